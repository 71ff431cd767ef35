//! Random valid records of every category (deterministic from a seed): every item present
//! with probability 1/2, every field uniformly random within its width, raw items built
//! to their declared structure and within what the edition defines (so an outside decoder
//! accepts them too).

use boresight_asterix::cat034::{
    CollimationError, MessageCount, PolarWindow, ProcessingMode, SitePosition, SystemConfiguration,
};
use boresight_asterix::cat048::{
    CartesianPosition, CommsCapability, FlightLevel, Mode3A, ModeSMb, PlotCharacteristics,
    PolarVelocity, ReportDescriptor, TrackStatus,
};
use boresight_asterix::cat062::{
    AirSpeed, AircraftDerivedData, BarometricAltitude, FinalSelectedAltitude, MeasuredInformation,
    MeasuredMode3A, MeasuredModeC, MeasuredReportType, SelectedAltitude, TargetIdentification,
    TrackAngleRate, TrackMode3A, TrackPosition, TrackStatus as Status62, TrackVelocity, UpdateAges,
    WgsPosition,
};
use boresight_asterix::{
    Block, Callsign, Cat034Record, Cat048Record, Cat062Record, MeasuredPolar, RawItem, RawSubfield,
    SacSic, TimeOfDay,
};
use rand::rngs::StdRng;
use rand::{Rng, RngCore};

fn bits(r: &mut StdRng, n: u32) -> u64 {
    r.next_u64() & ((1u64 << n) - 1)
}

fn signed(r: &mut StdRng, n: u32) -> i64 {
    let v = bits(r, n) as i64;
    (v << (64 - n)) >> (64 - n)
}

fn some<T>(r: &mut StdRng, f: impl FnOnce(&mut StdRng) -> T) -> Option<T> {
    if r.random_bool(0.5) {
        Some(f(r))
    } else {
        None
    }
}

fn bytes(r: &mut StdRng, n: usize) -> Vec<u8> {
    (0..n).map(|_| r.random::<u8>()).collect()
}

/// Extension parts (7 data bits each): between 0 and `max` of them.
fn parts(r: &mut StdRng, max: usize) -> Vec<u8> {
    let n = r.random_range(0..=max);
    (0..n).map(|_| bits(r, 7) as u8).collect()
}

/// A compound item's bytes: FSPEC with a random non-empty subset of the defined subfields
/// (`None`: a spare slot, never chosen).
fn compound(r: &mut StdRng, subs: &[Option<Sub>]) -> Vec<u8> {
    let mut chosen = vec![false; subs.len()];
    while !chosen.iter().any(|&c| c) {
        for (i, s) in subs.iter().enumerate() {
            chosen[i] = s.is_some() && r.random_bool(0.5);
        }
    }
    let last = chosen.iter().rposition(|&c| c).unwrap_or(0);
    let octets = last / 7 + 1;
    let mut out = vec![0u8; octets];
    let mut body = Vec::new();
    for (i, s) in subs.iter().enumerate() {
        if !chosen[i] {
            continue;
        }
        out[i / 7] |= 0x80 >> (i % 7);
        match s {
            Some(Sub::Fixed(n)) => body.extend(bytes(r, *n)),
            Some(Sub::Rep(n)) => {
                let k = r.random_range(0..4usize);
                body.push(k as u8);
                body.extend(bytes(r, k * n));
            }
            None => {}
        }
    }
    for o in out.iter_mut().take(octets - 1) {
        *o |= 1;
    }
    out.extend(body);
    out
}

#[derive(Clone, Copy)]
enum Sub {
    Fixed(usize),
    Rep(usize),
}

use Sub::{Fixed as F, Rep};

/// Raw items (or subfields) to draw: FRN (or index) and a generator of valid bytes.
type RawGen = (u8, fn(&mut StdRng) -> Vec<u8>);

fn rep_fx(r: &mut StdRng, size: usize) -> Vec<u8> {
    let n = r.random_range(1..4usize);
    let mut out = Vec::new();
    for i in 0..n {
        let mut e = bytes(r, size);
        let last = e.len() - 1;
        e[last] = (e[last] & !1) | u8::from(i + 1 < n);
        out.extend(e);
    }
    out
}

fn sac_sic(r: &mut StdRng) -> SacSic {
    SacSic::new(r.random(), r.random())
}

fn tod(r: &mut StdRng) -> TimeOfDay {
    TimeOfDay(bits(r, 24) as u32)
}

