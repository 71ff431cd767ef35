#!/usr/bin/env bash
# What the test suite left behind (issue 15, item 9): iceoryx2 files of the tests' prefixes in
# /dev/shm and /tmp/iceoryx2, the tests' scratch and run directories and prefix locks in the
# temporary directory.
#   bash scripts/leftovers.sh snapshot FILE   # before the tests: what exists already
#   bash scripts/leftovers.sh check FILE      # after: fails naming every new entry
# The tests name what they create after their process id (`bst_<test>_<pid>_`,
# `zz<pid>A`, `boresight-test-<test>-<pid>`, `boresight-bst_<test>_<pid>_`,
# `boresight-prefix-bst_<test>_<pid>_.lock`); an entry whose process still runs belongs to a
# test of someone else on this machine and is not counted.
set -euo pipefail
mode=${1:?snapshot or check}
file=${2:?state file}
tmp=${TMPDIR:-/tmp}

entries() {
  {
    find /dev/shm /tmp/iceoryx2 -maxdepth 3 \( -name 'bst_*' -o -name 'zz[0-9]*' \) 2>/dev/null || true
    find "$tmp" -maxdepth 1 \( -name 'boresight-test-*' -o -name 'boresight-bst_*' \
      -o -name 'boresight-prefix-bst_*' -o -name 'boresight-prefix-zz[0-9]*' \) 2>/dev/null || true
  } | sort -u
}

# The process id a test put into the entry's name (empty when none is found): for
# `bst_<test>_<pid>_…` the first field after `bst` that is all digits.
pid_of() {
  local name field
  name=$(basename "$1")
  if [[ $name =~ ^(boresight-prefix-|boresight-)?bst_(.*)$ ]]; then
    IFS=_ read -ra fields <<<"${BASH_REMATCH[2]}"
    for field in "${fields[@]:1}"; do
      if [[ $field =~ ^[0-9]+$ ]]; then
        echo "$field"
        return
      fi
    done
  elif [[ $name =~ ^(boresight-prefix-)?zz([0-9]+)A ]]; then
    echo "${BASH_REMATCH[2]}"
  elif [[ $name =~ ^boresight-test-.*-([0-9]+)$ ]]; then
    echo "${BASH_REMATCH[1]}"
  fi
}

case $mode in
  snapshot)
    entries >"$file"
    ;;
  check)
    left=()
    while IFS= read -r e; do
      [ -n "$e" ] || continue
      grep -qxF -- "$e" "$file" && continue
      pid=$(pid_of "$e")
      if [ -n "$pid" ] && [ -d "/proc/$pid" ]; then
        continue
      fi
      left+=("$e")
    done < <(entries)
    if [ ${#left[@]} -gt 0 ]; then
      echo "the tests left ${#left[@]} entries behind:" >&2
      printf '  %s\n' "${left[@]}" >&2
      exit 1
    fi
    echo "the tests left nothing behind (/dev/shm, /tmp/iceoryx2, $tmp)"
    ;;
  *)
    echo "usage: $0 snapshot|check FILE" >&2
    exit 2
    ;;
esac
