//! The report's numbers as tables. They are read back from the report's JSON (architecture.md,
//! "The demo report"), so the page shows exactly what `report.json` holds. Numbers the report
//! gives as `null` (NaN, unobservable) show as "n/a".

use crate::html::escape;
use crate::ReportError;
use serde::Deserialize;
use std::fmt::Write;

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct ScenarioRow {
    pub seed: Option<u64>,
    pub duration_s: Option<f64>,
    pub speed: Option<f64>,
    pub batching: Option<String>,
    pub radars: Option<u64>,
    pub aircraft: Option<u64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct PlotsRow {
    pub published: Option<u64>,
    pub received: Option<u64>,
    pub lost: Option<u64>,
    pub rejected: Option<u64>,
    pub calibrator_received: Option<u64>,
    pub integrator_received: Option<u64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct RadarRow {
    pub id: u16,
    pub name: String,
    pub injected_azimuth_bias_deg: Option<f64>,
    pub estimated_azimuth_bias_deg: Option<f64>,
    pub estimated_sigma_deg: Option<f64>,
    pub crlb_sigma_deg: Option<f64>,
    pub error_in_crlb_sigmas: Option<f64>,
    pub samples: Option<u64>,
    pub samples_rejected: Option<u64>,
    pub state: String,
    pub estimator: String,
    pub weighted_bias_deg: Option<f64>,
    pub weighted_sigma_deg: Option<f64>,
    pub running_mean_bias_deg: Option<f64>,
    pub running_mean_sigma_deg: Option<f64>,
    pub plots_published: Option<u64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct FusionRow {
    pub false_merge_rate: Option<f64>,
    pub split_rate: Option<f64>,
    pub rmse_m: Option<f64>,
    pub completeness: Option<f64>,
    pub confirmed_tracks: Option<u64>,
    pub confirmed_updates: Option<u64>,
    pub merged_updates: Option<u64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct FusionBlockRow {
    pub uncorrected_wide_gate: Option<FusionRow>,
    pub uncorrected_tight_gate: Option<FusionRow>,
    pub corrected_tight_gate: Option<FusionRow>,
    pub wide_gate_m: Option<f64>,
    pub aircraft_observed: Option<u64>,
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct LatencyRow {
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub p99: Option<f64>,
    pub p999: Option<f64>,
    pub max: Option<f64>,
    pub samples: Option<u64>,
}

/// The part of the demo report the tables show.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(default)]
pub struct Summary {
    pub scenario: ScenarioRow,
    pub wall_s: Option<f64>,
    pub plots: PlotsRow,
    pub radars: Vec<RadarRow>,
    pub fusion: FusionBlockRow,
    pub latency_us: Option<LatencyRow>,
}

impl Summary {
    pub fn from_json(v: &serde_json::Value) -> Result<Self, ReportError> {
        if !v.is_object() {
            return Err(ReportError::Schema("the report is not a JSON object".into()));
        }
        Summary::deserialize(v).map_err(|e| ReportError::Schema(e.to_string()))
    }
}

fn num(v: Option<f64>, decimals: usize) -> String {
    v.filter(|x| x.is_finite()).map_or_else(|| "n/a".into(), |x| format!("{x:.decimals$}"))
}

fn signed(v: Option<f64>, decimals: usize) -> String {
    v.filter(|x| x.is_finite()).map_or_else(|| "n/a".into(), |x| format!("{x:+.decimals$}"))
}

fn int(v: Option<u64>) -> String {
    v.map_or_else(|| "n/a".into(), group_digits)
}

fn pct(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite()).map_or_else(|| "n/a".into(), |x| format!("{:.2} %", 100.0 * x))
}

/// 34856 → "34 856" (thin space: readable and unambiguous in any locale).
pub fn group_digits(n: u64) -> String {
    let s = n.to_string();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i > 0 && (s.len() - i) % 3 == 0 {
            out.push('\u{2009}');
        }
        out.push(c);
    }
    out
}

fn table(out: &mut String, id: &str, caption: &str, head: &[&str], rows: &[Vec<String>]) {
    let _ = write!(out, "<table id=\"{}\"><caption>{}</caption><thead><tr>", escape(id), escape(caption));
    for h in head {
        let _ = write!(out, "<th>{}</th>", escape(h));
    }
    out.push_str("</tr></thead><tbody>");
    for r in rows {
        out.push_str("<tr>");
        for (i, c) in r.iter().enumerate() {
            let _ = if i == 0 { write!(out, "<th scope=\"row\">{}</th>", escape(c)) } else { write!(out, "<td>{}</td>", escape(c)) };
        }
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table>\n");
}

/// Per radar: the injected bias, both estimators, the published one, the bound.
pub fn estimates(out: &mut String, s: &Summary, simulated: bool) {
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
    let rows: Vec<Vec<String>> = s
        .radars
        .iter()
        .map(|r| {
            vec![
                format!("{} ({})", r.name, r.id),
                if simulated { format!("{}°", signed(r.injected_azimuth_bias_deg, 3)) } else { "n/a".into() },
                format!("{}° ± {}° ({})", signed(r.estimated_azimuth_bias_deg, 4), num(r.estimated_sigma_deg, 4), r.estimator),
                format!("{}° ± {}°", signed(r.weighted_bias_deg, 4), num(r.weighted_sigma_deg, 4)),
                format!("{}° ± {}°", signed(r.running_mean_bias_deg, 4), num(r.running_mean_sigma_deg, 4)),
                format!("{}°", num(r.crlb_sigma_deg, 4)),
                if simulated { signed(r.error_in_crlb_sigmas, 2) } else { "n/a".into() },
                format!("{} / {}", int(r.samples), int(r.samples_rejected)),
                r.state.replace('_', " "),
            ]
        })
        .collect();
    table(out, "table-estimates", "Azimuth bias per radar (bias = measured − true azimuth; the correction is its negative)", &head, &rows);
}

/// The three fusion configurations side by side (method rule M9 in numbers).
pub fn fusion(out: &mut String, s: &Summary) {
    let head = ["configuration", "false merge rate", "split rate", "position RMSE", "completeness", "confirmed tracks", "merged / confirmed updates"];
    let f = &s.fusion;
    let wide = f.wide_gate_m.map_or_else(String::new, |w| format!(" ({:.1} km window)", w / 1000.0));
    let rows: Vec<Vec<String>> = [
        (format!("uncorrected + wide gate{wide}"), &f.uncorrected_wide_gate),
        ("uncorrected + tight gate".to_string(), &f.uncorrected_tight_gate),
        ("corrected + tight gate".to_string(), &f.corrected_tight_gate),
    ]
    .into_iter()
    .filter_map(|(name, row)| {
        let m = row.as_ref()?;
        Some(vec![
            name,
            pct(m.false_merge_rate),
            pct(m.split_rate),
            format!("{} m", num(m.rmse_m, 1)),
            pct(m.completeness),
            int(m.confirmed_tracks),
            format!("{} / {}", int(m.merged_updates), int(m.confirmed_updates)),
        ])
    })
    .collect();
    let observed = f.aircraft_observed.map_or_else(String::new, |n| format!(", {n} aircraft observed"));
    table(out, "table-fusion", &format!("Fusion quality against truth{observed}"), &head, &rows);
}

/// End-to-end latency percentiles.
pub fn latency(out: &mut String, s: &Summary) {
    let Some(l) = &s.latency_us else { return };
    let head = ["plot → target update", "p50", "p90", "p99", "p99.9", "max", "updates"];
    let us = |v: Option<f64>| format!("{} µs", num(v, 1));
    let rows = vec![vec!["latency".to_string(), us(l.p50), us(l.p90), us(l.p99), us(l.p999), us(l.max), int(l.samples)]];
    let note = if s.scenario.speed == Some(0.0) {
        " (speed 0: the publishers run ahead of the pipeline, so this includes queueing)"
    } else {
        ""
    };
    table(out, "table-latency", &format!("Latency from a plot's publication to the target update that contains it{note}"), &head, &rows);
}

/// Plot counts: the run's, and per radar.
pub fn plots(out: &mut String, s: &Summary, placed_unplaced: u64) {
    let p = &s.plots;
    let head = ["plots", "published", "received (every consumer)", "lost", "rejected", "calibrator received", "integrator received"];
    let mut rows = vec![vec![
        "all radars".to_string(),
        int(p.published),
        int(p.received),
        int(p.lost),
        int(p.rejected),
        int(p.calibrator_received),
        int(p.integrator_received),
    ]];
    for r in &s.radars {
        rows.push(vec![format!("{} ({})", r.name, r.id), int(r.plots_published), String::new(), String::new(), String::new(), String::new(), String::new()]);
    }
    let note = if placed_unplaced > 0 { format!("; {placed_unplaced} plots without an altitude are not in the air picture") } else { String::new() };
    table(out, "table-plots", &format!("Plot counts{note}"), &head, &rows);
}

/// A rule's counter name (`boresight_calibrator::intersection::Rule::name`) for a person.
pub fn rule_text(name: &str) -> String {
    match name {
        "m1_measured_positions" => "M1, two intersections, decided by the measured positions".into(),
        "m1_track" => "M1, two intersections, decided by the track history".into(),
        "m1_tangent" => "M1, tangent circles".into(),
        "m2_apart" => "M2, circles apart, radii extended".into(),
        "m2_nested" => "M2, nested circles, radii extended".into(),
        "m3_midpoint" => "M3, undecidable pair: midpoint".into(),
        "m4_incenter" => "M4, three radars: incenter".into(),
        "m5_midpoint_of_incenters" => "M5, one undecidable pair: midpoint of two incenters".into(),
        "m5_mean_of_incenters" => "M5 extended, several undecidable pairs: mean of the incenters".into(),
        other => other.replace('_', " "),
    }
}

/// The calibrator's counters by reason and by rule.
pub fn calibrator(out: &mut String, cal: &boresight_calibrator::CalibratorReport) {
    // The log counts every used sample; a report without one has only the per-radar maximum.
    let used = if cal.sample_log.used.offered > 0 { cal.sample_log.used.offered } else { cal.samples_used };
    let mut rows: Vec<Vec<String>> = vec![vec!["used".into(), group_digits(used)]];
    rows.extend(cal.samples_rejected_by_reason.iter().map(|(k, n)| vec![format!("rejected: {}", k.replace('_', " ")), group_digits(*n)]));
    table(out, "table-samples", "Synchronized samples", &["samples", "count"], &rows);
    let rules: Vec<Vec<String>> =
        cal.rules.iter().filter(|(_, n)| *n > 0).map(|(k, n)| vec![rule_text(k), group_digits(*n)]).collect();
    table(out, "table-rules", "Reference points by rule (M1–M5)", &["rule", "count"], &rules);
}
