//! Shared by the integration tests: the outside reference (PyPI `libasterix` through
//! tests/python/asterix_libasterix.py), and a field-by-field comparison of our records
//! with what it printed.
#![allow(dead_code)]

pub mod gen;

use boresight_asterix::cat062::UpdateAges;
use boresight_asterix::{Block, Cat034Record, Cat048Record, Cat062Record, RawItem};
use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::Command;

pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("crate sits in the workspace")
        .to_path_buf()
}

/// The interpreter with the outside references: `BORESIGHT_PYTHON`, else
/// `<workspace>/.venv/bin/python`. Missing: the test fails (it never skips).
pub fn python() -> PathBuf {
    if let Some(p) = std::env::var_os("BORESIGHT_PYTHON").filter(|p| !p.is_empty()) {
        let p = PathBuf::from(p);
        assert!(
            p.exists(),
            "BORESIGHT_PYTHON={} does not exist: run scripts/setup-python.sh",
            p.display()
        );
        return p;
    }
    let p = workspace_root().join(".venv/bin/python");
    assert!(
        p.exists(),
        "no outside reference interpreter at {}: run scripts/setup-python.sh",
        p.display()
    );
    p
}

/// A fresh scratch directory for one test, removed when dropped (the reference outputs
/// are tens of MB); set BORESIGHT_KEEP_SCRATCH=1 to keep it for a look.
pub struct Scratch(PathBuf);

impl Scratch {
    pub fn join(&self, name: impl AsRef<Path>) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::env::var_os("BORESIGHT_KEEP_SCRATCH").is_none() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

pub fn scratch(name: &str) -> Scratch {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("asterix-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create scratch dir");
    Scratch(d)
}

/// A run of the reference script (tests/python/asterix_libasterix.py), started in the
/// background so that several can share the cores.
///
/// Its output is a pure function of the script, the pinned outside packages
/// (tests/python/requirements.txt), the arguments and the contents of input files, so it is
/// cached under the target directory by a hash of those: a repeated `cargo test` does not
/// pay the pure-Python libasterix again (set BORESIGHT_ASTERIX_NO_CACHE=1 to force a run).
/// Our own decoder always runs.
pub struct Reference {
    what: String,
    out: PathBuf,
    cache: PathBuf,
    child: Option<std::process::Child>,
}

impl Reference {
    pub fn start(what: &str, out: &Path, args: &[&str]) -> Reference {
        use std::hash::{Hash, Hasher};
        let root = workspace_root();
        let script = root.join("tests/python/asterix_libasterix.py");
        let mut h = std::collections::hash_map::DefaultHasher::new();
        std::fs::read(&script)
            .expect("read the reference script")
            .hash(&mut h);
        std::fs::read(root.join("tests/python/requirements.txt"))
            .unwrap_or_default()
            .hash(&mut h);
        python().hash(&mut h);
        for a in args {
            match std::fs::read(a) {
                Ok(content) => content.hash(&mut h),
                Err(_) => a.hash(&mut h),
            }
        }
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("asterix-reference-cache");
        let stem: String = what
            .chars()
            .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
            .collect();
        let cache = dir.join(format!("{stem}-{:016x}.jsonl", h.finish()));
        let use_cache = std::env::var_os("BORESIGHT_ASTERIX_NO_CACHE").is_none();
        let child = if use_cache && cache.exists() {
            None
        } else {
            let mut cmd = Command::new(python());
            cmd.arg(&script)
                .arg(out)
                .args(args)
                .stderr(std::process::Stdio::piped());
            Some(cmd.spawn().expect("start the libasterix reference script"))
        };
        Reference {
            what: what.to_string(),
            out: out.to_path_buf(),
            cache,
            child,
        }
    }

