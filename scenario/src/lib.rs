//! The scenario file (docs/architecture.md, "Scenario file"): TOML, strictly
//! checked. Unknown keys and invalid values are errors that name the key and
//! the reason; [`Scenario::embedded_default`] is used when no file is given.
//!
//! Geometry: a radar's `position_m = [east, north, up]` is read as east/north
//! metres in the stereographic system plane tangent at `[origin]` and the
//! antenna's height above the WGS-84 ellipsoid, which is what a user means by
//! "a site 100 km east of the origin, 120 m high" (a point 100 km along the
//! tangent plane itself would float 785 m above the ground). Sites may instead
//! be given as `lat_deg`/`lon_deg`/`alt_m`. Target kinematics are given the
//! same way: horizontal motion in the system plane, altitude above the ellipsoid.
//!
//! Impairments (all optional, all off by default, so a scenario that names none of
//! them gives exactly the plots it always gave, but the Mode S aircraft's 25 ft Mode C
//! steps): a radar's systematic errors (`range_bias_m`, `range_gain_ppm`,
//! `azimuth_bias_deg`, `time_bias_s`), the plots a real radar adds or changes
//! (`false_plots_per_scan`, `primary_only_fraction`, `duplicate_fraction`, with the
//! primary radar's own `psr_sigma_range_m`/`psr_sigma_azimuth_deg`), the traffic's
//! transponders (`mode_s_fraction`, `non_cooperative_fraction`,
//! `transponder_delay_sigma_m`) and the `[atmosphere]` that turns geometric heights
//! into the pressure altitudes Mode C reports (`isa_deviation_k`, `geoid_height_m`).
//! Their semantics are on the fields of [`RadarSpec`], [`Traffic`] and [`Atmosphere`].

pub mod deployment;

use boresight_geo::{Geodetic, PlaneXy, Stereographic};
use boresight_wire::{RadarId, RadarSite, SystemOrigin, MAX_RADARS};
use serde::Deserialize;
use std::path::Path;

/// The embedded default scenario, as TOML text.
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("default.toml");

/// Default tangent point when a scenario gives none.
pub const DEFAULT_ORIGIN: SystemOrigin = SystemOrigin {
    lat_deg: 50.0,
    lon_deg: 8.5,
    alt_m: 0.0,
};
/// Default start time: 2026-06-01T11:58:00Z.
pub const DEFAULT_START_UTC_NS: i64 = 1_780_315_080 * 1_000_000_000;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScenarioError {
    #[error("cannot read scenario file {path}: {cause}")]
    Io { path: String, cause: String },
    #[error("{source_name}: line {line}: {message}")]
    Syntax {
        source_name: String,
        line: usize,
        message: String,
    },
    #[error("{source_name}: {key}: {reason}")]
    Invalid {
        source_name: String,
        key: String,
        reason: String,
    },
}

/// How a publisher batches plots on the wire.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Batching {
    /// One plot per sample (lowest latency), plus an empty watermark sample per sector.
    Plot,
    /// One slice per antenna sector (highest throughput).
    Sector,
}

