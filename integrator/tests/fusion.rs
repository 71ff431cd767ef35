//! The method's claimed effect (M9) on a synthetic scenario, and the tracker's contracts.

mod common;

use boresight_integrator::{
    evaluate, CorrectionTable, EvaluationConfig, FusionMetrics, InitiationConfig, Rejection,
    Tracker, TrackerConfig, TrackerStats,
};
use boresight_wire::{Plot, PlotCheck, PlotRejection, RadarSet, Target, TargetStatus};
use common::{corrected_at_source, default_scenario, Scenario, NM};

/// The plots as a process takes them in: each batch through the intake's check, then the tracker.
fn run_checked(
    s: &Scenario,
    config: TrackerConfig,
    batches: &[Vec<Plot>],
    table: &CorrectionTable,
) -> (Vec<Target>, TrackerStats, PlotCheck) {
    let mut tracker = Tracker::new(s.sites(), s.origin, config).unwrap();
    let mut check = PlotCheck::new(tracker.radars().clone());
    let mut out = Vec::new();
    for b in batches {
        out.extend(tracker.process_batch(&check.accept(b), table));
    }
    (out, *tracker.stats(), check)
}

fn run(
    s: &Scenario,
    config: TrackerConfig,
    batches: &[Vec<Plot>],
    table: &CorrectionTable,
) -> (Vec<Target>, TrackerStats) {
    let (out, stats, check) = run_checked(s, config, batches, table);
    assert_eq!(
        check.rejected_total(),
        0,
        "{:?}",
        check.rejected_by_reason()
    );
    (out, stats)
}

fn metrics(s: &Scenario, targets: &[Target]) -> FusionMetrics {
    // W: 1.5 × the longest scan period (5 s).
    let cfg = EvaluationConfig {
        scan_window_ns: 7_500_000_000,
    };
    evaluate(targets, |id, t| s.truth(id, t), &s.truth_intervals(), &cfg).unwrap()
}

fn table(s: &Scenario) -> CorrectionTable {
    let mut t = CorrectionTable::new(RadarSet::new(s.sites().iter().map(|r| r.id)));
    // Residual error 0.01°, σ 0.01°: what a converged calibrator delivers.
    assert_eq!(t.update_all(&s.corrections(0.01, 0.01)), 3);
    t
}

fn report(name: &str, m: &FusionMetrics, st: &TrackerStats) {
    eprintln!(
        "{name}: false_merge {:.4} ({}/{}), split {:.4} ({:.1} s), rmse {:.1} m ({}), completeness {:.4}; \
         tracks initiated {} confirmed {} deleted {}; plots {} assoc {} init {} oosm {}",
        m.false_merge_rate,
        m.merged_updates,
        m.confirmed_updates,
        m.split_rate,
        m.split_time_s,
        m.rmse_m,
        m.rmse_samples,
        m.completeness,
        st.tracks_initiated,
        st.tracks_confirmed,
        st.tracks_deleted,
        st.plots_received,
        st.plots_associated,
        st.plots_initiated,
        st.plots_out_of_sequence
    );
}

fn assert_accounting(st: &TrackerStats) {
    assert_eq!(
        st.plots_received,
        st.rejected_total() + st.plots_associated + st.plots_initiated
    );
}

#[test]
fn m9_corrected_tight_gate_has_no_splits_and_no_false_merges() {
    let s = default_scenario(7);
    let batches = s.batches();
    let (targets, st) = run(
        &s,
        TrackerConfig::corrected_tight_gate(),
        &batches,
        &table(&s),
    );
    let m = metrics(&s, &targets);
    report("corrected_tight_gate", &m, &st);
    assert_accounting(&st);
    assert_eq!(st.rejected_total(), 0);
    assert_eq!(st.plots_corrected_central, st.plots_received);
    assert_eq!(m.merged_updates, 0, "no false merges");
    assert_eq!(m.split_time_s, 0.0, "no splits");
    assert!(m.completeness >= 0.97, "completeness {}", m.completeness);
    assert_eq!(m.confirmed_tracks, 6, "one track per aircraft");
    assert!(m.rmse_m < 150.0, "rmse {}", m.rmse_m);
    for t in &targets {
        assert_eq!(t.validate(), Ok(()));
    }
}

