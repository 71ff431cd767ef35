//! The ASTERIX sources: spec parsing; the recorded captures per SAC/SIC; a raw file across
//! midnight; malformed datagrams counted and skipped without losing good records; the
//! reorder window and time running backwards; live UDP on loopback, unicast and multicast.

use boresight_asterix::mapping::{
    cat034_sector_message, cat048_from_plot, time_of_day_from_utc_ns,
};
use boresight_asterix::{encode_datagram, utc_midnight_ns, Block, Cat048Record};
use boresight_publisher::emit::UdpEmitter;
use boresight_publisher::run::Batch;
use boresight_publisher::source::{
    AsterixSource, RadarSource, SourceConfig, SourcePoll, SourceSpec, SourceStats, UdpSpec,
};
use boresight_wire::{Plot, PlotFlags};
use rand::{Rng, SeedableRng};
use std::collections::BTreeMap;
use std::net::{Ipv4Addr, UdpSocket};
use std::path::{Path, PathBuf};
use std::time::Duration;

fn data(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../asterix/tests/data")
        .join(file)
}

/// Polls a source to its end; the batches and the stats.
fn drain(source: &mut RadarSource) -> (Vec<Batch>, SourceStats) {
    let mut out = Vec::new();
    loop {
        match source.poll(Duration::from_millis(100)).expect("poll") {
            SourcePoll::Batch(b) => out.push(b),
            SourcePoll::Idle => {}
            SourcePoll::End(last) => {
                out.extend(last);
                break;
            }
        }
    }
    assert!(matches!(
        source.poll(Duration::ZERO),
        Ok(SourcePoll::End(None))
    ));
    (out, source.stats().clone())
}

/// Every batch's plots in time order, numbered 1.. without gaps, and none of a later batch
/// older than an earlier watermark.
fn check_order(batches: &[Batch]) {
    let mut wm = i64::MIN;
    let mut seq = 0;
    let mut last_t = i64::MIN;
    for b in batches {
        for p in &b.plots {
            assert!(
                p.measured_utc_ns >= wm,
                "plot at {} behind watermark {wm}",
                p.measured_utc_ns
            );
            assert!(p.measured_utc_ns >= last_t);
            last_t = p.measured_utc_ns;
            seq += 1;
            assert_eq!(p.sequence, seq);
        }
        assert!(b.watermark_utc_ns >= wm, "watermarks go back");
        wm = b.watermark_utc_ns;
    }
}

#[test]
fn specs_parse_strictly_and_print_back() {
    let good = [
        ("file:/data/a.ast", SourceSpec::File("/data/a.ast".into())),
        ("pcap:rel/b.pcapng", SourceSpec::Pcap("rel/b.pcapng".into())),
        (
            "udp://239.255.0.1:8600?iface=127.0.0.1",
            SourceSpec::Udp(UdpSpec {
                addr: Ipv4Addr::new(239, 255, 0, 1),
                port: 8600,
                iface: Some(Ipv4Addr::LOCALHOST),
                ttl: None,
            }),
        ),
        (
            "udp://0.0.0.0:30001",
            SourceSpec::Udp(UdpSpec {
                addr: Ipv4Addr::UNSPECIFIED,
                port: 30001,
                iface: None,
                ttl: None,
            }),
        ),
        (
            "udp://239.1.2.3:5000?iface=10.0.0.1&ttl=4",
            SourceSpec::Udp(UdpSpec {
                addr: Ipv4Addr::new(239, 1, 2, 3),
                port: 5000,
                iface: Some(Ipv4Addr::new(10, 0, 0, 1)),
                ttl: Some(4),
            }),
        ),
    ];
    for (text, want) in good {
        let spec = SourceSpec::parse(text).expect(text);
        assert_eq!(spec, want);
        assert_eq!(spec.to_string(), text);
        assert_eq!(spec.is_recorded(), !text.starts_with("udp"));
    }
    for bad in [
        "",
        "file:",
        "pcap:",
        "tcp://1.2.3.4:5",
        "udp://239.255.0.1",
        "udp://239.255.0.1:99999",
        "udp://localhost:8600",
        "udp://[::1]:8600",
        "udp://239.255.0.1:8600?iface=eth0",
        "udp://239.255.0.1:8600?interface=1.2.3.4",
        "udp://239.255.0.1:8600?iface",
        "udp://239.255.0.1:8600?ttl=0",
        "udp://239.255.0.1:8600?iface=1.1.1.1&iface=2.2.2.2",
    ] {
        let e = SourceSpec::parse(bad).expect_err(bad);
        assert!(e.to_string().contains("source"), "{e}");
    }
    assert!(RadarSource::open(
        &SourceSpec::File("/nonexistent/x.ast".into()),
        SourceConfig::new(1, 1, 1)
    )
    .is_err());
    // A unicast bind with an interface is refused, not ignored.
    let spec = SourceSpec::parse("udp://127.0.0.1:0?iface=127.0.0.1").expect("parses");
    let e = RadarSource::open(&spec, SourceConfig::new(1, 1, 1)).expect_err("iface on unicast");
    assert!(e.to_string().contains("iface"), "{e}");
}

