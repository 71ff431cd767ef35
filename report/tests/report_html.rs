//! The report of a short fixed-seed run, built in-process from the library crates (the
//! simulator, the calibrator's replay, the tracker in its three configurations, the
//! evaluator): every figure exists, is valid SVG and holds the series it declares, the page
//! embeds them, and report.json has the demo report's schema with the figures' series.

mod support;

use boresight_geo::PlaneXy;
use boresight_report::{
    render, write_report, Frame, FusionRun, PageReport, ReportData, SeriesMark, TruthView,
    FUSION_KEYS,
};
use std::collections::{BTreeMap, BTreeSet};
use support::{titles, Run};

/// One run (the embedded default shortened to 300 s and 40 aircraft, with range offsets,
/// gains and clock offsets on its radars) for every test here.
fn simulate() -> &'static Run {
    static RUN: std::sync::OnceLock<Run> = std::sync::OnceLock::new();
    RUN.get_or_init(|| support::simulate(support::impaired(support::scenario(300.0, 40))))
}

/// The joint parameters' figures' keys, in order.
const PARAMETERS: [&str; 4] = ["azimuth_bias", "range_offset", "range_gain", "time_offset"];

/// Of one publication of one radar, parameter `k` of [`PARAMETERS`]: (estimate, σ, √CRLB).
fn parameter_of(p: &boresight_calibrator::run::EstimatePoint, k: usize) -> [Option<f64>; 3] {
    let j = &p.joint;
    match k {
        0 => [
            p.estimated_azimuth_bias_deg,
            p.estimated_sigma_deg,
            p.crlb_sigma_deg,
        ],
        1 => [
            j.estimated_range_bias_m,
            j.estimated_range_sigma_m,
            j.crlb_range_sigma_m,
        ],
        2 => [
            j.estimated_range_gain_ppm,
            j.estimated_range_gain_sigma_ppm,
            j.crlb_range_gain_sigma_ppm,
        ],
        _ => [
            j.estimated_time_bias_s,
            j.estimated_time_sigma_s,
            j.crlb_time_sigma_s,
        ],
    }
}

/// Counts of what an SVG draws, by (element kind, colour).
#[derive(Default, Debug)]
struct Drawn {
    /// Per stroke colour, the vertex count of each `<polyline>`.
    polylines: BTreeMap<String, Vec<usize>>,
    /// Per fill colour.
    polygons: BTreeMap<String, usize>,
    circles: BTreeMap<String, usize>,
    /// Per stroke colour.
    lines: BTreeMap<String, usize>,
    texts: Vec<String>,
}

fn parse_svg(svg: &str) -> Drawn {
    let doc = roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("not valid XML: {e}"));
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    assert_eq!(
        root.tag_name().namespace(),
        Some("http://www.w3.org/2000/svg")
    );
    let mut d = Drawn::default();
    for n in doc.descendants().filter(|n| n.is_element()) {
        let attr = |a: &str| n.attribute(a).unwrap_or("").to_string();
        match n.tag_name().name() {
            "polyline" => d
                .polylines
                .entry(attr("stroke"))
                .or_default()
                .push(attr("points").split_whitespace().count()),
            "polygon" => *d.polygons.entry(attr("fill")).or_default() += 1,
            "circle" => *d.circles.entry(attr("fill")).or_default() += 1,
            "line" => *d.lines.entry(attr("stroke")).or_default() += 1,
            "text" => d.texts.push(n.text().unwrap_or("").to_string()),
            _ => {}
        }
    }
    d
}

