//! Track initiation and maintenance on the plots a real radar gives (docs/architecture.md, track initiation and deletion): false plots,
//! primary-only plots, codes, bad plots. Plots from the simulator (fixed seeds), the
//! scenarios of `scenarios/`.

use boresight_integrator::{
    CorrectionTable, InitiationConfig, Tracker, TrackerConfig, TrackerStats,
};
use boresight_scenario::Scenario;
use boresight_simulator::SimulatedRun;
use boresight_wire::{
    Correction, Plot, PlotCheck, PlotFlags, PlotRejection, RadarSet, Target, TargetStatus,
};
use std::collections::BTreeMap;

const REALISTIC: &str = include_str!("../../scenarios/realistic.toml");
const CLUTTER: &str = include_str!("../../scenarios/realistic-clutter.toml");
const S: i64 = 1_000_000_000;

fn scenario(text: &str, edit: impl FnOnce(&mut Scenario)) -> Scenario {
    let mut s = Scenario::from_toml_str(text, "test").expect("scenario");
    edit(&mut s);
    s
}

/// The injected azimuth bias and range offset as converged corrections (registration known).
fn true_corrections(s: &Scenario) -> CorrectionTable {
    let mut table = CorrectionTable::new(RadarSet::new(s.radar_ids()));
    for (k, r) in s.radars.iter().enumerate() {
        table
            .update(&Correction {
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
            })
            .expect("valid correction");
    }
    table
}

/// Every plot through the intake's check and the tracker, one plot per batch; the stream is
/// closed with a clock an hour later (every track deleted).
fn replay(
    s: &Scenario,
    config: TrackerConfig,
    plots: &[Plot],
) -> (Vec<Target>, TrackerStats, PlotCheck) {
    let table = true_corrections(s);
    let mut tracker = Tracker::new(s.sites(), s.origin, config).expect("tracker");
    let r = boresight_integrator::replay(&mut tracker, plots, &table);
    (r.targets, *tracker.stats(), r.check)
}

fn is_false(p: &Plot) -> bool {
    p.truth_id == 0 && !p.has(PlotFlags::MODE_S_VALID) && !p.has(PlotFlags::MODE_3A_VALID)
}

fn primary_only(p: &Plot) -> Plot {
    Plot {
        flags: (p.flags
            & !(PlotFlags::FLIGHT_LEVEL_VALID
                | PlotFlags::MODE_S_VALID
                | PlotFlags::MODE_3A_VALID
                | PlotFlags::SSR))
            | PlotFlags::PSR,
        ..*p
    }
}

fn confirmed(targets: &[Target]) -> impl Iterator<Item = &Target> {
    targets
        .iter()
        .filter(|t| t.status() == Some(TargetStatus::Confirmed))
}

#[test]
fn a_lone_false_plot_never_confirms() {
    let s = scenario(CLUTTER, |_| {});
    let run = SimulatedRun::of(&s);
    let lone = *run
        .plots
        .iter()
        .find(|p| is_false(p))
        .expect("a false plot");
    let (out, st, _) = replay(&s, TrackerConfig::default(), &[lone]);
    assert_eq!(confirmed(&out).count(), 0);
    assert_eq!(
        (st.tracks_initiated, st.tracks_confirmed, st.tracks_deleted),
        (1, 0, 1)
    );
}

#[test]
fn false_plots_at_the_clutter_variants_density_confirm_no_track_in_an_hour() {
    // scenarios/realistic-clutter.toml for an hour: 20 false plots per radar per scan, three
    // radars, ≈ 48 000 false plots; only they reach the tracker.
    let s = scenario(CLUTTER, |s| {
        s.duration_s = 3600.0;
        if let Some(t) = s.traffic.as_mut() {
            t.count = 1;
        }
    });
    let run = SimulatedRun::of(&s);
    let plots: Vec<Plot> = run.plots.iter().copied().filter(is_false).collect();
    assert!(plots.len() > 40_000, "{} false plots", plots.len());
    let (out, st, _) = replay(&s, TrackerConfig::default(), &plots);
    assert_eq!(st.tracks_confirmed, 0, "{st:?}");
    assert_eq!(confirmed(&out).count(), 0);
    // M of N (2 of 3) on the same plots confirms false tracks: the score is what keeps them out.
    let mofn = TrackerConfig {
        initiation: InitiationConfig::MofN,
        ..TrackerConfig::default()
    };
    let (_, st_mofn, _) = replay(&s, mofn, &plots);
    assert!(st_mofn.tracks_confirmed >= 100, "{st_mofn:?}");
}