    /// Waits for the run (failing the test if it failed) and reads its output.
    pub fn finish(self) -> Vec<Value> {
        match self.child {
            None => read_jsonl(&self.cache),
            Some(child) => {
                let res = child
                    .wait_with_output()
                    .expect("wait for the reference script");
                assert!(
                    res.status.success(),
                    "libasterix reference ({}) failed: {}\n(if modules are missing: run scripts/setup-python.sh)",
                    self.what,
                    String::from_utf8_lossy(&res.stderr)
                );
                if let Some(dir) = self.cache.parent() {
                    let _ = std::fs::create_dir_all(dir);
                    // One entry per kind of run: drop the stale ones of this kind.
                    let name = self
                        .cache
                        .file_name()
                        .and_then(|n| n.to_str())
                        .unwrap_or("");
                    let kind = name
                        .rsplit_once('-')
                        .map(|(k, _)| format!("{k}-"))
                        .unwrap_or_default();
                    for old in std::fs::read_dir(dir).into_iter().flatten().flatten() {
                        let n = old.file_name();
                        let n = n.to_string_lossy();
                        if !kind.is_empty() && n.starts_with(&kind) && n != name {
                            let _ = std::fs::remove_file(old.path());
                        }
                    }
                    let tmp = self
                        .cache
                        .with_extension(format!("tmp{}", std::process::id()));
                    if std::fs::copy(&self.out, &tmp).is_ok() {
                        let _ = std::fs::rename(&tmp, &self.cache);
                    }
                }
                read_jsonl(&self.out)
            }
        }
    }
}

pub fn read_jsonl(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .expect("read reference output")
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).expect("reference output is JSON"))
        .collect()
}

pub fn unhex(s: &str) -> Vec<u8> {
    (0..s.len() / 2)
        .map(|i| u8::from_str_radix(&s[2 * i..2 * i + 2], 16).expect("hex"))
        .collect()
}

pub fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Our record flattened with libasterix's names: `items` present, `nodes` raw values of
/// elements or groups, `si` our SI accessors, `text` strings, `subs` compound subfields
/// kept as bytes, `typed` the items we decode field by field.
#[derive(Debug, Default)]
pub struct Flat {
    pub items: BTreeSet<String>,
    pub typed: BTreeSet<String>,
    pub nodes: BTreeMap<String, u64>,
    pub si: BTreeMap<String, f64>,
    pub text: BTreeMap<String, String>,
    pub subs: BTreeMap<String, Vec<u8>>,
}

impl Flat {
    fn item(&mut self, name: &str) {
        self.items.insert(name.to_string());
        self.typed.insert(name.to_string());
    }
    fn n(&mut self, k: impl Into<String>, v: impl Into<u64>) {
        self.nodes.insert(k.into(), v.into());
    }
    fn b(&mut self, k: impl Into<String>, v: bool) {
        self.nodes.insert(k.into(), u64::from(v));
    }
    fn q(&mut self, k: impl Into<String>, v: f64) {
        self.si.insert(k.into(), v);
    }
    fn t(&mut self, k: impl Into<String>, v: String) {
        self.text.insert(k.into(), v);
    }
    fn raw_items(&mut self, other: &[RawItem], names: &[(u8, &str)]) {
        for r in other {
            let name = names
                .iter()
                .find(|(f, _)| *f == r.frn)
                .map(|(_, n)| *n)
                .unwrap_or("?");
            self.items.insert(name.to_string());
        }
    }
}

const NAMES_048: &[(u8, &str)] = &[
    (15, "210"),
    (16, "030"),
    (17, "080"),
    (18, "100"),
    (19, "110"),
    (20, "120"),
    (22, "260"),
    (23, "055"),
    (24, "050"),
    (25, "065"),
    (26, "060"),
];

const NAMES_062: &[(u8, &str)] = &[
    (8, "210"),
    (15, "200"),
    (16, "295"),
    (21, "390"),
    (22, "270"),
    (23, "300"),
    (24, "110"),
    (25, "120"),
    (26, "510"),
    (27, "500"),
];

const I380_NAMES: [&str; 28] = [
    "ADR", "ID", "MHG", "IAS", "TAS", "SAL", "FSS", "TIS", "TID", "COM", "SAB", "ACS", "BVR",
    "GVR", "RAN", "TAR", "TAN", "GS", "VUN", "MET", "EMC", "POS", "GAL", "PUN", "BDSDATA", "IAR",
    "MAC", "BPS",
];

fn explicit(f: &mut Flat, name: &str, content: &Option<Vec<u8>>) {
    if let Some(c) = content {
        f.item(name);
        f.n(format!("{name}#"), c.len() as u64);
    }
}

