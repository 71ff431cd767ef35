//! Geodesy for boresight: WGS-84 geodetic ⇄ ECEF, local east-north-up frames and the polar
//! (range, azimuth, elevation) view of a radar, slant ⇄ ground range, the stereographic system
//! plane (PROJ `sterea`), the wrapping [`Azimuth`] type, and pressure altitude → geometric
//! height ([`atmosphere`]).
//!
//! Everything is NaN-safe: nothing here panics, a NaN input gives NaN outputs, and the
//! fallible range conversions return [`GeoError`] instead.
//!
//! Conventions: angles in radians unless a name says `_deg`; lengths in metres; altitudes are
//! heights above the WGS-84 ellipsoid; azimuths clockwise from north in [0, 2π).

pub mod atmosphere;
mod azimuth;
mod frame;
mod polar;
mod stereographic;
mod wgs84;

pub use atmosphere::Atmosphere;
pub use azimuth::Azimuth;
pub use frame::{enu_from_polar, polar_from_enu, Enu, LocalFrame};
pub use polar::{ground_range_m, slant_range_m, GeoError, Polar};
pub use stereographic::{PlaneXy, SpherePoint, Stereographic};
pub use wgs84::{
    gaussian_radius_m, meridian_radius_m, prime_vertical_radius_m, Ecef, Geodetic, WGS84_A_M,
    WGS84_B_M, WGS84_E2, WGS84_F, WGS84_ONE_MINUS_E2,
};
