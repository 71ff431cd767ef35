//! Pressure altitude → geometric height: what a Mode C (or Mode S) altitude means on the earth.
//!
//! An aircraft's reported altitude is its **pressure altitude** H: the height at which the
//! ICAO standard atmosphere (ISA, ICAO Doc 7488) has the static pressure the aircraft
//! measures, referred to 1013.25 hPa. It is a geometric height only in the standard
//! atmosphere. The joint estimator needs the geometric height (a slant range is a geometric
//! distance), and so does the integrator placing a plot (a slant range meets a height), so
//! both convert H with this one model (the calibrator estimates ΔT and a height offset, the
//! correction table carries them, docs/architecture.md) under an atmosphere that differs from ISA by a constant
//! temperature deviation ΔT (the "ISA + ΔT" of flight planning) at every pressure level.
//!
//! # Model ([`Atmosphere::height_above_ellipsoid_m`])
//! Hydrostatic balance dZ = −(R T / g₀) d ln p, with Z geopotential height. Between two
//! pressure levels the layer thickness is proportional to its temperature, so at the level
//! of pressure altitude H (the same pressure as ISA height H):
//!
//!   dZ/dH = T(H)/T_ISA(H) = 1 + ΔT/T_ISA(H)  ⇒  Z(H) = H + ΔT · I(H),  I(H) = ∫₀^H dH′/T_ISA(H′),
//!
//! with T_ISA piecewise linear in geopotential height (layers of the ISA table below, each
//! I in closed form: ln(T/T_b)/L with lapse rate L, or ΔH/T_b in isothermal layers).
//! Geopotential → geometric (the ISA's own earth radius r₀ = 6 356 766 m):
//! h_MSL = r₀ Z/(r₀ − Z). Height above the WGS-84 ellipsoid: h = h_MSL + N, N the geoid
//! height (geoid above the ellipsoid) of the area. The sensitivity used for the height
//! prior's uncertainty is ∂h/∂ΔT = I(H) · r₀²/(r₀ − Z)².
//!
//! Figures: ISA + 10 K at FL100 (3048 m) raises the aircraft by 110 m, at FL350 (10 668 m)
//! by 425 m; geometric and geopotential heights differ by 18 m at FL350.
//!
//! Not modelled (the estimator's height prior σ covers them): a sea-level pressure other than
//! 1013.25 hPa (≈ 8.3 m per hPa near the ground), a temperature deviation that varies with
//! height or place, humidity, the altimeter's own errors and the report's 25–100 ft
//! quantisation. Above the ISA table (84 852 m geopotential) the top layer is extended.

/// ISA layers: (base geopotential height m, base temperature K, lapse rate K/m).
const ISA_LAYERS: [(f64, f64, f64); 7] = [
    (0.0, 288.15, -0.0065),
    (11_000.0, 216.65, 0.0),
    (20_000.0, 216.65, 0.001),
    (32_000.0, 228.65, 0.0028),
    (47_000.0, 270.65, 0.0),
    (51_000.0, 270.65, -0.0028),
    (71_000.0, 214.65, -0.002),
];

/// The earth radius the ISA uses between geopotential and geometric height, metres.
pub const ISA_EARTH_RADIUS_M: f64 = 6_356_766.0;

/// ISA temperature at geopotential height `h_m` (the first layer extends below sea level,
/// the last above its top), kelvin.
pub fn isa_temperature_k(h_m: f64) -> f64 {
    let (hb, tb, l) = layer_of(h_m);
    tb + l * (h_m - hb)
}

fn layer_of(h_m: f64) -> (f64, f64, f64) {
    ISA_LAYERS
        .iter()
        .rev()
        .find(|l| h_m >= l.0)
        .copied()
        .unwrap_or(ISA_LAYERS[0])
}

/// I(H) = ∫₀^H dH′/T_ISA(H′), metres per kelvin (negative below sea level).
pub fn inverse_temperature_integral_m_per_k(pressure_altitude_m: f64) -> f64 {
    let segment = |from: f64, to: f64, (hb, tb, l): (f64, f64, f64)| {
        if l == 0.0 {
            (to - from) / tb
        } else {
            ((tb + l * (to - hb)) / (tb + l * (from - hb))).ln() / l
        }
    };
    let h = pressure_altitude_m;
    if !h.is_finite() {
        return f64::NAN;
    }
    if h <= 0.0 {
        return segment(0.0, h, ISA_LAYERS[0]);
    }
    let mut sum = 0.0;
    for (k, layer) in ISA_LAYERS.iter().enumerate() {
        let top = ISA_LAYERS.get(k + 1).map_or(f64::INFINITY, |next| next.0);
        if h <= layer.0 {
            break;
        }
        sum += segment(layer.0, h.min(top), *layer);
    }
    sum
}

