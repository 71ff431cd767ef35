//! The deployment file (docs/architecture.md, "Deployment file"): the real radars a `boresight run --config FILE` works
//! with, beside the scenario file of the simulator. TOML, checked as strictly as the
//! scenario: unknown keys and invalid values are errors that name the key and the reason.
//!
//! ```toml
//! [origin]                    # optional: tangent point of the system plane
//! lat_deg = 50.0              # (default: the mean of the sites)
//! lon_deg = 8.5
//! alt_m = 0.0                 # optional, default 0
//!
//! [[radar]]
//! id = 1                      # 1..=65535, unique
//! name = "A"
//! sac = 25                    # ASTERIX I048/010 of this radar: 0..=255 each,
//! sic = 1                     # the (sac, sic) pair unique
//! lat_deg = 50.0              # WGS-84 antenna position; height above the ellipsoid
//! lon_deg = 8.5
//! alt_m = 120.0
//! sigma_range_m = 50.0        # 1σ measurement errors
//! sigma_azimuth_deg = 0.08
//! source = "udp://239.255.0.1:8600?iface=127.0.0.1"   # or "file:PATH", "pcap:PATH"
//! scan_period_s = 4.0         # optional, default 4.0
//! max_range_m = 250000.0      # optional, default 250 km
//! reorder_window_s = 0.25     # optional, default 0.25 (see below)
//!
//! [calibrator]                # optional
//! state_dir = "/var/lib/boresight"  # the calibrator's state is kept here across runs
//!                             # (a private directory, created 0700 when missing; relative:
//!                             # to the deployment file's folder) and a restart continues
//!                             # the registration from it; without it each run starts afresh
//!
//! [output]                    # optional: where the fused targets go as ASTERIX CAT062
//! cat062 = "udp://239.255.0.62:8600?iface=127.0.0.1"   # or "file:PATH"
//! sac = 0                     # I062/010 of the fusion system (default 0/100)
//! sic = 100
//!
//! [recording]                 # optional
//! date = "2026-06-01"         # UTC date of raw `file:` recordings (they carry only the
//!                             # time of day); without it, today
//!
//! [integrator]                # optional
//! mode = "deterministic"      # "live" | "deterministic"; default: deterministic when
//!                             # every source is a recording, else live
//! fusion = "corrected-tight-gate"   # or "uncorrected-tight-gate", "uncorrected-wide-gate"
//! gate_probability = 0.99     # tight gate, chi-square probability in (0, 1)
//! wide_gate_m = 2000.0        # the wide baseline's window, metres
//! ```
//!
//! `source` is checked here for its scheme (`file:`, `pcap:`, `udp://`) and a non-empty
//! rest; the publisher parses it fully (`boresight_publisher::source::SourceSpec`). A
//! relative `file:`/`pcap:` path read by [`Deployment::from_file`] is taken relative to the
//! deployment file's folder, so a deployment and its recordings can move together.
//!
//! `reorder_window_s`: real radars send the plots of a sector slightly out of time order
//! and a little after the sector's CAT034 message; the ASTERIX source holds plots this long
//! behind the newest time it has seen before promising (watermarking) that nothing older
//! will come.
//!
//! Unlike a scenario, a deployment may have a single radar (to replay one recording through
//! the pipeline); calibrating a radar needs another radar with overlapping coverage.

use super::{ScenarioError, Validator};
use boresight_geo::{Geodetic, Stereographic};
use boresight_wire::{RadarId, RadarSite, SystemOrigin, MAX_RADARS};
use serde::Deserialize;
use std::path::Path;

/// Default antenna rotation period when a radar gives none, seconds.
pub const DEFAULT_SCAN_PERIOD_S: f64 = 4.0;
/// Default instrumented range when a radar gives none, metres.
pub const DEFAULT_MAX_RANGE_M: f64 = 250_000.0;
/// Default reorder window of an ASTERIX source, seconds.
pub const DEFAULT_REORDER_WINDOW_S: f64 = 0.25;
/// Farthest a site may be from the system plane's tangent point, metres (beyond, the
/// stereographic plane's scale error exceeds 2.5 %).
pub const MAX_SITE_DISTANCE_M: f64 = 2_000_000.0;

/// The source schemes a radar's `source` may use.
pub const SOURCE_SCHEMES: [&str; 3] = ["file:", "pcap:", "udp://"];

