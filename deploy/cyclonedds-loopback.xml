<?xml version="1.0" encoding="UTF-8"?>
<!--
  kwsim: Cyclone DDS 0.10 profile that keeps discovery and data on loopback.
  Used by default by the tests, the benchmarks and the demo
  (deploy/kwsim.sh sets CYCLONEDDS_URI to this file unless one is given).

  Loopback has no multicast flag, so discovery is unicast: every participant
  takes a participant index (ParticipantIndex auto) and probes the unicast
  discovery ports of indices 0..MaxAutoParticipantIndex on 127.0.0.1.
  Raise MaxAutoParticipantIndex if a machine runs more than that many
  DDS processes at once.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <Internal>
      <!-- Volume chunks and X-ray images are hundreds of KiB: a burst of
           fragments needs a large socket buffer. -->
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