#[test]
fn m9_uncorrected_tight_gate_breaks_aircraft_into_several_tracks() {
    let s = default_scenario(7);
    let batches = s.batches();
    let (corrected, _) = run(
        &s,
        TrackerConfig::corrected_tight_gate(),
        &batches,
        &table(&s),
    );
    let (targets, st) = run(
        &s,
        TrackerConfig::uncorrected_tight_gate(),
        &batches,
        &table(&s),
    );
    let m = metrics(&s, &targets);
    let c = metrics(&s, &corrected);
    report("uncorrected_tight_gate", &m, &st);
    assert_accounting(&st);
    assert_eq!(st.plots_uncorrected, st.plots_received);
    // The biases make one aircraft several tracks: one radar's plots miss the track's tight
    // gate and start a second track, which is dropped at confirmation as a duplicate (so no
    // split is shown: that radar's plots are lost to the picture) or breaks the track; either
    // way the position is far off. (Measured 8 vs 6 since a confirmed track's deletion counts
    // only the misses after its newest plot: a track fed by one radar outlives the other's
    // silence; 12 vs 6 before.)
    assert!(
        m.confirmed_tracks > c.confirmed_tracks,
        "{} vs {} tracks",
        m.confirmed_tracks,
        c.confirmed_tracks
    );
    assert!(
        st.duplicate_tracks_dropped > 0 || m.split_rate > 0.05,
        "{st:?}"
    );
    assert!(m.rmse_m >= 5.0 * c.rmse_m, "{} vs {}", m.rmse_m, c.rmse_m);
}

#[test]
fn m9_uncorrected_wide_gate_merges_the_pair_4_nm_apart() {
    let s = default_scenario(7);
    let batches = s.batches();
    let (corrected, _) = run(
        &s,
        TrackerConfig::corrected_tight_gate(),
        &batches,
        &table(&s),
    );
    let (targets, st) = run(
        &s,
        TrackerConfig::uncorrected_wide_gate(5.0 * NM),
        &batches,
        &table(&s),
    );
    let m = metrics(&s, &targets);
    let c = metrics(&s, &corrected);
    report("uncorrected_wide_gate", &m, &st);
    assert_accounting(&st);
    assert!(
        m.false_merge_rate > 0.05,
        "false merge rate {}",
        m.false_merge_rate
    );
    assert!(
        m.rmse_m >= 2.0 * c.rmse_m,
        "rmse {} vs corrected {}",
        m.rmse_m,
        c.rmse_m
    );
    // The second aircraft of the pair never gets a track of its own.
    let own: Vec<u64> = targets
        .iter()
        .filter(|t| t.status() == Some(TargetStatus::Confirmed) && t.newest_plot_truth_id == 6)
        .map(|t| t.track_id)
        .collect();
    assert!(own.iter().all(|id| targets
        .iter()
        .any(|t| t.track_id == *id && t.newest_plot_truth_id == 5)));
}

#[test]
fn m7a_and_m7b_give_the_same_fused_output() {
    let s = default_scenario(11);
    let batches = s.batches();
    let t = table(&s);
    let (central, st_a) = run(&s, TrackerConfig::corrected_tight_gate(), &batches, &t);
    let at_source: Vec<Vec<Plot>> = batches
        .iter()
        .map(|b| {
            b.iter()
                .map(|p| corrected_at_source(p, t.get(p.radar_id).unwrap()))
                .collect()
        })
        .collect();
    let (source, st_b) = run(&s, TrackerConfig::corrected_tight_gate(), &at_source, &t);
    // Bit for bit, but for the measured position before correction (I062/340): an M7b plot
    // carries the corrected values and the correction applied, so its raw azimuth and range
    // are reconstructed (corrected − applied) and may differ in the last bit.
    let fused_part = |t: &Target| Target {
        measured_azimuth_rad: 0.0,
        measured_slant_range_m: 0.0,
        ..*t
    };
    assert_eq!(central.len(), source.len());
    for (a, b) in central.iter().zip(&source) {
        assert_eq!(fused_part(a), fused_part(b));
        let close = |p: f64, q: f64, tol: f64| (p.is_nan() && q.is_nan()) || (p - q).abs() < tol;
        assert!(
            close(a.measured_azimuth_rad, b.measured_azimuth_rad, 1e-12)
                && close(a.measured_slant_range_m, b.measured_slant_range_m, 1e-6),
            "{a:?} {b:?}"
        );
    }
    assert_eq!(st_b.plots_corrected_at_source, st_b.plots_received);
    assert_eq!(st_a.plots_associated, st_b.plots_associated);
    // The baseline replayed on M7b plots sees the measured azimuths again.
    let (base_a, _) = run(&s, TrackerConfig::uncorrected_tight_gate(), &batches, &t);
    let (base_b, _) = run(&s, TrackerConfig::uncorrected_tight_gate(), &at_source, &t);
    let close = base_a.len() == base_b.len()
        && base_a
            .iter()
            .zip(&base_b)
            .all(|(a, b)| a.track_id == b.track_id && (a.x_m - b.x_m).abs() < 1e-3);
    assert!(close);
}