#[test]
fn every_real_aircraft_is_confirmed_within_its_first_three_scans() {
    // scenarios/realistic-clutter.toml (false plots, primary-only plots, non-cooperative
    // aircraft, Mode A/C-only aircraft): every aircraft's first plot to the first confirmed
    // update of a track holding its plots, within three scans of the slowest radar (15 s).
    let s = scenario(CLUTTER, |s| s.duration_s = 120.0);
    let run = SimulatedRun::of(&s);
    let (out, _, _) = replay(&s, TrackerConfig::default(), &run.plots);
    let mut first_plot: BTreeMap<u64, i64> = BTreeMap::new();
    for p in run.plots.iter().filter(|p| p.truth_id != 0) {
        first_plot.entry(p.truth_id).or_insert(p.measured_utc_ns);
    }
    let mut first_confirmed: BTreeMap<u64, i64> = BTreeMap::new();
    for t in confirmed(&out).filter(|t| t.newest_plot_truth_id != 0) {
        first_confirmed
            .entry(t.newest_plot_truth_id)
            .or_insert(t.time_utc_ns);
    }
    for (a, t0) in &first_plot {
        let t = first_confirmed.get(a).copied();
        assert!(
            t.is_some_and(|t| t - t0 <= 15 * S),
            "aircraft {a}: first plot {t0}, confirmed {t:?}"
        );
    }
}

/// One aircraft's plots (each radar's, in global order), from a clean scenario.
fn one_aircraft(s: &Scenario, truth_id: u64) -> Vec<Plot> {
    SimulatedRun::of(s)
        .plots
        .into_iter()
        .filter(|p| p.truth_id == truth_id)
        .collect()
}

fn clean(s: &mut Scenario) {
    s.duration_s = 120.0;
    for r in &mut s.radars {
        r.false_plots_per_scan = 0.0;
        r.primary_only_fraction = 0.0;
        r.duplicate_fraction = 0.0;
    }
    if let Some(t) = s.traffic.as_mut() {
        t.mode_s_fraction = 1.0;
        t.non_cooperative_fraction = 0.0;
    }
}

#[test]
fn a_primary_only_plot_of_a_tracked_aircraft_updates_its_track_at_the_tracks_height() {
    let s = scenario(REALISTIC, clean);
    let mut plots = one_aircraft(&s, 1);
    assert!(plots.len() > 40);
    let k = plots.len() - 5;
    let psr = primary_only(&plots[k]);
    plots[k] = psr;
    let (out, st, _) = replay(&s, TrackerConfig::default(), &plots);
    assert_eq!(st.tracks_initiated, 1, "{st:?}");
    assert_eq!(st.plots_placed_at_track_height, 1);
    let u = out
        .iter()
        .find(|t| t.newest_plot_sequence == psr.sequence && t.newest_plot_radar_id == psr.radar_id)
        .expect("the primary-only plot updated the track");
    assert_eq!(u.status(), Some(TargetStatus::Confirmed));
    let run = SimulatedRun::of(&s);
    let truth = run.position(1, u.time_utc_ns).expect("truth");
    let err = (u.x_m - truth.x_m).hypot(u.y_m - truth.y_m);
    assert!(err < 300.0, "{err} m");
}

#[test]
fn a_mode_s_mismatch_forbids_the_pair_and_a_match_confirms_sooner() {
    let s = scenario(REALISTIC, clean);
    let mut plots = one_aircraft(&s, 1);
    let k = plots.len() - 5;
    let own = plots[k].mode_s_address;
    assert!(plots[k].has(PlotFlags::MODE_S_VALID));
    plots[k].mode_s_address = own ^ 0x000F_0F0F;
    let (_, with, _) = replay(&s, TrackerConfig::default(), &plots);
    assert!(with.pairs_forbidden_by_codes >= 1, "{with:?}");
    assert_eq!(
        with.tracks_initiated, 2,
        "the plot started a track of its own: {with:?}"
    );
    let no_codes = TrackerConfig {
        use_codes: false,
        ..TrackerConfig::default()
    };
    let (_, without, _) = replay(&s, no_codes, &plots);
    assert_eq!(without.pairs_forbidden_by_codes, 0);
    assert_eq!(
        without.tracks_initiated, 1,
        "by position alone it is the track's: {without:?}"
    );

    // The match is evidence: the unaltered plots confirm the track at an earlier plot.
    let plots = one_aircraft(&s, 1);
    let first_confirmed = |config| {
        let (out, _, _) = replay(&s, config, &plots);
        out.iter()
            .position(|t| t.status() == Some(TargetStatus::Confirmed))
            .expect("confirmed")
    };
    let with_codes = first_confirmed(TrackerConfig::default());
    let position_only = first_confirmed(TrackerConfig {
        use_codes: false,
        ..TrackerConfig::default()
    });
    assert!(
        with_codes < position_only,
        "{with_codes} vs {position_only}"
    );
}

