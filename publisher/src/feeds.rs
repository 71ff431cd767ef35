//! The publisher's two ASTERIX paths: a real radar's feed (a recording or live UDP) into
//! shared memory, and a simulated radar sent out as a real one would be (CAT048 plots and
//! CAT034 sector messages over UDP), so a scenario can be run through the UDP ingest path.

use crate::emit::{simulated_emission, EmitStats, UdpEmitter};
use crate::run::{Outlet, PublisherError, PublisherStats};
use crate::source::{RadarSource, SourceConfig, SourcePoll, SourceSpec, SourceStats};
use boresight_scenario::Scenario;
use boresight_wire::RadarId;
use serde::{Deserialize, Serialize};
use std::time::{Duration, Instant};

/// One radar's ASTERIX feed into shared memory.
#[derive(Debug, Clone)]
pub struct FeedConfig {
    pub prefix: String,
    pub radar_id: RadarId,
    pub spec: SourceSpec,
    pub source: SourceConfig,
    pub wait_subscribers: usize,
    pub wait_timeout: Duration,
    /// A live feed stops after this long (recordings end on their own).
    pub duration: Option<Duration>,
}

/// What a feed did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FeedReport {
    #[serde(flatten)]
    pub publisher: PublisherStats,
    pub source: SourceStats,
}

/// How long a stopping live feed goes on publishing what was queued before it stopped.
const DRAIN_AT_STOP: Duration = Duration::from_secs(1);

/// Reads the source and publishes its batches until it ends (a recording, replayed as fast
/// as the consumers take it), `duration` passed, or SIGINT/SIGTERM (a live feed).
pub fn run_feed(cfg: &FeedConfig) -> Result<FeedReport, PublisherError> {
    let started = Instant::now();
    let mut source = RadarSource::open(&cfg.spec, cfg.source.clone())
        .map_err(|e| PublisherError::Source(e.to_string()))?;
    let outlet = Outlet::open(&cfg.prefix, cfg.radar_id)?;
    let mut stats = PublisherStats {
        radar_id: cfg.radar_id,
        ..Default::default()
    };
    // The handshake's empty batches promise nothing about time: watermark 0.
    if !outlet.handshake(cfg.wait_subscribers, cfg.wait_timeout, 0, &mut stats)? {
        stats.terminated = true;
        return Ok(FeedReport {
            publisher: stats,
            source: source.stats().clone(),
        });
    }
    let mut last_watermark = 0;
    loop {
        let expired = cfg.duration.is_some_and(|d| started.elapsed() >= d);
        if expired || outlet.terminated() {
            stats.terminated = !expired;
            // Datagrams already queued when a live feed stops arrived in time: published, not
            // dropped. Bounded, so a flood that goes on cannot hold the stop: what is left is
            // counted as dropped in the queue when the source closes.
            let until = Instant::now() + DRAIN_AT_STOP;
            while Instant::now() < until {
                match source
                    .poll(Duration::ZERO)
                    .map_err(|e| PublisherError::Source(e.to_string()))?
                {
                    SourcePoll::Batch(b) => {
                        last_watermark = b.watermark_utc_ns.max(last_watermark);
                        outlet.send(b.watermark_utc_ns, &b.plots, false, &mut stats)?;
                    }
                    SourcePoll::Idle => break,
                    SourcePoll::End(last) => {
                        if let Some(b) = last {
                            last_watermark = b.watermark_utc_ns.max(last_watermark);
                            outlet.send(b.watermark_utc_ns, &b.plots, false, &mut stats)?;
                        }
                        break;
                    }
                }
            }
            if let Some(b) = source.finish() {
                last_watermark = b.watermark_utc_ns.max(last_watermark);
                outlet.send(b.watermark_utc_ns, &b.plots, false, &mut stats)?;
            }
            break;
        }
        match source
            .poll(Duration::from_millis(50))
            .map_err(|e| PublisherError::Source(e.to_string()))?
        {
            SourcePoll::Batch(b) => {
                last_watermark = b.watermark_utc_ns.max(last_watermark);
                outlet.send(b.watermark_utc_ns, &b.plots, false, &mut stats)?;
            }
            SourcePoll::Idle => {}
            SourcePoll::End(last) => {
                if let Some(b) = last {
                    last_watermark = b.watermark_utc_ns.max(last_watermark);
                    outlet.send(b.watermark_utc_ns, &b.plots, false, &mut stats)?;
                }
                break;
            }
        }
    }
    outlet.send(last_watermark, &[], true, &mut stats)?;
    stats.wall_s = started.elapsed().as_secs_f64();
    let source_stats = source.stats().clone();
    // A recording that gave no plot of this radar is a wrong file, SAC/SIC or format: an
    // error, not an empty run (a live feed may be quiet for a short run).
    if source.is_recorded() && !stats.terminated && source_stats.plots == 0 {
        return Err(PublisherError::Source(no_plot_message(
            &cfg.spec,
            &source_stats,
        )));
    }
    Ok(FeedReport {
        publisher: stats,
        source: source_stats,
    })
}

