//! Per radar and per parameter the joint estimator estimates (azimuth bias, range offset,
//! range gain, time-stamp offset; only those it estimated): the published estimate against
//! time with its ±σ band, the Cramér–Rao σ as dashed lines around the injected value (in a
//! simulation; around the estimate otherwise), the injected value, and the publications at
//! which the radar's state was `model_mismatch` (its σ then inflated to what the residuals
//! show).

use super::bias::sig3;
use super::{
    hex, svg, DrawResult, CRLB, FONT, INJECTED, MARGIN, MERGE, X_LABEL_AREA, Y_LABEL_AREA,
};
use crate::series::{Derived, Parameter, ParameterPoint, ParameterSeries, RadarInfo};
use crate::{Figure, LegendItem, ReportError, SeriesInfo, SeriesMark, Swatch};
use plotters::prelude::*;

/// The joint estimator's colour (the published estimate).
pub const JOINT: RGBColor = RGBColor(0, 122, 122);
/// Two side by side on the page (its body is 1356 px wide between the paddings).
const SIZE: (u32, u32) = (660, 300);

/// The figure's id: `parameter-{key}-radar-{id}` ([`Parameter::key`]).
pub fn figure_id(parameter: Parameter, radar_id: u16) -> String {
    format!("parameter-{}-radar-{radar_id}", parameter.key())
}

pub fn figures(derived: &Derived) -> Result<Vec<Figure>, ReportError> {
    derived
        .parameters
        .iter()
        .filter_map(|s| {
            let radar = derived.radars.iter().find(|r| r.id == s.id)?;
            Some(figure(radar, s))
        })
        .collect()
}

/// Contiguous runs of the points where `f` gives (centre, half width).
fn runs(
    points: &[ParameterPoint],
    f: impl Fn(&ParameterPoint) -> Option<(f64, f64)>,
) -> Vec<Vec<(f64, f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    let mut run = Vec::new();
    for p in points {
        match f(p) {
            Some((v, s)) if v.is_finite() && s.is_finite() => run.push((p.t_s, v, s)),
            _ => {
                if !run.is_empty() {
                    out.push(std::mem::take(&mut run));
                }
            }
        }
    }
    if !run.is_empty() {
        out.push(run);
    }
    out
}

/// Smallest span of the value axis, in the parameter's unit (a converged estimate's band
/// stays visible).
fn min_span(p: Parameter) -> f64 {
    match p {
        Parameter::AzimuthBias => 0.02,
        Parameter::RangeOffset => 2.0,
        Parameter::RangeGain => 2.0,
        Parameter::TimeOffset => 0.01,
    }
}

/// The value axis: the estimates once they have settled a little (after the first tenth of
/// the run), the truth and the final bands, with a margin.
fn value_range(s: &ParameterSeries) -> (f64, f64) {
    let points = &s.points;
    let (t0, t1) = (
        points.first().map_or(0.0, |p| p.t_s),
        points.last().map_or(1.0, |p| p.t_s),
    );
    let settled = t0 + 0.1 * (t1 - t0);
    let mut values: Vec<f64> = points
        .iter()
        .filter(|p| p.t_s >= settled)
        .filter_map(|p| p.estimate)
        .collect();
    if let Some(last) = points.iter().rev().find(|p| p.estimate.is_some()) {
        let centre = s.truth.or(last.estimate).unwrap_or(0.0);
        for w in [last.sigma, last.crlb_sigma].into_iter().flatten() {
            values.extend([centre - 3.0 * w, centre + 3.0 * w]);
        }
    }
    values.extend(s.truth);
    values.retain(|v| v.is_finite());
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if !(lo.is_finite() && hi.is_finite()) {
        let h = min_span(s.parameter);
        return (-h, h);
    }
    let span = (hi - lo).max(min_span(s.parameter));
    let mid = 0.5 * (hi + lo);
    (mid - 0.6 * span, mid + 0.6 * span)
}