pub fn flat_048(r: &Cat048Record) -> Flat {
    let mut f = Flat::default();
    if let Some(s) = r.data_source {
        f.item("010");
        f.n("010.SAC", s.sac);
        f.n("010.SIC", s.sic);
    }
    if let Some(t) = r.time_of_day {
        f.item("140");
        f.n("140", t.0);
        f.q("140", t.seconds());
    }
    if let Some(d) = &r.report_descriptor {
        f.item("020");
        f.n("020.TYP", d.typ);
        f.b("020.SIM", d.sim);
        f.b("020.RDP", d.rdp);
        f.b("020.SPI", d.spi);
        f.b("020.RAB", d.rab);
        let flags = [
            ("TST", d.tst()),
            ("ERR", d.err()),
            ("XPP", d.xpp()),
            ("ME", d.me()),
            ("MI", d.mi()),
        ];
        for (k, v) in flags {
            if let Some(v) = v {
                f.b(format!("020.{k}"), v);
            }
        }
        let groups = [
            ("FOEFRI", d.foe_fri()),
            ("ADSB", d.adsb()),
            ("SCN", d.scn()),
            ("PAI", d.pai()),
            ("ACASXV", d.acasxv()),
            ("POXPR", d.poxpr()),
            ("POACT", d.poact()),
            ("DTFXPR", d.dtfxpr()),
            ("DTFACT", d.dtfact()),
            ("IRMXPR", d.irmxpr()),
            ("IRMACT", d.irmact()),
        ];
        for (k, v) in groups {
            if let Some(v) = v {
                f.n(format!("020.{k}"), v);
            }
        }
    }
    if let Some(p) = r.polar {
        f.item("040");
        f.n("040.RHO", p.rho);
        f.n("040.THETA", p.theta);
        f.q("040.RHO", p.rho_m());
        f.q("040.THETA", p.theta_rad());
    }
    if let Some(m) = r.mode_3a {
        f.item("070");
        f.b("070.V", m.v);
        f.b("070.G", m.g);
        f.b("070.L", m.l);
        f.n("070.MODE3A", m.code);
        f.t("070.MODE3A", m.code_octal());
    }
    if let Some(fl) = r.flight_level {
        f.item("090");
        f.b("090.V", fl.v);
        f.b("090.G", fl.g);
        f.n("090.FL", (fl.quarter_fl as u16 & 0x3FFF) as u64);
        f.q("090.FL", fl.altitude_m());
    }
    if let Some(p) = r.plot_characteristics {
        f.item("130");
        let u = |v: Option<u8>| v.map(u64::from);
        let i = |v: Option<i8>| v.map(|x| u64::from(x as u8));
        let subs = [
            ("SRL", u(p.srl), p.srl_rad()),
            ("SRR", u(p.srr), None),
            ("SAM", i(p.sam), p.sam.map(f64::from)),
            ("PRL", u(p.prl), p.prl_rad()),
            ("PAM", i(p.pam), p.pam.map(f64::from)),
            ("RPD", i(p.rpd), p.rpd_m()),
            ("APD", i(p.apd), p.apd_rad()),
        ];
        for (k, raw, si) in subs {
            if let Some(raw) = raw {
                f.n(format!("130.{k}"), raw);
            }
            if let Some(si) = si {
                f.q(format!("130.{k}"), si);
            }
        }
    }
    if let Some(a) = r.aircraft_address {
        f.item("220");
        f.n("220", a);
    }
    if let Some(c) = r.aircraft_id {
        f.item("240");
        f.n("240", c.0);
        f.t("240", c.text());
    }
    if let Some(list) = &r.mode_s_mb {
        f.item("250");
        f.n("250#", list.len() as u64);
        for (i, m) in list.iter().enumerate() {
            f.n(format!("250[{i}].MBDATA"), m.mb_data);
            f.n(format!("250[{i}].BDS1"), m.bds1);
            f.n(format!("250[{i}].BDS2"), m.bds2);
        }
    }
    if let Some(t) = r.track_number {
        f.item("161");
        f.n("161.TRN", t);
    }
    if let Some(c) = r.cartesian {
        f.item("042");
        f.n("042.X", c.x as u16);
        f.n("042.Y", c.y as u16);
        f.q("042.X", c.x_m());
        f.q("042.Y", c.y_m());
    }
    if let Some(v) = r.velocity {
        f.item("200");
        f.n("200.GSP", v.groundspeed);
        f.n("200.HDG", v.heading);
        f.q("200.GSP", v.groundspeed_mps());
        f.q("200.HDG", v.heading_rad());
    }
    if let Some(s) = &r.track_status {
        f.item("170");
        f.b("170.CNF", s.cnf);
        f.n("170.RAD", s.rad);
        f.b("170.DOU", s.dou);
        f.b("170.MAH", s.mah);
        f.n("170.CDM", s.cdm);
        for (k, v) in [
            ("TRE", s.tre()),
            ("GHO", s.gho()),
            ("SUP", s.sup()),
            ("TCC", s.tcc()),
        ] {
            if let Some(v) = v {
                f.b(format!("170.{k}"), v);
            }
        }
    }
    if let Some(c) = r.comms {
        f.item("230");
        f.n("230.COM", c.com);
        f.n("230.STAT", c.stat);
        f.b("230.SI", c.si);
        f.b("230.MSSC", c.mssc);
        f.b("230.ARC", c.arc);
        f.b("230.AIC", c.aic);
        f.b("230.B1A", c.b1a);
        f.n("230.B1B", c.b1b);
    }
    explicit(&mut f, "SP", &r.special_purpose);
    explicit(&mut f, "RE", &r.reserved_expansion);
    f.raw_items(&r.other, NAMES_048);
    f
}