/// Every declared series is in the SVG: colours that several series share are summed.
fn check_series(fig: &boresight_report::Figure, drawn: &Drawn) {
    let mut markers: BTreeMap<&str, usize> = BTreeMap::new();
    let mut crosses: BTreeMap<&str, usize> = BTreeMap::new();
    let mut triangles_bands: BTreeMap<&str, usize> = BTreeMap::new();
    let mut lines: BTreeMap<&str, usize> = BTreeMap::new();
    for s in &fig.series {
        let c = s.colour.as_str();
        let polys = drawn.polylines.get(c).cloned().unwrap_or_default();
        match s.mark {
            SeriesMark::Line { points } => assert!(
                polys.contains(&points),
                "{}: series {:?} ({c}) should be one polyline of {points} points; polylines {polys:?}",
                fig.id,
                s.name
            ),
            SeriesMark::Dashes { lines: n } => {
                assert!(polys.iter().filter(|&&p| p == 2).count() >= n, "{}: {} dashed lines of {c}", fig.id, s.name)
            }
            SeriesMark::Lines { count } => *lines.entry(c).or_default() += count,
            SeriesMark::Markers { count } => *markers.entry(c).or_default() += count,
            SeriesMark::Crosses { count } => *crosses.entry(c).or_default() += count,
            SeriesMark::Triangles { count } => *triangles_bands.entry(c).or_default() += count,
            SeriesMark::Band { parts } => *triangles_bands.entry(c).or_default() += parts,
        }
    }
    for (c, n) in markers {
        assert_eq!(
            drawn.circles.get(c).copied().unwrap_or(0),
            n,
            "{}: circles of {c}",
            fig.id
        );
    }
    for (c, n) in crosses {
        assert_eq!(
            drawn.lines.get(c).copied().unwrap_or(0),
            2 * n,
            "{}: crosses of {c}",
            fig.id
        );
    }
    for (c, n) in triangles_bands {
        assert_eq!(
            drawn.polygons.get(c).copied().unwrap_or(0),
            n,
            "{}: polygons of {c}",
            fig.id
        );
    }
    for (c, n) in lines {
        let polys = drawn.polylines.get(c).cloned().unwrap_or_default();
        assert_eq!(
            polys.iter().filter(|&&p| p >= 2).count(),
            n,
            "{}: polylines of {c}",
            fig.id
        );
    }
}

fn series_count(fig: &boresight_report::Figure, name: &str) -> usize {
    match fig.series.iter().find(|s| s.name == name).map(|s| &s.mark) {
        Some(SeriesMark::Line { points }) => *points,
        Some(SeriesMark::Markers { count })
        | Some(SeriesMark::Lines { count })
        | Some(SeriesMark::Crosses { count }) => *count,
        Some(m) => panic!("{}: {name} is {m:?}", fig.id),
        None => panic!(
            "{}: no series {name}; have {:?}",
            fig.id,
            fig.series.iter().map(|s| &s.name).collect::<Vec<_>>()
        ),
    }
}

