//! Simulated radar heads as real ones: a simulated radar's batches sent as CAT048 / CAT034
//! over loopback UDP (unicast and multicast) into an AsterixSource come back as the same
//! plots, to the ASTERIX LSB, in the same batches, with the sector boundaries' watermarks.

use boresight_asterix::{decode_datagram, Block, NM_M, TOD_LSB_NS};
use boresight_geo::Azimuth;
use boresight_publisher::emit::{simulated_emission, UdpEmitter, MAX_DATAGRAM_BYTES};
use boresight_publisher::run::{simulated_batches, Batch};
use boresight_publisher::source::{RadarSource, SourceConfig, SourcePoll, SourceSpec};
use boresight_scenario::{Scenario, DEFAULT_SCENARIO_TOML};
use boresight_wire::{Plot, PlotFlags};
use std::f64::consts::TAU;
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

const RANGE_HALF_LSB_M: f64 = NM_M / 512.0;
const AZIMUTH_HALF_LSB_RAD: f64 = TAU / 131_072.0;
const TIME_HALF_LSB_NS: i64 = TOD_LSB_NS as i64 / 2;

/// The embedded default scenario, shortened to keep the test quick.
fn scenario(batching: &str, duration_s: f64) -> Scenario {
    let text = DEFAULT_SCENARIO_TOML
        .replacen(
            "duration_s = 900.0",
            &format!("duration_s = {duration_s}"),
            1,
        )
        .replacen(
            "batching = \"plot\"",
            &format!("batching = \"{batching}\""),
            1,
        );
    Scenario::from_toml_str(&text, "test scenario").expect("scenario")
}

/// Emits radar `id` of `s` to `target` (from a thread) while a source bound to `listen`
/// collects; the source's batches and the number of datagrams sent.
fn round_trip(
    s: &Scenario,
    id: u16,
    target_of: impl Fn(u16) -> String,
    listen: &str,
    window_ns: i64,
) -> (Vec<Batch>, u64) {
    let spec = SourceSpec::parse(listen).expect("spec");
    let cfg = SourceConfig {
        reorder_window_ns: window_ns,
        reference_utc_ns: Some(s.start_utc_ns),
        ..SourceConfig::new(id, 25, id as u8)
    };
    let mut source = RadarSource::open(&spec, cfg).expect("bind the source");
    let port = source.local_addr().expect("bound").port();
    let emission = simulated_emission(s, id).expect("simulated radar");
    let target = target_of(port);
    let done = AtomicBool::new(false);
    let mut got = Vec::new();
    let sent = std::thread::scope(|scope| {
        let sender = scope.spawn(|| {
            let mut em = UdpEmitter::new(&target, 25, id as u8).expect("emitter");
            // Paced so that a busy shared machine never overflows the receive buffer.
            em.set_max_rate(Some(50_000.0));
            for (batch, az) in &emission {
                em.send_batch(batch, *az).expect("send");
            }
            done.store(true, Ordering::SeqCst);
            em.stats().datagrams
        });
        loop {
            match source.poll(Duration::from_millis(200)).expect("poll") {
                SourcePoll::Batch(b) => got.push(b),
                // Loopback hands a datagram over inside send_to: once the sender is done
                // and a poll finds nothing, everything has been read.
                SourcePoll::Idle if done.load(Ordering::SeqCst) => break,
                SourcePoll::Idle => {}
                SourcePoll::End(_) => unreachable!("a live source does not end by itself"),
            }
        }
        sender.join().expect("sender")
    });
    got.extend(source.finish());
    let stats = source.stats();
    assert_eq!(stats.rejected_total(), 0, "{:?}", stats.rejected);
    assert_eq!(stats.time_backwards, 0);
    assert_eq!(stats.datagrams, sent, "every datagram arrived");
    (got, sent)
}

fn same_plot(p: &Plot, q: &Plot) {
    assert!(
        (q.slant_range_m - p.slant_range_m).abs() <= RANGE_HALF_LSB_M + 1e-9,
        "range {p:?} {q:?}"
    );
    let da =
        Azimuth::from_radians(q.azimuth_rad).signed_diff_rad(Azimuth::from_radians(p.azimuth_rad));
    assert!(
        da.abs() <= AZIMUTH_HALF_LSB_RAD + 1e-12,
        "azimuth {p:?} {q:?}"
    );
    assert!(
        (q.measured_utc_ns - p.measured_utc_ns).abs() <= TIME_HALF_LSB_NS,
        "time {p:?} {q:?}"
    );
    // What CAT048 carries is exact; the truth id is not carried.
    // The received plot also carries the SAC/SIC it came with (I048/010; the emitter's
    // SAC 25, SIC = radar id), which a simulated plot has no use for.
    assert_eq!(
        q.flags & !PlotFlags::DATA_SOURCE_VALID,
        p.flags & !PlotFlags::SIMULATED
    );
    assert!(q.has(PlotFlags::DATA_SOURCE_VALID), "{q:?}");
    assert_eq!(q.data_source, (25 << 8) | p.radar_id, "{q:?}");
    assert_eq!((q.truth_id, q.correction_epoch), (0, 0));
    assert_eq!(
        (
            q.sequence,
            q.radar_id,
            q.flight_level_qfl,
            q.mode_s_address,
            q.mode_3a
        ),
        (
            p.sequence,
            p.radar_id,
            p.flight_level_qfl,
            p.mode_s_address,
            p.mode_3a
        )
    );
}

