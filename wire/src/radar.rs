//! Radar identities: the set of radars a consumer accepts plots from.

/// A radar's id as configured in the scenario or deployment file (1..=65535; 0 is never valid).
pub type RadarId = u16;

/// Upper bound on radars in one deployment; fixes the size of per-radar arrays on the wire.
pub const MAX_RADARS: usize = 16;

/// The radars a process knows. A plot or correction from any other id is rejected.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RadarSet {
    ids: Vec<RadarId>,
}

impl RadarSet {
    /// Builds the set; ids must be non-zero and unique (the scenario parser guarantees it,
    /// duplicates here are simply collapsed).
    pub fn new(ids: impl IntoIterator<Item = RadarId>) -> Self {
        let mut ids: Vec<RadarId> = ids.into_iter().filter(|&id| id != 0).collect();
        ids.sort_unstable();
        ids.dedup();
        Self { ids }
    }
    pub fn contains(&self, id: RadarId) -> bool {
        self.ids.binary_search(&id).is_ok()
    }
    /// Position of `id` in the sorted set: a dense index for per-radar arrays.
    pub fn index_of(&self, id: RadarId) -> Option<usize> {
        self.ids.binary_search(&id).ok()
    }
    pub fn ids(&self) -> &[RadarId] {
        &self.ids
    }
    pub fn len(&self) -> usize {
        self.ids.len()
    }
    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }
}

/// What a consumer (calibrator, integrator) knows of a radar: where it stands and
/// how well it measures. Comes from the scenario file or the deployment file;
/// never travels through shared memory.
#[derive(Debug, Clone, PartialEq)]
pub struct RadarSite {
    pub id: RadarId,
    pub name: String,
    /// WGS-84 geodetic latitude / longitude of the antenna, degrees; height above the ellipsoid, metres.
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    /// 1σ random errors of the radar's measurements.
    pub sigma_range_m: f64,
    pub sigma_azimuth_rad: f64,
    /// Antenna rotation period, seconds.
    pub scan_period_s: f64,
    /// Instrumented range, metres.
    pub max_range_m: f64,
}

/// The tangent point of the system plane (stereographic), WGS-84.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SystemOrigin {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
}