#[test]
fn the_report_of_a_short_run_has_every_figure_with_its_series() {
    let run = simulate();
    let report = support::report(run);
    let frame = Frame::of_scenario(&run.scenario);
    let position =
        |id: u64, t: i64| -> Option<PlaneXy> { run.world.truth_at_utc(id, t).map(|s| s.plane) };
    let fusion: Vec<FusionRun> = run
        .targets
        .iter()
        .map(|(k, t)| FusionRun {
            key: k,
            title: titles(k),
            targets: t,
        })
        .collect();
    let data = ReportData {
        report: PageReport::Demo(&report),
        frame: &frame,
        plots: &run.plots,
        fusion: &fusion,
        truth: Some(TruthView {
            position: &position,
            intervals: &run.intervals,
            scan_window_ns: run.scan_window_ns,
        }),
    };
    let rendered = render(&data).expect("render");

    // Every figure, valid SVG, embedded in the page, with what it declares.
    let mut expected: Vec<String> = Vec::new();
    for r in &run.scenario.radars {
        expected.push(format!("bias-radar-{}", r.site.id));
        expected.push(format!("sigma-radar-{}", r.site.id));
        // The joint estimator (the default) estimates all four parameters.
        for k in PARAMETERS {
            expected.push(format!("parameter-{k}-radar-{}", r.site.id));
        }
    }
    expected.extend(["air-picture", "fusion-tracks", "sample-map"].map(String::from));
    let ids: Vec<&str> = rendered.figures.iter().map(|f| f.id.as_str()).collect();
    assert_eq!(
        ids.iter().copied().collect::<BTreeSet<_>>(),
        expected.iter().map(String::as_str).collect::<BTreeSet<_>>()
    );
    let mut drawn = BTreeMap::new();
    for f in &rendered.figures {
        let d = parse_svg(&f.svg);
        check_series(f, &d);
        assert!(
            rendered.html.contains(&format!("<figure id=\"{}\"", f.id)),
            "{} not on the page",
            f.id
        );
        assert!(
            rendered.html.contains(&f.svg),
            "{}'s SVG not inline on the page",
            f.id
        );
        assert!(
            !f.legend.is_empty() && !f.caption.is_empty(),
            "{}: legend and caption",
            f.id
        );
        drawn.insert(f.id.clone(), d);
    }
    let fig = |id: &str| {
        rendered
            .figures
            .iter()
            .find(|f| f.id == id)
            .expect("figure")
    };

    // One bias curve per radar and estimator, one point per publication with a value; the
    // σ bands, the bound and the injected value.
    let history = &run.calibrator.estimate_history;
    assert!(history.len() >= 10, "{} publications", history.len());
    for r in &run.scenario.radars {
        let f = fig(&format!("bias-radar-{}", r.site.id));
        let with = |g: &dyn Fn(&boresight_calibrator::run::EstimatePoint) -> Option<f64>| {
            history
                .iter()
                .filter(|h| h.radars.iter().any(|p| p.id == r.site.id && g(p).is_some()))
                .count()
        };
        assert_eq!(series_count(f, "weighted"), with(&|p| p.weighted_bias_deg));
        assert_eq!(
            series_count(f, "running mean"),
            with(&|p| p.running_mean_bias_deg)
        );
        assert!(series_count(f, "weighted") >= 10);
        assert_eq!(series_count(f, "injected bias"), 2);
        for band in ["weighted ± σ", "running mean ± σ"] {
            assert!(
                matches!(f.series.iter().find(|s| s.name == band).map(|s| &s.mark), Some(SeriesMark::Band { parts }) if *parts >= 1)
            );
        }
        assert!(
            matches!(f.series.iter().find(|s| s.name == "injected ± Cramér–Rao σ").map(|s| &s.mark), Some(SeriesMark::Dashes { lines }) if *lines >= 2)
        );
        let s = fig(&format!("sigma-radar-{}", r.site.id));
        assert!(series_count(s, "weighted σ") >= 10 && series_count(s, "running mean σ") >= 10);
        // The axis titles are text in the SVG (the browser renders them; no font is rasterised).
        let texts = &drawn[&f.id].texts;
        assert!(
            texts.iter().any(|t| t.contains("azimuth bias"))
                && texts.iter().any(|t| t.contains("simulated time"))
        );
    }

    // Every joint parameter of every radar against time: one point per publication with a
    // value, its σ band and the bound, the injected value (the time offset relative to the
    // radars' mean), and the estimate ending near it.
    let mean_time_s = support::IMPAIRMENTS.iter().map(|i| i.2).sum::<f64>() / 3.0;
    let series = rendered.json["figures"]["parameters"]
        .as_array()
        .expect("parameter series");
    assert_eq!(series.len(), PARAMETERS.len() * run.scenario.radars.len());
    for (r, (bias, gain, time)) in run.scenario.radars.iter().zip(support::IMPAIRMENTS) {
        let truths = [r.azimuth_bias_deg, bias, gain, time - mean_time_s];
        for (k, key) in PARAMETERS.iter().enumerate() {
            let id = format!("parameter-{key}-radar-{}", r.site.id);
            let f = fig(&id);
            let values: Vec<[Option<f64>; 3]> = history
                .iter()
                .filter_map(|h| h.radars.iter().find(|p| p.id == r.site.id))
                .map(|p| parameter_of(p, k))
                .collect();
            let with_value = values.iter().filter(|v| v[0].is_some()).count();
            assert!(
                with_value >= 10,
                "{id}: {with_value} publications with a value"
            );
            assert_eq!(series_count(f, "estimate"), with_value, "{id}");
            assert_eq!(series_count(f, "injected"), 2, "{id}");
            assert!(
                matches!(f.series.iter().find(|s| s.name == "estimate ± σ").map(|s| &s.mark), Some(SeriesMark::Band { parts }) if *parts >= 1),
                "{id}"
            );
            assert!(
                matches!(f.series.iter().find(|s| s.name == "injected ± Cramér–Rao σ").map(|s| &s.mark), Some(SeriesMark::Dashes { lines }) if *lines >= 2),
                "{id}"
            );
            let texts = &drawn[&id].texts;
            assert!(
                texts
                    .iter()
                    .any(|t| t.contains(&format!("[{}]", ["°", "m", "ppm", "s"][k]))),
                "{id}: the value axis names the unit: {texts:?}"
            );
            // report.json: the series of this figure, with its truth.
            let s = series
                .iter()
                .find(|s| s["id"].as_u64() == Some(u64::from(r.site.id)) && s["parameter"] == *key)
                .unwrap_or_else(|| panic!("{id}: no series in report.json"));
            let truth = s["truth"].as_f64().expect("truth");
            assert!(
                (truth - truths[k]).abs() < 1e-12,
                "{id}: truth {truth}, injected {}",
                truths[k]
            );
            assert_eq!(
                s["points"].as_array().map(Vec::len),
                Some(values.len()),
                "{id}"
            );
            // The estimate converges on the injected value: the last one within 5 of its σ,
            // and its σ not under half the bound.
            let [v, sigma, bound] = values.last().copied().expect("a publication");
            let (v, sigma, bound) = (
                v.expect("estimate"),
                sigma.expect("σ"),
                bound.expect("bound"),
            );
            assert!(
                (v - truths[k]).abs() <= 5.0 * sigma,
                "{id}: {v} ± {sigma}, injected {}",
                truths[k]
            );
            assert!(sigma >= 0.5 * bound, "{id}: σ {sigma}, bound {bound}");
            assert!(rendered.html.contains(&format!("<figure id=\"{id}\"")));
        }
    }
    assert!(rendered.html.contains("<table id=\"table-joint\""));

    // The air picture: at least two radars' plots before and after, true tracks, and the
    // corrected plots closer to the truth than the raw ones (M9: one cluster per aircraft).
    let air = fig("air-picture");
    let mut radars_seen = 0;
    for r in &run.scenario.radars {
        let before = series_count(air, &format!("radar {} plots (before)", r.site.name));
        let after = series_count(air, &format!("radar {} plots (after)", r.site.name));
        if before > 0 && after > 0 {
            radars_seen += 1;
        }
    }
    assert!(
        radars_seen >= 2,
        "the busiest area is seen by {radars_seen} radars"
    );
    assert!(series_count(air, "true tracks") >= 2);
    let picture = &rendered.json["figures"]["air_picture"];
    let start = run.scenario.start_utc_ns;
    let (mut raw_err, mut cor_err, mut n) = (0.0, 0.0, 0.0);
    for p in picture["plots"].as_array().expect("plots") {
        let id = p["aircraft"].as_u64().expect("aircraft");
        let t = start + (p["t_s"].as_f64().expect("t") * 1e9).round() as i64;
        let truth = run.world.truth_at_utc(id, t).expect("truth").plane;
        let d = |k: &str| {
            (p[k][0].as_f64().unwrap_or(f64::NAN) - truth.x_m)
                .hypot(p[k][1].as_f64().unwrap_or(f64::NAN) - truth.y_m)
        };
        raw_err += d("raw_m");
        cor_err += d("corrected_m");
        n += 1.0;
    }
    assert!(n >= 20.0, "{n} plots in the air picture");
    assert!(
        cor_err / n < 0.5 * raw_err / n,
        "mean distance to truth: raw {:.0} m, corrected {:.0} m",
        raw_err / n,
        cor_err / n
    );

    // Fused tracks: a panel per configuration; every false-merge update of the evaluator is a
    // cross, and the tracks are there.
    let fu = fig("fusion-tracks");
    for (k, m) in FUSION_KEYS.iter().zip(&run.metrics) {
        assert_eq!(
            series_count(fu, &format!("{k}: false merges")) as u64,
            m.merged_updates,
            "{k}"
        );
        assert!(
            series_count(fu, &format!("{k}: confirmed tracks")) >= 10,
            "{k}"
        );
        assert!(series_count(fu, &format!("{k}: true tracks")) >= 10, "{k}");
        let _ = series_count(fu, &format!("{k}: splits"));
    }

    // Samples: every logged sample is on the map, by outcome, and the sites.
    let sm = fig("sample-map");
    let log = &run.calibrator.sample_log;
    assert!(!log.used.entries.is_empty());
    let used = sm
        .series
        .iter()
        .find(|s| s.name.starts_with("used"))
        .expect("used series");
    assert_eq!(
        used.mark,
        SeriesMark::Markers {
            count: log.used.entries.len()
        }
    );
    let rejected_drawn: usize = sm
        .series
        .iter()
        .filter(|s| s.name.starts_with("rejected"))
        .map(|s| match s.mark {
            SeriesMark::Markers { count } => count,
            _ => 0,
        })
        .sum();
    assert_eq!(rejected_drawn, log.rejected.entries.len());
    // The log saw every sample: the rejected ones add up to the counts by reason.
    let by_reason: u64 = run
        .calibrator
        .samples_rejected_by_reason
        .iter()
        .map(|(_, n)| n)
        .sum();
    assert_eq!(log.rejected.offered + log.unplaced, by_reason);
    assert!(log.used.offered >= run.calibrator.samples_used);
    assert_eq!(
        sm.series
            .iter()
            .filter(|s| matches!(s.mark, SeriesMark::Triangles { count: 1 }))
            .count(),
        run.scenario.radars.len()
    );

    // Tables.
    for table in [
        "table-estimates",
        "table-fusion",
        "table-latency",
        "table-plots",
        "table-samples",
        "table-rules",
    ] {
        assert!(
            rendered.html.contains(&format!("<table id=\"{table}\"")),
            "{table}"
        );
    }
    // Self-contained: nothing fetched.
    for forbidden in ["http://", "https://", "<script", "<link", "src=\""] {
        let outside_svg_ns = rendered.html.replace("http://www.w3.org/2000/svg", "");
        assert!(
            !outside_svg_ns.contains(forbidden),
            "the page refers to {forbidden}"
        );
    }

    // The files: the same page, and report.json = the report + the figures' series.
    let dir = std::env::temp_dir().join(format!("boresight-report-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    write_report(&dir, &data).expect("write");
    let html = std::fs::read_to_string(dir.join("index.html")).expect("index.html");
    assert_eq!(html, rendered.html);
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("report.json")).expect("report.json"),
    )
    .expect("json");
    for key in [
        "scenario",
        "wall_s",
        "plots",
        "radars",
        "fusion",
        "latency_us",
        "figures",
    ] {
        assert!(json.get(key).is_some(), "report.json lacks {key}");
    }
    assert_eq!(
        json["radars"],
        serde_json::to_value(&report.radars).expect("radars")
    );
    assert!(json["figures"]["bias"]
        .as_array()
        .is_some_and(|b| b.len() == run.scenario.radars.len()));
    assert!(json["processes"]["calibrator"]["estimate_history"]
        .as_array()
        .is_some_and(|h| h.len() == history.len()));
    let _ = std::fs::remove_dir_all(&dir);

    // Deterministic: the same inputs give the same bytes.
    assert_eq!(render(&data).expect("render again").html, rendered.html);
}

