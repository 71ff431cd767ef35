#!/usr/bin/env python3
"""Outside reference for the boresight-geo crate (geo/tests/outside_reference.rs).

Reads one JSON document on stdin and answers with one JSON document on stdout. All angles are
radians, all lengths metres, so no degree conversion blurs the comparison.

Input:
  {"cases": [{
      "origin":   {"lat_deg": .., "lon_deg": .., "lat_rad": .., "lon_rad": .., "alt_m": ..},
      "geodetic": [[lat_rad, lon_rad, alt_m], ...],   # inputs of the forward functions
      "ecef":     [[x_m, y_m, z_m], ...],             # inputs of ecef2geodetic
      "enu":      [[east_m, north_m, up_m], ...],     # inputs of enu2geodetic
      "plane":    [[x_m, y_m], ...]                   # inputs of the sterea inverse
  }, ...]}

Output (one list per function, in input order):
  {"versions": {...}, "cases": [{
      "geodetic2ecef":  [[x, y, z]]            from "geodetic"   (pymap3d)
      "ecef2geodetic":  [[lat, lon, alt]]      from "ecef"       (pymap3d)
      "geodetic2enu":   [[e, n, u]]            from "geodetic", frame at origin (pymap3d)
      "enu2geodetic":   [[lat, lon, alt]]      from "enu", frame at origin (pymap3d)
      "geodetic2aer":   [[az, el, srange]]     from "geodetic", seen from origin (pymap3d)
      "sterea_forward": [[x, y]]               from "geodetic" (pyproj / PROJ sterea)
      "sterea_inverse": [[lat, lon]]           from "plane"    (pyproj / PROJ sterea)
      "sterea_factors": [[k_meridional, k_parallel, convergence]] from "geodetic"
          convergence: clockwise angle from grid +y to true north, atan2(dx/dphi, dy/dphi)
          from PROJ's (numerically differentiated) factors.
  }]}

Any failure exits non-zero with a message on stderr.
"""

import json
import math
import sys

import pymap3d
import pyproj


def sterea(origin):
    # Same string the crate documents: +proj=sterea +lat_0 +lon_0 +k=1 +x_0=0 +y_0=0 +ellps=WGS84.
    return pyproj.Proj(
        proj="sterea",
        lat_0=origin["lat_deg"],
        lon_0=origin["lon_deg"],
        k=1,
        x_0=0,
        y_0=0,
        ellps="WGS84",
    )


def run_case(case):
    ell = pymap3d.Ellipsoid.from_name("wgs84")
    o = case["origin"]
    lat0, lon0, h0 = o["lat_rad"], o["lon_rad"], o["alt_m"]
    proj = sterea(o)
    out = {
        "geodetic2ecef": [],
        "ecef2geodetic": [],
        "geodetic2enu": [],
        "enu2geodetic": [],
        "geodetic2aer": [],
        "sterea_forward": [],
        "sterea_inverse": [],
        "sterea_factors": [],
    }
    for lat, lon, alt in case["geodetic"]:
        out["geodetic2ecef"].append(list(pymap3d.geodetic2ecef(lat, lon, alt, ell=ell, deg=False)))
        out["geodetic2enu"].append(
            list(pymap3d.geodetic2enu(lat, lon, alt, lat0, lon0, h0, ell=ell, deg=False))
        )
        out["geodetic2aer"].append(
            list(pymap3d.geodetic2aer(lat, lon, alt, lat0, lon0, h0, ell=ell, deg=False))
        )
        x, y = proj(lon, lat, radians=True, errcheck=True)
        out["sterea_forward"].append([x, y])
        f = proj.get_factors(lon, lat, radians=True, errcheck=True)
        out["sterea_factors"].append(
            [f.meridional_scale, f.parallel_scale, math.atan2(f.dx_dphi, f.dy_dphi)]
        )
    for x, y, z in case["ecef"]:
        out["ecef2geodetic"].append(list(pymap3d.ecef2geodetic(x, y, z, ell=ell, deg=False)))
    for e, n, u in case["enu"]:
        out["enu2geodetic"].append(
            list(pymap3d.enu2geodetic(e, n, u, lat0, lon0, h0, ell=ell, deg=False))
        )
    for x, y in case["plane"]:
        lon, lat = proj(x, y, inverse=True, radians=True, errcheck=True)
        out["sterea_inverse"].append([lat, lon])
    # Plain floats only (pymap3d may hand back numpy-free scalars, but be explicit).
    for key, rows in out.items():
        out[key] = [[float(v) for v in row] for row in rows]
    return out


def main():
    try:
        request = json.load(sys.stdin)
        answer = {
            "versions": {
                "pymap3d": pymap3d.__version__,
                "pyproj": pyproj.__version__,
                "proj": pyproj.proj_version_str,
            },
            "cases": [run_case(c) for c in request["cases"]],
        }
    except Exception as exc:  # report, never half-answer
        print(f"geodesy_ref.py: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    json.dump(answer, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
