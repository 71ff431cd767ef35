//! The deployment file: a good file with its defaults, and each kind of bad file rejected
//! with the key and the reason.

use boresight_scenario::deployment::{
    Deployment, DEFAULT_MAX_RANGE_M, DEFAULT_REORDER_WINDOW_S, DEFAULT_SCAN_PERIOD_S,
};
use boresight_scenario::ScenarioError;
use std::path::Path;

const GOOD: &str = r#"
# Three radars of a terminal area, fed by a multicast group, a recording and a capture.
[[radar]]
id = 1
name = "A"
sac = 25
sic = 1
lat_deg = 50.0
lon_deg = 8.5
alt_m = 120.0
sigma_range_m = 50.0
sigma_azimuth_deg = 0.08
source = "udp://239.255.0.1:8600?iface=127.0.0.1"

[[radar]]
id = 2
name = "B"
sac = 25
sic = 2
lat_deg = 50.1
lon_deg = 10.1
alt_m = 250.0
sigma_range_m = 60.0
sigma_azimuth_deg = 0.07
source = "file:recordings/b.ast"
scan_period_s = 4.5
max_range_m = 200000.0

[[radar]]
id = 3
name = "C"
sac = 26
sic = 1
lat_deg = 50.9
lon_deg = 9.2
alt_m = 480.0
sigma_range_m = 70.0
sigma_azimuth_deg = 0.08
source = "pcap:/data/c.pcapng"
reorder_window_s = 0.0
"#;

fn parse(text: &str) -> Result<Deployment, ScenarioError> {
    Deployment::from_toml_str(text, "d.toml")
}

fn bad(edit: impl Fn(&str) -> String) -> String {
    parse(&edit(GOOD))
        .expect_err("deployment should be rejected")
        .to_string()
}

#[test]
fn a_good_file_gives_sites_origin_and_sources() {
    let d = parse(GOOD).expect("good deployment");
    assert_eq!(d.radar_ids(), vec![1, 2, 3]);
    let a = d.radar(1).expect("radar 1");
    assert_eq!((a.sac, a.sic), (25, 1));
    assert_eq!(a.source, "udp://239.255.0.1:8600?iface=127.0.0.1");
    assert_eq!(a.site.name, "A");
    assert_eq!(
        (a.site.lat_deg, a.site.lon_deg, a.site.alt_m),
        (50.0, 8.5, 120.0)
    );
    assert_eq!(a.site.sigma_range_m, 50.0);
    assert_eq!(a.site.sigma_azimuth_rad, 0.08f64.to_radians());
    // Defaults.
    assert_eq!(a.site.scan_period_s, DEFAULT_SCAN_PERIOD_S);
    assert_eq!(a.site.max_range_m, DEFAULT_MAX_RANGE_M);
    assert_eq!(a.reorder_window_s, DEFAULT_REORDER_WINDOW_S);
    let b = d.radar(2).expect("radar 2");
    assert_eq!((b.site.scan_period_s, b.site.max_range_m), (4.5, 200_000.0));
    assert_eq!(d.radar(3).map(|r| r.reorder_window_s), Some(0.0));
    // No [origin]: the mean of the sites.
    assert!((d.origin.lat_deg - (50.0 + 50.1 + 50.9) / 3.0).abs() < 1e-12);
    assert!((d.origin.lon_deg - (8.5 + 10.1 + 9.2) / 3.0).abs() < 1e-3);
    assert!((d.origin.alt_m - (120.0 + 250.0 + 480.0) / 3.0).abs() < 1e-9);
    assert_eq!(d.sites().len(), 3);
    assert_eq!(d.sites()[1], b.site);
    // The plane is tangent there.
    let o = d.system_plane().origin();
    assert!((o.lat_deg() - d.origin.lat_deg).abs() < 1e-12);
}