pub fn flat_034(r: &Cat034Record) -> Flat {
    let mut f = Flat::default();
    if let Some(s) = r.data_source {
        f.item("010");
        f.n("010.SAC", s.sac);
        f.n("010.SIC", s.sic);
    }
    if let Some(m) = r.message_type {
        f.item("000");
        f.n("000", m);
    }
    if let Some(t) = r.time_of_day {
        f.item("030");
        f.n("030", t.0);
        f.q("030", t.seconds());
    }
    if let Some(s) = r.sector_number {
        f.item("020");
        f.n("020", s);
        f.q("020", r.sector_azimuth_rad().unwrap_or(f64::NAN));
    }
    if let Some(p) = r.antenna_rotation_period {
        f.item("041");
        f.n("041", p);
        f.q("041", r.antenna_rotation_period_s().unwrap_or(f64::NAN));
    }
    if let Some(c) = r.system_configuration {
        f.item("050");
        for (k, v) in [("COM", c.com), ("PSR", c.psr), ("SSR", c.ssr)] {
            if let Some(v) = v {
                f.n(format!("050.{k}"), v);
            }
        }
        if let Some(m) = c.mds {
            f.n("050.MDS", m);
        }
        if let Some(v) = c.nogo() {
            f.b("050.COM.NOGO", v);
        }
        if let Some(v) = c.tsv() {
            f.b("050.COM.TSV", v);
        }
    }
    if let Some(c) = r.processing_mode {
        f.item("060");
        for (k, v) in [
            ("COM", c.com),
            ("PSR", c.psr),
            ("SSR", c.ssr),
            ("MDS", c.mds),
        ] {
            if let Some(v) = v {
                f.n(format!("060.{k}"), v);
            }
        }
    }
    if let Some(list) = &r.message_counts {
        f.item("070");
        f.n("070#", list.len() as u64);
        for (i, m) in list.iter().enumerate() {
            f.n(format!("070[{i}].TYP"), m.typ);
            f.n(format!("070[{i}].COUNT"), m.count);
        }
    }
    if let Some(w) = r.polar_window {
        f.item("100");
        f.n("100.RHOST", w.rho_start);
        f.n("100.RHOEND", w.rho_end);
        f.n("100.THETAST", w.theta_start);
        f.n("100.THETAEND", w.theta_end);
        f.q("100.RHOST", w.rho_start_m());
        f.q("100.RHOEND", w.rho_end_m());
        f.q("100.THETAST", w.theta_start_rad());
        f.q("100.THETAEND", w.theta_end_rad());
    }
    if let Some(d) = r.data_filter {
        f.item("110");
        f.n("110", d);
    }
    if let Some(p) = r.site_position {
        f.item("120");
        f.n("120.HGT", p.height as u16);
        f.n("120.LAT", (p.lat as u32) & 0xFF_FFFF);
        f.n("120.LON", (p.lon as u32) & 0xFF_FFFF);
        f.q("120.HGT", p.height_m());
        f.q("120.LAT", p.lat_rad());
        f.q("120.LON", p.lon_rad());
    }
    if let Some(c) = r.collimation_error {
        f.item("090");
        f.n("090.RNG", c.range as u8);
        f.n("090.AZM", c.azimuth as u8);
        f.q("090.RNG", c.range_m());
        f.q("090.AZM", c.azimuth_rad());
    }
    explicit(&mut f, "RE", &r.reserved_expansion);
    explicit(&mut f, "SP", &r.special_purpose);
    f
}

