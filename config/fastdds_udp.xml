<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS over UDP on loopback only (no shared memory), with non-blocking sends. The
     launcher uses it with ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT: with LOCALHOST,
     rmw_fastrtps replaces the profile's transports by its own, shared memory among them
     (measured: /dev/shm/fastrtps_port* mapped by every node in spite of this file), so the
     localhost-only discovery is set here instead: unicast on 127.0.0.1, no multicast, peers
     found on the well-known ports of up to 32 participants per domain.
     A node killed with SIGKILL can leave a shared-memory port locked and stall every other
     reader of its topics (eProsima/Fast-DDS#5469); over UDP a dead peer only times out.
     Without non_blocking_send, a writer with a reader that was killed blocked in sendto for
     1 to 3 s per message; non-blocking, a datagram that finds the socket buffer full is
     dropped and the reliable protocol sends it again. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_only</transport_id>
      <type>UDPv4</type>
      <non_blocking_send>true</non_blocking_send>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
      <maxInitialPeersRange>32</maxInitialPeersRange>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_only_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <metatrafficUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
      <userTransports>
        <transport_id>udp_only</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