#[test]
fn an_unconverged_radar_is_fused_uncorrected_with_a_wider_covariance_not_dropped() {
    let s = default_scenario(7);
    let batches = s.batches();
    let mut t = CorrectionTable::new(RadarSet::new([1, 2, 3]));
    let mut cs = s.corrections(0.01, 0.01);
    cs[2].state = boresight_wire::CorrectionState::WarmingUp as u8;
    cs[2].azimuth_sigma_rad = 0.2f64.to_radians();
    t.update_all(&cs);
    let (targets, st) = run(&s, TrackerConfig::corrected_tight_gate(), &batches, &t);
    let m = metrics(&s, &targets);
    report("radar 3 warming up", &m, &st);
    assert_accounting(&st);
    assert!(st.plots_uncorrected > 0 && st.plots_corrected_central > 0);
    assert_eq!(st.rejected_total(), 0);
    // Radar 3's biased plots are absorbed by the widened covariance: no (or hardly any) splits.
    assert!(m.split_rate < 0.005, "split rate {}", m.split_rate);
    assert_eq!(m.merged_updates, 0);
    // Radar 3 (index 2) keeps contributing to tracks.
    assert!(targets
        .iter()
        .any(|t| t.radar_mask & 0b100 != 0 && t.newest_plot_radar_id == 3 && t.plot_count > 10));
}

#[test]
fn the_spatial_index_changes_nothing() {
    let s = default_scenario(3);
    let batches = s.batches();
    let t = table(&s);
    for config in [
        TrackerConfig::corrected_tight_gate(),
        TrackerConfig::uncorrected_wide_gate(5.0 * NM),
    ] {
        let (indexed, _) = run(&s, config.clone(), &batches, &t);
        let brute = TrackerConfig {
            use_spatial_index: false,
            ..config
        };
        let (all, _) = run(&s, brute, &batches, &t);
        assert_eq!(indexed, all);
    }
}

#[test]
fn a_plot_an_hour_in_the_future_is_rejected_and_deletes_no_track() {
    let s = default_scenario(6);
    let batches = s.batches();
    let t = table(&s);
    let (clean, clean_stats) = run(&s, TrackerConfig::corrected_tight_gate(), &batches, &t);
    // The same stream with one garbage copy of a mid-stream plot, an hour ahead, sent just
    // before the original (same sequence number, so the original still follows in order).
    let k = batches.len() / 2;
    let mut dirty = batches.clone();
    let original = dirty[k][0];
    let garbage = Plot {
        measured_utc_ns: original.measured_utc_ns + 3_600_000_000_000,
        ..original
    };
    dirty.insert(k, vec![garbage]);
    let (out, st, check) = run_checked(&s, TrackerConfig::corrected_tight_gate(), &dirty, &t);
    assert_eq!(check.rejected(PlotRejection::TimeJump), 1);
    assert_eq!(check.rejected_total(), 1);
    assert_eq!(st.tracks_deleted, clean_stats.tracks_deleted);
    assert_eq!(out, clean);
}