fn figure(radar: &RadarInfo, s: &ParameterSeries) -> Result<Figure, ReportError> {
    let id = figure_id(s.parameter, radar.id);
    let points = &s.points;
    let truth = s.truth;
    let unit = s.unit;
    let (y0, y1) = value_range(s);
    let clamp = |v: f64| v.clamp(y0, y1);
    let t_max = points.last().map_or(1.0, |p| p.t_s).max(1.0);
    let sigma_bands = runs(points, |p| Some((p.estimate?, p.sigma?)));
    let crlb_runs = runs(points, |p| Some((truth.or(p.estimate)?, p.crlb_sigma?)));
    let estimate: Vec<(f64, f64)> = points
        .iter()
        .filter_map(|p| Some((p.t_s, clamp(p.estimate?))))
        .collect();
    // Model mismatch: a dot along the top edge at each such publication.
    let mismatch_y = y1 - 0.04 * (y1 - y0);
    let mismatch: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.model_mismatch)
        .map(|p| (p.t_s, mismatch_y))
        .collect();
    let reference = if truth.is_some() {
        "injected"
    } else {
        "estimate"
    };
    let mut series = vec![
        SeriesInfo {
            name: "estimate ± σ".into(),
            colour: hex(JOINT),
            mark: SeriesMark::Band {
                parts: sigma_bands.len(),
            },
        },
        SeriesInfo {
            name: format!("{reference} ± Cramér–Rao σ"),
            colour: hex(CRLB),
            mark: SeriesMark::Dashes {
                lines: 2 * crlb_runs.len(),
            },
        },
    ];
    if truth.is_some() {
        series.push(SeriesInfo {
            name: "injected".into(),
            colour: hex(INJECTED),
            mark: SeriesMark::Line { points: 2 },
        });
    }
    series.push(SeriesInfo {
        name: "estimate".into(),
        colour: hex(JOINT),
        mark: SeriesMark::Line {
            points: estimate.len(),
        },
    });
    series.push(SeriesInfo {
        name: "model mismatch".into(),
        colour: hex(MERGE),
        mark: SeriesMark::Markers {
            count: mismatch.len(),
        },
    });

    let title = format!(
        "Radar {} ({}): {} estimate",
        radar.name,
        radar.id,
        s.parameter.title()
    );
    let y_desc = format!("{} [{unit}]", s.parameter.title());
    let svg = svg(&id, SIZE, |root| -> DrawResult {
        let mut chart = ChartBuilder::on(root)
            .caption(&title, (FONT, 18))
            .margin(MARGIN)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA + 8)
            .build_cartesian_2d(0.0..t_max, y0..y1)?;
        chart
            .configure_mesh()
            .max_light_lines(2)
            .light_line_style(RGBColor(243, 243, 243))
            .bold_line_style(RGBColor(215, 215, 215))
            .x_desc("simulated time [s]")
            .y_desc(&y_desc)
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 15))
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| sig3(*v))
            .draw()?;
        for run in &sigma_bands {
            let mut poly: Vec<(f64, f64)> =
                run.iter().map(|&(t, v, w)| (t, clamp(v + w))).collect();
            poly.extend(run.iter().rev().map(|&(t, v, w)| (t, clamp(v - w))));
            chart.draw_series(std::iter::once(Polygon::new(
                poly,
                JOINT.mix(0.18).filled(),
            )))?;
        }
        for run in &crlb_runs {
            for sign in [1.0, -1.0] {
                let line: Vec<(f64, f64)> = run
                    .iter()
                    .map(|&(t, r, w)| (t, clamp(r + sign * w)))
                    .collect();
                chart.draw_series(DashedLineSeries::new(line, 6, 4, CRLB.stroke_width(1)))?;
            }
        }
        if let Some(v) = truth {
            chart.draw_series(LineSeries::new(
                [(0.0, clamp(v)), (t_max, clamp(v))],
                INJECTED.stroke_width(1),
            ))?;
        }
        chart.draw_series(LineSeries::new(
            estimate.iter().copied(),
            JOINT.stroke_width(2),
        ))?;
        chart.draw_series(mismatch.iter().map(|&p| Circle::new(p, 3, MERGE.filled())))?;
        Ok(())
    })?;
    let mut legend = vec![
        LegendItem::new("estimate (joint)", hex(JOINT), Swatch::Line),
        LegendItem::new("estimate ± σ", hex(JOINT), Swatch::Band),
        LegendItem::new(
            format!("{reference} ± Cramér–Rao σ"),
            hex(CRLB),
            Swatch::Dashed,
        ),
    ];
    if truth.is_some() {
        legend.push(LegendItem::new("injected", hex(INJECTED), Swatch::Line));
    }
    if !mismatch.is_empty() {
        legend.push(LegendItem::new(
            "state model_mismatch",
            hex(MERGE),
            Swatch::Dot,
        ));
    }
    Ok(Figure {
        legend,
        id,
        title: format!(
            "Radar {} ({}): {} against time",
            radar.name,
            radar.id,
            s.parameter.title()
        ),
        caption: final_values(s),
        svg,
        series,
    })
}

fn value(v: Option<f64>, unit: &str, signed: bool) -> String {
    // Degrees stick to the number; other units stand apart.
    let gap = if unit == "°" { "" } else { " " };
    match v.filter(|x| x.is_finite()) {
        Some(x) if signed && x >= 0.0 => format!("+{}{gap}{unit}", sig3(x)),
        Some(x) => format!("{}{gap}{unit}", sig3(x)),
        None => "n/a".into(),
    }
}

/// The last publication's values, for the caption.
fn final_values(s: &ParameterSeries) -> String {
    let Some(p) = s.points.last() else {
        return "No estimate was published.".into();
    };
    let unit = s.unit;
    let mut out = format!(
        "At {:.0} s: {} ± {}, Cramér–Rao σ {}",
        p.t_s,
        value(p.estimate, unit, true),
        value(p.sigma, unit, false),
        value(p.crlb_sigma, unit, false),
    );
    if let (Some(sigma), Some(c)) = (p.sigma, p.crlb_sigma.filter(|c| *c > 0.0)) {
        out.push_str(&format!(" (σ/√CRLB {:.2})", sigma / c));
    }
    if let Some(t) = s.truth {
        if s.parameter == Parameter::TimeOffset {
            out.push_str(&format!(
                "; injected minus the radars' mean (the mean is not observable) {}",
                value(Some(t), unit, true)
            ));
        } else {
            out.push_str(&format!("; injected {}", value(Some(t), unit, true)));
        }
        if let (Some(e), Some(sigma)) = (p.estimate, p.sigma.filter(|v| *v > 0.0)) {
            out.push_str(&format!(", the estimate {:+.2} σ off", (e - t) / sigma));
        }
    }
    let mismatched = s.points.iter().filter(|p| p.model_mismatch).count();
    if mismatched > 0 {
        out.push_str(&format!(
            "; state model_mismatch at {mismatched} of {} publications",
            s.points.len()
        ));
    }
    out.push('.');
    out
}