/// One simulated radar.
#[derive(Debug, Clone, PartialEq)]
pub struct RadarSpec {
    /// What consumers know of the radar (site, σ, scan period, range).
    pub site: RadarSite,
    /// Antenna azimuth at t = 0 (degrees clockwise from true north).
    pub start_azimuth_deg: f64,
    /// Injected alignment error: measured azimuth = true + bias.
    pub azimuth_bias_deg: f64,
    /// Injected range offset, metres: measured range = (1 + g·10⁻⁶)·true + bias + noise.
    pub range_bias_m: f64,
    /// Injected range gain g, parts per million (a range clock off by g ppm; EUROCONTROL's
    /// limit, 1 m/NM, is 540 ppm): measured range = (1 + g·10⁻⁶)·true + bias + noise.
    pub range_gain_ppm: f64,
    /// The radar's clock error, seconds: a plot measured when the beam truly crosses the
    /// target at t is stamped t + bias (late when positive). Plots whose stamp would fall
    /// outside the run are not made.
    pub time_bias_s: f64,
    pub p_detect: f64,
    /// Mean number of false plots (clutter, angels, noise) per antenna revolution: each scan
    /// draws a Poisson count, each false plot uniform in area over the annulus from
    /// [`FALSE_PLOT_MIN_RANGE_M`] to `max_range_m`, primary-only (no Mode S, 3/A or C) and with
    /// `truth_id` 0 (no aircraft), stamped when the antenna points at it.
    pub false_plots_per_scan: f64,
    /// Fraction of the detections of transponder-equipped aircraft that come primary-only
    /// (the SSR reply was missed): position only, with the primary radar's σ.
    pub primary_only_fraction: f64,
    /// Fraction of detections that have a reflection in the same scan: a second plot with the
    /// same SSR data at an azimuth offset by ±[`REFLECTION_MIN_OFFSET_DEG`,
    /// `REFLECTION_MAX_OFFSET_DEG`] and a range longer by [`REFLECTION_MIN_EXCESS_M`,
    /// `REFLECTION_MAX_EXCESS_M`] (the reply travelled via a reflecting surface), stamped when
    /// the antenna points at it, `truth_id` 0 (no aircraft is where it shows).
    pub duplicate_fraction: f64,
    /// 1σ range noise of primary-only plots, metres (default: `site.sigma_range_m`).
    pub psr_sigma_range_m: f64,
    /// 1σ azimuth noise of primary-only plots, radians (default: `site.sigma_azimuth_rad`).
    pub psr_sigma_azimuth_rad: f64,
}

/// Most false plots one radar may make over a run (the expected count).
/// Slowest pacing a scenario may ask for (`speed`), × real time; 0 is "as fast as the
/// pipeline takes the plots". Slower would turn a minute into days (and overflow timers).
pub const MIN_SPEED: f64 = 1e-3;
/// Two radars closer than this share a site: their range circles are concentric, range
/// intersection (M1) has no baseline, and an estimate from them would be meaningless.
pub const MIN_SITE_SEPARATION_M: f64 = 100.0;

pub const MAX_FALSE_PLOTS_PER_RADAR: f64 = 20_000_000.0;
/// Nearest range of a false plot, metres (inside it a radar blanks its receiver).
pub const FALSE_PLOT_MIN_RANGE_M: f64 = 1_000.0;
/// Azimuth offset of a reflection from its aircraft's plot, degrees (either side).
pub const REFLECTION_MIN_OFFSET_DEG: f64 = 5.0;
pub const REFLECTION_MAX_OFFSET_DEG: f64 = 60.0;
/// Extra range of a reflection (the path via the reflector is longer), metres.
pub const REFLECTION_MIN_EXCESS_M: f64 = 100.0;
pub const REFLECTION_MAX_EXCESS_M: f64 = 3_000.0;

impl RadarSpec {
    pub fn geodetic(&self) -> Geodetic {
        Geodetic::from_degrees(self.site.lat_deg, self.site.lon_deg, self.site.alt_m)
    }
}

/// Random traffic drawn from the seed.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Traffic {
    pub count: u32,
    pub area_center_m: [f64; 2],
    pub area_radius_m: f64,
    pub altitude_m: [f64; 2],
    pub speed_mps: [f64; 2],
    #[serde(default)]
    pub turning_fraction: f64,
    /// Turn rates of turning aircraft, deg/s (coordinated, constant rate).
    #[serde(default = "default_turn_rate")]
    pub turn_rate_deg_s: [f64; 2],
    /// Fraction of the transponder-equipped aircraft that have Mode S (address, altitude in
    /// 25 ft); the others reply Mode 3/A and Mode C only (no address, altitude in 100 ft).
    #[serde(default = "one")]
    pub mode_s_fraction: f64,
    /// Fraction of the aircraft without a transponder: every plot of them is primary-only.
    #[serde(default)]
    pub non_cooperative_fraction: f64,
    /// 1σ of each aircraft's transponder reply delay error, as range, metres: drawn once per
    /// aircraft (Gaussian), added to every SSR range of it by every radar (ICAO Annex 10:
    /// 3 ± 0.5 µs for Mode A/C, 128 ± 0.25 µs for Mode S; 0.5 µs is 75 m of range).
    #[serde(default)]
    pub transponder_delay_sigma_m: f64,
}

