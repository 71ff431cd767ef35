//! The series the figures draw, derived from [`ReportData`] once (and written to
//! `report.json` under `"figures"`, so that the figures can be redrawn elsewhere).
//!
//! Times are seconds after the scenario start; positions are metres in the stereographic
//! system plane; angles are degrees, bias = measured − true.

use crate::{ReportData, ReportError};
use boresight_calibrator::earth::SiteGeometry;
use boresight_calibrator::run::EstimatePoint;
use boresight_geo::{Azimuth, PlaneXy, Stereographic};
use boresight_integrator::evaluate::{fusion_events, EvaluationConfig};
use boresight_wire::{Plot, PlotFlags, TargetStatus};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// The air picture's time window: long enough for a few plots of every radar on each aircraft
/// (trails), short enough that the trails stay shorter than the area.
pub const AIR_PICTURE_WINDOW_S: f64 = 30.0;
/// Half the side of the air picture's square area.
pub const AIR_PICTURE_HALF_SIDE_M: f64 = 20_000.0;
/// Smallest half side of the zoom on one aircraft.
pub const ZOOM_MIN_HALF_SIDE_M: f64 = 2_000.0;
/// Track polylines keep a vertex every this many metres (the maps show ~0.5 km per pixel).
pub const TRACK_VERTEX_SPACING_M: f64 = 1_000.0;

#[derive(Debug, Clone, Serialize)]
pub struct RadarInfo {
    pub id: u16,
    pub name: String,
    /// Dense index (colour).
    pub index: usize,
    pub x_m: f64,
    pub y_m: f64,
    pub max_range_m: f64,
    /// In a simulation.
    pub injected_bias_deg: Option<f64>,
    /// The calibrator's final estimate (its published estimator); the air picture's
    /// corrected plots use its negative.
    pub final_bias_deg: Option<f64>,
    pub final_state: String,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct BiasPoint {
    pub t_s: f64,
    pub running_mean_deg: Option<f64>,
    pub running_mean_sigma_deg: Option<f64>,
    pub weighted_deg: Option<f64>,
    pub weighted_sigma_deg: Option<f64>,
    pub crlb_sigma_deg: Option<f64>,
}

/// One radar's estimates at every publication of the calibrator.
#[derive(Debug, Clone, Serialize)]
pub struct BiasSeries {
    pub id: u16,
    pub points: Vec<BiasPoint>,
}

/// A joint-estimator parameter of a radar, as the series and figures name it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// Measured − true azimuth, degrees.
    AzimuthBias,
    /// Measured − true range beyond the gain, metres.
    RangeOffset,
    /// Range gain, ppm.
    RangeGain,
    /// Measured − true plot time, seconds, relative to the mean over the radars.
    TimeOffset,
}

impl Parameter {
    pub const ALL: [Parameter; 4] = [
        Self::AzimuthBias,
        Self::RangeOffset,
        Self::RangeGain,
        Self::TimeOffset,
    ];

    /// The name in figure ids and the JSON (`azimuth_bias`, `range_offset`, ...).
    pub fn key(self) -> &'static str {
        match self {
            Self::AzimuthBias => "azimuth_bias",
            Self::RangeOffset => "range_offset",
            Self::RangeGain => "range_gain",
            Self::TimeOffset => "time_offset",
        }
    }

    /// For a person.
    pub fn title(self) -> &'static str {
        match self {
            Self::AzimuthBias => "azimuth bias",
            Self::RangeOffset => "range offset",
            Self::RangeGain => "range gain",
            Self::TimeOffset => "time-stamp offset",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Self::AzimuthBias => "°",
            Self::RangeOffset => "m",
            Self::RangeGain => "ppm",
            Self::TimeOffset => "s",
        }
    }

    /// (estimate, σ, √CRLB) of one publication.
    fn of(self, p: &EstimatePoint) -> [Option<f64>; 3] {
        let j = &p.joint;
        match self {
            Self::AzimuthBias => [
                p.estimated_azimuth_bias_deg,
                p.estimated_sigma_deg,
                p.crlb_sigma_deg,
            ],
            Self::RangeOffset => [
                j.estimated_range_bias_m,
                j.estimated_range_sigma_m,
                j.crlb_range_sigma_m,
            ],
            Self::RangeGain => [
                j.estimated_range_gain_ppm,
                j.estimated_range_gain_sigma_ppm,
                j.crlb_range_gain_sigma_ppm,
            ],
            Self::TimeOffset => [
                j.estimated_time_bias_s,
                j.estimated_time_sigma_s,
                j.crlb_time_sigma_s,
            ],
        }
    }
}