#[test]
fn a_deployed_radar_gives_its_source_and_configuration() {
    let text = format!(
        "[[radar]]\nid = 4\nname = \"S\"\nsac = 147\nsic = 25\nlat_deg = 50.0\nlon_deg = 8.0\n\
         alt_m = 10.0\nsigma_range_m = 50.0\nsigma_azimuth_deg = 0.08\n\
         source = \"pcap:{}\"\nreorder_window_s = 0.5\n",
        data("sample.pcap").display()
    );
    let d = boresight_scenario::deployment::Deployment::from_toml_str(&text, "d.toml")
        .expect("deployment");
    let radar = &d.radars[0];
    let cfg = SourceConfig::from_deployed(radar);
    assert_eq!(
        (cfg.radar_id, cfg.sac, cfg.sic, cfg.reorder_window_ns),
        (4, 147, 25, 500_000_000)
    );
    let spec = SourceSpec::parse(&radar.source).expect("source");
    let (_, stats) = drain(&mut RadarSource::open(&spec, cfg).expect("open"));
    assert_eq!(stats.plots, 18);
}

#[test]
fn recorded_captures_give_their_radars_plots() {
    // sample.pcap: SAC/SIC 147/25, 18 CAT048 records (Mode S detections) and 11 sector
    // crossings, plus CAT062 of 1/2 and blocks of categories 0, 3, 4, 63, 65.
    let spec = SourceSpec::parse(&format!("pcap:{}", data("sample.pcap").display())).expect("spec");
    let mut src = RadarSource::open(&spec, SourceConfig::new(4, 147, 25)).expect("open");
    let (batches, stats) = drain(&mut src);
    eprintln!("sample.pcap as radar 147/25: {stats:?}");
    check_order(&batches);
    assert_eq!((stats.cat048_records, stats.cat034_records), (18, 11));
    assert_eq!(
        (stats.plots, stats.sector_crossings, stats.north_markers),
        (18, 11, 0)
    );
    assert_eq!(stats.rejected, BTreeMap::new());
    assert_eq!(stats.time_backwards, 0);
    // CAT062 and the categories not decoded are counted by block.
    assert!(stats.other_categories.contains_key("65") && stats.other_categories.contains_key("62"));
    assert!(stats.other_sources.is_empty());
    assert!(stats.end_of_stream && stats.datagrams == 44);
    let plots: Vec<&Plot> = batches.iter().flat_map(|b| &b.plots).collect();
    assert!(plots
        .iter()
        .all(|p| p.radar_id == 4 && p.has(PlotFlags::SSR) && p.has(PlotFlags::MODE_S_VALID)));

    // The same capture with no reorder window: its plots come up to ~90 ms out of order
    // and after their sector's CAT034 message, so some fall behind a watermark.
    let cfg = SourceConfig {
        reorder_window_ns: 0,
        ..SourceConfig::new(4, 147, 25)
    };
    let (batches0, stats0) = drain(&mut RadarSource::open(&spec, cfg).expect("open"));
    check_order(&batches0);
    eprintln!(
        "sample.pcap without a reorder window: {} plots, {} behind a watermark",
        stats0.plots, stats0.time_backwards
    );
    assert!(stats0.time_backwards > 0);
    assert_eq!(stats0.plots + stats0.time_backwards, 18);

    // example-asterix.pcapng: 0/1, 62 CAT048 records of which 31 say "no detection", and
    // 30 north markers.
    let spec = SourceSpec::parse(&format!(
        "pcap:{}",
        data("example-asterix.pcapng").display()
    ))
    .expect("spec");
    let (batches, stats) =
        drain(&mut RadarSource::open(&spec, SourceConfig::new(1, 0, 1)).expect("open"));
    eprintln!("example-asterix.pcapng as radar 0/1: {stats:?}");
    check_order(&batches);
    assert_eq!(
        (
            stats.cat048_records,
            stats.cat034_records,
            stats.north_markers
        ),
        (62, 30, 30)
    );
    assert_eq!(stats.plots, 31);
    assert_eq!(
        stats.rejected,
        BTreeMap::from([("cat048.no_detection".to_string(), 31)])
    );
    // North markers are watermarks: 30 of them, every one a batch (some with plots).
    assert!(batches.len() >= 30);

    // Another SAC/SIC selects nothing; the records are counted as other sources'.
    let (batches, stats) =
        drain(&mut RadarSource::open(&spec, SourceConfig::new(1, 9, 9)).expect("open"));
    assert!(batches.iter().all(|b| b.plots.is_empty()));
    assert_eq!(stats.plots, 0);
    assert_eq!(stats.other_sources.get("CAT048 0/1"), Some(&62));
    assert_eq!(stats.other_sources.get("CAT034 0/1"), Some(&30));

    // cat062_sample.bin as a raw file: CAT062 only, no plots.
    let spec =
        SourceSpec::parse(&format!("file:{}", data("cat062_sample.bin").display())).expect("spec");
    let (batches, stats) =
        drain(&mut RadarSource::open(&spec, SourceConfig::new(1, 25, 100)).expect("open"));
    assert!(batches.is_empty());
    assert_eq!(stats.other_categories.get("62"), Some(&1));
}