pub fn flat_062(r: &Cat062Record) -> Flat {
    let mut f = Flat::default();
    if let Some(s) = r.data_source {
        f.item("010");
        f.n("010.SAC", s.sac);
        f.n("010.SIC", s.sic);
    }
    if let Some(s) = r.service_id {
        f.item("015");
        f.n("015", s);
    }
    if let Some(t) = r.time_of_track {
        f.item("070");
        f.n("070", t.0);
        f.q("070", t.seconds());
    }
    if let Some(p) = r.wgs84 {
        f.item("105");
        f.n("105.LAT", p.lat as u32);
        f.n("105.LON", p.lon as u32);
        f.q("105.LAT", p.lat_rad());
        f.q("105.LON", p.lon_rad());
    }
    if let Some(p) = r.cartesian {
        f.item("100");
        f.n("100.X", (p.x as u32) & 0xFF_FFFF);
        f.n("100.Y", (p.y as u32) & 0xFF_FFFF);
        f.q("100.X", p.x_m());
        f.q("100.Y", p.y_m());
    }
    if let Some(v) = r.velocity {
        f.item("185");
        f.n("185.VX", v.vx as u16);
        f.n("185.VY", v.vy as u16);
        f.q("185.VX", v.vx_mps());
        f.q("185.VY", v.vy_mps());
    }
    if let Some(m) = r.mode_3a {
        f.item("060");
        f.b("060.V", m.v);
        f.b("060.G", m.g);
        f.b("060.CH", m.ch);
        f.n("060.MODE3A", m.code);
        f.t("060.MODE3A", m.code_octal());
    }
    if let Some(t) = r.target_id {
        f.item("245");
        f.n("245.STI", t.sti);
        f.n("245.CHR", t.callsign.0);
        f.t("245.CHR", t.callsign.text());
    }
    if let Some(d) = &r.aircraft_derived {
        f.item("380");
        if let Some(v) = d.adr {
            f.n("380.ADR", v);
        }
        if let Some(v) = d.id {
            f.n("380.ID", v.0);
            f.t("380.ID", v.text());
        }
        if let Some(v) = d.mhg {
            f.n("380.MHG", v);
            f.q("380.MHG", d.mhg_rad().unwrap_or(f64::NAN));
        }
        if let Some(v) = d.ias {
            f.b("380.IAS.IM", v.im);
            f.n("380.IAS.IAS", v.value);
        }
        if let Some(v) = d.tas {
            f.n("380.TAS", v);
            f.q("380.TAS", d.tas_mps().unwrap_or(f64::NAN));
        }
        if let Some(v) = d.sal {
            f.b("380.SAL.SAS", v.sas);
            f.n("380.SAL.SRC", v.src);
            f.n("380.SAL.ALT", (v.alt as u16) & 0x1FFF);
            f.q("380.SAL.ALT", v.alt_m());
        }
        if let Some(v) = d.fss {
            f.b("380.FSS.MV", v.mv);
            f.b("380.FSS.AH", v.ah);
            f.b("380.FSS.AM", v.am);
            f.n("380.FSS.ALT", (v.alt as u16) & 0x1FFF);
            f.q("380.FSS.ALT", v.alt_m());
        }
        for (k, v, si) in [
            ("BVR", d.bvr, d.bvr_mps()),
            ("GVR", d.gvr, d.gvr_mps()),
            ("RAN", d.ran, d.ran_rad()),
            ("GS", d.gs, d.gs_mps()),
        ] {
            if let Some(v) = v {
                f.n(format!("380.{k}"), v as u16);
                f.q(format!("380.{k}"), si.unwrap_or(f64::NAN));
            }
        }
        if let Some(v) = d.tar {
            f.n("380.TAR.TI", v.ti);
            f.n("380.TAR.ROT", (v.rot as u8) & 0x7F);
            f.q("380.TAR.ROT", v.rot_rad_per_s());
        }
        for (k, v, si) in [
            ("TAN", d.tan, d.tan_rad()),
            ("IAR", d.iar, d.iar_mps()),
            ("MAC", d.mac, d.mach()),
        ] {
            if let Some(v) = v {
                f.n(format!("380.{k}"), v);
                f.q(format!("380.{k}"), si.unwrap_or(f64::NAN));
            }
        }
        if let Some(v) = d.bps {
            f.n("380.BPS", v);
        }
        for s in &d.other {
            let name = I380_NAMES
                .get(usize::from(s.index) - 1)
                .copied()
                .unwrap_or("?");
            f.subs.insert(format!("380.{name}"), s.data.clone());
        }
    }
    if let Some(t) = r.track_number {
        f.item("040");
        f.n("040", t);
    }
    if let Some(s) = &r.track_status {
        f.item("080");
        f.b("080.MON", s.mon);
        f.b("080.SPI", s.spi);
        f.b("080.MRH", s.mrh);
        f.n("080.SRC", s.src);
        f.b("080.CNF", s.cnf);
        let flags = [
            ("SIM", s.sim()),
            ("TSE", s.tse()),
            ("TSB", s.tsb()),
            ("FPC", s.fpc()),
            ("AFF", s.aff()),
            ("STP", s.stp()),
            ("KOS", s.kos()),
            ("AMA", s.ama()),
            ("ME", s.me()),
            ("MI", s.mi()),
            ("CST", s.cst()),
            ("PSR", s.psr()),
            ("SSR", s.ssr()),
            ("MDS", s.mds()),
            ("ADS", s.ads()),
            ("SUC", s.suc()),
            ("AAC", s.aac()),
            ("PFT", s.pft()),
            ("FPLT", s.fplt()),
            ("DUPT", s.dupt()),
            ("DUPF", s.dupf()),
            ("DUPM", s.dupm()),
            ("SFC", s.sfc()),
            ("IDD", s.idd()),
            ("IEC", s.iec()),
            ("MLAT", s.mlat()),
            ("M5I", s.m5i()),
        ];
        for (k, v) in flags {
            if let Some(v) = v {
                f.b(format!("080.{k}"), v);
            }
        }
        for (k, v) in [
            ("MD4", s.md4()),
            ("MD5", s.md5()),
            ("SDS", s.sds()),
            ("EMS", s.ems()),
        ] {
            if let Some(v) = v {
                f.n(format!("080.{k}"), v);
            }
        }
    }
    if let Some(a) = &r.update_ages {
        f.item("290");
        let eight = [
            ("TRK", a.trk),
            ("PSR", a.psr),
            ("SSR", a.ssr),
            ("MDS", a.mds),
            ("ES", a.es),
            ("VDL", a.vdl),
            ("UAT", a.uat),
            ("LOP", a.lop),
            ("MLT", a.mlt),
        ];
        for (k, v) in eight {
            if let Some(v) = v {
                f.n(format!("290.{k}"), v);
                f.q(format!("290.{k}"), UpdateAges::seconds(v));
            }
        }
        if let Some(v) = a.ads {
            f.n("290.ADS", v);
            f.q("290.ADS", f64::from(v) * UpdateAges::LSB_S);
        }
    }
    if let Some(m) = &r.measured_information {
        f.item("340");
        if let Some(s) = m.sid {
            f.n("340.SID.SAC", s.sac);
            f.n("340.SID.SIC", s.sic);
        }
        if let Some(p) = m.pos {
            f.n("340.POS.RHO", p.rho);
            f.n("340.POS.THETA", p.theta);
            f.q("340.POS.RHO", p.rho_m());
            f.q("340.POS.THETA", p.theta_rad());
        }
        if let Some(h) = m.height {
            f.n("340.HEIGHT", h as u16);
            f.q("340.HEIGHT", f64::from(h) * 25.0 * boresight_asterix::FT_M);
        }
        if let Some(c) = m.mdc {
            f.b("340.MDC.V", c.v);
            f.b("340.MDC.G", c.g);
            f.n("340.MDC.LMC", (c.quarter_fl as u16) & 0x3FFF);
            f.q(
                "340.MDC.LMC",
                f64::from(c.quarter_fl) * 25.0 * boresight_asterix::FT_M,
            );
        }
        if let Some(a) = m.mda {
            f.b("340.MDA.V", a.v);
            f.b("340.MDA.G", a.g);
            f.b("340.MDA.L", a.l);
            f.n("340.MDA.MODE3A", a.code);
            f.t("340.MDA.MODE3A", boresight_asterix::octal_code(a.code));
        }
        if let Some(t) = m.typ {
            f.n("340.TYP.TYP", t.typ);
            f.b("340.TYP.SIM", t.sim);
            f.b("340.TYP.RAB", t.rab);
            f.b("340.TYP.TST", t.tst);
        }
    }
    if let Some(v) = r.measured_flight_level {
        f.item("136");
        f.n("136", v as u16);
        f.q(
            "136",
            r.measured_flight_level_fl().unwrap_or(f64::NAN) * 100.0 * boresight_asterix::FT_M,
        );
    }
    if let Some(v) = r.geometric_altitude {
        f.item("130");
        f.n("130", v as u16);
        f.q("130", r.geometric_altitude_m().unwrap_or(f64::NAN));
    }
    if let Some(v) = r.barometric_altitude {
        f.item("135");
        f.b("135.QNH", v.qnh);
        f.n("135.CTB", (v.quarter_fl as u16) & 0x7FFF);
        f.q("135.CTB", v.altitude_m());
    }
    if let Some(v) = r.rate_of_climb {
        f.item("220");
        f.n("220", v as u16);
        f.q("220", r.rate_of_climb_mps().unwrap_or(f64::NAN));
    }
    explicit(&mut f, "RE", &r.reserved_expansion);
    explicit(&mut f, "SP", &r.special_purpose);
    f.raw_items(&r.other, NAMES_062);
    f
}

