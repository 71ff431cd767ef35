//! Constructed cases for the synchronizer's rules (crate::sync): noise-free straight flight
//! seen by two radars, with one plot changed, added or removed, against the unchanged run.

mod common;

use boresight_calibrator::config::SyncConfig;
use boresight_calibrator::earth::SiteGeometry;
use boresight_calibrator::sync::{Sample, SyncStats, Synchronizer};
use boresight_geo::{Azimuth, Geodetic, Stereographic};
use boresight_wire::{Plot, PlotFlags};
use common::*;

/// Radar 1 (index 0, 4 s) and radar 2 (index 1, 5 s: the reference), one aircraft flying
/// east at 200 m/s, noise-free and without alignment errors, 120 s.
fn scenario(mode_s: Option<u32>, mode_3a: Option<u16>) -> Scenario {
    let mut s = Scenario::pair(1, 0, 120.0);
    s.noise = false;
    for r in &mut s.radars {
        r.bias_rad = 0.0;
    }
    s.aircraft = vec![aircraft([50e3, 40e3], mode_s, mode_3a)];
    s
}

fn aircraft(start_m: [f64; 2], mode_s: Option<u32>, mode_3a: Option<u16>) -> AircraftSpec {
    AircraftSpec {
        start_m,
        velocity_mps: [200.0, 0.0],
        turn_rate_rad_s: 0.0,
        flight_level_qfl: 4 * 300,
        mode_s,
        mode_3a,
    }
}

fn geometry(s: &Scenario) -> Vec<SiteGeometry> {
    let plane = Stereographic::new(Geodetic::from_degrees(ORIGIN.lat_deg, ORIGIN.lon_deg, 0.0));
    s.sites()
        .iter()
        .enumerate()
        .map(|(i, site)| SiteGeometry::new(i, site, &plane).expect("valid site"))
        .collect()
}

/// Every plot through a fresh synchronizer (plots in time order), then flushed.
fn run(sites: &[SiteGeometry], plots: &[Plot]) -> (Vec<Sample>, SyncStats) {
    let cfg = SyncConfig::default();
    let mut sync = Synchronizer::new();
    let mut plots = plots.to_vec();
    plots.sort_by_key(|p| (p.measured_utc_ns, p.radar_id));
    let mut out = Vec::new();
    for p in &plots {
        out.extend(sync.push(sites, &cfg, usize::from(p.radar_id - 1), p));
    }
    out.extend(sync.flush());
    (out, sync.stats.clone())
}

/// A copy of `p` seen `dazimuth_deg` away and `drange_m` longer (a reflection: same address,
/// code and flight level), at `t_ns`.
fn reflection(p: &Plot, t_ns: i64, dazimuth_deg: f64, drange_m: f64) -> Plot {
    Plot {
        measured_utc_ns: t_ns,
        slant_range_m: p.slant_range_m + drange_m,
        azimuth_rad: Azimuth::from_radians(p.azimuth_rad + dazimuth_deg.to_radians()).radians(),
        sequence: p.sequence + 10_000,
        truth_id: 0,
        ..*p
    }
}

/// Index in `plots` of radar `id`'s `k`-th plot.
fn nth_of(plots: &[Plot], id: u16, k: usize) -> usize {
    plots
        .iter()
        .enumerate()
        .filter(|(_, p)| p.radar_id == id)
        .nth(k)
        .map(|(i, _)| i)
        .expect("enough plots")
}

/// Largest distance between a sample's members' measured positions, metres (0 up to the
/// interpolation's rounding here; two aircraft mixed are tens of kilometres apart).
fn member_spread_m(sites: &[SiteGeometry], s: &Sample) -> f64 {
    let pos: Vec<_> = s
        .members
        .iter()
        .map(|m| {
            sites[m.radar_index]
                .position_at_altitude(m.slant_range_m, m.azimuth(), s.altitude_m)
                .expect("reachable")
        })
        .collect();
    let mut worst: f64 = 0.0;
    for a in &pos {
        for b in &pos {
            worst = worst.max(a.distance_m(b));
        }
    }
    worst
}

