<?xml version="1.0" encoding="UTF-8"?>
<!--
  armpc loopback configuration: every test, CI job and the demo runs with
    CYCLONEDDS_URI=file://<repo>/deploy/cyclonedds/loopback.xml
  Nothing leaves 127.0.0.1: the only interface is lo, multicast is off and the only
  discovery peer is 127.0.0.1.

  Domain id: a participant created with DDS_DOMAIN_DEFAULT joins ARMPC_DDS_DOMAIN (default
  0), so concurrent tests on one machine each get their own domain and never see each
  other's samples. Keep it in 0..230: each domain owns a block of 250 UDP ports starting
  at 7400 + 250 * id. Discovery tag: ARMPC_DDS_TAG (default armpc), see below.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <!-- Belt and braces: even a misrouted packet must not leave the host. -->
      <DontRoute>true</DontRoute>
      <MaxMessageSize>65500B</MaxMessageSize>
    </General>
    <Discovery>
      <!-- Unicast discovery needs a participant index per process; "auto" takes the
           lowest free one. 100 indices fit 50+ processes with room to spare and keep
           every port (7400 + 250 * domain + 10 + 2 * index + 1) inside the domain's
           own 250-port block. -->
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>100</MaxAutoParticipantIndex>
      <Peers>
        <Peer Address="127.0.0.1"/>
      </Peers>
      <!-- Peers that vanish without saying goodbye (killed processes in fault tests)
           are dropped after this lease. -->
      <LeaseDuration>5s</LeaseDuration>
      <SPDPInterval>1s</SPDPInterval>
      <!-- Participants with a different tag ignore each other even on the same domain id
           and ports: the test suite sets one per build tree (ARMPC_DDS_TAG), so two
           checkouts testing at once never see each other's samples. -->
      <Tag>${ARMPC_DDS_TAG:-armpc}</Tag>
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