/// The air the aircraft fly in, as far as Mode C sees it (`[atmosphere]`, optional).
///
/// The simulator's altitudes are geometric heights above the ellipsoid; an aircraft reports
/// its pressure altitude (standard setting 1013.25 hPa) in Mode C: h_MSL = h_ellipsoid −
/// `geoid_height_m`, then the pressure altitude of h_MSL in an ISA `isa_deviation_k` warmer
/// (boresight_simulator::altimetry gives the equations).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Atmosphere {
    /// Temperature deviation from the ISA at every pressure level, kelvin (warm > 0: the
    /// aircraft flies higher than its flight level says).
    #[serde(default)]
    pub isa_deviation_k: f64,
    /// Height of the geoid (mean sea level) above the ellipsoid, metres (EGM96 over Europe:
    /// 35-55 m).
    #[serde(default)]
    pub geoid_height_m: f64,
}

fn default_turn_rate() -> [f64; 2] {
    [0.75, 3.0]
}

/// One explicit target: straight line, or a constant-rate turn with `turn_rate_deg_s`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// [east, north] in the system plane, altitude above the ellipsoid, metres, at `start_s`.
    pub start_m: [f64; 3],
    /// [east, north, up] m/s.
    pub velocity_mps: [f64; 3],
    #[serde(default)]
    pub mode_s: Option<u32>,
    #[serde(default)]
    pub mode_3a: Option<u16>,
    /// Positive = clockwise (right) turn, deg/s; 0 = straight.
    #[serde(default)]
    pub turn_rate_deg_s: f64,
    /// When the target appears (s after start); it exists from then to the end.
    #[serde(default)]
    pub start_s: f64,
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub seed: u64,
    pub duration_s: f64,
    /// 0: as fast as the pipeline takes the plots (no loss); N: N × real time.
    pub speed: f64,
    pub start_utc_ns: i64,
    pub batching: Batching,
    /// Antenna sectors per scan: a sector's end is a watermark (and a slice with `Sector`).
    pub sectors_per_scan: u32,
    pub origin: SystemOrigin,
    pub radars: Vec<RadarSpec>,
    pub traffic: Option<Traffic>,
    pub targets: Vec<TargetSpec>,
    pub atmosphere: Atmosphere,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    seed: u64,
    duration_s: f64,
    #[serde(default)]
    speed: f64,
    #[serde(default)]
    start_utc: Option<toml::value::Datetime>,
    #[serde(default)]
    batching: Option<Batching>,
    #[serde(default)]
    sectors_per_scan: Option<u32>,
    #[serde(default)]
    origin: Option<RawOrigin>,
    radar: Vec<RawRadar>,
    #[serde(default)]
    traffic: Option<Traffic>,
    #[serde(default)]
    target: Vec<TargetSpec>,
    #[serde(default)]
    atmosphere: Option<Atmosphere>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOrigin {
    lat_deg: f64,
    lon_deg: f64,
    #[serde(default)]
    alt_m: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRadar {
    id: i64,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    position_m: Option<[f64; 3]>,
    #[serde(default)]
    lat_deg: Option<f64>,
    #[serde(default)]
    lon_deg: Option<f64>,
    #[serde(default)]
    alt_m: Option<f64>,
    scan_period_s: f64,
    #[serde(default)]
    start_azimuth_deg: f64,
    max_range_m: f64,
    sigma_range_m: f64,
    sigma_azimuth_deg: f64,
    #[serde(default)]
    azimuth_bias_deg: f64,
    #[serde(default)]
    range_bias_m: f64,
    #[serde(default)]
    range_gain_ppm: f64,
    #[serde(default)]
    time_bias_s: f64,
    #[serde(default = "one")]
    p_detect: f64,
    #[serde(default)]
    false_plots_per_scan: f64,
    #[serde(default)]
    primary_only_fraction: f64,
    #[serde(default)]
    duplicate_fraction: f64,
    #[serde(default)]
    psr_sigma_range_m: Option<f64>,
    #[serde(default)]
    psr_sigma_azimuth_deg: Option<f64>,
}

fn one() -> f64 {
    1.0
}

impl Scenario {
    /// The embedded default scenario.
    pub fn embedded_default() -> Self {
        // The embedded text is part of the build and covered by tests.
        Self::from_toml_str(DEFAULT_SCENARIO_TOML, "embedded default scenario")
            .unwrap_or_else(|e| unreachable!("embedded default scenario is invalid: {e}"))
    }

    /// Reads and validates a scenario file.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.display().to_string(),
            cause: e.to_string(),
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// `None` → the embedded default.
    pub fn load(path: Option<&Path>) -> Result<Self, ScenarioError> {
        match path {
            Some(p) => Self::from_file(p),
            None => Ok(Self::embedded_default()),
        }
    }

    /// Parses and validates scenario text; `source_name` names it in errors.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| {
            let line = e
                .span()
                .map(|s| text[..s.start.min(text.len())].lines().count().max(1))
                .unwrap_or(0);
            ScenarioError::Syntax {
                source_name: source_name.to_string(),
                line,
                message: e.message().trim().replace('\n', " "),
            }
        })?;
        Validator { source_name }.scenario(raw)
    }

    /// The stereographic system plane of this scenario.
    pub fn system_plane(&self) -> Stereographic {
        Stereographic::new(Geodetic::from_degrees(
            self.origin.lat_deg,
            self.origin.lon_deg,
            self.origin.alt_m,
        ))
    }

    pub fn radar(&self, id: RadarId) -> Option<&RadarSpec> {
        self.radars.iter().find(|r| r.site.id == id)
    }

    /// What the consumers need: every radar's site.
    pub fn sites(&self) -> Vec<RadarSite> {
        self.radars.iter().map(|r| r.site.clone()).collect()
    }

    pub fn radar_ids(&self) -> Vec<RadarId> {
        self.radars.iter().map(|r| r.site.id).collect()
    }
}