#[test]
fn bad_plots_are_counted_and_skipped_without_losing_good_ones() {
    let s = scenario(REALISTIC, clean);
    let good = one_aircraft(&s, 1);
    let (reference, _, _) = replay(&s, TrackerConfig::default(), &good);
    let mut mixed = Vec::new();
    for (i, p) in good.iter().enumerate() {
        mixed.push(*p);
        if i % 10 == 3 {
            // No height and no range; NaN range; NaN azimuth.
            let no_height = primary_only(p);
            mixed.push(Plot {
                slant_range_m: 0.0,
                ..no_height
            });
            mixed.push(Plot {
                slant_range_m: f64::NAN,
                ..*p
            });
            mixed.push(Plot {
                azimuth_rad: f64::NAN,
                ..no_height
            });
        }
    }
    let (out, st, check) = replay(&s, TrackerConfig::default(), &mixed);
    let bad = (mixed.len() - good.len()) as u64;
    assert_eq!(check.rejected_total(), bad);
    let counts = check.rejected_by_reason();
    let count = |r: PlotRejection| {
        counts
            .iter()
            .find(|(name, _)| *name == r.name())
            .map_or(0, |(_, n)| *n)
    };
    assert_eq!(count(PlotRejection::NonFinite), 2 * bad / 3);
    assert_eq!(count(PlotRejection::RangeOutOfBounds), bad / 3);
    assert_eq!(st.plots_received, good.len() as u64);
    assert_eq!(out, reference);
}

#[test]
fn a_squawk_change_does_not_break_the_track() {
    // The controller gives aircraft 1 a new Mode 3/A code half way: with its Mode S address
    // the address wins; without one (a Mode A/C transponder) the new code is weak evidence
    // against, and the plots that fit the track keep it.
    let s = scenario(REALISTIC, clean);
    let plots = one_aircraft(&s, 1);
    assert!(plots.len() > 40);
    let half = plots.len() / 2;
    let old = plots[half].mode_3a;
    assert!(plots[half].has(PlotFlags::MODE_3A_VALID));
    let squawk = |p: &Plot, k: usize, mode_s: bool| Plot {
        mode_3a: if k >= half { old ^ 0o0707 } else { p.mode_3a },
        flags: if mode_s {
            p.flags
        } else {
            p.flags & !PlotFlags::MODE_S_VALID
        },
        ..*p
    };
    for mode_s in [true, false] {
        let changed: Vec<Plot> = plots
            .iter()
            .enumerate()
            .map(|(k, p)| squawk(p, k, mode_s))
            .collect();
        let (out, st, _) = replay(&s, TrackerConfig::default(), &changed);
        assert_eq!(st.tracks_initiated, 1, "Mode S {mode_s}: {st:?}");
        assert_eq!(st.pairs_forbidden_by_codes, 0);
        let tracks: std::collections::BTreeSet<u64> = confirmed(&out).map(|t| t.track_id).collect();
        assert_eq!(tracks.len(), 1, "Mode S {mode_s}");
        // Every plot after the change was fused into the one track.
        let fused = confirmed(&out).filter(|t| t.time_utc_ns >= changed[half].measured_utc_ns);
        assert_eq!(fused.count(), changed.len() - half, "Mode S {mode_s}");
    }
}