pub fn cat048(r: &mut StdRng) -> Cat048Record {
    let mut other = Vec::new();
    let raw: [RawGen; 11] = [
        (15, |r| bytes(r, 4)),
        (16, |r| rep_fx(r, 1)),
        (17, |r| bytes(r, 2)),
        (18, |r| bytes(r, 4)),
        (19, |r| bytes(r, 2)),
        (20, |r| compound(r, &[Some(F(2)), Some(Rep(6))])),
        (22, |r| bytes(r, 7)),
        (23, |r| bytes(r, 1)),
        (24, |r| bytes(r, 2)),
        (25, |r| bytes(r, 1)),
        (26, |r| bytes(r, 2)),
    ];
    for (frn, f) in raw {
        if r.random_bool(0.5) {
            other.push(RawItem { frn, data: f(r) });
        }
    }
    Cat048Record {
        data_source: some(r, sac_sic),
        time_of_day: some(r, tod),
        report_descriptor: some(r, |r| ReportDescriptor {
            typ: bits(r, 3) as u8,
            sim: r.random(),
            rdp: r.random(),
            spi: r.random(),
            rab: r.random(),
            extensions: parts(r, 5),
        }),
        polar: some(r, |r| MeasuredPolar {
            rho: r.random(),
            theta: r.random(),
        }),
        mode_3a: some(r, |r| Mode3A {
            v: r.random(),
            g: r.random(),
            l: r.random(),
            code: bits(r, 12) as u16,
        }),
        flight_level: some(r, |r| FlightLevel {
            v: r.random(),
            g: r.random(),
            quarter_fl: signed(r, 14) as i16,
        }),
        plot_characteristics: some(r, |r| PlotCharacteristics {
            srl: some(r, |r| r.random()),
            srr: some(r, |r| r.random()),
            sam: some(r, |r| r.random()),
            prl: some(r, |r| r.random()),
            pam: some(r, |r| r.random()),
            rpd: some(r, |r| r.random()),
            apd: some(r, |r| r.random()),
        }),
        aircraft_address: some(r, |r| bits(r, 24) as u32),
        aircraft_id: some(r, |r| Callsign(bits(r, 48))),
        mode_s_mb: some(r, |r| {
            (0..r.random_range(0..4))
                .map(|_| ModeSMb {
                    mb_data: bits(r, 56),
                    bds1: bits(r, 4) as u8,
                    bds2: bits(r, 4) as u8,
                })
                .collect()
        }),
        track_number: some(r, |r| bits(r, 12) as u16),
        cartesian: some(r, |r| CartesianPosition {
            x: r.random(),
            y: r.random(),
        }),
        velocity: some(r, |r| PolarVelocity {
            groundspeed: r.random(),
            heading: r.random(),
        }),
        track_status: some(r, |r| TrackStatus {
            cnf: r.random(),
            rad: bits(r, 2) as u8,
            dou: r.random(),
            mah: r.random(),
            cdm: bits(r, 2) as u8,
            extensions: parts(r, 1),
        }),
        comms: some(r, |r| CommsCapability {
            com: bits(r, 3) as u8,
            stat: bits(r, 3) as u8,
            si: r.random(),
            mssc: r.random(),
            arc: r.random(),
            aic: r.random(),
            b1a: r.random(),
            b1b: bits(r, 4) as u8,
        }),
        special_purpose: some(r, |r| {
            let n = r.random_range(0..12);
            bytes(r, n)
        }),
        // RE content is parsed by libasterix against the REF expansion only on request, so
        // any bytes are valid here.
        reserved_expansion: some(r, |r| {
            let n = r.random_range(0..12);
            bytes(r, n)
        }),
        other,
    }
}

