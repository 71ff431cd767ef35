#!/usr/bin/env bash
# Installs tshark (Wireshark's command-line dissector, Debian's package), the second outside
# ASTERIX decoder of asterix/tests/outside_tshark.rs. Non-interactive (no debconf question
# about capture privileges); idempotent. As root it runs apt-get directly, else via sudo.
set -euo pipefail
if command -v tshark >/dev/null 2>&1; then
  exit 0
fi
as_root=()
if [ "$(id -u)" -ne 0 ]; then
  as_root=(sudo -n)
fi
export DEBIAN_FRONTEND=noninteractive
"${as_root[@]}" apt-get update -qq
"${as_root[@]}" env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
  -o Dpkg::Options::=--force-confdef -o Dpkg::Options::=--force-confold tshark
command -v tshark >/dev/null