/// Our records of a block, flattened, with their encodings (empty when a record does not
/// re-encode, which then shows as a byte mismatch).
pub fn flat_block(b: &Block) -> Vec<(Flat, Vec<u8>)> {
    fn enc<T>(
        r: &T,
        f: impl Fn(&T, &mut Vec<u8>) -> Result<(), boresight_asterix::EncodeError>,
    ) -> Vec<u8> {
        let mut v = Vec::new();
        match f(r, &mut v) {
            Ok(()) => v,
            Err(_) => Vec::new(),
        }
    }
    match b {
        Block::Cat034(rs) => rs
            .iter()
            .map(|r| (flat_034(r), enc(r, Cat034Record::encode)))
            .collect(),
        Block::Cat048(rs) => rs
            .iter()
            .map(|r| (flat_048(r), enc(r, Cat048Record::encode)))
            .collect(),
        Block::Cat062(rs) => rs
            .iter()
            .map(|r| (flat_062(r), enc(r, Cat062Record::encode)))
            .collect(),
    }
}

/// SI factor of a libasterix unit.
fn unit_factor(unit: &str) -> Option<f64> {
    Some(match unit {
        "" | "s" | "m" | "m/s" | "dBm" | "Mach" => 1.0,
        "NM" | "NM/s" => 1852.0,
        "°" | "°/s" => PI / 180.0,
        "FL" => 30.48,
        "ft" => 0.3048,
        "ft/min" => 0.3048 / 60.0,
        "kt" => 1852.0 / 3600.0,
        _ => return None,
    })
}

