//! The report for a person on a terminal: what `boresight demo` and `boresight run` print
//! without `--json`.

use crate::schema::{Report, RunReport};

/// The report for a person.
pub fn render_text(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "boresight demo: seed {}, {:.0} s simulated, {} radars, {} aircraft, {:.2} s wall",
        r.scenario.seed, r.scenario.duration_s, r.scenario.radars, r.scenario.aircraft, r.wall_s
    );
    let _ = writeln!(
        s,
        "plots: {} published, {} received, {} lost, {} rejected",
        r.plots.published, r.plots.received, r.plots.lost, r.plots.rejected
    );
    s += &losses(&r.plots);
    s += &state_writes(&r.processes.calibrator);
    let _ = writeln!(
        s,
        "{:>5} {:>5} {:>9} {:>10} {:>8} {:>8} {:>7} {:>8} {:>12} {:>11}",
        "radar",
        "name",
        "injected",
        "estimated",
        "sigma",
        "CRLB",
        "err/CRLB",
        "samples",
        "state",
        "running-mean"
    );
    for radar in &r.radars {
        let _ = writeln!(
            s,
            "{:>5} {:>5} {:>+8.3}° {:>+9.4}° {:>8} {:>7} {:>8} {:>8} {:>12} {:>+10.4}°",
            radar.id,
            radar.name,
            radar.injected_azimuth_bias_deg,
            radar.estimated_azimuth_bias_deg,
            radar
                .estimated_sigma_deg
                .map_or("n/a".into(), |c| format!("{c:.4}°")),
            radar
                .crlb_sigma_deg
                .map_or("n/a".into(), |c| format!("{c:.4}°")),
            radar
                .error_in_crlb_sigmas
                .map_or("n/a".into(), |e| format!("{e:+.2}")),
            radar.samples,
            radar.state,
            radar.running_mean_bias_deg,
        );
        s += &joint_line(
            &radar.joint,
            Some((
                radar.injected_range_bias_m,
                radar.injected_range_gain_ppm,
                radar.injected_time_bias_s,
            )),
        );
    }
    let f = &r.fusion;
    let _ = writeln!(
        s,
        "fusion: {:>24} {:>12} {:>10} {:>9} {:>12} {:>7} {:>10} {:>11} {:>7}",
        "",
        "false merge",
        "split",
        "RMSE",
        "completeness",
        "tracks",
        "per a/c",
        "false time",
        "breaks"
    );
    for (name, m) in [
        ("uncorrected + wide gate", &f.uncorrected_wide_gate),
        ("uncorrected + tight gate", &f.uncorrected_tight_gate),
        ("corrected + tight gate", &f.corrected_tight_gate),
    ] {
        let _ = writeln!(
            s,
            "        {:>24} {:>11.3}% {:>9.3}% {:>7.1} m {:>11.2}% {:>7} {:>10.2} {:>10.3}% {:>7}",
            name,
            100.0 * m.false_merge_rate,
            100.0 * m.split_rate,
            m.rmse_m,
            100.0 * m.completeness,
            m.confirmed_tracks,
            m.confirmed_tracks_per_aircraft,
            100.0 * m.false_track_time_fraction,
            m.track_breaks
        );
    }
    let l = &r.latency_us;
    let _ =
        writeln!(
        s,
        "latency plot → target [µs]: p50 {:.1}, p99 {:.1}, p99.9 {:.1}, max {:.1} ({} updates{})",
        l.p50,
        l.p99,
        l.p999,
        l.max,
        l.samples,
        if r.scenario.speed == 0.0 { "; speed 0: includes queueing" } else { "" }
    );
    s
}

/// The report of `boresight run` for a person.
pub fn render_run_text(r: &RunReport) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "boresight run: {} radars, {:.2} s wall",
        r.deployment.radars, r.wall_s
    );
    let _ = writeln!(
        s,
        "plots: {} published, {} received, {} lost, {} rejected",
        r.plots.published, r.plots.received, r.plots.lost, r.plots.rejected
    );
    s += &losses(&r.plots);
    s += &state_writes(&r.processes.calibrator);
    let _ = writeln!(
        s,
        "{:>5} {:>8} {:>9} {:>10} {:>8} {:>8} {:>8} {:>12}  source",
        "radar", "name", "SAC/SIC", "estimated", "sigma", "CRLB", "samples", "state"
    );
    for x in &r.radars {
        let e = &x.estimate;
        let _ = writeln!(
            s,
            "{:>5} {:>8} {:>4}/{:<4} {:>+9.4}° {:>8} {:>8} {:>8} {:>12}  {}",
            x.id,
            x.name,
            x.sac,
            x.sic,
            e.estimated_azimuth_bias_deg,
            e.estimated_sigma_deg
                .map_or("n/a".into(), |c| format!("{c:.4}°")),
            e.crlb_sigma_deg
                .map_or("n/a".into(), |c| format!("{c:.4}°")),
            e.samples,
            e.state,
            x.source
        );
        s += &joint_line(&e.joint, None);
    }
    let _ = writeln!(
        s,
        "targets: {} updates, {} tracks, {} confirmed",
        r.targets.updates, r.targets.tracks, r.targets.confirmed_tracks
    );
    s
}

