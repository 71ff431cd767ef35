//! The one angle type that wraps: azimuth clockwise from north.

use std::f64::consts::{PI, TAU};
use std::fmt;
use std::ops::{Add, AddAssign, Sub, SubAssign};

/// Azimuth clockwise from north, always in [0, 2π). Arithmetic wraps.
///
/// Construct it only through [`Azimuth::from_radians`] / [`Azimuth::from_degrees`] (which wrap),
/// so the invariant holds for every finite input. A NaN input stays NaN (NaN-safe, never a panic);
/// an infinite input becomes NaN, since it has no direction.
///
/// Adding or subtracting radians (`az + 0.1`, `az - 0.1`) wraps and gives an `Azimuth`; the
/// difference of two azimuths is [`Azimuth::signed_diff_rad`], a plain angle in (−π, π].
/// The derived ordering compares the wrapped values (so 359° > 1°); use `signed_diff_rad` for
/// "which side of" questions.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default)]
pub struct Azimuth(f64);

impl Azimuth {
    /// North.
    pub const NORTH: Azimuth = Azimuth(0.0);

    /// Wraps any finite value into [0, 2π).
    pub fn from_radians(rad: f64) -> Self {
        let mut r = rad.rem_euclid(TAU);
        // rem_euclid of a tiny negative value rounds to exactly 2π, which is outside the range.
        if r >= TAU {
            r = 0.0;
        }
        // + 0.0 turns −0.0 into +0.0 so the sign bit never leaks out.
        Azimuth(r + 0.0)
    }

    /// Wraps any finite value into [0°, 360°).
    pub fn from_degrees(deg: f64) -> Self {
        // Wrap in degrees first so whole turns are removed exactly (e.g. 720° + x).
        Self::from_radians(deg.rem_euclid(360.0).to_radians())
    }

    /// The azimuth in [0, 2π).
    pub fn radians(self) -> f64 {
        self.0
    }

    /// The azimuth in [0°, 360°).
    pub fn degrees(self) -> f64 {
        let d = self.0.to_degrees();
        // to_degrees of a value just below 2π can round up to 360.
        if d >= 360.0 {
            0.0
        } else {
            d
        }
    }

    /// self − other wrapped to (−π, π]: how far clockwise `self` lies from `other`.
    pub fn signed_diff_rad(self, other: Azimuth) -> f64 {
        // Both in [0, 2π), so the raw difference is in (−2π, 2π): one turn fixes it.
        let d = self.0 - other.0;
        if d > PI {
            d - TAU
        } else if d <= -PI {
            d + TAU
        } else {
            d
        }
    }

    /// This azimuth turned clockwise by `delta_rad` (anticlockwise when negative), wrapped.
    pub fn offset_rad(self, delta_rad: f64) -> Azimuth {
        Self::from_radians(self.0 + delta_rad)
    }

    /// True unless the azimuth is NaN.
    pub fn is_finite(self) -> bool {
        self.0.is_finite()
    }
}

impl Add<f64> for Azimuth {
    type Output = Azimuth;
    /// Turn clockwise by `rhs` radians, wrapped (same as [`Azimuth::offset_rad`]).
    fn add(self, rhs: f64) -> Azimuth {
        self.offset_rad(rhs)
    }
}

impl Sub<f64> for Azimuth {
    type Output = Azimuth;
    /// Turn anticlockwise by `rhs` radians, wrapped.
    fn sub(self, rhs: f64) -> Azimuth {
        self.offset_rad(-rhs)
    }
}

impl AddAssign<f64> for Azimuth {
    fn add_assign(&mut self, rhs: f64) {
        *self = self.offset_rad(rhs);
    }
}

impl SubAssign<f64> for Azimuth {
    fn sub_assign(&mut self, rhs: f64) {
        *self = self.offset_rad(-rhs);
    }
}