#[test]
fn a_simulated_radar_comes_back_through_udp_as_it_went_in() {
    let s = scenario("plot", 120.0);
    for (name, target, listen) in [
        ("unicast", "udp://127.0.0.1:{port}", "udp://127.0.0.1:0"),
        (
            "multicast",
            "udp://239.255.0.1:{port}?iface=127.0.0.1",
            "udp://239.255.0.1:0?iface=127.0.0.1",
        ),
    ] {
        for id in [1u16, 2] {
            let want = simulated_batches(&s, id).expect("batches");
            let (got, sent) = round_trip(
                &s,
                id,
                |port| target.replace("{port}", &port.to_string()),
                listen,
                0,
            );
            // With a zero window: the same batches, plot for plot, watermark for watermark.
            assert_eq!(got.len(), want.len(), "{name} radar {id}: batches");
            let mut boundaries = 0;
            let mut max_dw = 0;
            for (g, w) in got.iter().zip(&want) {
                assert_eq!(g.plots.len(), w.plots.len());
                for (q, p) in g.plots.iter().zip(&w.plots) {
                    same_plot(p, q);
                }
                let dw = (g.watermark_utc_ns - w.watermark_utc_ns).abs();
                assert!(
                    dw <= TIME_HALF_LSB_NS,
                    "{name} radar {id}: watermark off by {dw} ns"
                );
                max_dw = max_dw.max(dw);
                boundaries += usize::from(w.plots.is_empty());
            }
            let plots: usize = want.iter().map(|b| b.plots.len()).sum();
            eprintln!(
                "{name} radar {id}: {plots} plots and {boundaries} sector boundaries in {sent} datagrams \
                 came back as {} batches, watermarks within {max_dw} ns",
                got.len()
            );
            assert!(plots > 1000 && boundaries > 800);
        }
    }
}

#[test]
fn sector_batches_and_the_default_window_keep_plots_and_boundaries() {
    // Sector batching: several plots per datagram, a CAT034 after each sector; received with
    // the default 0.25 s reorder window (the batches differ, the plots and order do not).
    let s = scenario("sector", 60.0);
    let want = simulated_batches(&s, 3).expect("batches");
    let (got, sent) = round_trip(
        &s,
        3,
        |port| format!("udp://127.0.0.1:{port}"),
        "udp://127.0.0.1:0",
        250_000_000,
    );
    let want_plots: Vec<&Plot> = want.iter().flat_map(|b| &b.plots).collect();
    let got_plots: Vec<&Plot> = got.iter().flat_map(|b| &b.plots).collect();
    assert_eq!(got_plots.len(), want_plots.len());
    for (q, p) in got_plots.iter().zip(&want_plots) {
        same_plot(p, q);
    }
    // Each sector boundary shows as a watermark 0.25 s behind it (within the LSB).
    let boundaries: Vec<i64> = simulated_emission(&s, 3)
        .expect("emission")
        .into_iter()
        .filter(|(_, az)| az.is_some())
        .map(|(b, _)| b.watermark_utc_ns)
        .collect();
    let marks: Vec<i64> = got.iter().map(|b| b.watermark_utc_ns).collect();
    let hit = boundaries
        .iter()
        .filter(|&&b| {
            marks
                .iter()
                .any(|m| (m - (b - 250_000_000)).abs() <= TIME_HALF_LSB_NS)
        })
        .count();
    eprintln!(
        "sector batching, 0.25 s window: {} plots in {sent} datagrams, {hit} of {} boundaries seen as watermarks",
        got_plots.len(),
        boundaries.len()
    );
    assert_eq!(hit, boundaries.len());
    // Fewer datagrams than plots + boundaries: plots share blocks.
    assert!((sent as usize) < got_plots.len() / 2 + want.len());
}

#[test]
fn datagrams_hold_several_records_and_stay_under_the_limit() {
    let rx = UdpSocket::bind("127.0.0.1:0").expect("bind");
    rx.set_read_timeout(Some(Duration::from_millis(500)))
        .expect("timeout");
    let port = rx.local_addr().expect("addr").port();
    let mut em = UdpEmitter::new(&format!("udp://127.0.0.1:{port}"), 1, 2).expect("emitter");
    let s = scenario("plot", 60.0);
    let plots: Vec<Plot> = simulated_batches(&s, 1)
        .expect("batches")
        .into_iter()
        .flat_map(|b| b.plots)
        .take(500)
        .collect();
    em.send_plots(&plots).expect("send");
    em.send_sector_crossing(s.start_utc_ns, Azimuth::NORTH)
        .expect("north");
    em.send_sector_crossing(s.start_utc_ns, Azimuth::from_degrees(90.0))
        .expect("east");
    let stats = em.stats().clone();
    assert_eq!(
        (
            stats.cat048_records,
            stats.north_markers,
            stats.sector_crossings
        ),
        (500, 1, 1)
    );
    let mut buf = vec![0u8; 65_536];
    let (mut records, mut largest) = (0, 0);
    for _ in 0..stats.datagrams {
        let n = rx.recv(&mut buf).expect("datagram");
        largest = largest.max(n);
        assert!(n <= MAX_DATAGRAM_BYTES, "{n} bytes");
        let (blocks, errors) = decode_datagram(&buf[..n]);
        assert!(errors.is_empty());
        for b in blocks {
            if let Block::Cat048(r) = b {
                records += r.len();
            }
        }
    }
    eprintln!(
        "500 plots in {} CAT048 datagrams of at most {largest} bytes",
        stats.datagrams - 2
    );
    assert_eq!(records, 500);
    assert!(
        stats.datagrams - 2 <= 500 / 40,
        "{} datagrams",
        stats.datagrams
    );
    // A plot CAT048 cannot carry is refused, with its sequence number.
    let far = Plot {
        slant_range_m: 600_000.0,
        sequence: 77,
        ..plots[0]
    };
    let e = em.send_plots(&[far]).expect_err("beyond 256 NM");
    assert!(e.to_string().contains("77"), "{e}");
    assert!(UdpEmitter::new("udp://nowhere:1", 1, 1).is_err());
}
