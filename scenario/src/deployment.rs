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
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDeployment {
    #[serde(default)]
    calibrator: Option<RawCalibrator>,
    #[serde(default)]
    origin: Option<RawOrigin>,
    radar: Vec<RawRadar>,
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
    /// Reads and validates a deployment file; relative `file:`/`pcap:` paths are resolved
    /// against the file's folder.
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
        Ok(Deployment {
            calibrator_state_dir,
            origin,
            radars,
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
