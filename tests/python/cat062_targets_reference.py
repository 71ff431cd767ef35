#!/usr/bin/env python3
"""Outside reference for boresight's CAT062 output (boresight_asterix::mapping::
cat062_from_target): decodes the datagrams with PyPI `libasterix` (through
`describe_datagram` of asterix_libasterix.py beside this file, so the field names are the
same as in the codec's checks) and, independently of boresight's geodesy, inverts each
target's true system-plane position with PROJ `sterea` (pyproj), so the Rust test can
check that the WGS-84 position in I062/105 is the one of the system-plane position.

Usage: cat062_targets_reference.py IN OUT LAT0_DEG LON0_DEG
  IN:  JSON lines {"data": hex datagram, "xy": [[x_m, y_m], ...] one per record}
  OUT: JSON lines {"blocks": [...] as describe_datagram gives, "ref_latlon": [[lat_deg, lon_deg], ...]}
"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from asterix_libasterix import describe_datagram  # noqa: E402
import pyproj  # noqa: E402


def main():
    inp, out, lat0, lon0 = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    # The string boresight-geo documents for its system plane.
    proj = pyproj.Proj(proj="sterea", lat_0=lat0, lon_0=lon0, k=1, x_0=0, y_0=0, ellps="WGS84")
    with open(inp) as f, open(out, "w") as o:
        for line in f:
            line = line.strip()
            if not line:
                continue
            req = json.loads(line)
            d = describe_datagram(bytes.fromhex(req["data"]))
            ref = []
            for x, y in req["xy"]:
                lon, lat = proj(x, y, inverse=True, errcheck=True)
                ref.append([float(lat), float(lon)])
            o.write(json.dumps({"blocks": d["blocks"], "ref_latlon": ref}) + "\n")


if __name__ == "__main__":
    main()