#[test]
fn straight_flight_gives_exact_samples_and_the_true_velocity() {
    let s = scenario(Some(0x40_0001), Some(0o1001));
    let sites = geometry(&s);
    let (samples, stats) = run(&sites, &s.plots(1));
    assert!(samples.len() >= 20, "{} samples", samples.len());
    assert_eq!(stats.plots_off_track + stats.plots_same_scan, 0);
    let ac = &s.aircraft[0];
    for smp in &samples {
        // The reference radar is the slower one; the other is interpolated to its time.
        assert_eq!(smp.members[0].radar_index, 1);
        let t_s = (smp.t_ns - T0_NS) as f64 * 1e-9;
        let truth = position(ac, t_s);
        for m in &smp.members {
            let p = sites[m.radar_index].polar_of(&truth);
            assert!(
                (m.slant_range_m - p.slant_range_m).abs() < 0.05,
                "{m:?} {p:?}"
            );
            let daz = Azimuth::from_radians(m.azimuth_rad).signed_diff_rad(p.azimuth);
            assert!(daz.abs() < 1e-6, "{m:?} {p:?}");
        }
        if let Some(v) = smp.velocity_ecef_mps {
            // The true velocity at the sample's time (200 m/s in the tangent plane, a little
            // more at the aircraft's height).
            let (a, b) = (position(ac, t_s - 0.5), position(ac, t_s + 0.5));
            let truth = [b.x_m - a.x_m, b.y_m - a.y_m, b.z_m - a.z_m];
            let dv = (0..3).map(|c| (v[c] - truth[c]).abs()).fold(0.0, f64::max);
            assert!(dv < 0.05, "{v:?} {truth:?}");
            assert!(smp.velocity_covariance_enu.is_some());
        }
    }
    assert!(
        samples
            .iter()
            .filter(|s| s.velocity_ecef_mps.is_some())
            .count()
            >= 18
    );
}

/// The velocity of the sample of reference plot k comes from plots k−2, k−1, k+1, k+2 of the
/// reference radar: moving plot k changes the velocities of the samples of plots k ± 1 and
/// k ± 2, and not those of plot k itself or of plots k ± 3.
#[test]
fn the_velocity_is_fitted_to_two_plots_each_side_without_the_reference_plot() {
    let s = scenario(Some(0x40_0001), None);
    let sites = geometry(&s);
    let plots = s.plots(1);
    let (clean, _) = run(&sites, &plots);
    let k = 10;
    let mut moved = plots.clone();
    let i = nth_of(&moved, 2, k);
    moved[i].slant_range_m += 300.0;
    let t_k = moved[i].measured_utc_ns;
    let (changed, stats) = run(&sites, &moved);
    assert_eq!(stats.plots_off_track, 0, "300 m is within the track gate");
    assert_eq!(clean.len(), changed.len());
    let ref_times: Vec<i64> = plots
        .iter()
        .filter(|p| p.radar_id == 2)
        .map(|p| p.measured_utc_ns)
        .collect();
    let pos = |t: i64| {
        ref_times
            .iter()
            .position(|&x| x == t)
            .expect("a reference time")
    };
    let mut seen = [false; 4];
    for (a, b) in clean.iter().zip(&changed) {
        assert_eq!(a.t_ns, b.t_ns);
        let d = pos(a.t_ns) as i64 - k as i64;
        let (va, vb) = (a.velocity_ecef_mps.unwrap(), b.velocity_ecef_mps.unwrap());
        let dv = (0..3).map(|c| (va[c] - vb[c]).abs()).fold(0.0, f64::max);
        match d.abs() {
            0 => {
                assert_eq!(b.t_ns, t_k);
                assert!(
                    dv < 1e-9,
                    "the reference plot is not in its own velocity: {dv}"
                );
                seen[0] = true;
            }
            1 | 2 => {
                assert!(dv > 1.0, "plot k is in the velocity of k{d:+}: {dv}");
                seen[d.unsigned_abs() as usize] = true;
            }
            3 => {
                assert!(dv < 1e-9, "only two plots each side: {dv}");
                seen[3] = true;
            }
            _ => {}
        }
    }
    assert_eq!(seen, [true; 4]);
}