fn plot_at(t: i64, r: &mut impl Rng) -> Plot {
    Plot {
        measured_utc_ns: t,
        slant_range_m: r.random_range(1_000.0..400_000.0),
        azimuth_rad: r.random_range(0.0..std::f64::consts::TAU),
        radar_id: 1,
        flight_level_qfl: 1000,
        flags: PlotFlags::SSR | PlotFlags::FLIGHT_LEVEL_VALID,
        ..Plot::default()
    }
}

#[test]
fn a_raw_file_across_midnight_with_damage_loses_only_the_damage() {
    let mut r = rand::rngs::StdRng::seed_from_u64(34_048);
    let midnight = utc_midnight_ns(2026, 6, 2).expect("date");
    let scan = 4_000_000_000i64;
    let mut file = Vec::new();
    let mut sent = 0;
    // 20 scans from 40 s before midnight: per sector (8 per scan) a block of 3 plots, a
    // sector message, and from time to time a damaged block or a foreign radar's block.
    for k in 0..160i64 {
        let t0 = midnight - 40_000_000_000 + k * scan / 8;
        let plots: Vec<Cat048Record> = (0..3)
            .map(|i| cat048_from_plot(&plot_at(t0 + i * 40_000_000, &mut r), 5, 6).expect("plot"))
            .collect();
        sent += 3;
        let az = (k % 8) as f64 * std::f64::consts::TAU / 8.0;
        let mut blocks = vec![Block::Cat048(plots.clone())];
        if k % 7 == 3 {
            blocks.push(Block::Cat048(
                plots[..1]
                    .iter()
                    .cloned()
                    .map(|mut p| {
                        p.data_source = Some(boresight_asterix::SacSic::new(5, 7));
                        p
                    })
                    .collect(),
            ));
        }
        blocks.push(Block::Cat034(vec![cat034_sector_message(
            5,
            6,
            time_of_day_from_utc_ns(t0 + scan / 8),
            az,
        )]));
        let mut bytes = encode_datagram(&blocks).expect("encode");
        if k % 11 == 5 {
            // A CAT048 block whose record runs off its LEN: rejected whole, framing intact.
            bytes.extend_from_slice(&[48, 0, 6, 0xFF, 0xFF, 0xFF]);
        }
        file.extend_from_slice(&bytes);
    }
    // The recording was cut in the middle of a block.
    file.extend_from_slice(&[48, 0, 40, 1, 2]);
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("source-raw-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("radar.ast");
    std::fs::write(&path, &file).expect("write");

    let spec = SourceSpec::parse(&format!("file:{}", path.display())).expect("spec");
    // A raw file has no capture times: the date comes from the configuration.
    let cfg = SourceConfig {
        reference_utc_ns: Some(midnight - 3_600_000_000_000),
        ..SourceConfig::new(2, 5, 6)
    };
    let (batches, stats) = drain(&mut RadarSource::open(&spec, cfg).expect("open"));
    let _ = std::fs::remove_dir_all(&dir);
    eprintln!("raw file: {stats:?}");
    check_order(&batches);
    assert_eq!(stats.plots, sent, "every good record is kept");
    assert_eq!(stats.sector_crossings + stats.north_markers, 160);
    // The 15 damaged blocks (their FSPEC runs off the end), and the cut end of the file.
    assert_eq!(stats.rejected.get("decode.truncated"), Some(&15));
    assert_eq!(stats.rejected.get("capture.truncated"), Some(&1));
    assert_eq!(stats.other_sources.get("CAT048 5/7"), Some(&23));
    let times: Vec<i64> = batches
        .iter()
        .flat_map(|b| b.plots.iter().map(|p| p.measured_utc_ns))
        .collect();
    assert!(times[0] < midnight && *times.last().expect("plots") > midnight + 30_000_000_000);
    assert!(
        times.iter().all(|t| (t - midnight).abs() < 60_000_000_000),
        "all within a minute of midnight"
    );
}

#[test]
fn malformed_datagrams_never_cost_a_good_record() {
    let mut r = rand::rngs::StdRng::seed_from_u64(4_848);
    let t0 = 1_780_315_080_000_000_000i64;
    let mut src = AsterixSource::new(SourceConfig {
        reference_utc_ns: Some(t0),
        ..SourceConfig::new(3, 1, 2)
    });
    let mut out = Vec::new();
    let mut good = 0u64;
    for i in 0..3000i64 {
        let t = t0 + i * 10_000_000;
        let rec = cat048_from_plot(&plot_at(t, &mut r), 1, 2).expect("plot");
        let mut bytes = encode_datagram(&[Block::Cat048(vec![rec])]).expect("encode");
        good += 1;
        match i % 5 {
            // Random bytes after the good block.
            1 => bytes.extend((0..r.random_range(1..40)).map(|_| r.random::<u8>())),
            // A datagram of random bytes on its own.
            2 => {
                let junk: Vec<u8> = (0..r.random_range(0..200))
                    .map(|_| r.random::<u8>())
                    .collect();
                if let Some(b) = src.push_datagram(&junk, None) {
                    out.push(b);
                }
            }
            // A block claiming more than the datagram holds, before the good one.
            3 => {
                let mut bad = vec![48, 0xFF, 0xFF, 1, 2, 3];
                bad.extend_from_slice(&bytes);
                // Framing fails at once: the good block behind it is lost with it, so
                // send it again on its own (what follows a bad LEN cannot be trusted).
                if let Some(b) = src.push_datagram(&bad, None) {
                    out.push(b);
                }
            }
            _ => {}
        }
        if let Some(b) = src.push_datagram(&bytes, None) {
            out.push(b);
        }
    }
    out.extend(src.finish());
    let stats = src.stats();
    eprintln!(
        "malformed: {} plots, rejected {:?}",
        stats.plots, stats.rejected
    );
    check_order(&out);
    assert_eq!(stats.plots, good);
    // The junk was counted (not every random byte string is malformed: some decode as an
    // unknown category).
    assert!(stats.rejected_total() > 600, "{:?}", stats.rejected);
    assert!(stats
        .examples
        .values()
        .all(|v| v.len() == 1 && !v[0].is_empty()));
}

#[test]
fn plots_are_put_in_order_within_the_window_and_late_ones_counted() {
    let mut r = rand::rngs::StdRng::seed_from_u64(1);
    let t0 = 1_780_315_080_000_000_000i64; // 11:58:00, on the 1/128 s grid
    let lsb = 7_812_500i64; // 1/128 s: times below are on the grid, so exact
    let cfg = SourceConfig {
        reorder_window_ns: 13 * lsb,
        reference_utc_ns: Some(t0),
        ..SourceConfig::new(1, 1, 1)
    };
    let mut src = AsterixSource::new(cfg);
    let dg = |t: i64, r: &mut rand::rngs::StdRng| {
        let rec = cat048_from_plot(&plot_at(t, r), 1, 1).expect("plot");
        encode_datagram(&[Block::Cat048(vec![rec])]).expect("encode")
    };
    let sector = |t: i64| {
        encode_datagram(&[Block::Cat034(vec![cat034_sector_message(
            1,
            1,
            time_of_day_from_utc_ns(t),
            1.0,
        )])])
        .expect("encode")
    };
    let mut out = Vec::new();
    // Out of order by up to 6 LSB (47 ms), within the 13-LSB window: all sorted.
    for t in [0, 6, 3, 14, 12, 20, 17, 26] {
        out.extend(src.push_datagram(&dg(t0 + t * lsb, &mut r), None));
    }
    // A sector crossing at 39 moves the horizon to 26: everything so far goes out.
    out.extend(src.push_datagram(&sector(t0 + 39 * lsb), None));
    let wm = out.last().expect("a batch").watermark_utc_ns;
    assert_eq!(wm, t0 + 26 * lsb);
    assert_eq!(out.iter().map(|b| b.plots.len()).sum::<usize>(), 8);
    // 19 is behind that watermark: dropped and counted; 32 is fine.
    assert!(src
        .push_datagram(&dg(t0 + 19 * lsb, &mut r), None)
        .is_none());
    out.extend(src.push_datagram(&dg(t0 + 32 * lsb, &mut r), None));
    out.extend(src.finish());
    check_order(&out);
    let times: Vec<i64> = out
        .iter()
        .flat_map(|b| b.plots.iter().map(|p| (p.measured_utc_ns - t0) / lsb))
        .collect();
    assert_eq!(times, vec![0, 3, 6, 12, 14, 17, 20, 26, 32]);
    assert_eq!(src.stats().time_backwards, 1);
    assert_eq!(out.last().map(|b| b.watermark_utc_ns), Some(t0 + 39 * lsb));
    // After the end, nothing more.
    assert!(src
        .push_datagram(&dg(t0 + 50 * lsb, &mut r), None)
        .is_none());
    assert!(src.finish().is_none());
}

fn one_plot_datagram(t: i64, sac: u8, sic: u8) -> Vec<u8> {
    let mut r = rand::rngs::StdRng::seed_from_u64(t as u64);
    encode_datagram(&[Block::Cat048(vec![cat048_from_plot(
        &plot_at(t, &mut r),
        sac,
        sic,
    )
    .expect("plot")])])
    .expect("encode")
}

#[test]
fn live_udp_unicast_on_loopback_and_polls_that_time_out() {
    let t0 = 1_780_315_080_000_000_000i64;
    let spec = SourceSpec::parse("udp://127.0.0.1:0").expect("spec");
    let cfg = SourceConfig {
        reorder_window_ns: 0,
        reference_utc_ns: Some(t0),
        ..SourceConfig::new(1, 7, 8)
    };
    let mut src = RadarSource::open(&spec, cfg).expect("bind");
    assert!(!src.is_recorded());
    let port = src.local_addr().expect("bound").port();
    // Nothing sent: the poll returns after its timeout, so a process can look at SIGTERM.
    let start = std::time::Instant::now();
    assert_eq!(
        src.poll(Duration::from_millis(30)).expect("poll"),
        SourcePoll::Idle
    );
    assert!(start.elapsed() >= Duration::from_millis(25));
    let tx = UdpSocket::bind("127.0.0.1:0").expect("sender");
    for i in 0..50 {
        tx.send_to(
            &one_plot_datagram(t0 + i * 100_000_000, 7, 8),
            ("127.0.0.1", port),
        )
        .expect("send");
        // Junk and another radar in between.
        tx.send_to(&[48, 0, 9, 1], ("127.0.0.1", port))
            .expect("send");
        tx.send_to(
            &one_plot_datagram(t0 + i * 100_000_000, 7, 9),
            ("127.0.0.1", port),
        )
        .expect("send");
    }
    let mut batches = Vec::new();
    while let SourcePoll::Batch(b) = src.poll(Duration::from_millis(200)).expect("poll") {
        batches.push(b);
    }
    batches.extend(src.finish());
    check_order(&batches);
    let stats = src.stats();
    assert_eq!(stats.plots, 50);
    assert_eq!(stats.datagrams, 150);
    assert_eq!(stats.rejected.get("decode.length_exceeds_data"), Some(&50));
    assert_eq!(stats.other_sources.get("CAT048 7/9"), Some(&50));
    // Each plot its own batch, with its own time as the watermark (zero window).
    assert_eq!(batches.len(), 50);
    assert!(batches
        .iter()
        .all(|b| b.plots.len() == 1 && b.watermark_utc_ns == b.plots[0].measured_utc_ns));
    assert!((batches[0].plots[0].measured_utc_ns - t0).abs() <= 3_906_250);
}

#[test]
fn live_udp_multicast_on_loopback_reaches_every_radars_receiver() {
    // 239.255.0.2 (emit.rs uses .1) joined on the loopback interface; two publishers
    // (radars 7/8 and 7/9) listen on the same group and port (SO_REUSEADDR), each takes
    // its own radar.
    let t0 = 1_780_315_080_000_000_000i64;
    let first = SourceSpec::parse("udp://239.255.0.2:0?iface=127.0.0.1").expect("spec");
    let cfg = |sic| SourceConfig {
        reorder_window_ns: 0,
        reference_utc_ns: Some(t0),
        ..SourceConfig::new(u16::from(sic), 7, sic)
    };
    let mut a = RadarSource::open(&first, cfg(8)).expect("join on loopback");
    let port = a.local_addr().expect("bound").port();
    let spec =
        SourceSpec::parse(&format!("udp://239.255.0.2:{port}?iface=127.0.0.1")).expect("spec");
    let mut b = RadarSource::open(&spec, cfg(9)).expect("second receiver on the same group:port");
    let target = format!("udp://239.255.0.2:{port}?iface=127.0.0.1");
    let mut em8 = UdpEmitter::new(&target, 7, 8).expect("emitter");
    let mut em9 = UdpEmitter::new(&target, 7, 9).expect("emitter");
    let mut r = rand::rngs::StdRng::seed_from_u64(9);
    for i in 0..20 {
        let p = plot_at(t0 + i * 50_000_000, &mut r);
        em8.send_plots(&[p]).expect("send");
        em9.send_plots(&[
            p,
            // Another plot (not a duplicate: another range).
            Plot {
                measured_utc_ns: p.measured_utc_ns + 1_000_000,
                slant_range_m: p.slant_range_m + 500.0,
                ..p
            },
        ])
        .expect("send");
    }
    let mut got = BTreeMap::new();
    for (name, src) in [("7/8", &mut a), ("7/9", &mut b)] {
        let mut n = 0;
        while let SourcePoll::Batch(batch) = src.poll(Duration::from_millis(300)).expect("poll") {
            n += batch.plots.len();
        }
        n += src.finish().map_or(0, |b| b.plots.len());
        got.insert(name, (n, src.stats().other_sources.values().sum::<u64>()));
    }
    eprintln!("multicast 239.255.0.2 on loopback: (plots, other radars' records) {got:?}");
    assert_eq!(got["7/8"], (20, 40));
    assert_eq!(got["7/9"], (40, 20));
}