/// Counts of what a comparison looked at.
#[derive(Debug, Default, Clone, Copy)]
pub struct Tally {
    pub records: usize,
    pub fields: usize,
    pub si_values: usize,
    pub texts: usize,
    /// Records whose re-encoding is byte-identical to the input.
    pub same_bytes: usize,
}

impl std::ops::AddAssign for Tally {
    fn add_assign(&mut self, o: Tally) {
        self.records += o.records;
        self.fields += o.fields;
        self.si_values += o.si_values;
        self.texts += o.texts;
        self.same_bytes += o.same_bytes;
    }
}

fn prefixes(k: &str) -> impl Iterator<Item = &str> {
    k.char_indices()
        .filter(|(_, c)| *c == '.' || *c == '[' || *c == '#')
        .map(move |(i, _)| &k[..i])
}

/// Compares our record with libasterix's printout of the same record. `exact_bytes`: our
/// encoding must equal its bytes (true for records whose spare bits are zero).
pub fn compare(
    ours: &Flat,
    our_bytes: &[u8],
    theirs: &Value,
    exact_bytes: bool,
    t: &mut Tally,
) -> Vec<String> {
    let mut bad = Vec::new();
    t.records += 1;
    let items: BTreeSet<String> = theirs["items"]
        .as_object()
        .map(|m| m.keys().cloned().collect())
        .unwrap_or_default();
    if items != ours.items {
        bad.push(format!(
            "items differ: ours {:?}, libasterix {:?}",
            ours.items, items
        ));
    }
    let raw = theirs["raw"].as_str().unwrap_or("");
    if hex(our_bytes) == raw {
        t.same_bytes += 1;
    } else if exact_bytes {
        bad.push(format!(
            "bytes differ: ours {}, libasterix {raw}",
            hex(our_bytes)
        ));
    }
    let nodes = theirs["nodes"].as_object();
    let groups = theirs["groups"].as_object();
    let lookup = |k: &str| {
        nodes
            .and_then(|m| m.get(k))
            .or_else(|| groups.and_then(|m| m.get(k)))
            .and_then(Value::as_u64)
    };
    for (k, v) in &ours.nodes {
        t.fields += 1;
        match lookup(k) {
            Some(x) if x == *v => {}
            other => bad.push(format!("{k}: ours {v}, libasterix {other:?}")),
        }
    }
    // Every element libasterix found in an item we decode must be one of ours (or inside a
    // group or subfield we keep whole).
    if let Some(m) = nodes {
        for k in m.keys() {
            let item = prefixes(k).next().unwrap_or(k);
            if !ours.typed.contains(item) {
                continue;
            }
            let covered = std::iter::once(k.as_str())
                .chain(prefixes(k))
                .any(|p| ours.nodes.contains_key(p) || ours.subs.contains_key(p));
            if !covered {
                bad.push(format!("{k}: libasterix has it, we do not"));
            }
        }
    }
    let subs = theirs["sub"].as_object();
    for (k, v) in &ours.subs {
        t.fields += 1;
        let x = subs.and_then(|m| m.get(k)).and_then(Value::as_str);
        if x != Some(hex(v).as_str()) {
            bad.push(format!("subfield {k}: ours {}, libasterix {x:?}", hex(v)));
        }
    }
    let q = theirs["q"].as_object();
    for (k, v) in &ours.si {
        t.si_values += 1;
        let entry = q.and_then(|m| m.get(k)).and_then(Value::as_array);
        let Some([val, unit]) = entry.map(|a| a.as_slice()) else {
            bad.push(format!("{k}: SI {v}, libasterix has no quantity"));
            continue;
        };
        let (Some(val), Some(unit)) = (val.as_f64(), unit.as_str()) else {
            bad.push(format!("{k}: unreadable libasterix quantity"));
            continue;
        };
        let Some(factor) = unit_factor(unit) else {
            bad.push(format!("{k}: unknown unit {unit}"));
            continue;
        };
        let expect = val * factor;
        if (expect - v).abs() > 1e-9 * expect.abs().max(1.0) {
            bad.push(format!(
                "{k}: ours {v} SI, libasterix {val} {unit} = {expect} SI"
            ));
        }
    }
    let s = theirs["s"].as_object();
    for (k, v) in &ours.text {
        t.texts += 1;
        let x = s.and_then(|m| m.get(k)).and_then(Value::as_str);
        // libasterix drops characters outside the ICAO set; we show them as '?'.
        if x != Some(v.replace('?', "").as_str()) {
            bad.push(format!("{k}: ours {v:?}, libasterix {x:?}"));
        }
    }
    bad
}