#[test]
fn an_off_track_plot_is_dropped() {
    let s = scenario(Some(0x40_0001), Some(0o1001));
    let sites = geometry(&s);
    let plots = s.plots(1);
    let (clean, _) = run(&sites, &plots);
    let i = nth_of(&plots, 1, 8);
    let mut with = plots.clone();
    // Half a scan after the real plot, 20° away: a reflection via a building.
    with.push(reflection(
        &plots[i],
        plots[i].measured_utc_ns + 2_100_000_000,
        20.0,
        800.0,
    ));
    let (samples, stats) = run(&sites, &with);
    assert_eq!(stats.plots_off_track, 1);
    assert_eq!(samples, clean);
}

/// A missed detection leaves the radar's last two plots a scan further back; a reflection
/// in the next scan is still checked against them (and, were there no such plots, against
/// the other radar's), and the real plot after it is used.
#[test]
fn a_reflection_after_a_missed_detection_is_dropped() {
    let s = scenario(Some(0x40_0001), Some(0o1001));
    let sites = geometry(&s);
    let plots = s.plots(1);
    let mut missed = plots.clone();
    let i = nth_of(&missed, 1, 8);
    missed.remove(i);
    let (clean, _) = run(&sites, &missed);
    let next = missed[nth_of(&missed, 1, 8)];
    let mut with = missed.clone();
    // Earlier in the scan than the real plot (20° before it in the sweep).
    with.push(reflection(
        &next,
        next.measured_utc_ns - 600_000_000,
        -20.0,
        800.0,
    ));
    let (samples, stats) = run(&sites, &with);
    assert_eq!(stats.plots_off_track, 1);
    assert_eq!(
        stats.plots_same_scan, 0,
        "the real plot is not taken for a second one"
    );
    assert_eq!(samples, clean);
    for smp in &samples {
        assert!(member_spread_m(&sites, smp) < 5.0);
    }
}

#[test]
fn a_second_plot_of_one_scan_is_dropped() {
    let s = scenario(Some(0x40_0001), None);
    let sites = geometry(&s);
    let plots = s.plots(1);
    let (clean, _) = run(&sites, &plots);
    for radar in [1u16, 2] {
        let i = nth_of(&plots, radar, 7);
        let mut with = plots.clone();
        let mut second = reflection(&plots[i], plots[i].measured_utc_ns + 300_000_000, 0.0, 60.0);
        second.flags |= PlotFlags::SSR;
        with.push(second);
        let (samples, stats) = run(&sites, &with);
        assert_eq!(stats.plots_same_scan, 1, "radar {radar}");
        assert_eq!(stats.plots_off_track, 0);
        assert_eq!(samples, clean, "radar {radar}");
    }
}

/// Without Mode S a discrete Mode 3/A code names an aircraft only where that aircraft is:
/// two aircraft 60 km apart squawking the same code are counted as a conflict, and no
/// sample mixes them; one aircraft alone with the code makes samples.
#[test]
fn a_mode_3a_code_names_an_aircraft_only_within_the_gate() {
    let mut s = scenario(None, Some(0o4521));
    let sites = geometry(&s);
    let (alone, stats) = run(&sites, &s.plots(1));
    assert!(alone.len() >= 20);
    assert_eq!(stats.plots_code_conflict, 0);
    s.aircraft.push(aircraft([50e3, -20e3], None, Some(0o4521)));
    let (both, stats) = run(&sites, &s.plots(1));
    assert!(stats.plots_code_conflict > 0, "{stats:?}");
    for smp in &both {
        assert!(member_spread_m(&sites, smp) < 5.0, "{smp:?}");
    }
}