#[test]
fn an_origin_can_be_given_and_one_radar_is_enough() {
    let one: String = GOOD
        .split("[[radar]]")
        .take(2)
        .collect::<Vec<_>>()
        .join("[[radar]]");
    let text = format!("[origin]\nlat_deg = 49.5\nlon_deg = 8.0\n{one}");
    let d = parse(&text).expect("one radar with an origin");
    assert_eq!(d.radars.len(), 1);
    assert_eq!(
        (d.origin.lat_deg, d.origin.lon_deg, d.origin.alt_m),
        (49.5, 8.0, 0.0)
    );
}

#[test]
fn the_mean_longitude_does_not_jump_across_the_antimeridian() {
    let text = GOOD
        .replacen("lon_deg = 8.5", "lon_deg = 179.5", 1)
        .replacen("lon_deg = 10.1", "lon_deg = -179.5", 1)
        .replacen("lon_deg = 9.2", "lon_deg = 180.0", 1);
    let d = parse(&text).expect("good");
    assert!(d.origin.lon_deg.abs() > 179.9, "{}", d.origin.lon_deg);
}

#[test]
fn unknown_and_missing_keys_are_named() {
    let e = bad(|t| t.replacen("sic = 1\n", "sic = 1\nbeam_width_deg = 1.2\n", 1));
    assert!(
        e.contains("beam_width_deg") && e.lines().count() == 1,
        "{e}"
    );
    let e = bad(|t| t.replacen("sigma_range_m = 60.0\n", "", 1));
    assert!(e.contains("sigma_range_m") && e.contains("missing"), "{e}");
    let e = bad(|t| t.replacen("source = \"file:recordings/b.ast\"\n", "", 1));
    assert!(e.contains("source") && e.contains("missing"), "{e}");
    let e = bad(|t| format!("[origin]\nlat_deg = 50.0\nlon_deg = 8.0\nheight = 3.0\n{t}"));
    assert!(e.contains("height"), "{e}");
    let e = bad(|t| format!("speed = 1.0\n{t}"));
    assert!(e.contains("speed"), "{e}");
}

#[test]
fn invalid_values_are_named_with_the_reason() {
    let cases: [(&str, &str, &str); 12] = [
        ("id = 2", "id = 0", "d.toml: radar[1].id: must be within [1, 65535], got 0"),
        ("sac = 26", "sac = 256", "d.toml: radar[2].sac: must be within [0, 255], got 256"),
        ("sic = 2", "sic = -1", "d.toml: radar[1].sic: must be within [0, 255], got -1"),
        ("lat_deg = 50.1", "lat_deg = 95.0", "d.toml: radar[1].lat_deg: must be within [-89, 89], got 95"),
        ("sigma_range_m = 70.0", "sigma_range_m = 0.0", "d.toml: radar[2].sigma_range_m: must be positive, got 0"),
        ("sigma_azimuth_deg = 0.07", "sigma_azimuth_deg = nan", "d.toml: radar[1].sigma_azimuth_deg: must be a finite number, got NaN"),
        ("scan_period_s = 4.5", "scan_period_s = 0.1", "d.toml: radar[1].scan_period_s: must be within [0.5, 60], got 0.1"),
        ("max_range_m = 200000.0", "max_range_m = -1.0", "d.toml: radar[1].max_range_m: must be within [1000, 1000000], got -1"),
        ("reorder_window_s = 0.0", "reorder_window_s = 11.0", "d.toml: radar[2].reorder_window_s: must be within [0, 10], got 11"),
        ("name = \"B\"", "name = \" \"", "d.toml: radar[1].name: must not be empty"),
        ("source = \"file:recordings/b.ast\"", "source = \"tcp://1.2.3.4:5\"", "d.toml: radar[1].source: must start with file:, pcap: or udp://, got \"tcp://1.2.3.4:5\""),
        ("source = \"pcap:/data/c.pcapng\"", "source = \"pcap:\"", "d.toml: radar[2].source: nothing after pcap:"),
    ];
    for (from, to, want) in cases {
        assert!(GOOD.contains(from), "{from}");
        assert_eq!(bad(|t| t.replacen(from, to, 1)), want);
    }
    let e = bad(|t| format!("[origin]\nlat_deg = 50.0\nlon_deg = 200.0\n{t}"));
    assert_eq!(
        e,
        "d.toml: origin.lon_deg: must be within [-180, 180], got 200"
    );
}