/// Why a recording gave no plot: its counters, most frequent reason first.
fn no_plot_message(spec: &SourceSpec, s: &SourceStats) -> String {
    let mut msg = format!(
        "{spec} holds no plot of radar {} (SAC/SIC {}/{}): {} datagrams, {} bytes read",
        s.radar_id, s.sac, s.sic, s.datagrams, s.bytes
    );
    if s.bytes_skipped > 0 {
        msg += &format!(", {} bytes skipped as unreadable", s.bytes_skipped);
    }
    let mut reasons: Vec<(&String, &u64)> = s.rejected.iter().collect();
    reasons.sort_by(|a, b| b.1.cmp(a.1));
    for (reason, n) in reasons.iter().take(3) {
        let example = s
            .examples
            .get(*reason)
            .and_then(|e| e.first())
            .map_or(String::new(), |e| format!(" ({e})"));
        msg += &format!("; {n} × {reason}{example}");
    }
    if !s.other_sources.is_empty() {
        let others: Vec<String> = s.other_sources.keys().cloned().collect();
        msg += &format!("; records of other radars: {}", others.join(", "));
    }
    msg
}

/// What an emitting publisher did.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EmitReport {
    #[serde(flatten)]
    pub publisher: PublisherStats,
    pub emit: EmitStats,
}

/// Without pacing (`speed = 0`) UDP has no back-pressure: datagrams per second at most.
pub const UNPACED_MAX_DATAGRAMS_PER_S: f64 = 20_000.0;

/// Sends a simulated radar's plots as CAT048 and its sector boundaries as CAT034 to
/// `target` (`udp://GROUP:PORT[?iface=ADDR]`), paced by the scenario's `speed`.
pub fn run_emit(
    scenario: &Scenario,
    radar_id: RadarId,
    target: &str,
    sac: u8,
    sic: u8,
) -> Result<EmitReport, PublisherError> {
    let started = Instant::now();
    let emission = simulated_emission(scenario, radar_id)?;
    let mut emitter =
        UdpEmitter::new(target, sac, sic).map_err(|e| PublisherError::Send(e.to_string()))?;
    if scenario.speed <= 0.0 {
        emitter.set_max_rate(Some(UNPACED_MAX_DATAGRAMS_PER_S));
    }
    let mut stats = PublisherStats {
        radar_id,
        ..Default::default()
    };
    let wall0 = Instant::now();
    let t0 = scenario.start_utc_ns;
    for (batch, azimuth) in &emission {
        if scenario.speed > 0.0 {
            let due = Duration::try_from_secs_f64(
                ((batch.watermark_utc_ns - t0) as f64 * 1e-9 / scenario.speed).max(0.0),
            )
            .unwrap_or(Duration::MAX);
            let now = wall0.elapsed();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        emitter
            .send_batch(batch, *azimuth)
            .map_err(|e| PublisherError::Send(e.to_string()))?;
        stats.batches += 1;
        stats.plots_published += batch.plots.len() as u64;
    }
    stats.wall_s = started.elapsed().as_secs_f64();
    Ok(EmitReport {
        publisher: stats,
        emit: emitter.stats().clone(),
    })
}