/// One publication of one parameter. `None` where the calibrator did not know it
/// (unobservable, no samples yet).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ParameterPoint {
    pub t_s: f64,
    pub estimate: Option<f64>,
    pub sigma: Option<f64>,
    pub crlb_sigma: Option<f64>,
    /// The radar's state was `model_mismatch` at this publication (its σ then is inflated to
    /// what the residuals show).
    pub model_mismatch: bool,
}

/// One estimated parameter of one radar against time: what the joint estimator published at
/// every publication of the calibrator, in the parameter's unit ([`Parameter::unit`]).
#[derive(Debug, Clone, Serialize)]
pub struct ParameterSeries {
    pub id: u16,
    pub parameter: Parameter,
    pub unit: &'static str,
    /// In a simulation, the value the estimate is compared with: the injected value (the time
    /// offset minus its mean over the radars, as the estimator reports it: the mean is not
    /// observable); `None` without truth or when the run did not inject the parameter.
    pub truth: Option<f64>,
    pub points: Vec<ParameterPoint>,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    pub x_min_m: f64,
    pub x_max_m: f64,
    pub y_min_m: f64,
    pub y_max_m: f64,
}

impl Bounds {
    pub fn square(centre: [f64; 2], half_m: f64) -> Self {
        Self {
            x_min_m: centre[0] - half_m,
            x_max_m: centre[0] + half_m,
            y_min_m: centre[1] - half_m,
            y_max_m: centre[1] + half_m,
        }
    }
    pub fn contains(&self, p: [f64; 2]) -> bool {
        (self.x_min_m..=self.x_max_m).contains(&p[0])
            && (self.y_min_m..=self.y_max_m).contains(&p[1])
    }
    /// The smallest bounds holding every point (None without points).
    pub fn of(points: impl IntoIterator<Item = [f64; 2]>) -> Option<Self> {
        points.into_iter().fold(None, |b: Option<Bounds>, p| {
            Some(match b {
                None => Bounds {
                    x_min_m: p[0],
                    x_max_m: p[0],
                    y_min_m: p[1],
                    y_max_m: p[1],
                },
                Some(b) => Bounds {
                    x_min_m: b.x_min_m.min(p[0]),
                    x_max_m: b.x_max_m.max(p[0]),
                    y_min_m: b.y_min_m.min(p[1]),
                    y_max_m: b.y_max_m.max(p[1]),
                },
            })
        })
    }
    pub fn padded(&self, margin_m: f64) -> Self {
        Self {
            x_min_m: self.x_min_m - margin_m,
            x_max_m: self.x_max_m + margin_m,
            y_min_m: self.y_min_m - margin_m,
            y_max_m: self.y_max_m + margin_m,
        }
    }
}

/// One plot placed in the plane from its slant range, azimuth and reported altitude: as
/// measured, and with the calibrator's final correction of its radar.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct PlacedPlot {
    pub radar_id: u16,
    pub t_s: f64,
    /// The aircraft: its truth id in a simulation, else `2^32 + Mode S address`.
    pub aircraft: u64,
    pub raw_m: [f64; 2],
    pub corrected_m: [f64; 2],
}