#[test]
fn duplicates_and_far_sites_are_rejected() {
    assert_eq!(
        bad(|t| t.replacen("id = 3", "id = 1", 1)),
        "d.toml: radar[2].id: duplicate radar id 1 (also radar A)"
    );
    assert_eq!(
        bad(|t| t
            .replacen("sac = 26", "sac = 25", 1)
            .replacen("sic = 2", "sic = 1", 1)),
        "d.toml: radar[1].sic: duplicate SAC/SIC 25/1 (also radar 1)"
    );
    let far = format!("[origin]\nlat_deg = 0.0\nlon_deg = -60.0\n{GOOD}");
    let e = bad(|_| far.clone());
    assert!(
        e.starts_with("d.toml: radar[0]: radar 1 (A) is ") && e.ends_with("at most 2000 km"),
        "{e}"
    );
    assert_eq!(
        bad(|_| String::from("[origin]\nlat_deg = 1.0\nlon_deg = 2.0\n")),
        "d.toml: line 1: missing field `radar`"
    );
}

#[test]
fn too_many_radars_and_syntax_errors() {
    let one = GOOD.split("[[radar]]").nth(1).expect("a radar");
    let many: String = (1..=17)
        .map(|i| {
            format!("[[radar]]{one}")
                .replacen("id = 1", &format!("id = {i}"), 1)
                .replacen("sic = 1", &format!("sic = {i}"), 1)
        })
        .collect();
    assert_eq!(
        bad(|_| many.clone()),
        "d.toml: radar: at most 16 radars, got 17"
    );
    match parse(&GOOD.replacen("sac = 25", "sac = = 25", 1)) {
        Err(ScenarioError::Syntax { line, .. }) => assert_eq!(line, 6),
        other => panic!("{other:?}"),
    }
}