impl fmt::Display for Azimuth {
    /// Degrees, e.g. `123.456°` (precision from the formatter, default 3 decimals).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let prec = f.precision().unwrap_or(3);
        write!(f, "{:.*}°", prec, self.degrees())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn wraps_into_zero_to_two_pi() {
        assert!(close(Azimuth::from_radians(-0.1).radians(), TAU - 0.1));
        assert!(close(Azimuth::from_radians(7.0).radians(), 7.0 - TAU));
        assert!(close(
            Azimuth::from_radians(-7.0).radians(),
            2.0 * TAU - 7.0
        ));
        assert_eq!(Azimuth::from_radians(TAU).radians(), 0.0);
        // 1e6 turns: the input itself carries ~1e-9 rad of rounding.
        assert!((Azimuth::from_radians(1e6 * TAU + 0.25).radians() - 0.25).abs() < 1e-8);
        // Rounds to exactly 2π inside rem_euclid; must come out as 0, not 2π.
        assert_eq!(Azimuth::from_radians(-1e-20).radians(), 0.0);
        let z = Azimuth::from_radians(-0.0).radians();
        assert!(z == 0.0 && z.is_sign_positive());
        assert!(close(Azimuth::from_degrees(-90.0).degrees(), 270.0));
        assert!(close(Azimuth::from_degrees(720.5).degrees(), 0.5));
        assert!(close(Azimuth::from_degrees(360.0).degrees(), 0.0));
        assert_eq!(Azimuth::from_degrees(-1e-300).degrees(), 0.0);
        assert!(Azimuth::from_degrees(-1e-13).degrees() < 360.0);
        assert_eq!(Azimuth::default(), Azimuth::NORTH);
    }

    #[test]
    fn signed_diff_across_north() {
        let a = Azimuth::from_degrees(1.0);
        let b = Azimuth::from_degrees(359.0);
        assert!(close(a.signed_diff_rad(b), 2f64.to_radians()));
        assert!(close(b.signed_diff_rad(a), -2f64.to_radians()));
        assert_eq!(a.signed_diff_rad(a), 0.0);
        // Exactly opposite: the half-open range gives +π both ways.
        let n = Azimuth::from_radians(0.0);
        let s = Azimuth::from_radians(PI);
        assert_eq!(s.signed_diff_rad(n), PI);
        assert_eq!(n.signed_diff_rad(s), PI);
        assert!(close(
            Azimuth::from_degrees(90.0).signed_diff_rad(Azimuth::from_degrees(300.0)),
            150f64.to_radians()
        ));
    }

    #[test]
    fn offsets_wrap() {
        let a = Azimuth::from_degrees(359.5);
        assert!(close(a.offset_rad(1f64.to_radians()).degrees(), 0.5));
        assert!(close((a + 1f64.to_radians()).degrees(), 0.5));
        let b = Azimuth::from_degrees(0.5);
        assert!(close((b - 1f64.to_radians()).degrees(), 359.5));
        let mut c = b;
        c -= 1f64.to_radians();
        c += 3f64.to_radians();
        assert!(close(c.degrees(), 2.5));
        assert_eq!(format!("{}", Azimuth::from_degrees(12.5)), "12.500°");
        assert_eq!(format!("{:.1}", Azimuth::from_degrees(-12.5)), "347.5°");
    }

    #[test]
    fn nan_and_infinity_do_not_panic() {
        assert!(Azimuth::from_radians(f64::NAN).radians().is_nan());
        assert!(Azimuth::from_radians(f64::INFINITY).radians().is_nan());
        assert!(Azimuth::from_degrees(f64::NEG_INFINITY).degrees().is_nan());
        let a = Azimuth::from_degrees(10.0);
        assert!(a.offset_rad(f64::NAN).radians().is_nan());
        assert!(a.signed_diff_rad(Azimuth::from_radians(f64::NAN)).is_nan());
        assert!(!Azimuth::from_radians(f64::NAN).is_finite());
    }
}
