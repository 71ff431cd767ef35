//! boresight's report for a person: one self-contained `index.html` (SVG figures and
//! CSS inline, nothing fetched from the network) and `report.json` with the same numbers, so
//! that the figures can be redrawn elsewhere.
//!
//! The figures, each an SVG drawn with plotters:
//! - per radar, the azimuth bias estimate against time for both estimators with their ±σ
//!   bands, the Cramér–Rao σ as a band around the injected value (in a simulation; around the
//!   weighted estimate otherwise) and the injected value; beside it, the σs against time on a
//!   log scale ([`figures::bias`]);
//! - per radar and per parameter the joint estimator estimated (azimuth bias, range offset,
//!   range gain, time-stamp offset), the published estimate against time with its ±σ band,
//!   the Cramér–Rao σ around the injected value (around the estimate without truth), the
//!   injected value and the publications in `model_mismatch` ([`figures::parameters`]);
//! - the air picture of the busiest area before and after correction, each radar's plots in its
//!   own colour around the true tracks, as the method's figures 7 and 8 show it (M9), with a
//!   zoom on one aircraft ([`figures::air_picture`]);
//! - the fused tracks against truth for the three fusion configurations, false merges and
//!   splits marked ([`figures::fusion`]);
//! - the calibrator's samples, used and rejected by reason, on the coverage map with the radar
//!   sites, their coverage and the baselines ([`figures::samples`]);
//!
//! and the report's numbers as tables ([`tables`]).
//!
//! The data come from the caller ([`ReportData`]): the typed report ([`schema`]: the demo's or a
//! run's, with the calibrator's report and its estimate history and sample log), the radar
//! sites, system plane and time axis ([`Frame`]), the plots, the fused targets of each
//! configuration and, in a simulation, the truth. Everything drawn is a pure function of them:
//! the same run gives the same bytes. The same report renders as text ([`text`]).

pub mod figures;
pub mod html;
pub mod html_escape;
pub mod schema;
pub mod series;
pub mod tables;
pub mod text;

pub use schema::{
    DeploymentSummary, FusionBlock, FusionReport, PageReport, PlotCounts, ProcessReport, RadarLine,
    RadarReport, Report, RunProcesses, RunRadarReport, RunReport, ScenarioSummary, TargetSummary,
};

use boresight_geo::{Geodetic, PlaneXy, Stereographic};
use boresight_integrator::TruthInterval;
use boresight_scenario::Scenario;
use boresight_wire::{Plot, RadarSite, SystemOrigin, Target};
use std::path::Path;

/// Fusion configuration keys, in the report's order (docs/architecture.md, "The demo report",
/// `fusion`).
pub const FUSION_KEYS: [&str; 3] = [
    "uncorrected_wide_gate",
    "uncorrected_tight_gate",
    "corrected_tight_gate",
];

/// One fusion configuration's published target updates.
#[derive(Clone, Copy)]
pub struct FusionRun<'a> {
    /// The report's key (one of [`FUSION_KEYS`]).
    pub key: &'a str,
    /// For a person, e.g. "corrected + tight gate".
    pub title: &'a str,
    /// In publication order.
    pub targets: &'a [Target],
}

/// The simulation's truth, as the evaluator sees it.
#[derive(Clone, Copy)]
pub struct TruthView<'a> {
    /// An aircraft's true position in the system plane at a UTC time (ns); `None` when it does
    /// not exist then.
    pub position: &'a dyn Fn(u64, i64) -> Option<PlaneXy>,
    /// Per aircraft, the time it was observable (first to last plot by any radar).
    pub intervals: &'a [TruthInterval],
    /// The evaluator's "last scan" window, ns.
    pub scan_window_ns: i64,
}

/// Where and when the report's data lie: the radar sites (in the report's order; a radar's
/// colour is its index), the tangent point of the system plane, and the time axis (seconds
/// after `start_utc_ns`, `duration_s` long).
#[derive(Debug, Clone)]
pub struct Frame {
    pub sites: Vec<RadarSite>,
    pub origin: SystemOrigin,
    pub start_utc_ns: i64,
    pub duration_s: f64,
}

impl Frame {
    /// A simulation's: its radars, its plane, from its start for its duration.
    pub fn of_scenario(scenario: &Scenario) -> Self {
        Self {
            sites: scenario.sites(),
            origin: scenario.origin,
            start_utc_ns: scenario.start_utc_ns,
            duration_s: scenario.duration_s,
        }
    }

    /// The stereographic system plane tangent at the origin.
    pub fn system_plane(&self) -> Stereographic {
        Stereographic::new(Geodetic::from_degrees(
            self.origin.lat_deg,
            self.origin.lon_deg,
            self.origin.alt_m,
        ))
    }
}

