//! The report's numbers as tables, from the typed report (docs/architecture.md, "The demo report"),
//! so the page shows exactly what `report.json` holds. Numbers the report gives as `null` (NaN,
//! unobservable) show as "n/a".

use crate::html_escape::escape;
use crate::schema::{FusionBlock, PlotCounts, RadarLine};
use boresight_wire::Percentiles;
use std::fmt::Write;

/// `decimals` decimals; "n/a" for a missing or non-finite number.
pub(crate) fn num(v: impl Into<Option<f64>>, decimals: usize) -> String {
    v.into()
        .filter(|x| x.is_finite())
        .map_or_else(|| "n/a".into(), |x| format!("{x:.decimals$}"))
}

fn signed(v: impl Into<Option<f64>>, decimals: usize) -> String {
    v.into()
        .filter(|x| x.is_finite())
        .map_or_else(|| "n/a".into(), |x| format!("{x:+.decimals$}"))
}

/// A fraction as a percentage, two decimals.
pub(crate) fn pct(v: impl Into<Option<f64>>) -> String {
    v.into()
        .filter(|x| x.is_finite())
        .map_or_else(|| "n/a".into(), |x| format!("{:.2} %", 100.0 * x))
}

/// 34856 → "34 856" (thin space: readable and unambiguous in any locale).
pub fn group_digits(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i).is_multiple_of(3) {
            out.push('\u{2009}');
        }
        out.push(c);
    }
    out
}

