//! The figures, one module each, and what they share: colours, an SVG canvas, map charts with
//! equal scales on both axes, clipping.
//!
//! plotters writes every coordinate as given, also outside the plotting area, so values are
//! clamped (curves) or dropped (map points) here before they are drawn.

pub mod air_picture;
pub mod bias;
pub mod fusion;
pub mod parameters;
pub mod samples;

use crate::series::Bounds;
use crate::ReportError;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

pub(crate) type Area<'a> = DrawingArea<SVGBackend<'a>, Shift>;
pub(crate) type MapChart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
pub(crate) type DrawResult = Result<(), Box<dyn std::error::Error>>;

/// One colour per radar, by dense index (Tableau 10: distinct for colour-blind readers in
/// the first few).
pub const RADAR_COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

pub fn radar_colour(index: usize) -> RGBColor {
    RADAR_COLOURS[index % RADAR_COLOURS.len()]
}

/// The estimators' colours (not radar colours: in the bias figures colour means estimator).
pub const WEIGHTED: RGBColor = RGBColor(94, 60, 153);
pub const RUNNING_MEAN: RGBColor = RGBColor(200, 110, 0);
pub const CRLB: RGBColor = RGBColor(90, 90, 90);
pub const INJECTED: RGBColor = RGBColor(0, 0, 0);
pub const TRUTH: RGBColor = RGBColor(170, 170, 170);
pub const FUSED: RGBColor = RGBColor(31, 78, 121);
pub const MERGE: RGBColor = RGBColor(214, 39, 40);
pub const SPLIT: RGBColor = RGBColor(255, 153, 0);
pub const USED_SAMPLE: RGBColor = RGBColor(70, 110, 160);

/// `#RRGGBB`, as the SVG backend writes colours.
pub fn hex(c: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

pub(crate) const FONT: &str = "sans-serif";

/// Draws into a fresh SVG document of `size` pixels.
pub(crate) fn svg(
    figure: &str,
    size: (u32, u32),
    draw: impl FnOnce(&Area) -> DrawResult,
) -> Result<String, ReportError> {
    let mut buf = String::new();
    {
        let root = SVGBackend::with_string(&mut buf, size).into_drawing_area();
        let result = root
            .fill(&WHITE)
            .map_err(|e| e.to_string())
            .and_then(|_| draw(&root).map_err(|e| e.to_string()));
        result
            .and_then(|_| root.present().map_err(|e| e.to_string()))
            .map_err(|cause| ReportError::Draw {
                figure: figure.to_string(),
                cause,
            })?;
    }
    Ok(buf)
}

/// Label areas of every chart, pixels.
pub(crate) const X_LABEL_AREA: u32 = 42;
pub(crate) const Y_LABEL_AREA: u32 = 62;
pub(crate) const MARGIN: u32 = 12;

/// A map of `bounds` (metres) in kilometres with the same scale on both axes, on `area` (already
/// titled by the caller): the bounds are widened along one axis to the panel's aspect. Returns
/// the chart and the bounds it shows.
pub(crate) fn map_chart<'a, 'b>(
    area: &'a Area<'b>,
    bounds: &Bounds,
) -> Result<(MapChart<'a, 'b>, Bounds), Box<dyn std::error::Error>>
where
    'b: 'a,
{
    let (w, h) = area.dim_in_pixel();
    let pw = f64::from(w.saturating_sub(2 * MARGIN + Y_LABEL_AREA).max(10));
    let ph = f64::from(h.saturating_sub(2 * MARGIN + X_LABEL_AREA).max(10));
    let (bx, by) = (
        (bounds.x_max_m - bounds.x_min_m).max(1.0),
        (bounds.y_max_m - bounds.y_min_m).max(1.0),
    );
    let scale = (bx / pw).max(by / ph);
    let (cx, cy) = (
        0.5 * (bounds.x_min_m + bounds.x_max_m),
        0.5 * (bounds.y_min_m + bounds.y_max_m),
    );
    let shown = Bounds {
        x_min_m: cx - 0.5 * scale * pw,
        x_max_m: cx + 0.5 * scale * pw,
        y_min_m: cy - 0.5 * scale * ph,
        y_max_m: cy + 0.5 * scale * ph,
    };
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA)
        .build_cartesian_2d(
            shown.x_min_m / 1e3..shown.x_max_m / 1e3,
            shown.y_min_m / 1e3..shown.y_max_m / 1e3,
        )?;
    let decimals = if scale * pw < 20_000.0 { 1 } else { 0 };
    chart
        .configure_mesh()
        .max_light_lines(2)
        .light_line_style(RGBColor(243, 243, 243))
        .bold_line_style(RGBColor(215, 215, 215))
        .x_desc("east [km]")
        .y_desc("north [km]")
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .x_label_formatter(&move |v| format!("{v:.decimals$}"))
        .y_label_formatter(&move |v| format!("{v:.decimals$}"))
        .draw()?;
    Ok((chart, shown))
}

/// A point of the plane (metres) in the map's kilometres.
pub(crate) fn km(p: [f64; 2]) -> (f64, f64) {
    (p[0] / 1e3, p[1] / 1e3)
}

/// Splits a polyline into the runs of its points inside `bounds` (points outside are dropped,
/// so a line leaving the map ends at its last point inside).
pub(crate) fn inside_runs(points: &[[f64; 2]], bounds: &Bounds) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run: Vec<(f64, f64)> = Vec::new();
    for &p in points {
        if bounds.contains(p) {
            run.push(km(p));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs.retain(|r| r.len() >= 2);
    runs
}