#[test]
fn the_prefilter_changes_nothing() {
    // Sector batches and, with a lagging radar, out-of-sequence single plots.
    let s = default_scenario(4);
    let batches = s.batches();
    let mut singles: Vec<(i64, Plot)> = batches
        .iter()
        .flatten()
        .map(|p| {
            (
                p.measured_utc_ns + if p.radar_id == 2 { 1_500_000_000 } else { 0 },
                *p,
            )
        })
        .collect();
    singles.sort_by_key(|(arrival, p)| (*arrival, p.radar_id, p.sequence));
    let singles: Vec<Vec<Plot>> = singles.into_iter().map(|(_, p)| vec![p]).collect();
    let t = table(&s);
    for config in [
        TrackerConfig::corrected_tight_gate(),
        TrackerConfig::uncorrected_tight_gate(),
        TrackerConfig::uncorrected_wide_gate(5.0 * NM),
    ] {
        for input in [&batches, &singles] {
            let (fast, st) = run(&s, config.clone(), input, &t);
            let exact = TrackerConfig {
                use_prefilter: false,
                ..config.clone()
            };
            let (slow, st_slow) = run(&s, exact, input, &t);
            assert_eq!(fast, slow);
            assert_eq!(st_slow.candidates_excluded, 0);
            assert_eq!(
                st.candidates_predicted + st.candidates_excluded,
                st_slow.candidates_predicted
            );
            // Not vacuous: the bound excludes candidates of the tight gates (how many depends
            // on the density; `boresight bench throughput` reports the cost it saves). The
            // 5 NM window reaches as far as the index itself.
            if matches!(
                config.gate,
                boresight_integrator::GateConfig::ChiSquare { .. }
            ) {
                assert!(st.candidates_excluded > 0, "{st:?}");
            }
        }
    }
}

#[test]
fn live_order_single_plots_with_a_lagging_radar_are_fused_out_of_sequence() {
    // Live mode: every plot on its own, radar 2's plots arriving 1.5 s late.
    let s = default_scenario(5);
    let mut plots: Vec<(i64, Plot)> = s
        .batches()
        .into_iter()
        .flatten()
        .map(|p| {
            (
                p.measured_utc_ns + if p.radar_id == 2 { 1_500_000_000 } else { 0 },
                p,
            )
        })
        .collect();
    plots.sort_by_key(|(arrival, p)| (*arrival, p.radar_id, p.sequence));
    let singles: Vec<Vec<Plot>> = plots.into_iter().map(|(_, p)| vec![p]).collect();
    let (targets, st) = run(
        &s,
        TrackerConfig::corrected_tight_gate(),
        &singles,
        &table(&s),
    );
    let m = metrics(&s, &targets);
    report("live, radar 2 late", &m, &st);
    assert_accounting(&st);
    assert!(
        st.plots_out_of_sequence > 100,
        "{}",
        st.plots_out_of_sequence
    );
    assert_eq!(st.rejected_total(), 0);
    assert!(
        m.split_rate <= 0.005 && m.false_merge_rate <= 0.005 && m.completeness >= 0.97,
        "{m:?}"
    );
}

#[test]
fn bad_plots_are_counted_per_reason_and_skipped() {
    let s = default_scenario(7);
    let batches = s.batches();
    let t = table(&s);
    let mut tracker =
        Tracker::new(s.sites(), s.origin, TrackerConfig::corrected_tight_gate()).unwrap();
    let mut check = PlotCheck::new(tracker.radars().clone());
    let good = batches[0][0];
    tracker.process_batch(&check.accept(&[good]), &t);
    let mut nan = good;
    nan.slant_range_m = f64::NAN;
    nan.sequence += 1;
    let mut unknown = good;
    unknown.radar_id = 99;
    let duplicate = good;
    let mut backwards = good;
    backwards.sequence += 5;
    backwards.measured_utc_ns -= 1;
    let mut unmeasurable = good;
    unmeasurable.sequence += 6;
    unmeasurable.slant_range_m = 1000.0; // closer than the flight level is high
    let batch = [nan, unknown, duplicate, backwards, unmeasurable];
    let out = tracker.process_batch(&check.accept(&batch), &t);
    assert!(out.is_empty());
    // The check rejects the invalid and disordered plots, the tracker the one that fits no
    // geometry: each counted once, under its reason.
    assert_eq!(check.rejected(PlotRejection::NonFinite), 1);
    assert_eq!(check.rejected(PlotRejection::UnknownRadar), 1);
    assert_eq!(check.rejected(PlotRejection::Duplicate), 1);
    assert_eq!(check.rejected(PlotRejection::TimeBackwards), 1);
    assert_eq!(check.accepted + check.rejected_total(), 6);
    let st = tracker.stats();
    assert_eq!(st.rejected(Rejection::Unmeasurable), 1);
    assert_eq!(st.rejected_total(), 1);
    assert_eq!(st.plots_received, check.accepted);
    assert_accounting(st);
    let mut names: Vec<(&str, u64)> = check.rejected_by_reason();
    names.extend(st.rejections().filter(|(_, n)| *n > 0));
    assert_eq!(names.len(), 5);
    assert!(names.contains(&("unmeasurable", 1)));
}

