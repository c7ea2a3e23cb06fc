<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile for the stack: a 16 MB shared-memory segment so 640x480 rgb8 frames (921 KB) are not
     dropped (the default 512 KB segment loses 40-55 % of them), and UDP only on the loopback interface.
     For a multi-host setup remove the interfaceWhiteList. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>shm_large_frames</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
      <maxMessageSize>4194304</maxMessageSize>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="sslrl_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>shm_large_frames</transport_id>
        <transport_id>udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
