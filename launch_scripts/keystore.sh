#!/usr/bin/env bash
# An SROS2-layout DDS Security keystore made with the OpenSSL CLI only (no sros2 /
# `ros2 security` needed), readable by the nodes (RustDDS) and by rclpy nodes under
# rmw_cyclonedds_cpp (ROS_SECURITY_KEYSTORE=<dir>).
#
#   launch_scripts/keystore.sh create  KEYSTORE                 # CA + governance
#   launch_scripts/keystore.sh enclave KEYSTORE /hsmm/operator  # one enclave (identity + permissions)
#
# Layout (the one `ros2 security create_keystore` / `create_enclave` makes):
#   public/ca.cert.pem            the CA's certificate; identity_ca.cert.pem and
#                                 permissions_ca.cert.pem link to it (one CA for both)
#   private/ca.key.pem            the CA's key (identity_ca.key.pem, permissions_ca.key.pem link)
#   enclaves/governance.xml, .p7s the domain rules, S/MIME-signed by the permissions CA
#   enclaves/<enclave>/cert.pem   the enclave's identity, CN=<enclave>, signed by the identity CA
#                     key.pem     its private key (unencrypted, mode 600)
#                     identity_ca.cert.pem, permissions_ca.cert.pem, governance.p7s (links)
#                     permissions.xml, .p7s   may publish/subscribe every topic on domains
#                                 0-230 (KEYSTORE_DOMAINS="0 230"; Cyclone DDS refuses a domain above 230), signed
#
# Keys are ECDSA P-256 in PKCS#8 PEM (RustDDS reads no other form), signatures SHA-256 (what SROS2 makes, and what both RustDDS and
# Cyclone DDS accept). The governance: no unauthenticated participants, join access
# control on, discovery and liveliness encrypted, RTPS messages signed, every
# topic's submessages encrypted (metadata_protection_kind ENCRYPT: the whole DATA
# submessage, payload included, is encrypted on the wire) and, as in SROS2's
# governance, every payload too (data_protection_kind ENCRYPT: a second,
# payload-level encryption, end to end through relays), read and write access
# control on every topic. KEYSTORE_DATA_PROTECTION=NONE (or SIGN) sets the
# payload's protection otherwise.
set -euo pipefail

usage() {
    echo "usage: $0 create KEYSTORE | enclave KEYSTORE /ENCLAVE/PATH" >&2
    exit 2
}
[ "$#" -ge 2 ] || usage
verb=$1
ks=$2
command -v openssl >/dev/null || { echo "keystore.sh: openssl not found" >&2; exit 1; }

days=3650
now=$(date -u +%Y-%m-%dT%H:%M:%S)
until=$(date -u -d "+$days days" +%Y-%m-%dT%H:%M:%S)
read -r dmin dmax <<<"${KEYSTORE_DOMAINS:-0 230}"
data_protection="${KEYSTORE_DATA_PROTECTION:-ENCRYPT}"

# S/MIME signature (text, detached) of $1 into $2 with the permissions CA.
sign() {
    openssl smime -sign -text -in "$1" -out "$2" \
        -signer "$ks/public/permissions_ca.cert.pem" -inkey "$ks/private/permissions_ca.key.pem"
}

create() {
    if [ -e "$ks/public/ca.cert.pem" ]; then
        echo "keystore.sh: $ks already holds a keystore" >&2
        exit 1
    fi
    mkdir -p "$ks/public" "$ks/private" "$ks/enclaves"
    chmod 700 "$ks/private"
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$ks/private/ca.key.pem"
    chmod 600 "$ks/private/ca.key.pem"
    openssl req -x509 -new -key "$ks/private/ca.key.pem" -sha256 -days "$days" \
        -subj "/CN=sros2CA" -out "$ks/public/ca.cert.pem" \
        -addext basicConstraints=critical,CA:TRUE
    for role in identity_ca permissions_ca; do
        ln -sf ca.cert.pem "$ks/public/$role.cert.pem"
        ln -sf ca.key.pem "$ks/private/$role.key.pem"
    done
    cat >"$ks/enclaves/governance.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>$dmin</min><max>$dmax</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>SIGN</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>$data_protection</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
EOF
    sign "$ks/enclaves/governance.xml" "$ks/enclaves/governance.p7s"
    echo "keystore.sh: keystore $ks (CA CN=sros2CA)"
}

enclave() {
    local name=$1
    case "$name" in
        /*) ;;
        *) echo "keystore.sh: an enclave path is absolute (/name), not '$name'" >&2; exit 2 ;;
    esac
    [ -e "$ks/public/ca.cert.pem" ] || { echo "keystore.sh: $ks is not a keystore (run: $0 create $ks)" >&2; exit 1; }
    local dir="$ks/enclaves${name}"
    # Links relative to the enclave directory, as sros2 makes them.
    local up
    up=$(printf '%s' "${name#/}" | sed 's|[^/]*|..|g')
    mkdir -p "$dir"
    openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$dir/key.pem"
    chmod 600 "$dir/key.pem"
    # The CN is the enclave path itself; -subj needs its slashes escaped.
    openssl req -new -key "$dir/key.pem" -subj "/CN=${name//\//\\/}" -out "$dir/req.pem"
    openssl x509 -req -in "$dir/req.pem" -sha256 -days "$days" \
        -CA "$ks/public/identity_ca.cert.pem" -CAkey "$ks/private/identity_ca.key.pem" \
        -set_serial "0x$(openssl rand -hex 8)" -out "$dir/cert.pem" 2>/dev/null
    rm -f "$dir/req.pem"
    ln -sf "$up/../public/identity_ca.cert.pem" "$dir/identity_ca.cert.pem"
    ln -sf "$up/../public/permissions_ca.cert.pem" "$dir/permissions_ca.cert.pem"
    ln -sf "$up/governance.p7s" "$dir/governance.p7s"
    cat >"$dir/permissions.xml" <<EOF
<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="$name">
      <subject_name>CN=$name</subject_name>
      <validity>
        <not_before>$now</not_before>
        <not_after>$until</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>$dmin</min><max>$dmax</max></id_range>
        </domains>
        <publish>
          <topics><topic>*</topic></topics>
        </publish>
        <subscribe>
          <topics><topic>*</topic></topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
EOF
    sign "$dir/permissions.xml" "$dir/permissions.p7s"
    echo "keystore.sh: enclave $name in $dir"
}

case "$verb" in
    create) [ "$#" -eq 2 ] || usage; create ;;
    enclave) [ "$#" -eq 3 ] || usage; enclave "$3" ;;
    *) usage ;;
esac
