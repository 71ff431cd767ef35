//! Cross-check against outside implementations: pymap3d (geodetic/ECEF/ENU/AER) and PROJ via
//! pyproj (`sterea`), driven through tests/python/geodesy_ref.py with the workspace venv.
//!
//! Every function is fed the same inputs on both sides (sent as JSON, radians and metres), and
//! compared field by field. The worst difference of each quantity is printed (run with
//! `--nocapture` to see the table) and must stay under a tolerance far inside 1 mm / 1e-9 rad: 1e-7 m for positions, 1e-12 rad
//! for directions, 1e-9 for PROJ's (numerically differentiated) scale and convergence.

use std::f64::consts::{PI, TAU};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use boresight_geo::{Azimuth, Ecef, Enu, Geodetic, LocalFrame, PlaneXy, Stereographic, WGS84_A_M};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

const SEED: u64 = 0x0b0e_5167;
const POINTS_PER_ORIGIN: usize = 120;
const MAX_DISTANCE_M: f64 = 400_000.0;

/// Origins: Frankfurt, Sydney, Iceland, Fiji (its disc crosses the antimeridian), Svalbard
/// (high latitude), and the equator / prime meridian.
const ORIGINS_DEG: [(f64, f64, f64); 6] = [
    (50.03, 8.57, 111.0),
    (-33.9, 151.2, 6.0),
    (64.0, -21.0, 50.0),
    (-17.75, 179.5, 20.0),
    (78.25, 15.5, 30.0),
    (0.0, 0.0, 0.0),
];

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The venv interpreter, as the conventions say: env BORESIGHT_PYTHON, else <root>/.venv.
fn python() -> PathBuf {
    let path = match std::env::var_os("BORESIGHT_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => workspace_root().join(".venv/bin/python"),
    };
    assert!(
        path.exists(),
        "Python with pymap3d/pyproj not found at {} (BORESIGHT_PYTHON or <workspace>/.venv): \
         run scripts/setup-python.sh",
        path.display()
    );
    path
}