pub fn cat034(r: &mut StdRng) -> Cat034Record {
    Cat034Record {
        data_source: some(r, sac_sic),
        message_type: some(r, |r| r.random()),
        time_of_day: some(r, tod),
        sector_number: some(r, |r| r.random()),
        antenna_rotation_period: some(r, |r| r.random()),
        system_configuration: some(r, |r| SystemConfiguration {
            com: some(r, |r| r.random::<u8>() & !1),
            psr: some(r, |r| r.random::<u8>() & 0xF8),
            ssr: some(r, |r| r.random::<u8>() & 0xF8),
            mds: some(r, |r| r.random::<u16>() & 0xFF80),
        }),
        processing_mode: some(r, |r| ProcessingMode {
            com: some(r, |r| r.random::<u8>() & 0x7E),
            psr: some(r, |r| r.random::<u8>() & 0xFC),
            ssr: some(r, |r| r.random::<u8>() & 0xE0),
            mds: some(r, |r| r.random::<u8>() & 0xF0),
        }),
        message_counts: some(r, |r| {
            (0..r.random_range(0..5))
                .map(|_| MessageCount {
                    typ: bits(r, 5) as u8,
                    count: bits(r, 11) as u16,
                })
                .collect()
        }),
        polar_window: some(r, |r| PolarWindow {
            rho_start: r.random(),
            rho_end: r.random(),
            theta_start: r.random(),
            theta_end: r.random(),
        }),
        data_filter: some(r, |r| r.random()),
        site_position: some(r, |r| SitePosition {
            height: r.random(),
            lat: signed(r, 24) as i32,
            lon: signed(r, 24) as i32,
        }),
        collimation_error: some(r, |r| CollimationError {
            range: r.random(),
            azimuth: r.random(),
        }),
        reserved_expansion: some(r, |r| {
            let n = r.random_range(0..12);
            bytes(r, n)
        }),
        special_purpose: some(r, |r| {
            let n = r.random_range(0..12);
            bytes(r, n)
        }),
    }
}

pub fn cat062(r: &mut StdRng) -> Cat062Record {
    let mut other = Vec::new();
    let raw: [RawGen; 10] = [
        (8, |r| bytes(r, 2)),
        (15, |r| bytes(r, 1)),
        (16, |r| compound(r, &[Some(F(1)); 31])),
        (21, |r| {
            let s = [
                F(2),
                F(7),
                F(4),
                F(1),
                F(4),
                F(1),
                F(4),
                F(4),
                F(3),
                F(2),
                F(2),
                Rep(4),
                F(6),
                F(1),
                F(7),
                F(7),
                F(2),
                F(7),
            ];
            compound(r, &s.map(Some))
        }),
        (22, |r| {
            let n = r.random_range(1..=3usize);
            (0..n)
                .map(|i| (bits(r, 7) as u8) << 1 | u8::from(i + 1 < n))
                .collect()
        }),
        (23, |r| bytes(r, 1)),
        (24, |r| {
            compound(r, &[F(1), F(4), F(6), F(2), F(2), F(1), F(1)].map(Some))
        }),
        (25, |r| bytes(r, 2)),
        (26, |r| rep_fx(r, 3)),
        (27, |r| {
            compound(
                r,
                &[F(4), F(2), F(4), F(1), F(1), F(2), F(2), F(1)].map(Some),
            )
        }),
    ];
    for (frn, f) in raw {
        if r.random_bool(0.5) {
            other.push(RawItem { frn, data: f(r) });
        }
    }
    Cat062Record {
        data_source: some(r, sac_sic),
        service_id: some(r, |r| r.random()),
        time_of_track: some(r, tod),
        wgs84: some(r, |r| WgsPosition {
            lat: r.random(),
            lon: r.random(),
        }),
        cartesian: some(r, |r| TrackPosition {
            x: signed(r, 24) as i32,
            y: signed(r, 24) as i32,
        }),
        velocity: some(r, |r| TrackVelocity {
            vx: r.random(),
            vy: r.random(),
        }),
        mode_3a: some(r, |r| TrackMode3A {
            v: r.random(),
            g: r.random(),
            ch: r.random(),
            code: bits(r, 12) as u16,
        }),
        target_id: some(r, |r| TargetIdentification {
            sti: bits(r, 2) as u8,
            callsign: Callsign(bits(r, 48)),
        }),
        aircraft_derived: some(r, aircraft_derived),
        track_number: some(r, |r| r.random()),
        track_status: some(r, |r| Status62 {
            mon: r.random(),
            spi: r.random(),
            mrh: r.random(),
            src: bits(r, 3) as u8,
            cnf: r.random(),
            extensions: parts(r, 6),
        }),
        update_ages: some(r, update_ages),
        measured_flight_level: some(r, |r| r.random()),
        geometric_altitude: some(r, |r| r.random()),
        barometric_altitude: some(r, |r| BarometricAltitude {
            qnh: r.random(),
            quarter_fl: signed(r, 15) as i16,
        }),
        rate_of_climb: some(r, |r| r.random()),
        measured_information: some(r, measured_information),
        reserved_expansion: some(r, |r| {
            let n = r.random_range(0..12);
            bytes(r, n)
        }),
        special_purpose: some(r, |r| {
            let n = r.random_range(0..12);
            bytes(r, n)
        }),
        other,
    }
}