/// The atmosphere the pressure altitudes are converted under (module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Atmosphere {
    /// Temperature minus ISA temperature at every pressure level, kelvin (ISA + ΔT).
    pub isa_deviation_k: f64,
    /// Geoid height N (geoid above the WGS-84 ellipsoid) of the area, metres.
    pub geoid_height_m: f64,
}

impl Default for Atmosphere {
    /// The standard atmosphere on the ellipsoid (ΔT = 0, N = 0).
    fn default() -> Self {
        Self {
            isa_deviation_k: 0.0,
            geoid_height_m: 0.0,
        }
    }
}

impl Atmosphere {
    /// Geopotential height of the pressure level, metres above mean sea level: Z = H + ΔT·I(H).
    pub fn geopotential_height_m(&self, pressure_altitude_m: f64) -> f64 {
        pressure_altitude_m
            + self.isa_deviation_k * inverse_temperature_integral_m_per_k(pressure_altitude_m)
    }

    /// Geometric height above the WGS-84 ellipsoid of an aircraft at pressure altitude
    /// `pressure_altitude_m`: r₀ Z/(r₀ − Z) + N. NaN for a non-finite input.
    pub fn height_above_ellipsoid_m(&self, pressure_altitude_m: f64) -> f64 {
        let z = self.geopotential_height_m(pressure_altitude_m);
        ISA_EARTH_RADIUS_M * z / (ISA_EARTH_RADIUS_M - z) + self.geoid_height_m
    }

    /// ∂h/∂ΔT at this pressure altitude, metres per kelvin: how far a wrong ISA deviation
    /// moves the converted height.
    pub fn height_per_kelvin_m(&self, pressure_altitude_m: f64) -> f64 {
        let z = self.geopotential_height_m(pressure_altitude_m);
        let d = ISA_EARTH_RADIUS_M - z;
        inverse_temperature_integral_m_per_k(pressure_altitude_m)
            * ISA_EARTH_RADIUS_M
            * ISA_EARTH_RADIUS_M
            / (d * d)
    }