/// One real radar of a deployment.
#[derive(Debug, Clone, PartialEq)]
pub struct DeployedRadar {
    /// What consumers know of the radar (site, σ, scan period, range).
    pub site: RadarSite,
    /// ASTERIX system area code and system identification code (I048/010, I034/010) that
    /// select this radar's records in its source.
    pub sac: u8,
    pub sic: u8,
    /// Where its ASTERIX comes from: `file:PATH`, `pcap:PATH` or
    /// `udp://GROUP:PORT[?iface=ADDR]`.
    pub source: String,
    /// How long the source holds plots to put them in time order, seconds.
    pub reorder_window_s: f64,
}

/// A validated deployment file.
#[derive(Debug, Clone, PartialEq)]
pub struct Deployment {
    /// `[calibrator] state_dir`: where the calibrator's state is kept across runs.
    pub calibrator_state_dir: Option<std::path::PathBuf>,
    /// Tangent point of the system plane (given, or the mean of the sites).
    pub origin: SystemOrigin,
    pub radars: Vec<DeployedRadar>,
    /// `[output]`: the fused targets as CAT062, when given.
    pub output: Option<Cat062Output>,
    /// `[recording] date`: midnight (UTC ns) of the day raw recordings were made.
    pub recording_date_utc_ns: Option<i64>,
    /// `[integrator]`.
    pub integrator: IntegratorSettings,
}

/// `[output]`: where `boresight run` sends the fused targets as ASTERIX CAT062.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Cat062Output {
    /// `udp://GROUP:PORT[?iface=ADDR]` or `file:PATH`.
    pub destination: String,
    /// I062/010 of the fusion system.
    pub sac: u8,
    pub sic: u8,
}

/// Default SAC/SIC of the CAT062 output.
pub const DEFAULT_CAT062_SAC: u8 = 0;
pub const DEFAULT_CAT062_SIC: u8 = 100;

/// The integrator's fusion configurations, under their deployment-file (and command-line) names.
pub const FUSION_NAMES: [&str; 3] = [
    "corrected-tight-gate",
    "uncorrected-tight-gate",
    "uncorrected-wide-gate",
];

