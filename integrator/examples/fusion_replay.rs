//! Replays a scenario's simulated plots through the tracker in-process and scores the targets
//! against the truth, with the radars' injected biases as the corrections (the registration a
//! perfect calibrator would give) or uncorrected: separates fusion from registration.
//!
//! `cargo run --release -p boresight-integrator --example fusion_replay -- SCENARIO.toml
//!  [--uncorrected] [--mofn] [--no-codes] [--no-false-plots] [--no-range-time] [--no-isa] [--no-delay]
//!  [--no-height-from-ranges] [--breaks] [--trace AIRCRAFT --from S --to S]`
//!
//! `--breaks`: per aircraft shown by more than one track, each track's plots of it and how it
//! ended (stderr); `--trace`: every update carrying a plot of one aircraft in a time span.
//!
//! Prints one JSON line with the metrics, the tracker's counters and the cost per plot.

use boresight_integrator::{
    evaluate, CorrectionTable, EvaluationConfig, TrackerConfig, TruthInterval,
};
use boresight_integrator::{InitiationConfig, Tracker};
use boresight_scenario::Scenario;
use boresight_simulator::SimulatedRun;
use boresight_wire::{Correction, RadarSet};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or("usage: fusion_replay SCENARIO.toml [flags]")?;
    let flag = |f: &str| args.iter().any(|a| a == f);
    let mut scenario = Scenario::from_file(std::path::Path::new(path))?;
    if flag("--no-false-plots") {
        for r in &mut scenario.radars {
            r.false_plots_per_scan = 0.0;
        }
    }
    if flag("--no-range-time") {
        for r in &mut scenario.radars {
            r.range_bias_m = 0.0;
            r.range_gain_ppm = 0.0;
            r.time_bias_s = 0.0;
        }
    }
    if flag("--no-isa") {
        scenario.atmosphere.isa_deviation_k = 0.0;
        scenario.atmosphere.geoid_height_m = 0.0;
    }
    if flag("--no-delay") {
        if let Some(t) = scenario.traffic.as_mut() {
            t.transponder_delay_sigma_m = 0.0;
        }
    }
    let run = SimulatedRun::of(&scenario);
    let radars = RadarSet::new(scenario.radar_ids());
    let mut table = CorrectionTable::new(radars);
    let mut config = if flag("--uncorrected") {
        TrackerConfig::uncorrected_tight_gate()
    } else {
        TrackerConfig::corrected_tight_gate()
    };
    if flag("--mofn") {
        config.initiation = InitiationConfig::MofN;
    }
    if flag("--no-height-from-ranges") {
        config.height_from_ranges = false;
    }
    if let Some(f) = args
        .iter()
        .position(|a| a == "--fl-sigma")
        .and_then(|i| args.get(i + 1))
    {
        config.flight_level_sigma_fraction = f.parse()?;
    }
    let value = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse::<f64>().ok())
    };
    if let Some(v) = value("--drop") {
        config.score.confirmed_delete_drop = v;
    }
    if let Some(v) = value("--pd") {
        config.score.detection_probability = v;
    }
    if let Some(v) = value("--missed") {
        config.delete_after_missed_scans = v as u32;
    }
    if flag("--no-codes") {
        config.use_codes = false;
    }
    if !flag("--uncorrected") {
        for (k, r) in scenario.radars.iter().enumerate() {
            // The injected azimuth and range offset as a converged correction (the table could
            // also carry the gain and time offset; this replay keeps to these two).
            table.update(&Correction {
                epoch: k as u64 + 1,
                valid_from_utc_ns: 1,
                azimuth_correction_rad: -r.azimuth_bias_deg.to_radians(),
                azimuth_sigma_rad: 0.005f64.to_radians(),
                crlb_sigma_rad: f64::NAN,
                running_mean_correction_rad: 0.0,
                running_mean_sigma_rad: 0.0,
                range_bias_m: r.range_bias_m,
                range_bias_sigma_m: 5.0,
                samples_used: 1,
                samples_rejected: 0,
                radar_id: r.site.id,
                state: 2,
                valid: boresight_wire::CorrectionParameters::RANGE_BIAS,
                estimated: boresight_wire::CorrectionParameters::RANGE_BIAS,
                ..Default::default()
            })?;
        }
    }
    let mut tracker = Tracker::new(scenario.sites(), scenario.origin, config)?;
    let replayed = boresight_integrator::replay(&mut tracker, &run.plots, &table);
    let targets = replayed.targets;
    let wall = replayed.process_wall_s;
    let plots_fed = replayed.plots_fed as usize;
    let longest = scenario
        .radars
        .iter()
        .map(|r| r.site.scan_period_s)
        .fold(0.0, f64::max);
    let intervals: Vec<TruthInterval> = run
        .observed()
        .into_iter()
        .map(|o| TruthInterval {
            truth_id: o.truth_id,
            start_utc_ns: o.first_utc_ns,
            end_utc_ns: o.last_utc_ns,
        })
        .collect();
    let m = evaluate(
        &targets,
        |id, t| run.position(id, t),
        &intervals,
        &EvaluationConfig {
            scan_window_ns: (1.5 * longest * 1e9) as i64,
        },
    )?;
    if let (Some(a), Some(t0), Some(t1)) = (value("--trace"), value("--from"), value("--to")) {
        let first = targets.iter().map(|t| t.time_utc_ns).min().unwrap_or(0);
        for t in &targets {
            let ts = (t.time_utc_ns - first) as f64 * 1e-9;
            if t.newest_plot_truth_id == a as u64 && ts >= t0 && ts <= t1 {
                let truth = run.position(a as u64, t.time_utc_ns);
                eprintln!(
                    "{ts:.2} track {} st {} radar {} n {} err {:?} v ({:.0},{:.0}) alt {:.0}",
                    t.track_id,
                    t.status,
                    t.newest_plot_radar_id,
                    t.plot_count,
                    truth.map(|p| ((t.x_m - p.x_m) as i64, (t.y_m - p.y_m) as i64)),
                    t.vx_mps,
                    t.vy_mps,
                    t.altitude_m
                );
            }
        }
    }
    if flag("--breaks") {
        print_breaks(&targets);
    }
    let s = tracker.stats();
    println!(
        "{{\"scenario\":{path:?},\"plots\":{},\"aircraft\":{},\"confirmed_tracks\":{},\"tracks_per_aircraft\":{:.3},\"false_track_time_fraction\":{:.5},\"false_tracks\":{},\"false_tracks_per_hour\":{:.2},\"track_breaks\":{},\"completeness\":{:.4},\"false_merge_rate\":{:.5},\"split_rate\":{:.5},\"rmse_m\":{:.1},\"tracks_initiated\":{},\"plots_rejected\":{},\"ns_per_plot\":{:.0}}}",
        plots_fed,
        intervals.len(),
        m.confirmed_tracks,
        m.confirmed_tracks_per_aircraft,
        m.false_track_time_fraction,
        m.false_tracks,
        m.false_tracks_per_hour,
        m.track_breaks,
        m.completeness,
        m.false_merge_rate,
        m.split_rate,
        m.rmse_m,
        s.tracks_initiated,
        s.rejected_total(),
        wall * 1e9 / plots_fed.max(1) as f64,
    );
    Ok(())
}