#[test]
fn the_same_input_gives_the_same_output() {
    let s = default_scenario(9);
    let batches = s.batches();
    let (a, _) = run(
        &s,
        TrackerConfig::corrected_tight_gate(),
        &batches,
        &table(&s),
    );
    let (b, _) = run(
        &s,
        TrackerConfig::corrected_tight_gate(),
        &default_scenario(9).batches(),
        &table(&s),
    );
    assert_eq!(a, b);
}

fn single_aircraft_plots(s: &Scenario, truth_id: u64, until_s: i64) -> Vec<Plot> {
    let mut plots: Vec<Plot> = s
        .batches()
        .into_iter()
        .flatten()
        .filter(|p| {
            p.truth_id == truth_id && p.measured_utc_ns < common::T0_NS + until_s * 1_000_000_000
        })
        .collect();
    plots.sort_by_key(|p| (p.measured_utc_ns, p.radar_id));
    plots
}

#[test]
fn an_out_of_sequence_plot_is_fused_exactly_as_if_it_had_come_in_order() {
    let s = default_scenario(21);
    let t = table(&s);
    let in_order = single_aircraft_plots(&s, 1, 120);
    // Radar 3's plots arrive after the next two plots of the other radars.
    let mut late = in_order.clone();
    let mut i = 0;
    while i + 2 < late.len() {
        if late[i].radar_id == 3 {
            late[i..=i + 2].rotate_left(1);
            late[i + 1..=i + 2].rotate_left(1);
            i += 3;
        } else {
            i += 1;
        }
    }
    assert_ne!(in_order, late);
    let mut a = Tracker::new(s.sites(), s.origin, TrackerConfig::corrected_tight_gate()).unwrap();
    let mut b = Tracker::new(s.sites(), s.origin, TrackerConfig::corrected_tight_gate()).unwrap();
    let (mut check_a, mut check_b) = (
        PlotCheck::new(a.radars().clone()),
        PlotCheck::new(b.radars().clone()),
    );
    for p in &in_order {
        a.process_batch(&check_a.accept(std::slice::from_ref(p)), &t);
    }
    for p in &late {
        b.process_batch(&check_b.accept(std::slice::from_ref(p)), &t);
    }
    assert!(b.stats().plots_out_of_sequence > 10, "{:?}", b.stats());
    assert_eq!(b.stats().plots_retrodicted, 0);
    assert_eq!(a.stats().plots_associated, b.stats().plots_associated);
    let (sa, sb) = (a.snapshot(), b.snapshot());
    assert_eq!(sa.len(), 1);
    assert_eq!(sb.len(), 1);
    let (x, y) = (sa[0], sb[0]);
    assert_eq!(x.time_utc_ns, y.time_utc_ns);
    assert_eq!(x.plot_count, y.plot_count);
    for (u, v) in [
        (x.x_m, y.x_m),
        (x.y_m, y.y_m),
        (x.vx_mps, y.vx_mps),
        (x.vy_mps, y.vy_mps),
    ] {
        assert!((u - v).abs() < 1e-6, "{u} vs {v}");
    }
    for (u, v) in x.covariance.iter().zip(y.covariance.iter()) {
        assert!((u - v).abs() < 1e-6 * u.abs().max(1.0));
    }
}

