<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS over UDP on every interface (no shared memory), with non-blocking sends: the
     profile of a graph spread over several hosts (angle-coverage-launch
     --discovery-server). Peers are found through the discovery server(s) named in
     ROS_DISCOVERY_SERVER, which the launcher exports; no multicast is needed on the network.
     Shared memory and non_blocking_send are off and on for the reasons given in
     fastdds_udp.xml, the single-host profile. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_network</transport_id>
      <type>UDPv4</type>
      <non_blocking_send>true</non_blocking_send>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_network_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_network</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
