<?xml version="1.0" encoding="UTF-8"?>
<!--
  kwsim: Fast DDS 2.9 participant profile that meets Cyclone DDS configured
  by deploy/cyclonedds-loopback.xml (unicast discovery on 127.0.0.1,
  participant indices 0..40). UDPv4 on 127.0.0.1 only: no shared memory
  (Cyclone has none) and no multicast (loopback has none). The initial peer
  has no port: Fast DDS then probes the discovery port of every participant
  index below maxInitialPeersRange (7400 + 250 * domain + 10 + 2 * index).
  Use it as FASTRTPS_DEFAULT_PROFILES_FILE, or load it and create the
  participant with profile "kwsim_loopback" (kwsim-fastdds-peer - -xml FILE).
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>kwsim_udp_loopback</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
        <maxInitialPeersRange>41</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="kwsim_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>kwsim_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
