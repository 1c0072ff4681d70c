<?xml version="1.0" encoding="UTF-8"?>
<!--
  kwsim: Cyclone DDS 0.10 profile for a training lab LAN (haptic PC running
  kwsim-server, display and GUI PCs, an instructor's PC, X-ray clients).

  Use it on every machine of the lab:
    KWSIM_DDS_CONFIG=/path/to/cyclonedds-lab.xml kwsim-server ...
  or pass it with each program's - -dds-config option.

  1. Pin the interface: set KWSIM_DDS_ADDRESS to this machine's address on
     the lab network (Cyclone expands ${VAR} and ${VAR:-default} in the
     file, so one copy serves every PC), e.g.
       KWSIM_DDS_ADDRESS=192.168.10.11 KWSIM_DDS_CONFIG=.../cyclonedds-lab.xml kwsim-gui
     Unset, it is 192.168.10.10. Or edit the address below, or use
     name="eth0". Pinning keeps DDS off Wi-Fi, VPN and docker bridges,
     which otherwise get picked and lose samples.
  2. Choose discovery:
     a) Multicast (default here): nothing else to set, every PC on the same
        subnet finds the others. Needs a switch that forwards multicast
        (IGMP snooping with a querier, or flooding). tests/lab runs three
        hosts (network namespaces on a Linux bridge) this way.
     b) Unicast peer list, when multicast is blocked: set AllowMulticast to
        false, ParticipantIndex to auto, and list every lab PC as a Peer.
  3. Keep the DDS domain the same on all PCs (KWSIM_DOMAIN, default 0) and
     different from any other lab sharing the network.
  4. Large samples (volume chunks, X-ray images) want a large socket receive
     buffer; raise net.core.rmem_max to at least 8 MB on the receiving PCs.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <!-- 1. this PC's address on the lab network -->
        <NetworkInterface address="${KWSIM_DDS_ADDRESS:-192.168.10.10}"/>
      </Interfaces>
      <!-- 2a. multicast for participant discovery (SPDP) only, data goes
           unicast; 2b: set to false -->
      <AllowMulticast>spdp</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <!-- 2b. unicast discovery: one Peer per lab PC
      <Peers>
        <Peer address="192.168.10.10"/>
        <Peer address="192.168.10.11"/>
        <Peer address="192.168.10.20"/>
      </Peers>
      -->
    </Discovery>
    <Internal>
      <SocketReceiveBufferSize min="2MB"/>
      <!-- A reliable writer's heartbeat slows from 100 ms by doubling once it
           has written nothing for five beats, up to 8 s by default: a reader
           that lost part of the volume's burst (a lossy link, a late joiner)
           then waits seconds per retransmit round. 1 s at most. -->
      <HeartbeatInterval max="1 s">100 ms</HeartbeatInterval>
      <!-- A reader that joins while the server writes its volume (3740
           chunks in a burst) catches up on the history through a per-reader
           re-order buffer, fed while the live burst goes on. With the
           defaults (256 queued deliveries, 128 re-ordered samples) a busy PC
           fills them, and Cyclone 0.10.2 then sometimes marked such a reader
           in sync with a few chunks never delivered (seen under 7-12 % loss:
           4 of 78 readers short by 1-11 bricks; with these 0 of 120). The
           client library also fetches the volume again when bricks stay
           missing (SessionMirror). Memory is only taken while samples wait. -->
      <DeliveryQueueMaxSamples>4096</DeliveryQueueMaxSamples>
      <PrimaryReorderMaxSamples>4096</PrimaryReorderMaxSamples>
      <SecondaryReorderMaxSamples>4096</SecondaryReorderMaxSamples>
    </Internal>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
</CycloneDDS>