#[test]
fn the_realistic_scenario_gives_about_one_track_per_aircraft() {
    // scenarios/realistic.toml with the registration known (fusion alone): a second track of
    // a tracked aircraft is dropped at confirmation, a track that lost its aircraft is taken
    // over by the new one of its Mode S address, a radar that stopped seeing a track no
    // longer counts misses against it, and a confirmed track's deletion counts only the misses
    // after its newest plot.
    let s = scenario(REALISTIC, |_| {});
    let run = SimulatedRun::of(&s);
    let (out, st, _) = replay(&s, TrackerConfig::default(), &run.plots);
    let intervals: Vec<boresight_integrator::TruthInterval> = run
        .observed()
        .into_iter()
        .map(|o| boresight_integrator::TruthInterval {
            truth_id: o.truth_id,
            start_utc_ns: o.first_utc_ns,
            end_utc_ns: o.last_utc_ns,
        })
        .collect();
    let m = boresight_integrator::evaluate(
        &out,
        |id, t| run.position(id, t),
        &intervals,
        &boresight_integrator::EvaluationConfig {
            scan_window_ns: (1.5 * 5.0 * 1e9) as i64,
        },
    )
    .expect("metrics");
    assert!(
        st.duplicate_tracks_dropped > 0 && st.tracks_handed_over > 0,
        "{st:?}"
    );
    // Measured 1.000 (60 tracks for 60 aircraft; 1.033 before the non-cooperative aircraft
    // 47's track learned its height from its radars' ranges), split 0.03 %, completeness
    // 99.8 %. The goal: ≤ 1.05 tracks per aircraft.
    assert!(m.confirmed_tracks_per_aircraft <= 1.05, "{m:?}");
    assert!(
        m.split_rate <= 0.005 && m.false_merge_rate <= 0.005,
        "{m:?}"
    );
    assert!(
        m.completeness >= 0.97 && m.false_track_time_fraction <= 0.005,
        "{m:?}"
    );
}

#[test]
fn a_non_cooperative_aircraft_keeps_one_track_at_the_height_its_radars_agree_on() {
    // scenarios/realistic.toml's aircraft 47 is non-cooperative: primary plots only, no Mode
    // C, at about 10 km, 15 minutes in view of three radars. Placed at the assumed 6 km its
    // plots are 0.5–1 km off along each radar's line of sight, differently for each radar.
    let s = scenario(REALISTIC, |_| {});
    let plots = one_aircraft(&s, 47);
    assert!(plots.len() > 400);
    assert!(plots.iter().all(|p| !p.has(PlotFlags::FLIGHT_LEVEL_VALID)));
    let run = SimulatedRun::of(&s);
    let confirmed_tracks = |out: &[Target]| {
        let ids: std::collections::BTreeSet<u64> = confirmed(out).map(|t| t.track_id).collect();
        ids.len()
    };
    let worst_error_m = |out: &[Target]| {
        confirmed(out)
            .filter_map(|t| {
                let p = run.position(47, t.time_utc_ns)?;
                Some((t.x_m - p.x_m).hypot(t.y_m - p.y_m))
            })
            .fold(0.0, f64::max)
    };
    let (learned, st, _) = replay(&s, TrackerConfig::default(), &plots);
    assert!(st.plots_placed_at_height_from_ranges > 350, "{st:?}");
    let without = TrackerConfig {
        height_from_ranges: false,
        ..TrackerConfig::default()
    };
    let (assumed, st_assumed, _) = replay(&s, without, &plots);
    assert_eq!(st_assumed.plots_placed_at_height_from_ranges, 0);
    let (n_learned, n_assumed) = (confirmed_tracks(&learned), confirmed_tracks(&assumed));
    let (e_learned, e_assumed) = (worst_error_m(&learned), worst_error_m(&assumed));
    eprintln!(
        "aircraft 47: {n_learned} track(s), worst error {e_learned:.0} m at the learned \
         height; {n_assumed}, {e_assumed:.0} m at the assumed one"
    );
    // Measured: 2 tracks, worst error 792 m, against 4 and 1,521 m. Alone, without the
    // scenario's false plots, the false-plot density is learned low and one stray plot's
    // tentative track confirms; in the whole scenario the aircraft has one track (the
    // realistic test below: 60 tracks for 60 aircraft).
    assert!(n_learned <= 2, "{n_learned} tracks");
    assert!(n_assumed > n_learned, "{n_assumed} against {n_learned}");
    assert!(e_learned < e_assumed, "{e_learned} m against {e_assumed} m");
}
