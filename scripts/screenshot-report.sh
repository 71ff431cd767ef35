#!/usr/bin/env bash
# Takes a screenshot of a boresight HTML report in headless Chromium (Debian's `chromium`,
# installed here when it is missing), so a person can check what the page shows:
#
#   bash scripts/screenshot-report.sh REPORT_DIR [OUT.png] [WIDTHxHEIGHT]
#
# REPORT_DIR holds index.html (written by `boresight demo --report REPORT_DIR`; when it is
# missing, that command is run first). OUT.png defaults to REPORT_DIR/screenshot.png, the
# window to 1400x3000. The page needs no network; Chromium is started with its background
# networking, updates and sync off.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
dir=${1:?usage: screenshot-report.sh REPORT_DIR [OUT.png] [WIDTHxHEIGHT]}
dir=$(mkdir -p "$dir" && cd "$dir" && pwd)
out=${2:-$dir/screenshot.png}
size=${3:-1400x3000}
if [ ! -f "$dir/index.html" ]; then
  (cd "$root" && cargo run -q --release -- demo --report "$dir")
fi
if ! command -v chromium >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
chromium --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
  --disable-background-networking --disable-component-update --disable-sync \
  --hide-scrollbars --user-data-dir="$profile" \
  --screenshot="$out" --window-size="${size/x/,}" "file://$dir/index.html" 2>/dev/null
echo "$out"