/// The joint estimator's range and time parameters of a radar, one indented line (nothing
/// when none is known): estimate ± σ (√CRLB) and, in a simulation, what was injected.
fn joint_line(
    j: &boresight_calibrator::JointParametersReport,
    injected: Option<(f64, Option<f64>, Option<f64>)>,
) -> String {
    let part = |name: &str,
                v: Option<f64>,
                sigma: Option<f64>,
                bound: Option<f64>,
                truth: Option<f64>,
                unit: &str,
                d: usize| {
        let v = v?;
        let mut t = format!(
            "{name} {v:+.d$} ± {} {unit} (CRLB {})",
            sigma.map_or("n/a".into(), |x| format!("{x:.d$}")),
            bound.map_or("n/a".into(), |x| format!("{x:.d$}"))
        );
        if let Some(i) = truth {
            t += &format!(", injected {i:+.d$}");
        }
        Some(t)
    };
    let (ib, ig, it) = match injected {
        Some((b, g, t)) => (Some(b), g, t),
        None => (None, None, None),
    };
    let parts: Vec<String> = [
        part(
            "range offset",
            j.estimated_range_bias_m,
            j.estimated_range_sigma_m,
            j.crlb_range_sigma_m,
            ib,
            "m",
            1,
        ),
        part(
            "gain",
            j.estimated_range_gain_ppm,
            j.estimated_range_gain_sigma_ppm,
            j.crlb_range_gain_sigma_ppm,
            ig,
            "ppm",
            1,
        ),
        part(
            "time offset (vs mean)",
            j.estimated_time_bias_s,
            j.estimated_time_sigma_s,
            j.crlb_time_sigma_s,
            it,
            "s",
            4,
        ),
    ]
    .into_iter()
    .flatten()
    .collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!("      {}\n", parts.join("; "))
    }
}

/// The loss breakdown, one line, when anything was lost or skipped (else nothing).
pub fn losses(p: &crate::schema::PlotCounts) -> String {
    if p.lost == 0
        && p.bytes_skipped == 0
        && p.datagrams_dropped == 0
        && p.publishers_terminated.is_empty()
    {
        return String::new();
    }
    let mut line = format!(
        "LOST: {} in sources, {} never sent, {} in transit; {} bytes skipped",
        p.lost_in_sources, p.lost_unsent, p.lost_in_transit, p.bytes_skipped
    );
    if p.datagrams_dropped > 0 {
        line += &format!("; {} UDP datagrams dropped", p.datagrams_dropped);
    }
    if !p.publishers_terminated.is_empty() {
        line += &format!(
            "; publishers ended early: radar {:?}",
            p.publishers_terminated
        );
    }
    line + "\n"
}

/// The calibrator's failed state writes, one line, when any failed (else nothing): the
/// corrections went on, but a restart would resume from an older state (state write
/// failures are logged at once by the calibrator and the launcher, and shown here).
pub fn state_writes(c: &boresight_calibrator::CalibratorReport) -> String {
    state_write_line(
        c.state_write_failures,
        c.state_path.as_deref(),
        c.state_last_error.as_deref(),
    )
}

fn state_write_line(failures: u64, path: Option<&str>, last_error: Option<&str>) -> String {
    if failures == 0 {
        return String::new();
    }
    format!(
        "STATE: {failures} writes of the calibrator's state {} failed (last: {}); the corrections were still published\n",
        path.unwrap_or("(no path)"),
        last_error.unwrap_or("unknown")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_state_writes_are_one_line_and_a_healthy_state_none() {
        assert_eq!(state_write_line(0, Some("/x"), None), "");
        assert_eq!(
            state_write_line(
                7,
                Some("/run/x/calibrator-state.json"),
                Some("Not a directory (os error 20)")
            ),
            "STATE: 7 writes of the calibrator's state /run/x/calibrator-state.json failed \
             (last: Not a directory (os error 20)); the corrections were still published\n"
        );
    }
}