struct Validator<'a> {
    source_name: &'a str,
}

impl Validator<'_> {
    fn err(&self, key: impl Into<String>, reason: impl Into<String>) -> ScenarioError {
        ScenarioError::Invalid {
            source_name: self.source_name.to_string(),
            key: key.into(),
            reason: reason.into(),
        }
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be a finite number, got {v}")))
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, ScenarioError> {
        self.finite(key, v)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be positive, got {v}")))
        }
    }

    fn within(&self, key: &str, v: f64, lo: f64, hi: f64) -> Result<f64, ScenarioError> {
        self.finite(key, v)?;
        if (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(self.err(key, format!("must be within [{lo}, {hi}], got {v}")))
        }
    }

    fn range_pair(&self, key: &str, v: [f64; 2], lo: f64, hi: f64) -> Result<(), ScenarioError> {
        self.within(&format!("{key}[0]"), v[0], lo, hi)?;
        self.within(&format!("{key}[1]"), v[1], lo, hi)?;
        if v[0] > v[1] {
            return Err(self.err(
                key,
                format!("lower bound {} above upper bound {}", v[0], v[1]),
            ));
        }
        Ok(())
    }

    fn scenario(&self, raw: RawScenario) -> Result<Scenario, ScenarioError> {
        self.within("duration_s", raw.duration_s, 1e-3, 7.0 * 86_400.0)?;
        self.within("speed", raw.speed, 0.0, 1e6)?;
        if raw.speed != 0.0 && raw.speed < MIN_SPEED {
            return Err(self.err(
                "speed",
                format!(
                    "must be 0 (as fast as the pipeline takes the plots) or within [{MIN_SPEED}, 1e6], got {}",
                    raw.speed
                ),
            ));
        }
        let start_utc_ns = match &raw.start_utc {
            None => DEFAULT_START_UTC_NS,
            Some(dt) => datetime_to_utc_ns(dt).map_err(|reason| self.err("start_utc", reason))?,
        };
        let sectors_per_scan = raw.sectors_per_scan.unwrap_or(32);
        if !(1..=1024).contains(&sectors_per_scan) {
            return Err(self.err(
                "sectors_per_scan",
                format!("must be within [1, 1024], got {sectors_per_scan}"),
            ));
        }
        let origin = match raw.origin {
            None => DEFAULT_ORIGIN,
            Some(o) => SystemOrigin {
                lat_deg: self.within("origin.lat_deg", o.lat_deg, -89.0, 89.0)?,
                lon_deg: self.within("origin.lon_deg", o.lon_deg, -180.0, 180.0)?,
                alt_m: self.within("origin.alt_m", o.alt_m, -500.0, 9000.0)?,
            },
        };
        let plane = Stereographic::new(Geodetic::from_degrees(
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
        ));

        if raw.radar.is_empty() {
            return Err(self.err("radar", "at least two [[radar]] tables are needed"));
        }
        if raw.radar.len() > MAX_RADARS {
            return Err(self.err(
                "radar",
                format!("at most {MAX_RADARS} radars, got {}", raw.radar.len()),
            ));
        }
        let mut radars = Vec::with_capacity(raw.radar.len());
        for (i, r) in raw.radar.into_iter().enumerate() {
            radars.push(self.radar(i, r, &plane, raw.duration_s)?);
        }
        for (i, r) in radars.iter().enumerate() {
            if radars[..i].iter().any(|o| o.site.id == r.site.id) {
                return Err(self.err(
                    format!("radar[{i}].id"),
                    format!("duplicate radar id {}", r.site.id),
                ));
            }
        }
        if radars.len() < 2 {
            return Err(self.err(
                "radar",
                "at least two radars with overlapping coverage are needed",
            ));
        }
        // Every radar must share coverage with another one, or it can never be calibrated.
        let xy: Vec<PlaneXy> = radars
            .iter()
            .map(|r| plane.project(&r.geodetic()))
            .collect();
        for (i, r) in radars.iter().enumerate() {
            for (j, o) in radars.iter().enumerate().take(i) {
                let d = (xy[i].x_m - xy[j].x_m).hypot(xy[i].y_m - xy[j].y_m);
                if d.is_nan() || d < MIN_SITE_SEPARATION_M {
                    return Err(self.err(
                        format!("radar[{i}]"),
                        format!(
                            "radar {} is {d:.0} m from radar {}: two radars at one site (closer than {MIN_SITE_SEPARATION_M} m) give range intersection no baseline",
                            r.site.id, o.site.id
                        ),
                    ));
                }
            }
        }
        for (i, r) in radars.iter().enumerate() {
            let overlaps = radars.iter().enumerate().any(|(j, o)| {
                j != i && {
                    let d = (xy[i].x_m - xy[j].x_m).hypot(xy[i].y_m - xy[j].y_m);
                    d < r.site.max_range_m + o.site.max_range_m
                }
            });
            if !overlaps {
                return Err(self.err(
                    format!("radar[{i}]"),
                    format!(
                        "radar {} ({}) overlaps no other radar's coverage",
                        r.site.id, r.site.name
                    ),
                ));
            }
        }

        if let Some(t) = &raw.traffic {
            if t.count > 100_000 {
                return Err(self.err("traffic.count", format!("at most 100000, got {}", t.count)));
            }
            self.finite("traffic.area_center_m[0]", t.area_center_m[0])?;
            self.finite("traffic.area_center_m[1]", t.area_center_m[1])?;
            self.within("traffic.area_radius_m", t.area_radius_m, 0.0, 2_000_000.0)?;
            self.range_pair("traffic.altitude_m", t.altitude_m, -400.0, 25_000.0)?;
            self.range_pair("traffic.speed_mps", t.speed_mps, 0.0, 1_000.0)?;
            self.within("traffic.turning_fraction", t.turning_fraction, 0.0, 1.0)?;
            self.range_pair("traffic.turn_rate_deg_s", t.turn_rate_deg_s, 0.0, 10.0)?;
            self.within("traffic.mode_s_fraction", t.mode_s_fraction, 0.0, 1.0)?;
            self.within(
                "traffic.non_cooperative_fraction",
                t.non_cooperative_fraction,
                0.0,
                1.0,
            )?;
            self.within(
                "traffic.transponder_delay_sigma_m",
                t.transponder_delay_sigma_m,
                0.0,
                500.0,
            )?;
        }
        let atmosphere = raw.atmosphere.unwrap_or_default();
        self.within(
            "atmosphere.isa_deviation_k",
            atmosphere.isa_deviation_k,
            -50.0,
            50.0,
        )?;
        self.within(
            "atmosphere.geoid_height_m",
            atmosphere.geoid_height_m,
            -150.0,
            150.0,
        )?;
        for (i, t) in raw.target.iter().enumerate() {
            for (k, v) in t.start_m.iter().enumerate() {
                self.within(
                    &format!("target[{i}].start_m[{k}]"),
                    *v,
                    -2_000_000.0,
                    2_000_000.0,
                )?;
            }
            self.within(
                &format!("target[{i}].start_m[2]"),
                t.start_m[2],
                -400.0,
                25_000.0,
            )?;
            for (k, v) in t.velocity_mps.iter().enumerate() {
                self.within(
                    &format!("target[{i}].velocity_mps[{k}]"),
                    *v,
                    -1_000.0,
                    1_000.0,
                )?;
            }
            self.within(
                &format!("target[{i}].turn_rate_deg_s"),
                t.turn_rate_deg_s,
                -10.0,
                10.0,
            )?;
            self.within(
                &format!("target[{i}].start_s"),
                t.start_s,
                0.0,
                raw.duration_s,
            )?;
            if let Some(m) = t.mode_s {
                if m == 0 || m > 0x00FF_FFFF {
                    return Err(self.err(
                        format!("target[{i}].mode_s"),
                        format!("must be a 24-bit address, got {m:#x}"),
                    ));
                }
            }
            if let Some(m) = t.mode_3a {
                if m > 0o7777 {
                    return Err(self.err(
                        format!("target[{i}].mode_3a"),
                        format!("must be a 12-bit code, got {m:o}"),
                    ));
                }
            }
        }
        Ok(Scenario {
            seed: raw.seed,
            duration_s: raw.duration_s,
            speed: raw.speed,
            start_utc_ns,
            batching: raw.batching.unwrap_or(Batching::Plot),
            sectors_per_scan,
            origin,
            radars,
            traffic: raw.traffic,
            targets: raw.target,
            atmosphere,
        })
    }

    fn radar(
        &self,
        i: usize,
        r: RawRadar,
        plane: &Stereographic,
        duration_s: f64,
    ) -> Result<RadarSpec, ScenarioError> {
        let k = |f: &str| format!("radar[{i}].{f}");
        if !(1..=i64::from(u16::MAX)).contains(&r.id) {
            return Err(self.err(k("id"), format!("must be within [1, 65535], got {}", r.id)));
        }
        let id = r.id as RadarId;
        let position = match (r.position_m, r.lat_deg, r.lon_deg) {
            (Some(p), None, None) => {
                if r.alt_m.is_some() {
                    return Err(self.err(
                        k("alt_m"),
                        "give either position_m or lat_deg/lon_deg/alt_m, not both",
                    ));
                }
                self.within(&k("position_m[0]"), p[0], -2_000_000.0, 2_000_000.0)?;
                self.within(&k("position_m[1]"), p[1], -2_000_000.0, 2_000_000.0)?;
                self.within(&k("position_m[2]"), p[2], -500.0, 9_000.0)?;
                plane.unproject(
                    &PlaneXy {
                        x_m: p[0],
                        y_m: p[1],
                    },
                    p[2],
                )
            }
            (None, Some(lat), Some(lon)) => Geodetic::from_degrees(
                self.within(&k("lat_deg"), lat, -89.0, 89.0)?,
                self.within(&k("lon_deg"), lon, -180.0, 180.0)?,
                self.within(&k("alt_m"), r.alt_m.unwrap_or(0.0), -500.0, 9_000.0)?,
            ),
            (Some(_), _, _) => {
                return Err(self.err(
                    k("position_m"),
                    "give either position_m or lat_deg/lon_deg/alt_m, not both",
                ))
            }
            _ => {
                return Err(self.err(
                    k("position_m"),
                    "missing: give position_m or lat_deg and lon_deg",
                ))
            }
        };
        let sigma_range_m = self.positive(&k("sigma_range_m"), r.sigma_range_m)?;
        let sigma_azimuth_deg = self.positive(&k("sigma_azimuth_deg"), r.sigma_azimuth_deg)?;
        let psr_sigma_range_m = match r.psr_sigma_range_m {
            Some(v) => self
                .positive(&k("psr_sigma_range_m"), v)
                .and_then(|v| self.within(&k("psr_sigma_range_m"), v, 0.0, 5_000.0))?,
            None => sigma_range_m,
        };
        let psr_sigma_azimuth_deg = match r.psr_sigma_azimuth_deg {
            Some(v) => self
                .positive(&k("psr_sigma_azimuth_deg"), v)
                .and_then(|v| self.within(&k("psr_sigma_azimuth_deg"), v, 0.0, 5.0))?,
            None => sigma_azimuth_deg,
        };
        let scan_period_s = self.within(&k("scan_period_s"), r.scan_period_s, 0.5, 60.0)?;
        let false_plots_per_scan = self.within(
            &k("false_plots_per_scan"),
            r.false_plots_per_scan,
            0.0,
            1_000.0,
        )?;
        // The run's false plots are held in memory with the others: bound the total too.
        let expected_false = false_plots_per_scan * (duration_s / scan_period_s).ceil();
        if expected_false > MAX_FALSE_PLOTS_PER_RADAR {
            return Err(self.err(
                k("false_plots_per_scan"),
                format!("{expected_false:.0} false plots over the run, at most {MAX_FALSE_PLOTS_PER_RADAR:.0} per radar"),
            ));
        }
        Ok(RadarSpec {
            site: RadarSite {
                id,
                name: r.name.unwrap_or_else(|| format!("radar{id}")),
                lat_deg: position.lat_deg(),
                lon_deg: position.lon_deg(),
                alt_m: position.alt_m,
                sigma_range_m,
                sigma_azimuth_rad: sigma_azimuth_deg.to_radians(),
                scan_period_s,
                max_range_m: self.within(&k("max_range_m"), r.max_range_m, 1_000.0, 1_000_000.0)?,
            },
            start_azimuth_deg: self.within(
                &k("start_azimuth_deg"),
                r.start_azimuth_deg,
                -360.0,
                360.0,
            )?,
            azimuth_bias_deg: self.within(&k("azimuth_bias_deg"), r.azimuth_bias_deg, -5.0, 5.0)?,
            range_bias_m: self.within(&k("range_bias_m"), r.range_bias_m, -2_000.0, 2_000.0)?,
            range_gain_ppm: self.within(
                &k("range_gain_ppm"),
                r.range_gain_ppm,
                -5_000.0,
                5_000.0,
            )?,
            time_bias_s: self.within(&k("time_bias_s"), r.time_bias_s, -10.0, 10.0)?,
            p_detect: self.within(&k("p_detect"), r.p_detect, 0.0, 1.0)?,
            false_plots_per_scan,
            primary_only_fraction: self.within(
                &k("primary_only_fraction"),
                r.primary_only_fraction,
                0.0,
                1.0,
            )?,
            duplicate_fraction: self.within(
                &k("duplicate_fraction"),
                r.duplicate_fraction,
                0.0,
                1.0,
            )?,
            psr_sigma_range_m,
            psr_sigma_azimuth_rad: psr_sigma_azimuth_deg.to_radians(),
        })
    }
}

