#!/usr/bin/env bash
# Test PKI for DDS Security (Cyclone DDS builtin plugins: PKI-DH authentication, permissions
# access control, AES-GCM cryptography), made with openssl:
#
#   deploy/security/make-pki.sh OUTDIR
#
# OUTDIR gets
#   identity_ca.{pem,key}        identity CA (signs the participants' certificates)
#   permissions_ca.{pem,key}     permissions CA (signs governance and permissions, S/MIME)
#   governance.{xml,p7s}         domains 0..230: authenticated participants only, join access
#                                control, every armpc topic read- and write-protected and encrypted
#   <id>.{cert.pem,key.pem}      identity of service, plant, supervisor, monitor, rogue
#   <id>.permissions.{xml,p7s}   what each identity may publish and subscribe (below)
#   forged/                      the rogue identity with permissions that grant everything, signed
#                                by a permissions CA of its own (the service must refuse it)
#
# Grants (topic level: docs/security.md says why not per loop):
#   service     publish Move, Status, Trend, Performance;
#               subscribe Measurement, Tuning, Setpoint, Limits, Move, Status
#               (the other services' Moves and Status: hot standby, solo conflicts)
#   plant       publish Measurement;           subscribe Move, Status, Tuning, Setpoint
#   supervisor  publish Tuning, Setpoint, Limits; subscribe Tuning, Setpoint, Limits, Status,
#               Move, Trend, Performance (auto --assessment; armpc-monitor serve with its slider)
#   monitor     (nothing);                     subscribe Status, Move, Trend, Performance
#   rogue       (nothing);                     subscribe Status   (valid certificate, no Tuning)
#
# Select an identity at run time with deploy/cyclonedds/secure.xml:
#   CYCLONEDDS_URI=file://$PWD/deploy/cyclonedds/secure.xml ARMPC_SECURITY_DIR=OUTDIR \
#   ARMPC_SECURITY_IDENTITY=supervisor armpc-supervisor set --loop siso --alpha 0.5
# The keys are unencrypted test keys: never use this PKI outside tests and demos.
set -euo pipefail

if [[ $# -ne 1 ]]; then
  echo "usage: $0 OUTDIR" >&2
  exit 2
fi
out=$1
mkdir -p "$out/forged"
out=$(cd "$out" && pwd)
command -v openssl >/dev/null || { echo "$0: openssl not found (apt-get install openssl)" >&2; exit 1; }

days=3650
org="armpc test"
# Permissions validity: from yesterday (clock skew between hosts) for ten years.
not_before=$(date -u -d '-1 day' +%Y-%m-%dT%H:%M:%S)
not_after=$(date -u -d "+${days} days" +%Y-%m-%dT%H:%M:%S)

# ECDSA P-256 keys: supported by the builtin authentication plugin and fast to make.
new_key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

new_ca() {  # new_ca DIR NAME COMMON_NAME
  new_key "$1/$2.key"
  openssl req -x509 -new -key "$1/$2.key" -sha256 -days "$days" -subj "/O=$org/CN=$3" \
    -addext "basicConstraints=critical,CA:TRUE" \
    -out "$1/$2.pem"
}

new_identity() {  # new_identity ID
  local id=$1
  new_key "$out/$id.key.pem"
  openssl req -new -key "$out/$id.key.pem" -subj "/O=$org/CN=armpc-$id" -out "$out/$id.csr"
  printf 'basicConstraints=CA:FALSE\nkeyUsage=critical,digitalSignature,keyAgreement\n' >"$out/$id.ext"
  openssl x509 -req -in "$out/$id.csr" -CA "$out/identity_ca.pem" -CAkey "$out/identity_ca.key" \
    -CAcreateserial -days "$days" -sha256 -extfile "$out/$id.ext" -out "$out/$id.cert.pem" 2>/dev/null
  rm -f "$out/$id.csr" "$out/$id.ext"
}

sign() {  # sign CA_DIR CA_NAME IN.xml OUT.p7s
  openssl smime -sign -text -in "$3" -out "$4" -signer "$1/$2.pem" -inkey "$1/$2.key"
}

topics() {  # topics NAME... -> <topic> elements of armpc_NAME
  local t
  for t in "$@"; do printf '            <topic>armpc_%s</topic>\n' "$t"; done
}

# permissions_xml ID "PUBLISHED TOPICS" "SUBSCRIBED TOPICS"
permissions_xml() {
  local id=$1 pub=$2 sub=$3
  cat <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="armpc_$id">
      <subject_name>CN=armpc-$id,O=$org</subject_name>
      <validity>
        <not_before>$not_before</not_before>
        <not_after>$not_after</not_after>
      </validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>230</max></id_range></domains>
XML
  if [[ -n $pub ]]; then
    printf '        <publish>\n          <topics>\n'
    # shellcheck disable=SC2086
    topics $pub
    printf '          </topics>\n        </publish>\n'
  fi
  if [[ -n $sub ]]; then
    printf '        <subscribe>\n          <topics>\n'
    # shellcheck disable=SC2086
    topics $sub
    printf '          </topics>\n        </subscribe>\n'
  fi
  cat <<XML
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
XML
}

governance_xml() {
  cat <<XML
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>230</max></id_range></domains>
      <!-- Only participants with an identity certificate of the identity CA take part. -->
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <!-- And only those the permissions CA granted this domain. -->
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>NONE</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>armpc_*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>SIGN</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
XML
}

new_ca "$out" identity_ca "armpc identity CA"
new_ca "$out" permissions_ca "armpc permissions CA"

governance_xml >"$out/governance.xml"
sign "$out" permissions_ca "$out/governance.xml" "$out/governance.p7s"

# What each identity may do, a row each: its id | the topics it publishes | the topics it subscribes
# to (read on descriptor 3, so that openssl in the loop cannot take the rows from stdin).
while IFS='|' read -r id publish subscribe <&3; do
  new_identity "$id"
  permissions_xml "$id" "$publish" "$subscribe" >"$out/$id.permissions.xml"
  sign "$out" permissions_ca "$out/$id.permissions.xml" "$out/$id.permissions.p7s"
done 3<<'RULES'
service|Move Status Trend Performance|Measurement Tuning Setpoint Limits Move Status
plant|Measurement|Move Status Tuning Setpoint
supervisor|Tuning Setpoint Limits|Tuning Setpoint Limits Status Move Trend Performance
monitor||Status Move Trend Performance
rogue||Status
RULES

# forged/: the rogue's real identity certificate, with a governance and permissions (everything
# granted) signed by a permissions CA nobody else trusts.
forged=$out/forged
cp "$out/identity_ca.pem" "$out/rogue.cert.pem" "$out/rogue.key.pem" "$forged/"
new_ca "$forged" permissions_ca "forged permissions CA"
cp "$out/governance.xml" "$forged/governance.xml"
sign "$forged" permissions_ca "$forged/governance.xml" "$forged/governance.p7s"
all="Measurement Setpoint Limits Move Tuning Status Trend Performance"
permissions_xml rogue "$all" "$all" >"$forged/rogue.permissions.xml"
sign "$forged" permissions_ca "$forged/rogue.permissions.xml" "$forged/rogue.permissions.p7s"

rm -f "$out/identity_ca.srl"
chmod 600 "$out"/*.key "$out"/*.key.pem "$forged"/*.key "$forged"/*.key.pem
echo "PKI in $out: identities service plant supervisor monitor rogue (and forged/rogue)"