#[test]
fn a_report_without_truth_or_fusion_still_renders() {
    let run = simulate();
    let report = support::report(run);
    let frame = Frame::of_scenario(&run.scenario);
    let data = ReportData {
        report: PageReport::Demo(&report),
        frame: &frame,
        plots: &run.plots,
        fusion: &[],
        truth: None,
    };
    let rendered = render(&data).expect("render");
    for f in &rendered.figures {
        let _ = parse_svg(&f.svg);
    }
    assert!(rendered.figures.iter().all(|f| f.id != "fusion-tracks"));
    let bias = rendered
        .figures
        .iter()
        .find(|f| f.id.starts_with("bias-radar-"))
        .expect("bias");
    assert!(bias.series.iter().all(|s| s.name != "injected bias"));
    assert!(bias
        .series
        .iter()
        .any(|s| s.name == "weighted ± Cramér–Rao σ"));
    // The joint parameters are drawn without truth too: around the estimate, nothing injected.
    let params: Vec<_> = rendered
        .figures
        .iter()
        .filter(|f| f.id.starts_with("parameter-"))
        .collect();
    assert_eq!(params.len(), PARAMETERS.len() * run.scenario.radars.len());
    for f in params {
        assert!(f.series.iter().all(|s| s.name != "injected"), "{}", f.id);
        assert!(
            f.series.iter().any(|s| s.name == "estimate ± Cramér–Rao σ"),
            "{}",
            f.id
        );
        assert!(series_count(f, "estimate") >= 10, "{}", f.id);
    }
    assert!(rendered.json["figures"]["parameters"]
        .as_array()
        .is_some_and(|s| s.iter().all(|s| s["truth"].is_null())));
}