/// Everything the report shows.
#[derive(Clone, Copy)]
pub struct ReportData<'a> {
    /// The report, written to `report.json` with the figures' series added under `"figures"`,
    /// and shown as the tables; its calibrator's estimate history and sample log are drawn.
    pub report: PageReport<'a>,
    pub frame: &'a Frame,
    /// Every plot of the run (any order): the air picture.
    pub plots: &'a [Plot],
    /// The fusion configurations that were run (any subset of [`FUSION_KEYS`]).
    pub fusion: &'a [FusionRun<'a>],
    /// `None` for recorded data: no truth, no injected values.
    pub truth: Option<TruthView<'a>>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("cannot write {path}: {source}")]
    Write {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot draw figure {figure}: {cause}")]
    Draw { figure: String, cause: String },
    #[error("the report JSON does not have the demo report's schema: {0}")]
    Schema(String),
    #[error("cannot evaluate the fused targets: {0}")]
    Evaluate(#[from] boresight_integrator::EvaluateError),
    #[error("cannot serialise the report: {0}")]
    Json(#[from] serde_json::Error),
}

/// One figure of the page.
#[derive(Debug, Clone)]
pub struct Figure {
    /// Unique on the page (the `<figure>` element's id).
    pub id: String,
    pub title: String,
    /// What to look at, for a person (HTML-escaped when written).
    pub caption: String,
    /// The SVG document.
    pub svg: String,
    /// What is drawn, for tests and for anyone redrawing it.
    pub series: Vec<SeriesInfo>,
    /// The key shown under the figure (HTML, so that it never covers the data).
    pub legend: Vec<LegendItem>,
}

/// How a legend entry's swatch looks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Swatch {
    Line,
    /// A broad line.
    Broad,
    Band,
    Dashed,
    Dot,
    Cross,
    Triangle,
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LegendItem {
    pub label: String,
    /// `#RRGGBB`.
    pub colour: String,
    pub swatch: Swatch,
}

impl LegendItem {
    pub fn new(label: impl Into<String>, colour: String, swatch: Swatch) -> Self {
        Self {
            label: label.into(),
            colour,
            swatch,
        }
    }
}

/// How a series appears in its SVG.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SeriesMark {
    /// One `<polyline>` of `stroke` with `points` vertices.
    Line { points: usize },
    /// `count` `<polyline>`s of `stroke` (tracks), each of two or more vertices.
    Lines { count: usize },
    /// `<polygon>`s filled with the colour (σ bands; `parts` of them).
    Band { parts: usize },
    /// `lines` dashed lines, each drawn as many two-point `<polyline>`s of `stroke`.
    Dashes { lines: usize },
    /// `count` filled `<circle>` markers of the colour.
    Markers { count: usize },
    /// `count` crosses, each two `<line>`s of `stroke`.
    Crosses { count: usize },
    /// `count` filled triangles (`<polygon>`) of the colour.
    Triangles { count: usize },
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeriesInfo {
    pub name: String,
    /// `#RRGGBB`, as the SVG writes it.
    pub colour: String,
    pub mark: SeriesMark,
}

/// The page and its JSON, before they are written.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub html: String,
    pub json: serde_json::Value,
    pub figures: Vec<Figure>,
}

/// Draws every figure and builds the page and the JSON (no file is written).
pub fn render(data: &ReportData) -> Result<Rendered, ReportError> {
    let derived = series::Derived::build(data)?;
    let mut figures = Vec::new();
    figures.extend(figures::bias::figures(data, &derived)?);
    figures.extend(figures::parameters::figures(&derived)?);
    if let Some(air) = &derived.air_picture {
        figures.push(figures::air_picture::figure(data, air)?);
    }
    if !derived.fused.is_empty() {
        figures.push(figures::fusion::figure(data.report.fusion(), &derived)?);
    }
    figures.push(figures::samples::figure(data, &derived)?);
    let html = html::page(data, &derived, &figures);
    let mut json = data.report.to_json()?;
    if let serde_json::Value::Object(map) = &mut json {
        map.insert("figures".into(), serde_json::to_value(&derived)?);
    } else {
        return Err(ReportError::Schema(
            "the report is not a JSON object".into(),
        ));
    }
    Ok(Rendered {
        html,
        json,
        figures,
    })
}

/// Writes `dir/index.html` and `dir/report.json` (creating `dir`).
pub fn write_report(dir: &Path, data: &ReportData) -> Result<(), ReportError> {
    let rendered = render(data)?;
    let write = |name: &str, bytes: &[u8]| {
        let path = dir.join(name);
        std::fs::write(&path, bytes).map_err(|source| ReportError::Write {
            path: path.display().to_string(),
            source,
        })
    };
    std::fs::create_dir_all(dir).map_err(|source| ReportError::Write {
        path: dir.display().to_string(),
        source,
    })?;
    write("index.html", rendered.html.as_bytes())?;
    write(
        "report.json",
        serde_json::to_string(&rendered.json)?.as_bytes(),
    )?;
    Ok(())
}