/// A TOML datetime with date, time and offset → UTC ns since the Unix epoch.
fn datetime_to_utc_ns(dt: &toml::value::Datetime) -> Result<i64, String> {
    let (Some(date), Some(time)) = (dt.date, dt.time) else {
        return Err("must be a full date and time, e.g. 2026-06-01T12:00:00Z".into());
    };
    let offset_min: i64 = match dt.offset {
        Some(toml::value::Offset::Z) => 0,
        Some(toml::value::Offset::Custom { minutes }) => i64::from(minutes),
        None => return Err("needs a UTC offset, e.g. 2026-06-01T12:00:00Z".into()),
    };
    if !(1970..=2200).contains(&date.year) {
        return Err(format!("year {} outside 1970..2200", date.year));
    }
    let days = days_from_civil(
        i64::from(date.year),
        i64::from(date.month),
        i64::from(date.day),
    );
    let secs = days * 86_400
        + i64::from(time.hour) * 3600
        + i64::from(time.minute) * 60
        + i64::from(time.second)
        - offset_min * 60;
    Ok(secs * 1_000_000_000 + i64::from(time.nanosecond))
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's algorithm).
pub fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let doy = (153 * (m + if m > 2 { -3 } else { 9 }) + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

#[cfg(test)]
mod tests;