/// The report of the same plots with another calibrator configuration (no fusion, no truth).
fn rendered_with(engine: boresight_calibrator::CalibratorConfig) -> boresight_report::Rendered {
    let run = simulate();
    let mut role = boresight_calibrator::run::CalibratorRoleConfig::new(
        "unused",
        run.scenario.sites(),
        run.scenario.origin,
    );
    role.engine = engine;
    let calibrator = boresight_calibrator::run::replay(&role, &run.plots).expect("replay");
    let mut report = support::report(run);
    for r in &mut report.radars {
        let e = calibrator
            .radars
            .iter()
            .find(|e| e.id == r.id)
            .expect("estimate");
        let spec = run
            .scenario
            .radars
            .iter()
            .find(|s| s.site.id == r.id)
            .expect("radar");
        *r = boresight_report::RadarReport::of_estimate(spec, e, r.plots_published, true);
    }
    report.processes.calibrator = calibrator;
    let frame = Frame::of_scenario(&run.scenario);
    render(&ReportData {
        report: PageReport::Demo(&report),
        frame: &frame,
        plots: &run.plots,
        fusion: &[],
        truth: None,
    })
    .expect("render")
}

#[test]
fn only_the_parameters_the_calibrator_estimated_are_drawn() {
    use boresight_calibrator::{CalibratorConfig, EstimatorKind};
    let radars = simulate().scenario.radars.len();
    let ids = |r: &boresight_report::Rendered| -> BTreeSet<String> {
        r.figures
            .iter()
            .filter(|f| f.id.starts_with("parameter-"))
            .map(|f| f.id.clone())
            .collect()
    };
    // The range gain fixed at 0: no range-gain figure, the other three per radar.
    let mut no_gain = CalibratorConfig::default();
    no_gain.joint.layout.range_gain = false;
    let shown = ids(&rendered_with(no_gain));
    assert_eq!(shown.len(), 3 * radars, "{shown:?}");
    assert!(
        shown.iter().all(|id| !id.contains("range_gain")),
        "{shown:?}"
    );
    // The weighted estimator estimates only the azimuth: the bias figures, no parameter figures.
    let weighted = rendered_with(CalibratorConfig {
        estimator: EstimatorKind::Weighted,
        ..CalibratorConfig::default()
    });
    assert!(ids(&weighted).is_empty(), "{:?}", ids(&weighted));
    assert!(weighted
        .figures
        .iter()
        .any(|f| f.id.starts_with("bias-radar-")));
    assert!(!weighted.html.contains("table-joint"));
}
