<?xml version="1.0" encoding="UTF-8"?>
<!--
  armpc multi-host template: service and plants on different hosts, unicast discovery.
  Every site-specific value comes from the environment (Cyclone expands ${VAR} and
  ${VAR:-default} in the configuration), so one file serves every host:

    ARMPC_DDS_INTERFACE  network interface name or address to use (required)
    ARMPC_DDS_PEER1..4   unicast addresses of the other hosts (ARMPC_DDS_PEER1 required;
                         unused ones default to 127.0.0.1, which costs nothing)
    ARMPC_DDS_DOMAIN     domain id, default 0
    ARMPC_DDS_TAG        discovery tag; participants with different tags ignore each
                         other, which keeps two plants on one network apart (default armpc)

  Example (the network-namespace recipe in deploy/ uses 198.51.100.0/24):
    ARMPC_DDS_INTERFACE=veth-host1 ARMPC_DDS_PEER1=198.51.100.2 \
    CYCLONEDDS_URI=file:///opt/armpc/deploy/cyclonedds/multihost.xml armpc-service ...
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${ARMPC_DDS_INTERFACE:?ARMPC_DDS_INTERFACE must name the network interface}"/>
      </Interfaces>
      <!-- Unicast only: predictable on routed networks, switches without IGMP snooping
           and network namespaces. -->
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <Tag>${ARMPC_DDS_TAG:-armpc}</Tag>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>
      <Peers>
        <Peer Address="${ARMPC_DDS_PEER1:?ARMPC_DDS_PEER1 must give another host's address}"/>
        <Peer Address="${ARMPC_DDS_PEER2:-127.0.0.1}"/>
        <Peer Address="${ARMPC_DDS_PEER3:-127.0.0.1}"/>
        <Peer Address="${ARMPC_DDS_PEER4:-127.0.0.1}"/>
      </Peers>
      <LeaseDuration>10s</LeaseDuration>
      <SPDPInterval>2s</SPDPInterval>
    </Discovery>
    <Tracing>
      <Verbosity>warning</Verbosity>
      <OutputFile>stderr</OutputFile>
    </Tracing>
  </Domain>
  <!-- An empty element with a concrete id: it adds no settings, but it is the id a
       participant created with DDS_DOMAIN_DEFAULT joins. The settings above apply to
       every domain id ("any"), so a participant that names its domain explicitly gets
       them too and can never fall back to Cyclone's multicast-on-every-interface default. -->
  <Domain Id="${ARMPC_DDS_DOMAIN:-0}"/>
</CycloneDDS>