#[test]
fn files_resolve_relative_paths_against_their_folder() {
    let dir =
        Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("deployment-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("site.toml");
    std::fs::write(&path, GOOD).expect("write");
    let d = Deployment::from_file(&path).expect("good file");
    assert_eq!(
        d.radar(2).map(|r| r.source.clone()),
        Some(format!("file:{}", dir.join("recordings/b.ast").display()))
    );
    // Absolute paths and UDP sources are kept.
    assert_eq!(
        d.radar(3).map(|r| r.source.as_str()),
        Some("pcap:/data/c.pcapng")
    );
    assert_eq!(
        d.radar(1).map(|r| r.source.as_str()),
        Some("udp://239.255.0.1:8600?iface=127.0.0.1")
    );
    let _ = std::fs::remove_dir_all(&dir);
    let e = Deployment::from_file(Path::new("/nonexistent/site.toml")).expect_err("missing");
    assert!(
        e.to_string()
            .starts_with("cannot read scenario file /nonexistent/site.toml"),
        "{e}"
    );
}

const SITE_KEYS: &str = r#"
[output]
cat062 = "udp://239.255.0.62:8600?iface=127.0.0.1"
sac = 7
sic = 200

[recording]
date = "2024-02-29"

[integrator]
mode = "live"
fusion = "uncorrected-wide-gate"
gate_probability = 0.995
wide_gate_m = 1500.0
"#;

#[test]
fn output_recording_and_integrator_keys_are_read() {
    let d = parse(&format!("{GOOD}{SITE_KEYS}")).expect("good deployment");
    let o = d.output.as_ref().expect("[output]");
    assert_eq!(o.destination, "udp://239.255.0.62:8600?iface=127.0.0.1");
    assert_eq!((o.sac, o.sic), (7, 200));
    // 2024-02-29 00:00 UTC is 19782 days after the epoch.
    assert_eq!(
        d.recording_date_utc_ns,
        Some(19_782 * 86_400 * 1_000_000_000)
    );
    assert_eq!(
        d.recording_reference_utc_ns(),
        Some((19_782 * 86_400 + 43_200) * 1_000_000_000)
    );
    assert_eq!(d.integrator.mode.as_deref(), Some("live"));
    assert_eq!(
        d.integrator.fusion.as_deref(),
        Some("uncorrected-wide-gate")
    );
    assert_eq!(d.integrator.gate_probability, Some(0.995));
    assert_eq!(d.integrator.wide_gate_m, Some(1500.0));
    // All three tables are optional; [output] alone takes the default SAC/SIC.
    let d = parse(GOOD).expect("good deployment");
    assert_eq!(d.output, None);
    assert_eq!(d.recording_date_utc_ns, None);
    assert_eq!(d.integrator, Default::default());
    let d = parse(&format!("{GOOD}\n[output]\ncat062 = \"file:/tmp/t.ast\"\n")).expect("file");
    let o = d.output.expect("[output]");
    assert_eq!(
        (o.destination.as_str(), o.sac, o.sic),
        ("file:/tmp/t.ast", 0, 100)
    );
}

#[test]
fn bad_output_recording_and_integrator_keys_are_named() {
    let with = |from: &str, to: &str| {
        let text = format!("{GOOD}{}", SITE_KEYS.replace(from, to));
        parse(&text)
            .expect_err("deployment should be rejected")
            .to_string()
    };
    for (from, to, key) in [
        ("sic = 200", "sic = 256", "output.sic"),
        (
            "udp://239.255.0.62:8600",
            "tcp://239.255.0.62:8600",
            "output.cat062",
        ),
        ("239.255.0.62:8600", "239.255.0.62:0", "output.cat062"),
        ("?iface=127.0.0.1", "?iface=eth0", "output.cat062"),
        ("2024-02-29", "2023-02-29", "recording.date"),
        ("2024-02-29", "29.02.2024", "recording.date"),
        ("mode = \"live\"", "mode = \"fast\"", "integrator.mode"),
        ("uncorrected-wide-gate", "widest", "integrator.fusion"),
        ("0.995", "1.0", "integrator.gate_probability"),
        ("1500.0", "-1.0", "integrator.wide_gate_m"),
    ] {
        let e = with(from, to);
        assert!(e.contains(key), "{from} -> {to}: {e}");
    }
    // Unknown keys in the new tables stay errors naming the key.
    for (from, to, key) in [
        ("sac = 7", "sacc = 7", "sacc"),
        ("date = ", "day = ", "day"),
        ("wide_gate_m", "wide_gate", "wide_gate"),
        ("[output]", "[outputs]", "outputs"),
    ] {
        let e = with(from, to);
        assert!(
            e.contains(key) && e.contains("unknown"),
            "{from} -> {to}: {e}"
        );
    }
}

/// The example deployments in deploy/ are valid, with their [output] and [recording].
#[test]
fn the_example_deployments_are_valid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy");
    let live = Deployment::from_file(&dir.join("site-live.toml")).expect("site-live.toml");
    assert_eq!(live.radar_ids(), vec![1, 2, 3]);
    let out = live.output.expect("[output]");
    assert_eq!(out.destination, "udp://239.255.0.62:8600?iface=10.10.0.20");
    assert!(live.radars.iter().all(|r| r.source.contains(":8600")));
    let rec = Deployment::from_file(&dir.join("site-recorded.toml")).expect("site-recorded.toml");
    assert_eq!(rec.radar_ids(), vec![1, 2, 3]);
    assert!(rec.recording_date_utc_ns.is_some());
    // Relative paths are beside the file, the CAT062 output's too.
    let out = rec.output.expect("[output]");
    assert!(out.destination.starts_with("file:") && out.destination.contains("deploy/recordings/"));
}
