<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS over UDP only (no shared memory). The launcher uses it: a node killed with
     SIGKILL can leave a shared-memory port locked and stall every other reader of its topics;
     over UDP a dead peer only times out. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_only</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_only_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>udp_only</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
