<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS over UDP only (no shared memory), with non-blocking sends. The launcher uses it.
     A node killed with SIGKILL can leave a shared-memory port locked and stall every other
     reader of its topics; over UDP a dead peer only times out. Without non_blocking_send, a
     writer with a reader that was killed blocked in sendto for 1 to 3 s per message (measured
     with a SIGKILLed controller: the lock-step rounds then waited ros.lockstep_timeout each);
     non-blocking, a datagram that finds the socket buffer full is dropped and the reliable
     protocol sends it again. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_only</transport_id>
      <type>UDPv4</type>
      <non_blocking_send>true</non_blocking_send>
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
