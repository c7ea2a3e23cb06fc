<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for a stack split over Wi-Fi (`sslrl up`, network wifi): UDPv4 only, 4 MB socket
     buffers, and DDS messages of at most 1400 bytes so that no sample is split into IP fragments (one lost
     fragment loses the whole frame: a 100x100 frame is 21 fragments and lost 9 to 11 % at 0.5 % packet loss);
     reliable topics then repair single lost packets. A 20 s participant lease announced every 2 s rides through
     a radio's dropouts. The kernel must allow the buffers: net.core.rmem_max and net.core.wmem_max >= 4194304
     (`sslrl doctor` checks with network wifi). Peers come from ROS_STATIC_PEERS (the launcher's robot-host /
     learner-host options), with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_wifi</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
      <maxMessageSize>1400</maxMessageSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="sslrl_wifi" is_default_profile="true">
    <rtps>
      <sendSocketBufferSize>4194304</sendSocketBufferSize>
      <listenSocketBufferSize>4194304</listenSocketBufferSize>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>20</sec></leaseDuration>
          <leaseAnnouncement><sec>2</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
      <userTransports>
        <transport_id>udp_wifi</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