/// I062/290 with a random non-empty subset of its ten ages.
fn update_ages(r: &mut StdRng) -> UpdateAges {
    loop {
        let a = UpdateAges {
            trk: some(r, |r| r.random()),
            psr: some(r, |r| r.random()),
            ssr: some(r, |r| r.random()),
            mds: some(r, |r| r.random()),
            ads: some(r, |r| r.random()),
            es: some(r, |r| r.random()),
            vdl: some(r, |r| r.random()),
            uat: some(r, |r| r.random()),
            lop: some(r, |r| r.random()),
            mlt: some(r, |r| r.random()),
        };
        if a != UpdateAges::default() {
            return a;
        }
    }
}

/// I062/340 with a random non-empty subset of its six subfields.
fn measured_information(r: &mut StdRng) -> MeasuredInformation {
    loop {
        let m = MeasuredInformation {
            sid: some(r, sac_sic),
            pos: some(r, |r| MeasuredPolar {
                rho: r.random(),
                theta: r.random(),
            }),
            height: some(r, |r| r.random()),
            mdc: some(r, |r| MeasuredModeC {
                v: r.random(),
                g: r.random(),
                quarter_fl: signed(r, 14) as i16,
            }),
            mda: some(r, |r| MeasuredMode3A {
                v: r.random(),
                g: r.random(),
                l: r.random(),
                code: bits(r, 12) as u16,
            }),
            typ: some(r, |r| MeasuredReportType {
                typ: bits(r, 3) as u8,
                sim: r.random(),
                rab: r.random(),
                tst: r.random(),
            }),
        };
        if m != MeasuredInformation::default() {
            return m;
        }
    }
}

fn aircraft_derived(r: &mut StdRng) -> AircraftDerivedData {
    let mut other = Vec::new();
    let raw: [RawGen; 12] = [
        // TIS: one part only in edition 1.21 (its FX must be clear).
        (8, |r| vec![(r.random::<u8>()) & 0xFE]),
        (9, |r| {
            let n = r.random_range(0..3usize);
            let mut v = vec![n as u8];
            v.extend(bytes(r, 15 * n));
            v
        }),
        (10, |r| bytes(r, 2)),
        (11, |r| bytes(r, 2)),
        (12, |r| bytes(r, 7)),
        (19, |r| bytes(r, 1)),
        (20, |r| bytes(r, 8)),
        (21, |r| bytes(r, 1)),
        (22, |r| bytes(r, 6)),
        (23, |r| bytes(r, 2)),
        (24, |r| bytes(r, 1)),
        (25, |r| {
            let n = r.random_range(0..3usize);
            let mut v = vec![n as u8];
            v.extend(bytes(r, 8 * n));
            v
        }),
    ];
    for (index, f) in raw {
        if r.random_bool(0.5) {
            other.push(RawSubfield { index, data: f(r) });
        }
    }
    AircraftDerivedData {
        adr: some(r, |r| bits(r, 24) as u32),
        id: some(r, |r| Callsign(bits(r, 48))),
        mhg: some(r, |r| r.random()),
        ias: some(r, |r| AirSpeed {
            im: r.random(),
            value: bits(r, 15) as u16,
        }),
        tas: some(r, |r| r.random()),
        sal: some(r, |r| SelectedAltitude {
            sas: r.random(),
            src: bits(r, 2) as u8,
            alt: signed(r, 13) as i16,
        }),
        fss: some(r, |r| FinalSelectedAltitude {
            mv: r.random(),
            ah: r.random(),
            am: r.random(),
            alt: signed(r, 13) as i16,
        }),
        bvr: some(r, |r| r.random()),
        gvr: some(r, |r| r.random()),
        ran: some(r, |r| r.random()),
        tar: some(r, |r| TrackAngleRate {
            ti: bits(r, 2) as u8,
            rot: signed(r, 7) as i8,
        }),
        tan: some(r, |r| r.random()),
        gs: some(r, |r| r.random()),
        iar: some(r, |r| r.random()),
        mac: some(r, |r| r.random()),
        bps: some(r, |r| bits(r, 12) as u16),
        other,
    }
}

/// A random datagram: 1 to 3 blocks of the given category, 1 to 5 records each.
pub fn datagram(r: &mut StdRng, category: u8) -> Vec<Block> {
    let blocks = r.random_range(1..=3);
    (0..blocks)
        .map(|_| {
            let n = r.random_range(1..=5);
            match category {
                34 => Block::Cat034((0..n).map(|_| cat034(r)).collect()),
                48 => Block::Cat048((0..n).map(|_| cat048(r)).collect()),
                _ => Block::Cat062((0..n).map(|_| cat062(r)).collect()),
            }
        })
        .collect()
}