#[test]
fn plots_older_than_the_rerun_window_get_a_retrodicted_update_and_are_not_dropped() {
    // Radar 2 lags 20 s behind the others (its own plots stay in order, as the contract says);
    // the re-run window is 2 s, so each of its plots is fused by retrodiction.
    let s = default_scenario(21);
    let t = table(&s);
    let mut plots: Vec<(i64, Plot)> = single_aircraft_plots(&s, 1, 200)
        .into_iter()
        .map(|p| {
            (
                p.measured_utc_ns + if p.radar_id == 2 { 20_000_000_000 } else { 0 },
                p,
            )
        })
        .collect();
    plots.sort_by_key(|(arrival, p)| (*arrival, p.radar_id));
    let config = TrackerConfig {
        oosm_window_s: 2.0,
        ..TrackerConfig::corrected_tight_gate()
    };
    let mut tracker = Tracker::new(s.sites(), s.origin, config).unwrap();
    let mut check = PlotCheck::new(tracker.radars().clone());
    let mut targets = Vec::new();
    for (_, p) in &plots {
        let out = tracker.process_batch(&check.accept(std::slice::from_ref(p)), &t);
        if p.radar_id == 2 && p.measured_utc_ns > common::T0_NS + 30_000_000_000 {
            // A retrodicted plot updates the track at the track's own (newer) time.
            assert_eq!(out.len(), 1);
            assert!(out[0].time_utc_ns > p.measured_utc_ns, "{:?}", out[0]);
            assert_eq!(out[0].newest_plot_sequence, p.sequence);
        }
        targets.extend(out);
    }
    let st = tracker.stats();
    assert_accounting(st);
    assert_eq!(st.rejected_total(), 0);
    assert_eq!(check.rejected_total(), 0);
    let radar2 = plots.iter().filter(|(_, p)| p.radar_id == 2).count() as u64;
    assert!(st.plots_retrodicted + 2 >= radar2, "{st:?}");
    assert_eq!(st.tracks_confirmed, 1, "{st:?}");
    // The retrodicted plots do not spoil the track.
    for u in targets
        .iter()
        .filter(|u| u.status() == Some(TargetStatus::Confirmed))
    {
        let truth = s.truth(1, u.time_utc_ns).unwrap();
        assert!((u.x_m - truth.x_m).hypot(u.y_m - truth.y_m) < 300.0);
    }
}

#[test]
fn tracks_end_with_a_deleted_update_after_the_missed_scans() {
    let s = default_scenario(21);
    let t = table(&s);
    let plots = single_aircraft_plots(&s, 2, 60);
    // M of N: deletion by missed scans only (the score's deletion has its own test).
    let config = TrackerConfig {
        initiation: InitiationConfig::MofN,
        ..TrackerConfig::corrected_tight_gate()
    };
    let mut tracker = Tracker::new(s.sites(), s.origin, config).unwrap();
    let mut check = PlotCheck::new(tracker.radars().clone());
    for p in &plots {
        tracker.process_batch(&check.accept(std::slice::from_ref(p)), &t);
    }
    let last = plots.last().unwrap().measured_utc_ns;
    // Three missed scans of the slowest radar (5 s) and a half: not yet at 17 s, deleted by 18 s,
    // stamped with the time it fell due even when the clock jumps much further.
    assert!(tracker.advance_to(last + 17_000_000_000).is_empty());
    let gone = tracker.advance_to(last + 3_600_000_000_000);
    assert_eq!(gone.len(), 1);
    assert_eq!(gone[0].status(), Some(TargetStatus::Deleted));
    assert_eq!(gone[0].time_utc_ns, last + 17_500_000_000);
    let truth = s.truth(2, gone[0].time_utc_ns).unwrap();
    assert!((gone[0].x_m - truth.x_m).hypot(gone[0].y_m - truth.y_m) < 1_000.0);
    assert_eq!(tracker.track_count(), 0);
    assert_eq!(
        (
            tracker.stats().tracks_confirmed,
            tracker.stats().tracks_deleted
        ),
        (1, 1)
    );
}