/// A polyline in the plane.
#[derive(Debug, Clone, Serialize)]
pub struct Track {
    pub id: u64,
    pub points_m: Vec<[f64; 2]>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Zoom {
    pub aircraft: u64,
    pub area: Bounds,
}

/// The busiest area at the busiest time (most aircraft seen by two or more radars).
#[derive(Debug, Clone, Serialize)]
pub struct AirPicture {
    pub from_s: f64,
    pub to_s: f64,
    pub area: Bounds,
    /// Aircraft seen by two or more radars in the area during the window.
    pub aircraft: usize,
    pub zoom: Option<Zoom>,
    /// The plots in the area (raw or corrected) during the window.
    pub plots: Vec<PlacedPlot>,
    /// True tracks over the window (simulation).
    pub truth: Vec<Track>,
    /// The correction applied per radar, degrees (−final bias; 0 when there is none).
    pub corrections_deg: Vec<(u16, f64)>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Merge {
    pub t_s: f64,
    pub track_id: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub aircraft: Vec<u64>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Split {
    pub truth_id: u64,
    pub from_s: f64,
    pub to_s: f64,
    pub tracks: Vec<u64>,
    /// The aircraft's true path during the split.
    pub path_m: Vec<[f64; 2]>,
}

/// One fusion configuration's confirmed tracks and, against truth, its events.
#[derive(Debug, Clone, Serialize)]
pub struct FusedSeries {
    pub key: String,
    pub title: String,
    pub tracks: Vec<Track>,
    pub merges: Vec<Merge>,
    pub splits: Vec<Split>,
}

/// Everything the figures draw.
#[derive(Debug, Clone, Serialize)]
pub struct Derived {
    pub start_utc_ns: i64,
    pub simulated: bool,
    pub radars: Vec<RadarInfo>,
    pub bias: Vec<BiasSeries>,
    /// The joint estimator's parameters, per radar (in the radars' order) and parameter
    /// ([`Parameter::ALL`] order): only the parameters the calibrator estimated (a value or a
    /// bound at some publication). Empty when the published estimator is not the joint one.
    pub parameters: Vec<ParameterSeries>,
    pub air_picture: Option<AirPicture>,
    /// Every aircraft's true track over its observable interval (simulation).
    pub truth_tracks: Vec<Track>,
    pub fused: Vec<FusedSeries>,
    /// Plots that could not be placed (no altitude, or a range that does not reach it).
    pub plots_unplaced: u64,
}

impl Derived {
    pub fn build(data: &ReportData) -> Result<Self, ReportError> {
        let frame = data.frame;
        let start = frame.start_utc_ns;
        let t_s = move |t_ns: i64| (t_ns - start) as f64 * 1e-9;
        let plane = frame.system_plane();
        let calibrator = data.report.calibrator();
        let lines = data.report.radars();
        let mut geometry = Vec::new();
        for (i, site) in frame.sites.iter().enumerate() {
            geometry.push(
                SiteGeometry::new(i, site, &plane)
                    .map_err(|e| ReportError::Schema(format!("radar {}: {e}", site.id)))?,
            );
        }
        let radars: Vec<RadarInfo> = frame
            .sites
            .iter()
            .zip(&geometry)
            .enumerate()
            .map(|(index, (site, g))| {
                let est = calibrator.radars.iter().find(|e| e.id == site.id);
                let usable = est.filter(|e| {
                    e.estimated_azimuth_bias_deg.is_finite() && e.state != "unobservable"
                });
                let injected = lines
                    .iter()
                    .find(|l| l.id == site.id)
                    .and_then(|l| l.injected_azimuth_bias_deg);
                RadarInfo {
                    id: site.id,
                    name: site.name.clone(),
                    index,
                    x_m: g.plane.x_m,
                    y_m: g.plane.y_m,
                    max_range_m: site.max_range_m,
                    injected_bias_deg: injected.filter(|_| data.truth.is_some()),
                    final_bias_deg: usable.map(|e| e.estimated_azimuth_bias_deg),
                    final_state: est.map_or_else(|| "missing".to_string(), |e| e.state.clone()),
                }
            })
            .collect();

        let bias = radars
            .iter()
            .map(|r| BiasSeries {
                id: r.id,
                points: calibrator
                    .estimate_history
                    .iter()
                    .filter_map(|h| {
                        let p = h.radars.iter().find(|p| p.id == r.id)?;
                        Some(BiasPoint {
                            t_s: t_s(h.t_utc_ns),
                            running_mean_deg: p.running_mean_bias_deg,
                            running_mean_sigma_deg: p.running_mean_sigma_deg,
                            weighted_deg: p.weighted_bias_deg,
                            weighted_sigma_deg: p.weighted_sigma_deg,
                            crlb_sigma_deg: p.crlb_sigma_deg,
                        })
                    })
                    .collect(),
            })
            .collect();

        let parameters = parameter_series(data, &radars, &t_s);

        let corrections_rad: Vec<f64> = radars
            .iter()
            .map(|r| r.final_bias_deg.map_or(0.0, |b| -b.to_radians()))
            .collect();
        let (placed, plots_unplaced) =
            place_plots(data.plots, start, &geometry, &plane, &corrections_rad);
        let mut air_picture = busiest_area(&placed, frame.duration_s);
        if let Some(air) = &mut air_picture {
            air.corrections_deg = radars
                .iter()
                .zip(&corrections_rad)
                .map(|(r, c)| (r.id, c.to_degrees()))
                .collect();
            if let Some(truth) = &data.truth {
                let keys: BTreeSet<u64> = air
                    .plots
                    .iter()
                    .map(|p| p.aircraft)
                    .filter(|&a| a < 1 << 32)
                    .collect();
                air.truth = keys
                    .into_iter()
                    .filter_map(|id| {
                        let points = sample_path(
                            truth.position,
                            id,
                            start,
                            air.from_s - 5.0,
                            air.to_s + 5.0,
                            1.0,
                        );
                        (points.len() >= 2).then_some(Track {
                            id,
                            points_m: points,
                        })
                    })
                    .collect();
            }
        }

        let truth_tracks = match &data.truth {
            None => Vec::new(),
            Some(truth) => truth
                .intervals
                .iter()
                .filter_map(|iv| {
                    let points = sample_path(
                        truth.position,
                        iv.truth_id,
                        start,
                        t_s(iv.start_utc_ns),
                        t_s(iv.end_utc_ns),
                        10.0,
                    );
                    (points.len() >= 2).then(|| Track {
                        id: iv.truth_id,
                        points_m: decimate(&points, TRACK_VERTEX_SPACING_M),
                    })
                })
                .collect(),
        };

        let mut fused = Vec::new();
        for run in data.fusion {
            let mut by_track: BTreeMap<u64, Vec<[f64; 2]>> = BTreeMap::new();
            for t in run.targets {
                if t.status() == Some(TargetStatus::Confirmed) && t.validate().is_ok() {
                    by_track.entry(t.track_id).or_default().push([t.x_m, t.y_m]);
                }
            }
            let tracks = by_track
                .into_iter()
                .map(|(id, points)| Track {
                    id,
                    points_m: decimate(&points, TRACK_VERTEX_SPACING_M),
                })
                .collect();
            let (merges, splits) = match &data.truth {
                None => (Vec::new(), Vec::new()),
                Some(truth) => {
                    let events = fusion_events(
                        run.targets,
                        truth.position,
                        truth.intervals,
                        &EvaluationConfig {
                            scan_window_ns: truth.scan_window_ns,
                        },
                    )?;
                    let merges = events
                        .merges
                        .iter()
                        .map(|m| Merge {
                            t_s: t_s(m.time_utc_ns),
                            track_id: m.track_id,
                            x_m: m.x_m,
                            y_m: m.y_m,
                            aircraft: m.aircraft.clone(),
                        })
                        .collect();
                    let splits = events
                        .splits
                        .iter()
                        .map(|s| Split {
                            truth_id: s.truth_id,
                            from_s: t_s(s.start_utc_ns),
                            to_s: t_s(s.end_utc_ns),
                            tracks: s.tracks.clone(),
                            path_m: sample_path(
                                truth.position,
                                s.truth_id,
                                start,
                                t_s(s.start_utc_ns),
                                t_s(s.end_utc_ns),
                                2.0,
                            ),
                        })
                        .collect();
                    (merges, splits)
                }
            };
            fused.push(FusedSeries {
                key: run.key.to_string(),
                title: run.title.to_string(),
                tracks,
                merges,
                splits,
            });
        }

        Ok(Self {
            start_utc_ns: start,
            simulated: data.truth.is_some(),
            radars,
            bias,
            parameters,
            air_picture,
            truth_tracks,
            fused,
            plots_unplaced,
        })
    }
}

/// Every radar's joint-estimator parameters against time (see [`Derived::parameters`]).
fn parameter_series(
    data: &ReportData,
    radars: &[RadarInfo],
    t_s: &dyn Fn(i64) -> f64,
) -> Vec<ParameterSeries> {
    let calibrator = data.report.calibrator();
    let lines = data.report.radars();
    let simulated = data.truth.is_some();
    // The time offsets are relative to their mean over the radars (the estimator's anchor).
    let times: Vec<f64> = lines
        .iter()
        .filter_map(|l| l.injected_time_bias_s)
        .collect();
    let mean_time_s = (!times.is_empty() && times.len() == lines.len())
        .then(|| times.iter().sum::<f64>() / times.len() as f64);
    let mut out = Vec::new();
    for r in radars {
        let line = lines.iter().find(|l| l.id == r.id);
        let joint = line.is_some_and(|l| l.estimate.estimator == "joint")
            || calibrator
                .radars
                .iter()
                .any(|e| e.id == r.id && e.estimator == "joint");
        if !joint {
            continue;
        }
        for parameter in Parameter::ALL {
            let points: Vec<ParameterPoint> = calibrator
                .estimate_history
                .iter()
                .filter_map(|h| {
                    let p = h.radars.iter().find(|p| p.id == r.id)?;
                    let finite = |v: Option<f64>| v.filter(|x| x.is_finite());
                    let [estimate, sigma, crlb_sigma] = parameter.of(p).map(finite);
                    Some(ParameterPoint {
                        t_s: t_s(h.t_utc_ns),
                        estimate,
                        sigma,
                        crlb_sigma,
                        model_mismatch: p.state == "model_mismatch",
                    })
                })
                .collect();
            if !points
                .iter()
                .any(|p| p.estimate.is_some() || p.crlb_sigma.is_some())
            {
                continue;
            }
            let truth = line.filter(|_| simulated).and_then(|l| match parameter {
                Parameter::AzimuthBias => l.injected_azimuth_bias_deg,
                Parameter::RangeOffset => l.injected_range_bias_m,
                Parameter::RangeGain => l.injected_range_gain_ppm,
                Parameter::TimeOffset => Some(l.injected_time_bias_s? - mean_time_s?),
            });
            out.push(ParameterSeries {
                id: r.id,
                parameter,
                unit: parameter.unit(),
                truth: truth.filter(|v| v.is_finite()),
                points,
            });
        }
    }
    out
}

/// The aircraft a plot belongs to, for grouping (never used for anything but drawing).
fn aircraft_key(p: &Plot) -> Option<u64> {
    if p.truth_id != 0 {
        Some(p.truth_id)
    } else if p.has(PlotFlags::MODE_S_VALID) && p.mode_s_address != 0 {
        Some((1 << 32) + u64::from(p.mode_s_address))
    } else {
        None
    }
}

/// Every plot with an aircraft and an altitude, placed as measured and as corrected: the exact
/// inverse of the measurement model on the WGS-84 earth (the calibrator's
/// [`SiteGeometry::position_at_altitude`]), projected into the system plane.
fn place_plots(
    plots: &[Plot],
    start_utc_ns: i64,
    geometry: &[SiteGeometry],
    plane: &Stereographic,
    corrections_rad: &[f64],
) -> (Vec<PlacedPlot>, u64) {
    let mut placed = Vec::with_capacity(plots.len());
    let mut unplaced = 0;
    let place = |g: &SiteGeometry, range_m: f64, az: Azimuth, alt_m: f64| -> Option<[f64; 2]> {
        let p = g.position_at_altitude(range_m, az, alt_m).ok()?;
        let xy = plane.project(&p.to_geodetic());
        (xy.x_m.is_finite() && xy.y_m.is_finite()).then_some([xy.x_m, xy.y_m])
    };
    for p in plots {
        let (Some(index), Some(key), Some(alt_m)) = (
            geometry.iter().position(|g| g.id == p.radar_id),
            aircraft_key(p),
            p.altitude_m(),
        ) else {
            unplaced += 1;
            continue;
        };
        let g = &geometry[index];
        let raw_az = if p.has(PlotFlags::CORRECTED_AT_SOURCE) {
            Azimuth::from_radians(p.azimuth_rad - p.applied_correction_rad)
        } else {
            Azimuth::from_radians(p.azimuth_rad)
        };
        let corrected_az = raw_az.offset_rad(corrections_rad.get(index).copied().unwrap_or(0.0));
        match (
            place(g, p.slant_range_m, raw_az, alt_m),
            place(g, p.slant_range_m, corrected_az, alt_m),
        ) {
            (Some(raw_m), Some(corrected_m)) => placed.push(PlacedPlot {
                radar_id: p.radar_id,
                t_s: (p.measured_utc_ns - start_utc_ns) as f64 * 1e-9,
                aircraft: key,
                raw_m,
                corrected_m,
            }),
            _ => unplaced += 1,
        }
    }
    placed.sort_by(|a, b| a.t_s.total_cmp(&b.t_s).then(a.radar_id.cmp(&b.radar_id)));
    (placed, unplaced)
}

/// Picks the window (every half window) and square area holding the most aircraft seen by two
/// or more radars; ties go to the earlier window and the lower aircraft id.
fn busiest_area(placed: &[PlacedPlot], duration_s: f64) -> Option<AirPicture> {
    struct Best {
        score: usize,
        from_s: f64,
        centre: [f64; 2],
        members: Vec<(u64, usize, usize)>,
    }
    let mut best: Option<Best> = None;
    let step = AIR_PICTURE_WINDOW_S / 2.0;
    let windows = ((duration_s - AIR_PICTURE_WINDOW_S).max(0.0) / step).floor() as usize + 1;
    let mut first = 0usize;
    for w in 0..windows {
        let from_s = w as f64 * step;
        let to_s = from_s + AIR_PICTURE_WINDOW_S;
        while first < placed.len() && placed[first].t_s < from_s {
            first += 1;
        }
        // Per aircraft: sum of raw positions, plot count, radars.
        let mut acc: BTreeMap<u64, ([f64; 2], usize, BTreeSet<u16>)> = BTreeMap::new();
        for p in placed[first..].iter().take_while(|p| p.t_s < to_s) {
            let e = acc
                .entry(p.aircraft)
                .or_insert(([0.0, 0.0], 0, BTreeSet::new()));
            e.0[0] += p.raw_m[0];
            e.0[1] += p.raw_m[1];
            e.1 += 1;
            e.2.insert(p.radar_id);
        }
        let multi: Vec<(u64, [f64; 2], usize, usize)> = acc
            .into_iter()
            .filter(|(_, (_, _, radars))| radars.len() >= 2)
            .map(|(k, (s, n, radars))| (k, [s[0] / n as f64, s[1] / n as f64], n, radars.len()))
            .collect();
        for &(_, c, _, _) in &multi {
            let inside: Vec<&(u64, [f64; 2], usize, usize)> = multi
                .iter()
                .filter(|m| Bounds::square(c, AIR_PICTURE_HALF_SIDE_M).contains(m.1))
                .collect();
            if best.as_ref().is_none_or(|b| inside.len() > b.score) {
                let n = inside.len() as f64;
                let centre = [
                    inside.iter().map(|m| m.1[0]).sum::<f64>() / n,
                    inside.iter().map(|m| m.1[1]).sum::<f64>() / n,
                ];
                best = Some(Best {
                    score: inside.len(),
                    from_s,
                    centre,
                    members: inside.iter().map(|m| (m.0, m.3, m.2)).collect(),
                });
            }
        }
    }
    let best = best?;
    let area = Bounds::square(best.centre, AIR_PICTURE_HALF_SIDE_M);
    let to_s = best.from_s + AIR_PICTURE_WINDOW_S;
    let plots: Vec<PlacedPlot> = placed
        .iter()
        .filter(|p| {
            p.t_s >= best.from_s
                && p.t_s < to_s
                && (area.contains(p.raw_m) || area.contains(p.corrected_m))
        })
        .copied()
        .collect();
    // Zoom on the aircraft with the most radars, then the most plots, then the lowest id.
    let zoom = best
        .members
        .iter()
        .max_by(|a, b| a.1.cmp(&b.1).then(a.2.cmp(&b.2)).then(b.0.cmp(&a.0)))
        .and_then(|&(key, _, _)| {
            let own: Vec<&PlacedPlot> = plots.iter().filter(|p| p.aircraft == key).collect();
            let mid_s = best.from_s + AIR_PICTURE_WINDOW_S / 2.0;
            // Centre: its corrected plot nearest the middle of the window.
            let centre = own
                .iter()
                .min_by(|a, b| (a.t_s - mid_s).abs().total_cmp(&(b.t_s - mid_s).abs()))?
                .corrected_m;
            // Wide enough for the raw trails: three times their largest offset from the centre
            // line, measured at the plots near the middle.
            let spread = own
                .iter()
                .filter(|p| (p.t_s - mid_s).abs() < 6.0)
                .map(|p| {
                    ((p.raw_m[0] - p.corrected_m[0]).powi(2)
                        + (p.raw_m[1] - p.corrected_m[1]).powi(2))
                    .sqrt()
                })
                .fold(0.0, f64::max);
            Some(Zoom {
                aircraft: key,
                area: Bounds::square(centre, (3.0 * spread).max(ZOOM_MIN_HALF_SIDE_M)),
            })
        });
    Some(AirPicture {
        from_s: best.from_s,
        to_s,
        area,
        aircraft: best.score,
        zoom,
        plots,
        truth: Vec::new(),
        corrections_deg: Vec::new(),
    })
}

/// The true path of an aircraft from `from_s` to `to_s`, every `step_s` (and at `to_s`).
fn sample_path(
    position: &dyn Fn(u64, i64) -> Option<PlaneXy>,
    id: u64,
    start_utc_ns: i64,
    from_s: f64,
    to_s: f64,
    step_s: f64,
) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let n = ((to_s - from_s) / step_s).ceil().max(0.0) as usize;
    for k in 0..=n {
        let t = (from_s + k as f64 * step_s).min(to_s);
        if let Some(p) = position(id, start_utc_ns + (t * 1e9).round() as i64) {
            out.push([p.x_m, p.y_m]);
        }
    }
    out
}

/// Keeps the first point, every point at least `spacing_m` from the last kept one, and the last.
pub fn decimate(points: &[[f64; 2]], spacing_m: f64) -> Vec<[f64; 2]> {
    let mut out: Vec<[f64; 2]> = Vec::new();
    for (i, &p) in points.iter().enumerate() {
        let far = out
            .last()
            .is_none_or(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() >= spacing_m);
        if far || i + 1 == points.len() {
            out.push(p);
        }
    }
    out
}
