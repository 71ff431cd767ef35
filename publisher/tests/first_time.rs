//! A stream whose *first* plot has an implausible time of day (6 h off): that one plot is
//! rejected, not the stream. Before a source has accepted any plot it has no newest time to
//! compare with, so the first plot must be confirmed by the next ones like any jump; else a
//! bad first time becomes the radar's clock and every good plot after it falls behind the
//! watermark (`time_backwards`): the radar is locked out.

use boresight_asterix::mapping::cat048_from_plot;
use boresight_asterix::{encode_datagram, Block};
use boresight_publisher::run::Batch;
use boresight_publisher::source::{AsterixSource, SourceConfig};
use boresight_wire::{Plot, PlotFlags};

const T0_NS: i64 = 1_780_315_080_000_000_000; // 2026-06-01 11:58:00, on the 1/128 s grid
const SCAN_NS: i64 = 4_000_000_000;
const SIX_HOURS_NS: i64 = 6 * 3_600_000_000_000;

fn datagram(t_ns: i64, k: u32) -> Vec<u8> {
    let plot = Plot {
        measured_utc_ns: t_ns,
        slant_range_m: 50_000.0 + 1_000.0 * f64::from(k),
        azimuth_rad: 0.1 * f64::from(k % 60),
        radar_id: 1,
        flight_level_qfl: 1000,
        flags: PlotFlags::SSR | PlotFlags::FLIGHT_LEVEL_VALID,
        ..Plot::default()
    };
    let rec = cat048_from_plot(&plot, 1, 1).expect("plot");
    encode_datagram(&[Block::Cat048(vec![rec])]).expect("encode")
}

/// Feeds `first_ns` then `n` good plots a scan apart from `T0_NS`, live (capture time = the
/// plot's time, as a live feed's clock would be) or recorded (no capture time; the
/// recording's date as the reference); returns the plots given out and the source.
fn feed(first_ns: i64, n: u32, live: bool) -> (Vec<Plot>, AsterixSource) {
    feed_near(first_ns, n, live, T0_NS)
}

/// As [`feed`], the feed's clock (reference or capture time) at `clock_ns` instead.
fn feed_near(first_ns: i64, n: u32, live: bool, clock_ns: i64) -> (Vec<Plot>, AsterixSource) {
    let shift = clock_ns - T0_NS;
    let cfg = SourceConfig {
        reference_utc_ns: (!live).then_some(clock_ns),
        ..SourceConfig::new(1, 1, 1)
    };
    let mut src = AsterixSource::new(cfg);
    let mut out: Vec<Batch> = Vec::new();
    let capture = |t: i64| live.then_some(t + shift);
    out.extend(src.push_datagram(&datagram(first_ns, 0), capture(T0_NS)));
    for k in 1..=n {
        let t = T0_NS + i64::from(k) * SCAN_NS;
        out.extend(src.push_datagram(&datagram(t, k), capture(t)));
    }
    out.extend(src.finish());
    (out.into_iter().flat_map(|b| b.plots).collect(), src)
}

#[test]
fn a_first_plot_6_h_off_is_rejected_and_the_stream_kept() {
    for live in [true, false] {
        for off_ns in [SIX_HOURS_NS, -SIX_HOURS_NS] {
            let (plots, src) = feed(T0_NS + off_ns, 20, live);
            let s = src.stats();
            assert_eq!(plots.len(), 20, "live {live}, off {off_ns}: {s:?}");
            let times: Vec<i64> = plots.iter().map(|p| p.measured_utc_ns).collect();
            let good: Vec<i64> = (1..=20).map(|k| T0_NS + k * SCAN_NS).collect();
            assert_eq!(times, good, "live {live}, off {off_ns}");
            assert_eq!(s.rejected.get("cat048.time_jump"), Some(&1), "{s:?}");
            assert_eq!(s.time_backwards, 0, "{s:?}");
        }
    }
}

#[test]
fn a_good_first_plot_is_kept_and_a_stream_of_one_or_two_plots_too() {
    for live in [true, false] {
        let (plots, src) = feed(T0_NS, 20, live);
        assert_eq!(plots.len(), 21, "{:?}", src.stats());
        assert!(src.stats().rejected.is_empty(), "{:?}", src.stats());
        // Too short to be confirmed, yet nothing says it is wrong: given out at the end.
        for n in [0, 1] {
            let (plots, src) = feed(T0_NS, n, live);
            assert_eq!(plots.len(), n as usize + 1, "{:?}", src.stats());
            assert!(src.stats().rejected.is_empty(), "{:?}", src.stats());
        }
    }
}

/// A replay far from the feed's clock (another day's recording, a scenario sent faster than
/// real time): its first plots are held until they confirm each other, then all kept; a
/// first plot 6 h off is still the only one rejected.
#[test]
fn a_stream_far_from_the_feed_s_clock_keeps_every_plot() {
    for live in [true, false] {
        let clock = T0_NS + 2 * 3_600_000_000_000;
        let (plots, src) = feed_near(T0_NS, 20, live, clock);
        assert_eq!(plots.len(), 21, "{:?}", src.stats());
        assert!(src.stats().rejected.is_empty(), "{:?}", src.stats());
        let (plots, src) = feed_near(T0_NS + SIX_HOURS_NS, 20, live, clock);
        assert_eq!(plots.len(), 20, "{:?}", src.stats());
        assert_eq!(src.stats().rejected.get("cat048.time_jump"), Some(&1));
        assert_eq!(src.stats().time_backwards, 0);
    }
}

/// A north marker of radar 1 at `t_ns` (CAT034, I034/030).
fn north_marker(t_ns: i64) -> Vec<u8> {
    let tod = boresight_asterix::mapping::time_of_day_from_utc_ns(t_ns);
    let rec = boresight_asterix::mapping::cat034_north_marker(1, 1, tod);
    encode_datagram(&[Block::Cat034(vec![rec])]).expect("encode")
}

#[test]
fn a_first_north_marker_6_h_off_does_not_lock_the_radar_out() {
    // Before any plot a north marker 6 h later than the truth (a garbage time of day) would
    // have become the radar's newest time: every good plot after it behind the watermark.
    for live in [true, false] {
        for off_ns in [SIX_HOURS_NS, -SIX_HOURS_NS] {
            let cfg = SourceConfig {
                reference_utc_ns: (!live).then_some(T0_NS),
                ..SourceConfig::new(1, 1, 1)
            };
            let mut src = AsterixSource::new(cfg);
            let capture = |t: i64| live.then_some(t);
            let mut out: Vec<Batch> = Vec::new();
            out.extend(src.push_datagram(&north_marker(T0_NS + off_ns), capture(T0_NS)));
            for k in 1..=20 {
                let t = T0_NS + i64::from(k) * SCAN_NS;
                out.extend(src.push_datagram(&datagram(t, k), capture(t)));
                out.extend(src.push_datagram(&north_marker(t + 1_000_000_000), capture(t)));
            }
            out.extend(src.finish());
            let s = src.stats();
            let plots: Vec<Plot> = out.iter().flat_map(|b| b.plots.clone()).collect();
            assert_eq!(plots.len(), 20, "live {live}, off {off_ns}: {s:?}");
            assert_eq!(s.time_backwards, 0, "{s:?}");
            assert_eq!(s.service_unanchored, 1, "{s:?}");
            // The first is counted as not anchored, the 20 after it as north markers.
            assert_eq!(s.north_markers, 20, "{s:?}");
        }
    }
}
