<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for a stack split over a wired link (`sslrl up`, network lan): UDPv4 only (shared
     memory cannot cross hosts, and a node that would use it for local peers and UDP for remote ones doubles the
     traffic paths), 4 MB socket buffers (the default 212 KB ones lost 27 % of one raw camera's frames, 90 % under
     load), a 10 s participant lease announced every second so that a short link cut does not drop the peer.
     The kernel must allow the buffers: net.core.rmem_max and net.core.wmem_max >= 4194304 (`sslrl doctor`
     checks with network lan). Peers come from ROS_STATIC_PEERS, set by the launcher from the robot-host /
     learner-host options, with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_lan</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>4194304</sendBufferSize>
      <receiveBufferSize>4194304</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="sslrl_lan" is_default_profile="true">
    <rtps>
      <sendSocketBufferSize>4194304</sendSocketBufferSize>
      <listenSocketBufferSize>4194304</listenSocketBufferSize>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>10</sec></leaseDuration>
          <leaseAnnouncement><sec>1</sec></leaseAnnouncement>
        </discovery_config>
      </builtin>
      <userTransports>
        <transport_id>udp_lan</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