fn table(out: &mut String, id: &str, caption: &str, head: &[&str], rows: &[Vec<String>]) {
    let _ = write!(
        out,
        "<table id=\"{}\"><caption>{}</caption><thead><tr>",
        escape(id),
        escape(caption)
    );
    for h in head {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr></thead><tbody>");
    for r in rows {
        out.push_str("<tr>");
        for (i, c) in r.iter().enumerate() {
            let _ = if i == 0 {
                write!(out, "<th scope=\"row\">{}</th>", escape(c))
            } else {
                write!(out, "<td>{}</td>", escape(c))
            };
        }
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table>\n");
}

/// Per radar: the injected bias, both estimators, the published one, the bound.
pub fn estimates(out: &mut String, radars: &[RadarLine], simulated: bool) {
    let head = [
        "radar",
        "injected",
        "published ± σ",
        "weighted ± σ",
        "running mean ± σ",
        "Cramér–Rao σ",
        "error / CRLB σ",
        "samples used / rejected",
        "state",
    ];
    let rows: Vec<Vec<String>> = radars
        .iter()
        .map(|r| {
            let e = &r.estimate;
            vec![
                format!("{} ({})", r.name, r.id),
                if simulated {
                    format!("{}°", signed(r.injected_azimuth_bias_deg, 3))
                } else {
                    "n/a".into()
                },
                format!(
                    "{}° ± {}° ({})",
                    signed(e.estimated_azimuth_bias_deg, 4),
                    num(e.estimated_sigma_deg, 4),
                    e.estimator
                ),
                format!(
                    "{}° ± {}°",
                    signed(e.weighted_bias_deg, 4),
                    num(e.weighted_sigma_deg, 4)
                ),
                format!(
                    "{}° ± {}°",
                    signed(e.running_mean_bias_deg, 4),
                    num(e.running_mean_sigma_deg, 4)
                ),
                format!("{}°", num(e.crlb_sigma_deg, 4)),
                if simulated {
                    signed(r.error_in_crlb_sigmas, 2)
                } else {
                    "n/a".into()
                },
                format!(
                    "{} / {}",
                    group_digits(e.samples),
                    group_digits(e.samples_rejected)
                ),
                e.state.replace('_', " "),
            ]
        })
        .collect();
    table(
        out,
        "table-estimates",
        "Azimuth bias per radar (bias = measured − true azimuth; the correction is its negative)",
        &head,
        &rows,
    );
}

/// Per radar, the joint estimator's range and time parameters at the end: injected (in a
/// simulation), estimate ± σ, the bound. No rows when no radar has them (another estimator).
pub fn joint_parameters(out: &mut String, radars: &[RadarLine], simulated: bool) {
    let head = [
        "radar",
        "range offset: injected",
        "estimate ± σ",
        "Cramér–Rao σ",
        "range gain: injected",
        "estimate ± σ",
        "Cramér–Rao σ",
        "time offset: injected",
        "estimate ± σ (vs the radars' mean)",
        "Cramér–Rao σ",
    ];
    let with_unit = |v: String, unit: &str| {
        if v == "n/a" {
            v
        } else {
            format!("{v} {unit}")
        }
    };
    let pm = |v: Option<f64>, s: Option<f64>, d: usize, unit: &str| match v {
        Some(_) => format!("{} ± {} {unit}", signed(v, d), num(s, d)),
        None => "n/a".into(),
    };
    let rows: Vec<Vec<String>> = radars
        .iter()
        .filter(|r| r.estimate.estimator == "joint")
        .map(|r| {
            let j = &r.estimate.joint;
            let injected = |v: Option<f64>, d: usize, unit: &str| {
                if simulated {
                    with_unit(signed(v, d), unit)
                } else {
                    "n/a".into()
                }
            };
            vec![
                format!("{} ({})", r.name, r.id),
                injected(r.injected_range_bias_m, 1, "m"),
                pm(j.estimated_range_bias_m, j.estimated_range_sigma_m, 1, "m"),
                with_unit(num(j.crlb_range_sigma_m, 1), "m"),
                injected(r.injected_range_gain_ppm, 1, "ppm"),
                pm(
                    j.estimated_range_gain_ppm,
                    j.estimated_range_gain_sigma_ppm,
                    1,
                    "ppm",
                ),
                with_unit(num(j.crlb_range_gain_sigma_ppm, 1), "ppm"),
                injected(r.injected_time_bias_s, 3, "s"),
                pm(j.estimated_time_bias_s, j.estimated_time_sigma_s, 4, "s"),
                with_unit(num(j.crlb_time_sigma_s, 4), "s"),
            ]
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    table(
        out,
        "table-joint",
        "Range and time parameters per radar, joint estimator (measured − true; null: not estimated or unobservable)",
        &head,
        &rows,
    );
}

/// The three fusion configurations side by side (method rule M9 in numbers); no rows without
/// truth.
pub fn fusion(out: &mut String, f: Option<&FusionBlock>) {
    let head = [
        "configuration",
        "false merge rate",
        "split rate",
        "position RMSE",
        "completeness",
        "confirmed tracks",
        "tracks per aircraft",
        "false track-time",
        "false tracks (per hour)",
        "track breaks",
        "merged / confirmed updates",
    ];
    let rows: Vec<Vec<String>> = f.map_or_else(Vec::new, |f| {
        let wide = format!(" ({:.1} km window)", f.wide_gate_m / 1000.0);
        [
            (
                format!("uncorrected + wide gate{wide}"),
                &f.uncorrected_wide_gate,
            ),
            (
                "uncorrected + tight gate".to_string(),
                &f.uncorrected_tight_gate,
            ),
            (
                "corrected + tight gate".to_string(),
                &f.corrected_tight_gate,
            ),
        ]
        .into_iter()
        .map(|(name, m)| {
            vec![
                name,
                pct(m.false_merge_rate),
                pct(m.split_rate),
                format!("{} m", num(m.rmse_m, 1)),
                pct(m.completeness),
                group_digits(m.confirmed_tracks),
                num(m.confirmed_tracks_per_aircraft, 2),
                pct(m.false_track_time_fraction),
                format!(
                    "{} ({})",
                    group_digits(m.false_tracks),
                    num(m.false_tracks_per_hour, 1)
                ),
                group_digits(m.track_breaks),
                format!(
                    "{} / {}",
                    group_digits(m.merged_updates),
                    group_digits(m.confirmed_updates)
                ),
            ]
        })
        .collect()
    });
    let observed = f.map_or_else(String::new, |f| {
        format!(", {} aircraft observed", f.aircraft_observed)
    });
    table(
        out,
        "table-fusion",
        &format!("Fusion quality against truth{observed}"),
        &head,
        &rows,
    );
}

/// End-to-end latency percentiles; `speed` is the simulation's (none for real sources).
pub fn latency(out: &mut String, l: &Percentiles, speed: Option<f64>) {
    let head = [
        "plot → target update",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "max",
        "updates",
    ];
    let us = |v: f64| format!("{} µs", num(v, 1));
    let rows = vec![vec![
        "latency".to_string(),
        us(l.p50),
        us(l.p90),
        us(l.p99),
        us(l.p999),
        us(l.max),
        group_digits(l.samples),
    ]];
    let note = if speed == Some(0.0) {
        " (speed 0: the publishers run ahead of the pipeline, so this includes queueing)"
    } else {
        ""
    };
    table(
        out,
        "table-latency",
        &format!("Latency from a plot's publication to the target update that contains it{note}"),
        &head,
        &rows,
    );
}

/// Plot counts: the run's, and per radar.
pub fn plots(out: &mut String, p: &PlotCounts, radars: &[RadarLine], placed_unplaced: u64) {
    let head = [
        "plots",
        "published",
        "received (every consumer)",
        "lost",
        "rejected",
        "calibrator received",
        "integrator received",
    ];
    let mut rows = vec![vec![
        "all radars".to_string(),
        group_digits(p.published),
        group_digits(p.received),
        group_digits(p.lost),
        group_digits(p.rejected),
        group_digits(p.calibrator_received),
        group_digits(p.integrator_received),
    ]];
    for r in radars {
        rows.push(vec![
            format!("{} ({})", r.name, r.id),
            group_digits(r.plots_published),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
            String::new(),
        ]);
    }
    let note = if placed_unplaced > 0 {
        format!("; {placed_unplaced} plots without an altitude are not in the air picture")
    } else {
        String::new()
    };
    table(
        out,
        "table-plots",
        &format!("Plot counts{note}"),
        &head,
        &rows,
    );
}

/// A rule's counter name (`boresight_calibrator::intersection::Rule::name`) for a person.
pub fn rule_text(name: &str) -> String {
    match name {
        "m1_measured_positions" => {
            "M1, two intersections, decided by the measured positions".into()
        }
        "m1_track" => "M1, two intersections, decided by the track history".into(),
        "m1_tangent" => "M1, tangent circles".into(),
        "m2_apart" => "M2, circles apart, radii extended".into(),
        "m2_nested" => "M2, nested circles, radii extended".into(),
        "m3_midpoint" => "M3, undecidable pair: midpoint".into(),
        "m4_incenter" => "M4, three radars: incenter".into(),
        "m5_midpoint_of_incenters" => "M5, one undecidable pair: midpoint of two incenters".into(),
        "m5_mean_of_incenters" => {
            "M5 extended, several undecidable pairs: mean of the incenters".into()
        }
        other => other.replace('_', " "),
    }
}

/// The calibrator's counters by reason and by rule.
pub fn calibrator(out: &mut String, cal: &boresight_calibrator::CalibratorReport) {
    // The log counts every used sample; a report without one has only the per-radar maximum.
    let used = if cal.sample_log.used.offered > 0 {
        cal.sample_log.used.offered
    } else {
        cal.samples_used
    };
    let mut rows: Vec<Vec<String>> = vec![vec!["used".into(), group_digits(used)]];
    rows.extend(cal.samples_rejected_by_reason.iter().map(|(k, n)| {
        vec![
            format!("rejected: {}", k.replace('_', " ")),
            group_digits(*n),
        ]
    }));
    table(
        out,
        "table-samples",
        "Synchronized samples",
        &["samples", "count"],
        &rows,
    );
    let rules: Vec<Vec<String>> = cal
        .rules
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(k, n)| vec![rule_text(k), group_digits(*n)])
        .collect();
    table(
        out,
        "table-rules",
        "Reference points by rule (M1–M5)",
        &["rule", "count"],
        &rules,
    );
}