/// A constant-rate turn (3°/s at 200 m/s, the simulator's fastest): the interpolated radar's
/// measurement follows the arc (crate::sync::interpolate_on_arc with the acceleration of its
/// plots on both sides of the interval), not the chord, which misses it by up to
/// v ω Δt²/8 = 10.5 m over the 4 s scan.
#[test]
fn a_turn_is_interpolated_along_the_arc() {
    let mut s = scenario(Some(0x40_0001), None);
    s.aircraft[0].turn_rate_rad_s = 3f64.to_radians();
    let sites = geometry(&s);
    let (samples, stats) = run(&sites, &s.plots(1));
    assert_eq!(stats.plots_off_track + stats.plots_same_scan, 0);
    let ac = &s.aircraft[0];
    let (mut worst_arc, mut interpolated) = (0.0f64, 0);
    for smp in &samples {
        let t_s = (smp.t_ns - T0_NS) as f64 * 1e-9;
        // The arc needs two plots of the interpolated radar before the interval: from the
        // third scan on; and two after it: not the last 8 s.
        if !(12.0..110.0).contains(&t_s) {
            continue;
        }
        let truth = position(ac, t_s);
        for m in smp.members.iter().filter(|m| m.interpolated) {
            let site = &sites[m.radar_index];
            let p = site
                .position_at_altitude(m.slant_range_m, m.azimuth(), smp.altitude_m)
                .expect("reachable");
            worst_arc = worst_arc.max(p.distance_m(&truth));
            interpolated += 1;
        }
    }
    assert!(interpolated >= 15, "{interpolated} interpolations");
    assert!(stats.interpolations_on_arc >= interpolated as u64);
    println!(
        "turn 3°/s, 200 m/s, 4 s radar: worst interpolation error on the arc {worst_arc:.3} m"
    );
    assert!(worst_arc < 1.0, "{worst_arc} m");
}

/// The quadratic's acceleration of plots on a circle is the centripetal one at their mean
/// time, v²/R toward the centre (either way round); on a straight line zero; two plots give
/// none.
#[test]
fn the_arc_acceleration_of_plots_on_a_circle_is_centripetal() {
    use boresight_calibrator::sync::{track_acceleration, TrackPlot};
    let v = 200.0f64;
    let centre = [30_000.0, 50_000.0];
    let position = |t_s: f64, w: f64| {
        let radius = v / w.abs();
        let phase = 0.3 + w * t_s;
        [
            centre[0] + radius * phase.cos(),
            centre[1] + radius * phase.sin(),
        ]
    };
    let plot = |t_s: f64, w: f64| {
        let p = position(t_s, w);
        TrackPlot {
            t_ns: (t_s * 1e9) as i64,
            slant_range_m: 0.0,
            azimuth_rad: 0.0,
            altitude_m: 9000.0,
            enu_m: [p[0], p[1], 9000.0],
        }
    };
    let times = [0.0, 4.0, 8.0, 12.0, 16.0, 20.0];
    for w in [3f64.to_radians(), -0.75f64.to_radians()] {
        let plots: Vec<TrackPlot> = times.iter().map(|&t| plot(t, w)).collect();
        let a = track_acceleration(&plots).unwrap();
        let mid = position(10.0, w);
        let want = [(centre[0] - mid[0]) * w * w, (centre[1] - mid[1]) * w * w];
        let err = (a[0] - want[0]).hypot(a[1] - want[1]);
        // A quadratic's constant acceleration for a turning one: 2.5 % short over 20 s at 3°/s.
        assert!(err < 0.04 * v * w.abs(), "{a:?} {want:?}");
        assert!(track_acceleration(&plots[..2]).is_none());
    }
    let line: Vec<TrackPlot> = (0..5)
        .map(|k| TrackPlot {
            enu_m: [1000.0 + 800.0 * k as f64, 20.0 * k as f64, 9000.0],
            ..plot(4.0 * k as f64, 1.0)
        })
        .collect();
    let a = track_acceleration(&line).unwrap();
    assert!(a[0].abs() < 1e-6 && a[1].abs() < 1e-6, "{a:?}");
}