fn run_reference(request: &Value) -> Value {
    let script = workspace_root().join("tests/python/geodesy_ref.py");
    let mut child = Command::new(python())
        .arg(&script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| {
            panic!(
                "cannot start {}: {e}; run scripts/setup-python.sh",
                script.display()
            )
        });
    let body = serde_json::to_vec(request).expect("request serialises");
    child
        .stdin
        .take()
        .expect("stdin is piped")
        .write_all(&body)
        .expect("write request to geodesy_ref.py");
    let out = child.wait_with_output().expect("geodesy_ref.py runs");
    assert!(
        out.status.success(),
        "geodesy_ref.py failed ({}): {}\n(if pymap3d/pyproj are missing: run scripts/setup-python.sh)",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("geodesy_ref.py answers JSON")
}

/// Destination on a sphere (independent of the crate) so inputs do not come from the code
/// under test; exact positions do not matter, only their spread.
fn destination(o: &Geodetic, distance_m: f64, bearing_rad: f64) -> (f64, f64) {
    let delta = distance_m / 6_371_000.0;
    let (sl, cl) = o.lat_rad.sin_cos();
    let lat = (sl * delta.cos() + cl * delta.sin() * bearing_rad.cos()).asin();
    let lon =
        o.lon_rad + (bearing_rad.sin() * delta.sin() * cl).atan2(delta.cos() - sl * lat.sin());
    (lat, (lon + PI).rem_euclid(TAU) - PI)
}

struct Case {
    origin: Geodetic,
    geodetic: Vec<Geodetic>,
    ecef: Vec<Ecef>,
    enu: Vec<Enu>,
    plane: Vec<PlaneXy>,
}

fn make_case(rng: &mut ChaCha8Rng, (lat, lon, alt): (f64, f64, f64)) -> Case {
    let origin = Geodetic::from_degrees(lat, lon, alt);
    let mut geodetic = vec![origin]; // the origin itself: zero range, zero plane coordinates
    let mut ecef = Vec::new();
    let mut enu = Vec::new();
    let mut plane = vec![PlaneXy { x_m: 0.0, y_m: 0.0 }];
    for i in 0..POINTS_PER_ORIGIN {
        // Uniform over the disc, plus a few exactly on the 400 km rim.
        let d = if i < 8 {
            MAX_DISTANCE_M
        } else {
            MAX_DISTANCE_M * rng.random::<f64>().sqrt()
        };
        let bearing = rng.random_range(0.0..TAU);
        let (plat, plon) = destination(&origin, d, bearing);
        geodetic.push(Geodetic {
            lat_rad: plat,
            lon_rad: plon,
            alt_m: rng.random_range(0.0..13_000.0),
        });

        // ECEF inputs for the reverse transform: a wider height band (−500 m .. 20 km).
        let (elat, elon) = destination(
            &origin,
            MAX_DISTANCE_M * rng.random::<f64>().sqrt(),
            rng.random_range(0.0..TAU),
        );
        let h = rng.random_range(-500.0..20_000.0);
        let (sl, cl) = elat.sin_cos();
        let n = WGS84_A_M / (1.0 - boresight_geo::WGS84_E2 * sl * sl).sqrt();
        ecef.push(Ecef {
            x_m: (n + h) * cl * elon.cos(),
            y_m: (n + h) * cl * elon.sin(),
            z_m: (n * (1.0 - boresight_geo::WGS84_E2) + h) * sl,
        });

        let r = MAX_DISTANCE_M * rng.random::<f64>().sqrt();
        let b = rng.random_range(0.0..TAU);
        enu.push(Enu {
            east_m: r * b.sin(),
            north_m: r * b.cos(),
            up_m: rng.random_range(-13_000.0..13_000.0),
        });

        let r = MAX_DISTANCE_M * rng.random::<f64>().sqrt();
        let b = rng.random_range(0.0..TAU);
        plane.push(PlaneXy {
            x_m: r * b.sin(),
            y_m: r * b.cos(),
        });
    }
    Case {
        origin,
        geodetic,
        ecef,
        enu,
        plane,
    }
}

fn request(cases: &[Case]) -> Value {
    let cases: Vec<Value> = cases
        .iter()
        .map(|c| {
            json!({
                "origin": {
                    "lat_deg": c.origin.lat_deg(), "lon_deg": c.origin.lon_deg(),
                    "lat_rad": c.origin.lat_rad, "lon_rad": c.origin.lon_rad, "alt_m": c.origin.alt_m,
                },
                "geodetic": c.geodetic.iter().map(|g| [g.lat_rad, g.lon_rad, g.alt_m]).collect::<Vec<_>>(),
                "ecef": c.ecef.iter().map(|e| [e.x_m, e.y_m, e.z_m]).collect::<Vec<_>>(),
                "enu": c.enu.iter().map(|e| [e.east_m, e.north_m, e.up_m]).collect::<Vec<_>>(),
                "plane": c.plane.iter().map(|p| [p.x_m, p.y_m]).collect::<Vec<_>>(),
            })
        })
        .collect();
    json!({ "cases": cases })
}

fn rows(answer: &Value, key: &str, n: usize) -> Vec<Vec<f64>> {
    let list = answer[key]
        .as_array()
        .unwrap_or_else(|| panic!("answer lacks {key}"));
    assert_eq!(list.len(), n, "{key}: wrong number of rows");
    list.iter()
        .map(|r| {
            r.as_array()
                .unwrap_or_else(|| panic!("{key}: row is not a list"))
                .iter()
                .map(|v| {
                    v.as_f64()
                        .unwrap_or_else(|| panic!("{key}: not a number: {v}"))
                })
                .collect()
        })
        .collect()
}

/// Angle difference wrapped to (−π, π].
fn wrap(d: f64) -> f64 {
    let w = (d + PI).rem_euclid(TAU) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}

/// Geodetic difference in metres (latitude, longitude along the parallel, height).
fn geodetic_diff_m(a: &Geodetic, lat: f64, lon: f64, alt: f64) -> [f64; 3] {
    let r = WGS84_A_M + a.alt_m;
    [
        (a.lat_rad - lat) * r,
        wrap(a.lon_rad - lon) * r * a.lat_rad.cos(),
        a.alt_m - alt,
    ]
}

/// Worst absolute difference of one quantity, with where it happened.
struct Worst {
    name: &'static str,
    unit: &'static str,
    tol: f64,
    value: f64,
    at: String,
}

impl Worst {
    fn new(name: &'static str, unit: &'static str, tol: f64) -> Self {
        Self {
            name,
            unit,
            tol,
            value: 0.0,
            at: String::new(),
        }
    }
    fn add(&mut self, diff: f64, at: impl FnOnce() -> String) {
        // NaN counts as the worst possible difference.
        let d = if diff.is_nan() {
            f64::INFINITY
        } else {
            diff.abs()
        };
        if d > self.value {
            self.value = d;
            self.at = at();
        }
    }
}

#[test]
fn agrees_with_pymap3d_and_proj() {
    let mut rng = ChaCha8Rng::seed_from_u64(SEED);
    let cases: Vec<Case> = ORIGINS_DEG
        .iter()
        .map(|&o| make_case(&mut rng, o))
        .collect();
    let total: usize = cases.iter().map(|c| c.geodetic.len()).sum();
    assert!(total >= 500, "{total} points");
    let answer = run_reference(&request(&cases));
    let answers = answer["cases"].as_array().expect("cases list");
    assert_eq!(answers.len(), cases.len());

    let mut ecef_pos = Worst::new("geodetic2ecef position", "m", 1e-7);
    let mut rev_h = Worst::new("ecef2geodetic horizontal", "m", 1e-7);
    let mut rev_alt = Worst::new("ecef2geodetic altitude", "m", 1e-7);
    let mut enu_pos = Worst::new("geodetic2enu position", "m", 1e-7);
    let mut enu_inv_h = Worst::new("enu2geodetic horizontal", "m", 1e-7);
    let mut enu_inv_alt = Worst::new("enu2geodetic altitude", "m", 1e-7);
    let mut aer_az = Worst::new("geodetic2aer azimuth (r > 1 km)", "rad", 1e-12);
    let mut aer_el = Worst::new("geodetic2aer elevation (r > 1 km)", "rad", 1e-12);
    let mut aer_r = Worst::new("geodetic2aer slant range", "m", 1e-7);
    let mut st_fwd = Worst::new("sterea forward x,y", "m", 1e-7);
    let mut st_inv = Worst::new("sterea inverse lat,lon", "m", 1e-7);
    let mut st_k = Worst::new("sterea scale factor vs PROJ factors", "1", 1e-9);
    let mut st_gamma = Worst::new("sterea convergence vs PROJ factors", "rad", 1e-9);

    for (case, ans) in cases.iter().zip(answers) {
        let n = case.geodetic.len();
        let frame = LocalFrame::new(case.origin);
        let stereo = Stereographic::new(case.origin);
        let o = case.origin;
        let tag = |i: usize| format!("origin ({:.2}, {:.2}) point {i}", o.lat_deg(), o.lon_deg());

        for (i, (g, r)) in case
            .geodetic
            .iter()
            .zip(rows(ans, "geodetic2ecef", n))
            .enumerate()
        {
            let e = g.to_ecef();
            ecef_pos.add(
                e.distance_m(&Ecef {
                    x_m: r[0],
                    y_m: r[1],
                    z_m: r[2],
                }),
                || tag(i),
            );
        }
        for (i, (p, r)) in case
            .ecef
            .iter()
            .zip(rows(ans, "ecef2geodetic", case.ecef.len()))
            .enumerate()
        {
            let g = p.to_geodetic();
            let d = geodetic_diff_m(&g, r[0], r[1], r[2]);
            rev_h.add(d[0].hypot(d[1]), || tag(i));
            rev_alt.add(d[2], || tag(i));
        }
        for (i, (g, r)) in case
            .geodetic
            .iter()
            .zip(rows(ans, "geodetic2enu", n))
            .enumerate()
        {
            let e = frame.enu_from_geodetic(g);
            enu_pos.add(
                (e.east_m - r[0])
                    .hypot(e.north_m - r[1])
                    .hypot(e.up_m - r[2]),
                || tag(i),
            );
        }
        for (i, (e, r)) in case
            .enu
            .iter()
            .zip(rows(ans, "enu2geodetic", case.enu.len()))
            .enumerate()
        {
            let g = frame.geodetic_from_enu(e);
            let d = geodetic_diff_m(&g, r[0], r[1], r[2]);
            enu_inv_h.add(d[0].hypot(d[1]), || tag(i));
            enu_inv_alt.add(d[2], || tag(i));
        }
        for (i, (g, r)) in case
            .geodetic
            .iter()
            .zip(rows(ans, "geodetic2aer", n))
            .enumerate()
        {
            let p = frame.polar_of(&g.to_ecef());
            aer_r.add(p.slant_range_m - r[2], || tag(i));
            // Directions of points metres from the origin are rounding noise on both sides.
            if p.slant_range_m > 1_000.0 {
                aer_az.add(
                    p.azimuth.signed_diff_rad(Azimuth::from_radians(r[0])),
                    || tag(i),
                );
                aer_el.add(p.elevation_rad - r[1], || tag(i));
            }
        }
        let factors = rows(ans, "sterea_factors", n);
        for (i, (g, r)) in case
            .geodetic
            .iter()
            .zip(rows(ans, "sterea_forward", n))
            .enumerate()
        {
            let p = stereo.project(g);
            st_fwd.add((p.x_m - r[0]).hypot(p.y_m - r[1]), || tag(i));
            let f = &factors[i];
            let k = stereo.scale_factor(&p);
            st_k.add((k - f[0]).abs().max((k - f[1]).abs()), || tag(i));
            st_gamma.add(wrap(stereo.convergence_rad(&p) - f[2]), || tag(i));
        }
        for (i, (p, r)) in case
            .plane
            .iter()
            .zip(rows(ans, "sterea_inverse", case.plane.len()))
            .enumerate()
        {
            let g = stereo.unproject(p, 0.0);
            let d = geodetic_diff_m(&g, r[0], r[1], 0.0);
            st_inv.add(d[0].hypot(d[1]), || tag(i));
        }
    }

    let all = [
        &ecef_pos,
        &rev_h,
        &rev_alt,
        &enu_pos,
        &enu_inv_h,
        &enu_inv_alt,
        &aer_az,
        &aer_el,
        &aer_r,
        &st_fwd,
        &st_inv,
        &st_k,
        &st_gamma,
    ];
    println!(
        "boresight-geo vs {} ({} points over {} origins):",
        answer["versions"],
        total,
        cases.len()
    );
    println!(
        "{:<40} {:>12} {:>10}  {:<5} at",
        "quantity", "worst", "tolerance", "unit"
    );
    for w in all {
        println!(
            "{:<40} {:>12.3e} {:>10.0e}  {:<5} {}",
            w.name, w.value, w.tol, w.unit, w.at
        );
    }
    let failed: Vec<&str> = all
        .iter()
        .filter(|w| w.value > w.tol) // NaN was recorded as infinity
        .map(|w| w.name)
        .collect();
    assert!(failed.is_empty(), "over tolerance: {failed:?}");
}
