//! The page: one HTML document, CSS and SVG inline, no script, nothing fetched.

use crate::html_escape::escape;
use crate::series::Derived;
use crate::tables::{self, num, pct};
use crate::{Figure, ReportData, Swatch};
use std::fmt::Write;

const CSS: &str = r#"
:root { --ink: #1b1b1b; --muted: #5a5a5a; --rule: #d9d9d9; --bg: #ffffff; --band: #f6f7f9; }
* { box-sizing: border-box; }
body { margin: 0; padding: 24px 32px 48px; font: 15px/1.45 "DejaVu Sans", "Liberation Sans", Arial, sans-serif; color: var(--ink); background: var(--bg); max-width: 1420px; }
h1 { font-size: 26px; margin: 0 0 4px; }
h2 { font-size: 20px; margin: 36px 0 6px; padding-top: 12px; border-top: 2px solid var(--rule); }
h3 { font-size: 17px; margin: 26px 0 4px; }
p.lead { color: var(--muted); margin: 0 0 10px; max-width: 1100px; }
.facts { display: flex; flex-wrap: wrap; gap: 8px 28px; margin: 10px 0 6px; padding: 10px 14px; background: var(--band); border-radius: 6px; }
.facts div { white-space: nowrap; }
.facts b { font-weight: 600; }
nav { margin: 8px 0 0; color: var(--muted); }
nav a { color: #1f4e79; margin-right: 16px; text-decoration: none; }
.row { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start; }
figure { margin: 10px 0 14px; }
figure svg { display: block; max-width: 100%; height: auto; border: 1px solid var(--rule); border-radius: 4px; }
figcaption { max-width: 1100px; margin-top: 6px; color: var(--ink); }
figcaption .what { font-weight: 600; }
ul.legend { list-style: none; padding: 0; margin: 6px 0 0; display: flex; flex-wrap: wrap; gap: 4px 18px; font-size: 14px; }
ul.legend li { display: flex; align-items: center; gap: 6px; }
.sw { display: inline-block; width: 22px; height: 12px; flex: none; }
.sw.line { height: 3px; }
.sw.band { opacity: 0.3; }
.sw.broad { height: 8px; }
.sw.dashed { height: 0; border-top: 2px dashed; }
.sw.dot { width: 10px; height: 10px; border-radius: 50%; }
.sw.cross, .sw.triangle { width: auto; height: auto; background: none !important; font-weight: 700; font-size: 15px; line-height: 1; }
table { border-collapse: collapse; margin: 10px 0 22px; font-size: 14px; font-variant-numeric: tabular-nums; }
caption { text-align: left; font-weight: 600; padding: 0 0 6px; }
th, td { padding: 4px 10px; border-bottom: 1px solid var(--rule); text-align: right; white-space: nowrap; }
thead th { border-bottom: 2px solid #b5b5b5; background: var(--band); }
thead th:first-child { text-align: left; }
tbody th { text-align: left; font-weight: 600; }
footer { margin-top: 30px; color: var(--muted); font-size: 13px; }
"#;

fn legend(out: &mut String, f: &Figure) {
    if f.legend.is_empty() {
        return;
    }
    out.push_str("<ul class=\"legend\">");
    for item in &f.legend {
        let c = escape(&item.colour);
        let swatch = match item.swatch {
            Swatch::Line => format!("<span class=\"sw line\" style=\"background:{c}\"></span>"),
            Swatch::Broad => format!("<span class=\"sw broad\" style=\"background:{c}\"></span>"),
            Swatch::Band => format!("<span class=\"sw band\" style=\"background:{c}\"></span>"),
            Swatch::Dashed => {
                format!("<span class=\"sw dashed\" style=\"border-color:{c}\"></span>")
            }
            Swatch::Dot => format!("<span class=\"sw dot\" style=\"background:{c}\"></span>"),
            Swatch::Cross => format!("<span class=\"sw cross\" style=\"color:{c}\">×</span>"),
            Swatch::Triangle => format!("<span class=\"sw triangle\" style=\"color:{c}\">▲</span>"),
        };
        let _ = write!(out, "<li>{swatch}{}</li>", escape(&item.label));
    }
    out.push_str("</ul>");
}

fn figure(out: &mut String, f: &Figure) {
    let names: Vec<String> = f.series.iter().map(|s| s.name.clone()).collect();
    // The figure is as wide as its SVG (narrower on a narrow screen), so that the caption wraps
    // under it and two figures can stand side by side.
    let width = svg_width(&f.svg).map_or_else(String::new, |w| {
        format!(" style=\"width:{w}px;max-width:100%\"")
    });
    let _ = write!(
        out,
        "<figure id=\"{}\" data-series=\"{}\"{width}>",
        escape(&f.id),
        escape(&names.join("|"))
    );
    out.push_str(&f.svg);
    out.push_str("<figcaption>");
    legend(out, f);
    let _ = write!(
        out,
        "<p><span class=\"what\">{}.</span> {}</p>",
        escape(&f.title),
        escape(&f.caption)
    );
    out.push_str("</figcaption></figure>\n");
}

/// The `width` of the SVG's root element, pixels.
fn svg_width(svg: &str) -> Option<u32> {
    let head = &svg[svg.find("<svg")?..];
    let head = &head[..head.find('>')?];
    let rest = &head[head.find(" width=\"")? + 8..];
    rest[..rest.find('"')?].parse().ok()
}

/// The whole page.
pub fn page(data: &ReportData, d: &Derived, figures: &[Figure]) -> String {
    let report = &data.report;
    let scenario = report.scenario();
    let radars = report.radars();
    let mut out = String::new();
    let title = format!(
        "boresight report: seed {}, {} radars, {} aircraft",
        scenario.map_or("n/a".into(), |s| s.seed.to_string()),
        scenario.map_or(d.radars.len(), |s| s.radars),
        scenario.map_or("n/a".into(), |s| s.aircraft.to_string()),
    );
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{CSS}</style>\n</head>\n<body>\n",
        escape(&title)
    );
    let _ = write!(out, "<header><h1>{}</h1>", escape(&title));
    out.push_str("<p class=\"lead\">Radar alignment errors (the azimuth bias and, with the joint estimator, the range offset and gain and the time-stamp offset) estimated by range intersection (method rules M1–M6), removed from the plots (M7), and the fusion of the corrected plots with a tight gate compared with the uncorrected baselines (M9).</p>");
    out.push_str("<div class=\"facts\">");
    let fact = |out: &mut String, k: &str, v: String| {
        let _ = write!(out, "<div>{}: <b>{}</b></div>", escape(k), escape(&v));
    };
    fact(
        &mut out,
        "simulated time",
        format!("{} s", num(scenario.map(|s| s.duration_s), 0)),
    );
    fact(
        &mut out,
        "wall time",
        format!("{} s", num(report.wall_s(), 2)),
    );
    let plots = report.plots();
    fact(
        &mut out,
        "plots",
        format!(
            "{} published, {} lost",
            tables::group_digits(plots.published),
            tables::group_digits(plots.lost)
        ),
    );
    for r in &radars {
        let state = &r.estimate.state;
        let est = Some(r.estimate.estimated_azimuth_bias_deg).filter(|v| v.is_finite());
        let injected = r
            .injected_azimuth_bias_deg
            .filter(|v| d.simulated && v.is_finite());
        let v = match (injected, est) {
            (Some(i), Some(e)) => format!("{e:+.3}° (injected {i:+.3}°), {state}"),
            (None, Some(e)) => format!("{e:+.3}°, {state}"),
            _ => state.clone(),
        };
        fact(&mut out, &format!("radar {} bias", r.name), v);
    }
    if let Some(f) = report.fusion() {
        let (w, t, c) = (
            &f.uncorrected_wide_gate,
            &f.uncorrected_tight_gate,
            &f.corrected_tight_gate,
        );
        fact(
            &mut out,
            "false merges, uncorrected wide gate → corrected tight gate",
            format!("{} → {}", pct(w.false_merge_rate), pct(c.false_merge_rate)),
        );
        fact(
            &mut out,
            "splits, uncorrected tight gate → corrected",
            format!("{} → {}", pct(t.split_rate), pct(c.split_rate)),
        );
        fact(
            &mut out,
            "position RMSE, wide gate → corrected",
            format!("{} m → {} m", num(w.rmse_m, 0), num(c.rmse_m, 0)),
        );
    }
    out.push_str("</div>");
    out.push_str("<nav><a href=\"#convergence\">1 Convergence</a><a href=\"#air\">2 Air picture</a><a href=\"#fusion\">3 Fused tracks</a><a href=\"#samples\">4 Samples</a><a href=\"#numbers\">5 Numbers</a></nav></header>\n");

    let by_id = |id: &str| figures.iter().find(|f| f.id == id);
    out.push_str("<section id=\"convergence\"><h2>1 Does the estimate settle, and how well?</h2>");
    out.push_str("<p class=\"lead\">Per radar, left: the azimuth bias (measured − true azimuth) that each estimator gives at every publication of the calibrator, with its ±σ band; the dashed lines are the injected value (in a simulation; otherwise the weighted estimate) ± the Cramér–Rao σ of the samples used, where an efficient estimator stays about two times in three. Values beyond the axis are drawn at its edge. Right: each estimator's σ and the bound, log scale: the weighted estimator's σ runs along the bound; the running mean's σ is s/√n from the spread of its M6 corrections, every sample weighing the same whatever its geometry, so it does not reach it. The published estimate is the configured estimator's (see the table).</p>");
    for r in &d.radars {
        out.push_str("<div class=\"row\">");
        for id in [
            format!("bias-radar-{}", r.id),
            format!("sigma-radar-{}", r.id),
        ] {
            if let Some(f) = by_id(&id) {
                figure(&mut out, f);
            }
        }
        out.push_str("</div>");
    }
    if !d.parameters.is_empty() {
        out.push_str("<h3 id=\"parameters\">Every parameter of the joint estimator</h3>");
        out.push_str("<p class=\"lead\">Per radar, every parameter the joint estimator estimated (azimuth bias, range offset, range gain, time-stamp offset; bias convention measured − true): the published estimate at every publication with its ±σ band, and the dashed lines the injected value (in a simulation; otherwise the estimate) ± the Cramér–Rao σ of the joint model for the samples used. The time offsets are relative to their mean over the radars, which no geometry observes (it needs an absolute time reference), and are compared with the injected offsets minus their mean. Red dots along the top mark the publications at which the radar's state was model_mismatch: the residuals' windowed χ² rejects the model and the σ is inflated to what they show, so it is then wider than the bound.</p>");
        for r in &d.radars {
            let own: Vec<&Figure> = crate::series::Parameter::ALL
                .iter()
                .filter_map(|&p| by_id(&crate::figures::parameters::figure_id(p, r.id)))
                .collect();
            if own.is_empty() {
                continue;
            }
            out.push_str("<div class=\"row\">");
            for f in own {
                figure(&mut out, f);
            }
            out.push_str("</div>");
        }
    }
    out.push_str("</section>\n");

    out.push_str("<section id=\"air\"><h2>2 Does the air picture close up once the corrections are applied?</h2>");
    match by_id("air-picture") {
        Some(f) => figure(&mut out, f),
        None => out
            .push_str("<p>No area was seen by two radars: there is no air picture to compare.</p>"),
    }
    out.push_str("</section>\n");

    out.push_str("<section id=\"fusion\"><h2>3 Fused tracks against truth</h2>");
    match by_id("fusion-tracks") {
        Some(f) => figure(&mut out, f),
        None => out.push_str("<p>No fusion configuration was run.</p>"),
    }
    out.push_str("</section>\n");

    out.push_str("<section id=\"samples\"><h2>4 What the calibrator used, and where</h2>");
    if let Some(f) = by_id("sample-map") {
        figure(&mut out, f);
    }
    out.push_str("</section>\n");

    out.push_str("<section id=\"numbers\"><h2>5 The numbers</h2>");
    tables::estimates(&mut out, &radars, d.simulated);
    tables::joint_parameters(&mut out, &radars, d.simulated);
    tables::fusion(&mut out, report.fusion());
    tables::latency(&mut out, report.latency_us(), scenario.map(|s| s.speed));
    tables::plots(&mut out, plots, &radars, d.plots_unplaced);
    tables::calibrator(&mut out, report.calibrator());
    out.push_str("</section>\n");
    out.push_str("<footer>Written by boresight. <code>report.json</code> beside this page holds the same report as JSON (the demo report of docs/architecture.md) and, under <code>figures</code>, the series drawn here.</footer>\n</body>\n</html>\n");
    out
}
