<?xml version="1.0" encoding="UTF-8"?>
<!--
  armpc multi-host configuration: plants, services and supervisors on different hosts, unicast
  discovery, one named interface, no multicast. Every site-specific value comes from the
  environment (Cyclone expands ${VAR}, ${VAR:-default} and ${VAR:?message}), so one file serves
  every host; the systemd units read the values from /etc/armpc/armpc.env.

    ARMPC_DDS_INTERFACE  the network interface to use, by name (required; e.g. eth0, enp3s0)
    ARMPC_DDS_PEER1..4   unicast addresses of the other armpc hosts (ARMPC_DDS_PEER1 required).
                         Unused ones repeat ARMPC_DDS_PEER1, which Cyclone merges into one
                         locator. A host needs the others in its list, or they in theirs:
                         listing every other host on every host is the simple, robust choice.
                         The host itself is always a peer (127.0.0.1), so several armpc
                         processes on one host find each other too.
    ARMPC_DDS_DOMAIN     domain id, 0..230, default 0 (ports 7400 + 250 * domain upwards)
    ARMPC_DDS_TAG        discovery tag, default armpc: participants with different tags ignore
                         each other even in the same domain, which keeps two plants (or a test
                         bench and production) on one network apart

  A missing required value stops the process at start-up with the message given below, rather
  than letting Cyclone fall back to its default of multicast on every interface.

  Example (the network-namespace test, tests/netns/multihost.sh, uses 198.51.100.0/24):
    ARMPC_DDS_INTERFACE=eth0 ARMPC_DDS_PEER1=198.51.100.11 ARMPC_DDS_PEER2=198.51.100.12 \
    ARMPC_DDS_DOMAIN=3 ARMPC_DDS_TAG=line1 \
    CYCLONEDDS_URI=file:///usr/share/armpc/cyclonedds/multihost.xml armpc-plant --config plant.yaml
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${ARMPC_DDS_INTERFACE:?ARMPC_DDS_INTERFACE must name the network interface (see /etc/armpc/armpc.env)}"/>
      </Interfaces>
      <!-- Unicast only: predictable on routed networks, on switches without IGMP snooping
           and in network namespaces; discovery goes to the peers listed below. -->
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <Tag>${ARMPC_DDS_TAG:-armpc}</Tag>
      <!-- Unicast discovery needs a participant index per process on a host; "auto" takes the
           lowest free one. A host runs a few armpc processes (a service, a plant gateway, a
           supervisor, a monitor), and discovery probes indices 0..MaxAutoParticipantIndex on
           every peer every SPDPInterval: 20 leaves room without flooding the peers. -->
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers>
        <!-- This host itself: with multicast off, two armpc processes on one host (a service
             and armpc-monitor, a plant gateway and a recorder) find each other only through
             a peer address of their own host. -->
        <Peer Address="127.0.0.1"/>
        <Peer Address="${ARMPC_DDS_PEER1:?ARMPC_DDS_PEER1 must give another armpc host's address (see /etc/armpc/armpc.env)}"/>
        <Peer Address="${ARMPC_DDS_PEER2:-${ARMPC_DDS_PEER1}}"/>
        <Peer Address="${ARMPC_DDS_PEER3:-${ARMPC_DDS_PEER1}}"/>
        <Peer Address="${ARMPC_DDS_PEER4:-${ARMPC_DDS_PEER1}}"/>
      </Peers>
      <!-- A host that dies without saying goodbye is forgotten after the lease; a service's
           liveliness (Status writer lease, armpc-service liveliness-lease-ms) is separate
           and shorter. -->
      <LeaseDuration>10s</LeaseDuration>
      <SPDPInterval>1s</SPDPInterval>
    </Discovery>
    <Internal>
      <!-- A reader that learns of a writer after that writer's first heartbeat drops the first
           sample it then receives and asks for it again only NackDelay later (100 ms by
           default). A Move lives for one sampling interval (its lifespan), so with the default
           the answer to a plant's first sample could expire before it is resent. -->
      <NackDelay>10ms</NackDelay>
      <!-- The sockets' receive buffer: Cyclone's default asks for 1 MiB and goes on with what the
           kernel grants. A service of thousands of loops receives bursts larger than that at
           start-up (every loop's first sample and Status within one interval): a full buffer
           drops datagrams, and their resends come after the answers' lifespan. ARMPC_DDS_RCVBUF
           (e.g. 4MiB; at most net.core.rmem_max, else the participant is not created) asks for
           more; the load driver sets it (docs/deploy.md). -->
      <SocketReceiveBufferSize min="${ARMPC_DDS_RCVBUF:-default}"/>
    </Internal>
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
