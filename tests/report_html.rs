//! `boresight demo --report DIR` on a short fixed-seed scenario, with the real processes: the
//! page and its JSON are written, self-contained, with every figure. (The figures' content is
//! checked in depth in-process by report/tests/report_html.rs.)

mod common;
use common::*;
use std::time::Duration;

/// The SVG documents of the page, by the id of the figure that holds each.
fn figures(html: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find("<figure id=\"") {
        let after = &rest[i + 12..];
        let id = after[..after.find('"').expect("figure id")].to_string();
        let svg_start = after.find("<svg").expect("an SVG in the figure");
        let svg_end = after.find("</svg>").expect("end of the SVG") + 6;
        out.push((id, after[svg_start..svg_end].to_string()));
        rest = &after[svg_end..];
    }
    out
}

#[test]
fn demo_writes_a_self_contained_report_with_every_figure() {
    let dir = scratch("report-html");
    let pfx = prefix("reporthtml");
    // With range offsets, gains and clock offsets (scenarios/realistic.toml's) for the joint
    // estimator's figures.
    let mut text = short_scenario(180.0, 20, 0.0);
    for (bias, gain, time) in [(60.0, 40.0, 0.25), (-45.0, -25.0, 0.0), (30.0, 15.0, -0.15)] {
        text = text.replacen(
            "range_bias_m = 0.0\n",
            &format!(
                "range_bias_m = {bias:?}\nrange_gain_ppm = {gain:?}\ntime_bias_s = {time:?}\n"
            ),
            1,
        );
    }
    let scenario = write(&dir, "s.toml", &text);
    let report_dir = dir.join("report");
    let out = run(
        &[
            "demo",
            "--scenario",
            scenario.to_str().unwrap(),
            "--json",
            "--prefix",
            &pfx,
            "--report",
            report_dir.to_str().unwrap(),
        ],
        Duration::from_secs(180),
    );
    sweep(&pfx);
    assert!(
        out.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let html = std::fs::read_to_string(report_dir.join("index.html")).expect("index.html");
    let figs = figures(&html);
    let ids: Vec<&str> = figs.iter().map(|(id, _)| id.as_str()).collect();
    for id in [
        "bias-radar-1",
        "bias-radar-2",
        "bias-radar-3",
        "sigma-radar-1",
        "sigma-radar-2",
        "sigma-radar-3",
        "air-picture",
        "fusion-tracks",
        "sample-map",
    ] {
        assert!(ids.contains(&id), "no figure {id}; have {ids:?}");
    }
    // Every parameter of the joint estimator (the default), per radar.
    for radar in 1..=3 {
        for p in ["azimuth_bias", "range_offset", "range_gain", "time_offset"] {
            let id = format!("parameter-{p}-radar-{radar}");
            assert!(ids.contains(&id.as_str()), "no figure {id}; have {ids:?}");
        }
    }
    for (id, svg) in &figs {
        assert!(svg.contains("xmlns=\"http://www.w3.org/2000/svg\""), "{id}");
        // Curves, markers or tracks: something was drawn beyond the axes.
        assert!(
            svg.matches("<polyline").count() + svg.matches("<circle").count() >= 3,
            "{id} is empty"
        );
    }
    // Self-contained: no script, no stylesheet or image to fetch.
    let page = html.replace("http://www.w3.org/2000/svg", "");
    for forbidden in ["http://", "https://", "<script", "<link", "src=\""] {
        assert!(!page.contains(forbidden), "the page refers to {forbidden}");
    }

    // report.json: the demo report (the same as --json printed) and the figures' series.
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(report_dir.join("report.json")).expect("report.json"),
    )
    .expect("JSON");
    let printed: serde_json::Value = serde_json::from_slice(
        out.stdout
            .split(|&b| b == b'\n')
            .rev()
            .find(|l| l.starts_with(b"{"))
            .expect("the --json line"),
    )
    .expect("printed JSON");
    for key in ["scenario", "plots", "radars", "fusion", "latency_us"] {
        assert_eq!(json[key], printed[key], "{key}");
    }
    let history = json["processes"]["calibrator"]["estimate_history"]
        .as_array()
        .expect("estimate history");
    assert!(history.len() >= 5, "{} publications", history.len());
    assert!(
        json["processes"]["calibrator"]["sample_log"]["used"]["entries"]
            .as_array()
            .is_some_and(|e| !e.is_empty())
    );
    assert!(json["figures"]["air_picture"]["plots"]
        .as_array()
        .is_some_and(|p| p.len() >= 10));
    assert_eq!(json["figures"]["fused"].as_array().map(Vec::len), Some(3));
    // The parameters' series: a point per publication, the truth the demo injected (the time
    // offsets relative to their mean over the radars), and estimates with σ and bound.
    let series = json["figures"]["parameters"]
        .as_array()
        .expect("parameters");
    assert_eq!(series.len(), 12);
    let radars = json["radars"].as_array().expect("radars");
    let mean_time_s = radars
        .iter()
        .map(|r| r["injected_time_bias_s"].as_f64().expect("injected time"))
        .sum::<f64>()
        / 3.0;
    for s in series {
        let radar = radars
            .iter()
            .find(|r| r["id"] == s["id"])
            .expect("the series' radar");
        let injected = match s["parameter"].as_str().expect("parameter") {
            "azimuth_bias" => radar["injected_azimuth_bias_deg"].as_f64(),
            "range_offset" => radar["injected_range_bias_m"].as_f64(),
            "range_gain" => radar["injected_range_gain_ppm"].as_f64(),
            "time_offset" => radar["injected_time_bias_s"]
                .as_f64()
                .map(|t| t - mean_time_s),
            other => panic!("parameter {other}"),
        }
        .expect("injected value");
        let truth = s["truth"].as_f64().expect("truth");
        assert!((truth - injected).abs() < 1e-12, "{s}");
        let points = s["points"].as_array().expect("points");
        assert_eq!(points.len(), history.len(), "{}", s["parameter"]);
        let known = points
            .iter()
            .filter(|p| {
                p["estimate"].as_f64().is_some_and(f64::is_finite)
                    && p["sigma"].as_f64().is_some_and(|v| v > 0.0)
                    && p["crlb_sigma"].as_f64().is_some_and(|v| v > 0.0)
            })
            .count();
        assert!(known >= 5, "{known} publications with a value: {s}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