/// Per aircraft shown by more than one track: each track's plots of it (first, last, count)
/// and how the track ended.
fn print_breaks(targets: &[boresight_wire::Target]) {
    use boresight_wire::TargetStatus;
    use std::collections::BTreeMap;
    // (aircraft, track) -> (first, last, n, confirmed-first)
    let mut per: BTreeMap<(u64, u64), (i64, i64, u32)> = BTreeMap::new();
    let mut end: BTreeMap<u64, (i64, u32, u32)> = BTreeMap::new();
    let mut conf: BTreeMap<u64, i64> = BTreeMap::new();
    let mut mix: BTreeMap<u64, BTreeMap<u64, u32>> = BTreeMap::new();
    for t in targets {
        if t.status == TargetStatus::Deleted as u8 {
            end.insert(t.track_id, (t.time_utc_ns, t.plot_count, t.mode_s_address));
            continue;
        }
        if t.status == TargetStatus::Confirmed as u8 {
            conf.entry(t.track_id).or_insert(t.time_utc_ns);
        }
        *mix.entry(t.track_id)
            .or_default()
            .entry(t.newest_plot_truth_id)
            .or_default() += 1;
        if t.newest_plot_truth_id == 0 {
            continue;
        }
        let e = per.entry((t.newest_plot_truth_id, t.track_id)).or_insert((
            t.time_utc_ns,
            t.time_utc_ns,
            0,
        ));
        e.1 = t.time_utc_ns;
        e.2 += 1;
    }
    // aircraft → (track, (first plot, last plot, plots)).
    type Spans = Vec<(u64, (i64, i64, u32))>;
    let mut by_aircraft: BTreeMap<u64, Spans> = BTreeMap::new();
    for ((a, k), v) in per {
        if conf.contains_key(&k) {
            by_aircraft.entry(a).or_default().push((k, v));
        }
    }
    let t0 = targets.iter().map(|t| t.time_utc_ns).min().unwrap_or(0);
    let s = |t: i64| (t - t0) as f64 * 1e-9;
    for (a, tracks) in by_aircraft.iter().filter(|(_, v)| v.len() > 1) {
        eprintln!("aircraft {a}:");
        for (k, (f, l, n)) in tracks {
            let e = end.get(k);
            eprintln!(
                "  track {k}: plots {:.1}..{:.1} s n={n} confirmed {:.1} deleted {:?} mix {:?}",
                s(*f),
                s(*l),
                conf.get(k).map_or(f64::NAN, |c| s(*c)),
                e.map(|e| (s(e.0), e.1, format!("{:06x}", e.2))),
                mix.get(k)
            );
        }
    }
}