/// `[integrator]`: each `None` leaves the integrator's own default.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IntegratorSettings {
    /// `"live"` or `"deterministic"`; `None`: deterministic for recordings, else live.
    pub mode: Option<String>,
    /// One of [`FUSION_NAMES`].
    pub fusion: Option<String>,
    pub gate_probability: Option<f64>,
    pub wide_gate_m: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDeployment {
    #[serde(default)]
    calibrator: Option<RawCalibrator>,
    #[serde(default)]
    origin: Option<RawOrigin>,
    radar: Vec<RawRadar>,
    #[serde(default)]
    output: Option<RawOutput>,
    #[serde(default)]
    recording: Option<RawRecording>,
    #[serde(default)]
    integrator: Option<RawIntegrator>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawOutput {
    cat062: String,
    #[serde(default)]
    sac: Option<i64>,
    #[serde(default)]
    sic: Option<i64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRecording {
    #[serde(default)]
    date: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIntegrator {
    #[serde(default)]
    mode: Option<String>,
    #[serde(default)]
    fusion: Option<String>,
    #[serde(default)]
    gate_probability: Option<f64>,
    #[serde(default)]
    wide_gate_m: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCalibrator {
    #[serde(default)]
    state_dir: Option<String>,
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
    name: String,
    sac: i64,
    sic: i64,
    lat_deg: f64,
    lon_deg: f64,
    alt_m: f64,
    sigma_range_m: f64,
    sigma_azimuth_deg: f64,
    source: String,
    #[serde(default)]
    scan_period_s: Option<f64>,
    #[serde(default)]
    max_range_m: Option<f64>,
    #[serde(default)]
    reorder_window_s: Option<f64>,
}

impl Deployment {
    /// Reads and validates a deployment file; relative `file:`/`pcap:` paths (sources and
    /// the CAT062 output) are resolved against the file's folder.
    pub fn from_file(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
            path: path.display().to_string(),
            cause: e.to_string(),
        })?;
        let mut d = Self::from_toml_str(&text, &path.display().to_string())?;
        let dir = path.parent().unwrap_or(Path::new(""));
        if let Some(state_dir) = &mut d.calibrator_state_dir {
            if state_dir.is_relative() {
                *state_dir = dir.join(&*state_dir);
            }
        }
        for r in &mut d.radars {
            for scheme in ["file:", "pcap:"] {
                if let Some(rest) = r.source.strip_prefix(scheme) {
                    let p = Path::new(rest);
                    if p.is_relative() {
                        r.source = format!("{scheme}{}", dir.join(p).display());
                    }
                }
            }
        }
        if let Some(o) = &mut d.output {
            if let Some(rest) = o.destination.strip_prefix("file:") {
                if Path::new(rest).is_relative() {
                    o.destination = format!("file:{}", dir.join(rest).display());
                }
            }
        }
        Ok(d)
    }

    /// Parses and validates deployment text; `source_name` names it in errors. Paths in
    /// `source` are kept as written.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Self, ScenarioError> {
        let raw: RawDeployment = toml::from_str(text).map_err(|e| {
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
        Validator { source_name }.deployment(raw)
    }

    /// The stereographic system plane of this deployment.
    pub fn system_plane(&self) -> Stereographic {
        Stereographic::new(Geodetic::from_degrees(
            self.origin.lat_deg,
            self.origin.lon_deg,
            self.origin.alt_m,
        ))
    }

    pub fn radar(&self, id: RadarId) -> Option<&DeployedRadar> {
        self.radars.iter().find(|r| r.site.id == id)
    }

    /// What the consumers need: every radar's site.
    pub fn sites(&self) -> Vec<RadarSite> {
        self.radars.iter().map(|r| r.site.clone()).collect()
    }

    pub fn radar_ids(&self) -> Vec<RadarId> {
        self.radars.iter().map(|r| r.site.id).collect()
    }

    /// The reference time a raw recording's times of day are placed near (noon of
    /// `[recording] date`, so that 00:00..24:00 all fall on that date), if given.
    pub fn recording_reference_utc_ns(&self) -> Option<i64> {
        self.recording_date_utc_ns
            .map(|midnight| midnight + 12 * 3_600 * 1_000_000_000)
    }
}

/// `YYYY-MM-DD` → midnight UTC, ns since the Unix epoch.
fn parse_date_utc_ns(text: &str) -> Result<i64, String> {
    let bad = || format!("must be a date YYYY-MM-DD, got {text:?}");
    let parts: Vec<&str> = text.trim().split('-').collect();
    let [y, m, d] = parts.as_slice() else {
        return Err(bad());
    };
    if y.len() != 4 || m.len() != 2 || d.len() != 2 {
        return Err(bad());
    }
    let num = |s: &str| s.parse::<i64>().map_err(|_| bad());
    let (y, m, d) = (num(y)?, num(m)?, num(d)?);
    if !(1970..=2200).contains(&y) {
        return Err(format!("year {y} outside 1970..2200"));
    }
    let leap = (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
    let days_in_month = match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        2 if leap => 29,
        2 => 28,
        _ => return Err(format!("month {m} of {text:?} is not 01..12")),
    };
    if !(1..=days_in_month).contains(&d) {
        return Err(format!("day {d} of {text:?} is not in its month"));
    }
    Ok(crate::days_from_civil(y, m, d) * 86_400 * 1_000_000_000)
}

/// Mean of the sites: latitude and height arithmetically, longitude as the direction of
/// the mean unit vector (so sites on both sides of ±180° average to near ±180°, not 0°).
fn mean_origin(sites: &[RadarSite]) -> SystemOrigin {
    let n = sites.len().max(1) as f64;
    let (s, c) = sites.iter().fold((0.0, 0.0), |(s, c), r| {
        let (sin, cos) = r.lon_deg.to_radians().sin_cos();
        (s + sin, c + cos)
    });
    SystemOrigin {
        lat_deg: sites.iter().map(|r| r.lat_deg).sum::<f64>() / n,
        lon_deg: f64::atan2(s, c).to_degrees(),
        alt_m: sites.iter().map(|r| r.alt_m).sum::<f64>() / n,
    }
}

impl Validator<'_> {
    fn deployment(&self, raw: RawDeployment) -> Result<Deployment, ScenarioError> {
        if raw.radar.is_empty() {
            return Err(self.err("radar", "at least one [[radar]] table is needed"));
        }
        if raw.radar.len() > MAX_RADARS {
            return Err(self.err(
                "radar",
                format!("at most {MAX_RADARS} radars, got {}", raw.radar.len()),
            ));
        }
        let calibrator_state_dir = match raw.calibrator.and_then(|c| c.state_dir) {
            Some(d) if d.trim().is_empty() => {
                return Err(self.err("calibrator.state_dir", "an empty path"))
            }
            Some(d) => Some(std::path::PathBuf::from(d)),
            None => None,
        };
        let mut radars = Vec::with_capacity(raw.radar.len());
        for (i, r) in raw.radar.into_iter().enumerate() {
            let radar = self.deployed_radar(i, r)?;
            if let Some(o) = radars
                .iter()
                .find(|o: &&DeployedRadar| o.site.id == radar.site.id)
            {
                return Err(self.err(
                    format!("radar[{i}].id"),
                    format!(
                        "duplicate radar id {} (also radar {})",
                        radar.site.id, o.site.name
                    ),
                ));
            }
            if let Some(o) = radars
                .iter()
                .find(|o: &&DeployedRadar| (o.sac, o.sic) == (radar.sac, radar.sic))
            {
                return Err(self.err(
                    format!("radar[{i}].sic"),
                    format!(
                        "duplicate SAC/SIC {}/{} (also radar {})",
                        radar.sac, radar.sic, o.site.id
                    ),
                ));
            }
            radars.push(radar);
        }
        let origin = match raw.origin {
            Some(o) => SystemOrigin {
                lat_deg: self.within("origin.lat_deg", o.lat_deg, -89.0, 89.0)?,
                lon_deg: self.within("origin.lon_deg", o.lon_deg, -180.0, 180.0)?,
                alt_m: self.within("origin.alt_m", o.alt_m, -500.0, 9000.0)?,
            },
            None => mean_origin(&radars.iter().map(|r| r.site.clone()).collect::<Vec<_>>()),
        };
        let plane = Stereographic::new(Geodetic::from_degrees(
            origin.lat_deg,
            origin.lon_deg,
            origin.alt_m,
        ));
        let xy: Vec<_> = radars
            .iter()
            .map(|r| {
                plane.project(&Geodetic::from_degrees(
                    r.site.lat_deg,
                    r.site.lon_deg,
                    r.site.alt_m,
                ))
            })
            .collect();
        for (i, r) in radars.iter().enumerate() {
            for (j, o) in radars.iter().enumerate().take(i) {
                let d = (xy[i].x_m - xy[j].x_m).hypot(xy[i].y_m - xy[j].y_m);
                if d.is_nan() || d < crate::MIN_SITE_SEPARATION_M {
                    return Err(self.err(
                        format!("radar[{i}]"),
                        format!(
                            "radar {} is {d:.0} m from radar {}: two radars at one site (closer than {} m) give range intersection no baseline",
                            r.site.id, o.site.id, crate::MIN_SITE_SEPARATION_M
                        ),
                    ));
                }
            }
        }
        for (i, r) in radars.iter().enumerate() {
            let xy = xy[i];
            let d = xy.x_m.hypot(xy.y_m);
            if d.is_nan() || d > MAX_SITE_DISTANCE_M {
                return Err(self.err(
                    format!("radar[{i}]"),
                    format!(
                        "radar {} ({}) is {:.0} km from the system plane's origin, at most {:.0} km",
                        r.site.id,
                        r.site.name,
                        d / 1000.0,
                        MAX_SITE_DISTANCE_M / 1000.0
                    ),
                ));
            }
        }
        let output = match raw.output {
            None => None,
            Some(o) => Some(self.output(o)?),
        };
        let recording_date_utc_ns = match raw.recording.and_then(|r| r.date) {
            None => None,
            Some(d) => Some(parse_date_utc_ns(&d).map_err(|e| self.err("recording.date", e))?),
        };
        let integrator = match raw.integrator {
            None => IntegratorSettings::default(),
            Some(i) => self.integrator(i)?,
        };
        Ok(Deployment {
            calibrator_state_dir,
            origin,
            radars,
            output,
            recording_date_utc_ns,
            integrator,
        })
    }

    fn output(&self, o: RawOutput) -> Result<Cat062Output, ScenarioError> {
        let destination = o.cat062.trim().to_string();
        let rest = destination
            .strip_prefix("udp://")
            .or_else(|| destination.strip_prefix("file:"));
        match rest {
            None => {
                return Err(self.err(
                    "output.cat062",
                    format!(
                        "must be udp://GROUP:PORT[?iface=ADDR] or file:PATH, got {destination:?}"
                    ),
                ))
            }
            Some("") => return Err(self.err("output.cat062", "nothing after the scheme")),
            Some(_) => {}
        }
        if let Some(rest) = destination.strip_prefix("udp://") {
            let (addr, query) = rest.split_once('?').unwrap_or((rest, ""));
            let ok_addr = addr
                .parse::<std::net::SocketAddrV4>()
                .is_ok_and(|a| a.port() != 0);
            let ok_query = query.is_empty()
                || query
                    .strip_prefix("iface=")
                    .is_some_and(|a| a.parse::<std::net::Ipv4Addr>().is_ok());
            if !(ok_addr && ok_query) {
                return Err(self.err(
                    "output.cat062",
                    format!(
                        "must be udp://IPV4:PORT[?iface=IPV4] with a port > 0, got {destination:?}"
                    ),
                ));
            }
        }
        let byte = |key: &str, v: Option<i64>, default: u8| match v {
            None => Ok(default),
            Some(v) => u8::try_from(v).map_err(|_| {
                self.err(
                    format!("output.{key}"),
                    format!("must be within [0, 255], got {v}"),
                )
            }),
        };
        Ok(Cat062Output {
            destination,
            sac: byte("sac", o.sac, DEFAULT_CAT062_SAC)?,
            sic: byte("sic", o.sic, DEFAULT_CAT062_SIC)?,
        })
    }

    fn integrator(&self, i: RawIntegrator) -> Result<IntegratorSettings, ScenarioError> {
        if let Some(m) = &i.mode {
            if !["live", "deterministic"].contains(&m.as_str()) {
                return Err(self.err(
                    "integrator.mode",
                    format!("must be \"live\" or \"deterministic\", got {m:?}"),
                ));
            }
        }
        if let Some(f) = &i.fusion {
            if !FUSION_NAMES.contains(&f.as_str()) {
                return Err(self.err(
                    "integrator.fusion",
                    format!("must be one of {}, got {f:?}", FUSION_NAMES.join(", ")),
                ));
            }
        }
        if let Some(p) = i.gate_probability {
            self.finite("integrator.gate_probability", p)?;
            if !(p > 0.0 && p < 1.0) {
                return Err(self.err(
                    "integrator.gate_probability",
                    format!("must be within (0, 1), got {p}"),
                ));
            }
        }
        if let Some(w) = i.wide_gate_m {
            self.within("integrator.wide_gate_m", w, 1.0, 100_000.0)?;
        }
        Ok(IntegratorSettings {
            mode: i.mode,
            fusion: i.fusion,
            gate_probability: i.gate_probability,
            wide_gate_m: i.wide_gate_m,
        })
    }

    fn deployed_radar(&self, i: usize, r: RawRadar) -> Result<DeployedRadar, ScenarioError> {
        let k = |f: &str| format!("radar[{i}].{f}");
        if !(1..=i64::from(u16::MAX)).contains(&r.id) {
            return Err(self.err(k("id"), format!("must be within [1, 65535], got {}", r.id)));
        }
        if r.name.trim().is_empty() {
            return Err(self.err(k("name"), "must not be empty"));
        }
        let byte = |key: &str, v: i64| {
            u8::try_from(v)
                .map_err(|_| self.err(k(key), format!("must be within [0, 255], got {v}")))
        };
        let sac = byte("sac", r.sac)?;
        let sic = byte("sic", r.sic)?;
        let source = r.source.trim().to_string();
        match SOURCE_SCHEMES.iter().find(|s| source.starts_with(*s)) {
            None => {
                return Err(self.err(
                    k("source"),
                    format!("must start with file:, pcap: or udp://, got {source:?}"),
                ))
            }
            Some(s) if source.len() == s.len() => {
                return Err(self.err(k("source"), format!("nothing after {s}")))
            }
            Some(_) => {}
        }
        if let Some(rest) = source.strip_prefix("udp://") {
            let addr = rest.split('?').next().unwrap_or(rest);
            if addr.rsplit(':').next().and_then(|p| p.parse::<u16>().ok()) == Some(0) {
                return Err(self.err(
                    k("source"),
                    format!("port 0 in {source:?}: a radar feed arrives on a fixed port"),
                ));
            }
        }
        Ok(DeployedRadar {
            site: RadarSite {
                id: r.id as RadarId,
                name: r.name,
                lat_deg: self.within(&k("lat_deg"), r.lat_deg, -89.0, 89.0)?,
                lon_deg: self.within(&k("lon_deg"), r.lon_deg, -180.0, 180.0)?,
                alt_m: self.within(&k("alt_m"), r.alt_m, -500.0, 9_000.0)?,
                sigma_range_m: self.positive(&k("sigma_range_m"), r.sigma_range_m)?,
                sigma_azimuth_rad: self
                    .positive(&k("sigma_azimuth_deg"), r.sigma_azimuth_deg)?
                    .to_radians(),
                scan_period_s: self.within(
                    &k("scan_period_s"),
                    r.scan_period_s.unwrap_or(DEFAULT_SCAN_PERIOD_S),
                    0.5,
                    60.0,
                )?,
                max_range_m: self.within(
                    &k("max_range_m"),
                    r.max_range_m.unwrap_or(DEFAULT_MAX_RANGE_M),
                    1_000.0,
                    1_000_000.0,
                )?,
            },
            sac,
            sic,
            source,
            reorder_window_s: self.within(
                &k("reorder_window_s"),
                r.reorder_window_s.unwrap_or(DEFAULT_REORDER_WINDOW_S),
                0.0,
                10.0,
            )?,
        })
    }
}