    /// σ of [`Atmosphere::height_above_ellipsoid_m`] when ΔT is known to σ_ΔT and the height
    /// offset (N, or whatever the conversion adds at every level) to σ_N, with σ₀ what this
    /// model leaves out (the aircraft's own altimeter error, quantisation, local pressure):
    ///
    ///   σ_h = √((∂h/∂ΔT · σ_ΔT)² + σ_N² + σ₀²)
    ///
    /// NaN for a non-finite pressure altitude.
    pub fn height_sigma_m(
        &self,
        pressure_altitude_m: f64,
        isa_deviation_sigma_k: f64,
        offset_sigma_m: f64,
        floor_sigma_m: f64,
    ) -> f64 {
        let per_k = self.height_per_kelvin_m(pressure_altitude_m);
        (per_k * isa_deviation_sigma_k)
            .hypot(offset_sigma_m)
            .hypot(floor_sigma_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FT: f64 = 0.3048;

    /// Independent of the closed form: the midpoint rule on dZ/dH = 1 + ΔT/T_ISA(H).
    fn numeric_geopotential(h: f64, dt: f64) -> f64 {
        let steps = 200_000;
        let dh = h / steps as f64;
        (0..steps)
            .map(|k| (1.0 + dt / isa_temperature_k((k as f64 + 0.5) * dh)) * dh)
            .sum()
    }

    #[test]
    fn the_standard_atmosphere_changes_only_geopotential_to_geometric() {
        let a = Atmosphere::default();
        assert_eq!(a.geopotential_height_m(10_000.0), 10_000.0);
        assert_eq!(a.height_above_ellipsoid_m(0.0), 0.0);
        // r₀ Z/(r₀ − Z) at 11 km geopotential: 11 019.07 m geometric.
        assert!((a.height_above_ellipsoid_m(11_000.0) - 11_019.07).abs() < 0.01);
        // FL350: 18 m between geopotential and geometric.
        let fl350 = 35_000.0 * FT;
        assert!((a.height_above_ellipsoid_m(fl350) - fl350 - 17.9).abs() < 0.1);
    }

    #[test]
    fn isa_temperatures_match_the_table() {
        assert_eq!(isa_temperature_k(0.0), 288.15);
        assert!((isa_temperature_k(11_000.0) - 216.65).abs() < 1e-9);
        assert!((isa_temperature_k(5_000.0) - 255.65).abs() < 1e-9);
        assert!((isa_temperature_k(15_000.0) - 216.65).abs() < 1e-9);
        assert!((isa_temperature_k(32_000.0) - 228.65).abs() < 1e-9);
        assert!((isa_temperature_k(-500.0) - 291.4).abs() < 1e-9);
    }

    #[test]
    fn a_warm_atmosphere_lifts_the_aircraft_by_the_thickness_ratio() {
        let warm = Atmosphere {
            isa_deviation_k: 10.0,
            geoid_height_m: 0.0,
        };
        // Troposphere by hand: (1/0.0065) ln(288.15/255.65) = 18.41 m/K at 5000 m.
        let got = warm.geopotential_height_m(5_000.0) - 5_000.0;
        assert!((got - 184.1).abs() < 0.1, "{got}");
        // Across layer boundaries, against the numeric integral.
        for h in [
            3_048.0, 10_668.0, 11_000.0, 15_000.0, 25_000.0, 40_000.0, 50_000.0,
        ] {
            for dt in [-20.0, -5.0, 10.0, 25.0] {
                let a = Atmosphere {
                    isa_deviation_k: dt,
                    geoid_height_m: 0.0,
                };
                let want = numeric_geopotential(h, dt);
                assert!((a.geopotential_height_m(h) - want).abs() < 1e-3, "{h} {dt}");
            }
        }
        // The module's figures: ISA + 10 at FL100 and FL350.
        let fl100 = warm.height_above_ellipsoid_m(10_000.0 * FT)
            - Atmosphere::default().height_above_ellipsoid_m(10_000.0 * FT);
        let fl350 = warm.height_above_ellipsoid_m(35_000.0 * FT)
            - Atmosphere::default().height_above_ellipsoid_m(35_000.0 * FT);
        assert!((fl100 - 110.0).abs() < 1.0, "{fl100}");
        assert!((fl350 - 425.0).abs() < 1.0, "{fl350}");
        // Below sea level the cold column is thinner the same way.
        let cold = Atmosphere {
            isa_deviation_k: -10.0,
            geoid_height_m: 0.0,
        };
        assert!(cold.geopotential_height_m(-300.0) > -300.0);
    }

    #[test]
    fn the_geoid_height_adds_and_the_sensitivity_is_the_derivative() {
        let a = Atmosphere {
            isa_deviation_k: 7.0,
            geoid_height_m: 47.0,
        };
        let b = Atmosphere {
            isa_deviation_k: 7.0,
            geoid_height_m: 0.0,
        };
        assert!(
            (a.height_above_ellipsoid_m(9_000.0) - b.height_above_ellipsoid_m(9_000.0) - 47.0)
                .abs()
                < 1e-9
        );
        for h in [1_000.0, 9_000.0, 12_500.0, 30_000.0] {
            let up = Atmosphere {
                isa_deviation_k: 7.001,
                ..a
            }
            .height_above_ellipsoid_m(h);
            let down = Atmosphere {
                isa_deviation_k: 6.999,
                ..a
            }
            .height_above_ellipsoid_m(h);
            let numeric = (up - down) / 0.002;
            assert!(
                (a.height_per_kelvin_m(h) - numeric).abs() < 1e-4 * numeric,
                "{h}"
            );
        }
    }

    #[test]
    fn the_height_sigma_adds_its_three_parts_in_quadrature() {
        let a = Atmosphere {
            isa_deviation_k: 15.0,
            geoid_height_m: 40.0,
        };
        let fl350 = 35_000.0 * FT;
        // ≈ 42.5 m/K at FL350 (the module's 425 m for 10 K).
        let per_k = a.height_per_kelvin_m(fl350);
        assert!((per_k - 42.5).abs() < 0.2, "{per_k}");
        let s = a.height_sigma_m(fl350, 0.5, 12.0, 30.0);
        let want = ((per_k * 0.5).powi(2) + 144.0 + 900.0).sqrt();
        assert!((s - want).abs() < 1e-9);
        assert_eq!(a.height_sigma_m(fl350, 0.0, 0.0, 30.0), 30.0);
        assert!(a.height_sigma_m(f64::NAN, 0.5, 12.0, 30.0).is_nan());
    }

    #[test]
    fn heights_increase_with_pressure_altitude_and_nan_stays_nan() {
        let a = Atmosphere {
            isa_deviation_k: -15.0,
            geoid_height_m: 10.0,
        };
        let mut last = f64::NEG_INFINITY;
        for k in -20..600 {
            let h = a.height_above_ellipsoid_m(f64::from(k) * 100.0);
            assert!(h > last);
            last = h;
        }
        assert!(a.height_above_ellipsoid_m(f64::NAN).is_nan());
    }
}