#[test]
fn published_targets_carry_the_newest_plot_and_the_contributing_radars() {
    let s = default_scenario(21);
    let t = table(&s);
    let plots = single_aircraft_plots(&s, 3, 60);
    let mut tracker =
        Tracker::new(s.sites(), s.origin, TrackerConfig::corrected_tight_gate()).unwrap();
    let mut check = PlotCheck::new(tracker.radars().clone());
    let mut last = None;
    for p in &plots {
        let out = tracker.process_batch(&check.accept(std::slice::from_ref(p)), &t);
        assert_eq!(out.len(), 1);
        let u = out[0];
        assert_eq!(
            (u.newest_plot_radar_id, u.newest_plot_sequence),
            (p.radar_id, p.sequence)
        );
        assert_eq!(u.newest_plot_published_mono_ns, p.published_mono_ns);
        assert_eq!(u.newest_plot_truth_id, 3);
        assert_eq!(
            u.mode_s_address, p.mode_s_address,
            "reported, never associated on"
        );
        assert!((u.altitude_m - p.altitude_m().unwrap()).abs() < 1e-9);
        assert_eq!(u.validate(), Ok(()));
        // Covariance: xx, yy, vxvx, vyvy positive.
        assert!(
            u.covariance[0] > 0.0
                && u.covariance[4] > 0.0
                && u.covariance[7] > 0.0
                && u.covariance[9] > 0.0
        );
        last = Some(u);
    }
    let u = last.unwrap();
    assert_eq!(u.radar_mask, 0b111, "all three radars within the last scan");
    assert_eq!(u.plot_count as usize, plots.len());
    assert_eq!(u.status(), Some(TargetStatus::Confirmed));
    let truth = s.truth(3, u.time_utc_ns).unwrap();
    assert!((u.x_m - truth.x_m).hypot(u.y_m - truth.y_m) < 200.0);
    // Aircraft 3 flies north at 180 m/s.
    assert!(
        (u.vy_mps - 180.0).abs() < 15.0 && u.vx_mps.abs() < 15.0,
        "{} {}",
        u.vx_mps,
        u.vy_mps
    );
}

#[test]
fn bad_configurations_are_refused() {
    use boresight_integrator::ConfigError;
    let s = default_scenario(1);
    assert_eq!(
        Tracker::new(vec![], s.origin, TrackerConfig::default()).err(),
        Some(ConfigError::NoSites)
    );
    let mut sites = s.sites();
    sites[1].id = sites[0].id;
    assert!(matches!(
        Tracker::new(sites, s.origin, TrackerConfig::default()),
        Err(ConfigError::BadRadarId(_))
    ));
    let mut sites = s.sites();
    sites[2].sigma_azimuth_rad = f64::NAN;
    assert!(matches!(
        Tracker::new(sites, s.origin, TrackerConfig::default()),
        Err(ConfigError::BadSite { id: 3, .. })
    ));
    let mut origin = s.origin;
    origin.lat_deg = f64::INFINITY;
    assert_eq!(
        Tracker::new(s.sites(), origin, TrackerConfig::default()).err(),
        Some(ConfigError::BadOrigin)
    );
    let config = TrackerConfig {
        confirm_n: 0,
        ..TrackerConfig::default()
    };
    assert!(matches!(
        Tracker::new(s.sites(), s.origin, config),
        Err(ConfigError::MofN { .. })
    ));
}

#[test]
fn m9_on_dense_traffic_with_pairs_3_to_5_nm_apart() {
    let s = common::dense_scenario(7);
    let batches = s.batches();
    let t = table(&s);
    let (c_targets, c_st) = run(&s, TrackerConfig::corrected_tight_gate(), &batches, &t);
    let (u_targets, u_st) = run(&s, TrackerConfig::uncorrected_tight_gate(), &batches, &t);
    let (w_targets, w_st) = run(
        &s,
        TrackerConfig::uncorrected_wide_gate(5.0 * NM),
        &batches,
        &t,
    );
    let (c, u, w) = (
        metrics(&s, &c_targets),
        metrics(&s, &u_targets),
        metrics(&s, &w_targets),
    );
    report("dense corrected_tight_gate", &c, &c_st);
    report("dense uncorrected_tight_gate", &u, &u_st);
    report("dense uncorrected_wide_gate", &w, &w_st);
    // M9 with margins: corrected + tight gate neither merges nor splits (≤ 0.5 %) and shows
    // ≥ 97 % of the aircraft-time; without correction the tight gate makes at least twice as
    // many tracks (second tracks of an aircraft, dropped as duplicates or breaking it) and is
    // five times as far off, and the wide window merges more than 1 % and is at least twice as
    // far off.
    assert!(
        c.false_merge_rate <= 0.005 && c.split_rate <= 0.005 && c.completeness >= 0.97,
        "{c:?}"
    );
    assert!(u.confirmed_tracks >= 2 * c.confirmed_tracks, "{u:?}");
    assert!(u.rmse_m >= 5.0 * c.rmse_m, "{u:?}");
    assert!(w.false_merge_rate > 0.01, "{w:?}");
    assert!(w.rmse_m >= 2.0 * c.rmse_m, "{} vs {}", w.rmse_m, c.rmse_m);
}

#[test]
fn the_tracker_can_move_to_another_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Tracker>();
    assert_send::<CorrectionTable>();
}
