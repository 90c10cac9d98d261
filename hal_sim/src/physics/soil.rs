//! Soil parameters and the wheel–ground force law of the physics core.
//!
//! The force law is a regularised, saturating slip model (brush-like, one
//! isotropic saturation for the combined slip vector) plus a rolling
//! resistance that is nonlinear in load (Bekker compaction: sinkage grows with
//! load, so the resistance coefficient grows with `N^e`), speed (bulldozing)
//! and slip (slip sinkage). The soil is specified by the *body-level* slip it
//! produces at a reference condition, i.e. by slip parameters in the sense of
//! Eq. (4.2) (p1, p2, p3), and [`Soil::from_spec`] solves for the physical
//! stiffnesses so that the linearisation of the simulated slip at that
//! reference condition equals the linear model. Away from it (other loads,
//! speeds, slopes near the friction limit) the simulated slip departs from
//! (4.2), which is the point of the simulator (§4.1.5, §4.2).

use std::fmt;

/// A soil as written in a terrain description: the body-level slip parameters
/// it produces at the reference condition, plus its nonlinearities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilSpec {
    /// Peak traction coefficient μ_max (Mohr–Coulomb `c/p + tan φ`), –.
    pub peak_friction: f64,
    /// Slope-dependent longitudinal slip at the reference, p1 of Eq. (4.2), –.
    pub slope_slip: f64,
    /// Constant longitudinal slip (compaction + bulldozing), p2 of Eq. (4.2), –.
    pub rolling_slip: f64,
    /// Slope-dependent lateral slip, p3 of Eq. (4.2), –.
    pub lateral_slip: f64,
    /// Exponent e of the load dependence of the rolling-resistance coefficient,
    /// `(N/N_ref)^e`; Bekker compaction with sinkage exponent n gives e = 1/(2n+1).
    pub load_exponent: f64,
    /// Bulldozing speed coefficient c_v, s²/m²: resistance ∝ (1 + c_v v²).
    pub speed_coefficient: f64,
    /// Slip-sinkage coefficient k_ss: resistance ∝ (1 + k_ss |s|).
    pub slip_sinkage: f64,
}

impl SoilSpec {
    /// Table 4.1 (p1 = 0.6367, p2 = 0.1089, p3 = 0.2465) on a gravel-like soil
    /// with placeholder nonlinearities: μ_max = 0.8 (sharp-edged volcanic
    /// gravel, internal friction angle ≈ 38°), e = 1/3 (n = 1), c_v = 1 s²/m²,
    /// k_ss = 0.5.
    pub fn table_4_1() -> Self {
        Self {
            peak_friction: 0.8,
            slope_slip: 0.6367,
            rolling_slip: 0.1089,
            lateral_slip: 0.2465,
            load_exponent: 1.0 / 3.0,
            speed_coefficient: 1.0,
            slip_sinkage: 0.5,
        }
    }
}

/// Why a soil specification cannot be realised by the force law.
#[derive(Debug, Clone, PartialEq)]
pub struct SoilError(pub String);

impl fmt::Display for SoilError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for SoilError {}

/// Reference condition at which a [`SoilSpec`] is calibrated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoilReference {
    /// Static wheel load, N (LRU: 42 kg · g / 4).
    pub wheel_load: f64,
    /// Driving speed, m/s.
    pub speed: f64,
}

impl Default for SoilReference {
    fn default() -> Self {
        Self {
            wheel_load: 42.0 * etna_model::STANDARD_GRAVITY / 4.0,
            speed: 0.2,
        }
    }
}

/// Physical soil parameters used by the force law (derived from a [`SoilSpec`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Soil {
    /// μ_max, –.
    pub peak_friction: f64,
    /// Longitudinal slip stiffness dμ/ds at s = 0, –.
    pub slip_stiffness: f64,
    /// Lateral slip stiffness dμ/d(tan α) at α = 0, –.
    pub lateral_stiffness: f64,
    /// Rolling-resistance coefficient at the reference load and speed and zero slip, –.
    pub rolling_resistance: f64,
    /// See [`SoilSpec::load_exponent`].
    pub load_exponent: f64,
    /// See [`SoilSpec::speed_coefficient`].
    pub speed_coefficient: f64,
    /// See [`SoilSpec::slip_sinkage`].
    pub slip_sinkage: f64,
    /// Reference wheel load, N.
    pub reference_load: f64,
    /// Reference speed, m/s.
    pub reference_speed: f64,
}

/// Traction coefficient of the saturating slip law, μ(σ) = μ_max tanh(σ/μ_max).
fn saturate(peak: f64, linear: f64) -> f64 {
    peak * (linear / peak).tanh()
}

impl Soil {
    /// A frictionless ground (no traction, no rolling resistance), for passivity checks.
    pub fn frictionless() -> Self {
        Self {
            peak_friction: 0.0,
            slip_stiffness: 0.0,
            lateral_stiffness: 0.0,
            rolling_resistance: 0.0,
            load_exponent: 0.0,
            speed_coefficient: 0.0,
            slip_sinkage: 0.0,
            reference_load: 1.0,
            reference_speed: 1.0,
        }
    }

    /// Calibrates the force law to a slip specification.
    ///
    /// Straight driving on a plane of slope angle γ (uphill positive) at the
    /// reference load and speed: all wheels run at one slip s and the steady
    /// state is μ(s) = c(s) + tan γ, with μ(s) = μ_max tanh(k_s s/μ_max) and
    /// c(s) = c_0 (1 + k_ss s). Eq. (4.2) says s = p2 + p1 tan γ for small γ, so
    /// μ(p2) = c(p2) and μ'(p2) − c'(p2) = 1/p1; with u = k_s p2/μ_max that is
    /// one equation in u, solved by bisection on the rising branch of
    /// u sech² u. Side slip on a cross slope γ: μ_y = k_α tan α = tan γ, and
    /// (4.2) gives tan α = p3 tan γ, so k_α = 1/p3 (before the combined-slip
    /// saturation, which is part of the nonlinearity).
    pub fn from_spec(spec: &SoilSpec, reference: SoilReference) -> Result<Self, SoilError> {
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(SoilError(format!(
                    "`{name}` must be finite and > 0, got {v}"
                )))
            }
        };
        let non_negative = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(v)
            } else {
                Err(SoilError(format!(
                    "`{name}` must be finite and ≥ 0, got {v}"
                )))
            }
        };
        let mu = positive("peak_friction", spec.peak_friction)?;
        let p1 = positive("slope_slip", spec.slope_slip)?;
        let p2 = positive("rolling_slip", spec.rolling_slip)?;
        let p3 = positive("lateral_slip", spec.lateral_slip)?;
        let kss = non_negative("slip_sinkage", spec.slip_sinkage)?;
        non_negative("load_exponent", spec.load_exponent)?;
        non_negative("speed_coefficient", spec.speed_coefficient)?;
        if p2 >= 1.0 {
            return Err(SoilError(format!("`rolling_slip` must be < 1, got {p2}")));
        }
        // g(u) = (μ/p2) u sech²u − μ tanh u · kss/(1 + kss p2) − 1/p1, rising on [0, u*].
        let g = |u: f64| {
            let sech2 = 1.0 / u.cosh().powi(2);
            mu / p2 * u * sech2 - mu * u.tanh() * kss / (1.0 + kss * p2) - 1.0 / p1
        };
        // u sech²u peaks at u ≈ 0.7717; beyond it the slip curve is past its knee.
        let (mut lo, mut hi) = (0.0_f64, 0.7717_f64);
        if g(hi) < 0.0 {
            return Err(SoilError(format!(
                "`peak_friction` = {mu} is too low for slope_slip = {p1}, rolling_slip = {p2}: \
                 the traction curve cannot be that stiff at the rolling slip"
            )));
        }
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if g(mid) < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let u = 0.5 * (lo + hi);
        let slip_stiffness = u * mu / p2;
        let rolling_resistance = mu * u.tanh() / (1.0 + kss * p2);
        Ok(Self {
            peak_friction: mu,
            slip_stiffness,
            lateral_stiffness: 1.0 / p3,
            rolling_resistance,
            load_exponent: spec.load_exponent,
            speed_coefficient: spec.speed_coefficient,
            slip_sinkage: kss,
            reference_load: positive("reference wheel load", reference.wheel_load)?,
            reference_speed: non_negative("reference speed", reference.speed)?,
        })
    }

    /// Traction coefficient of the combined slip (σ_x longitudinal, σ_y lateral),
    /// saturated isotropically: returns (μ_x, μ_y) with |μ| ≤ μ_max.
    pub fn traction(&self, sigma_x: f64, sigma_y: f64) -> (f64, f64) {
        let fx = self.slip_stiffness * sigma_x;
        let fy = self.lateral_stiffness * sigma_y;
        let lin = fx.hypot(fy);
        if lin < 1e-12 || self.peak_friction <= 0.0 {
            return (0.0, 0.0);
        }
        let scale = saturate(self.peak_friction, lin) / lin;
        (fx * scale, fy * scale)
    }

    /// Rolling-resistance coefficient c(N, v, s) (compaction ∝ N^e, bulldozing ∝ 1 + c_v v²,
    /// slip sinkage ∝ 1 + k_ss |s|), normalised to [`Soil::rolling_resistance`] at the reference.
    pub fn rolling_coefficient(&self, load: f64, speed: f64, slip: f64) -> f64 {
        if self.rolling_resistance <= 0.0 || load <= 0.0 {
            return 0.0;
        }
        let load_factor = (load / self.reference_load).powf(self.load_exponent);
        let v_ref = self.reference_speed;
        let speed_factor = (1.0 + self.speed_coefficient * speed * speed)
            / (1.0 + self.speed_coefficient * v_ref * v_ref);
        self.rolling_resistance
            * load_factor
            * speed_factor
            * (1.0 + self.slip_sinkage * slip.abs())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steady straight-line slip on a plane of slope tan γ at the reference, by bisection
    /// on μ(s) − c(s) − tan γ (independent of the calibration algebra).
    fn steady_slip(soil: &Soil, tan_gamma: f64) -> f64 {
        let n = soil.reference_load;
        let v = soil.reference_speed;
        let (mut lo, mut hi) = (-0.9, 0.99);
        for _ in 0..100 {
            let s = 0.5 * (lo + hi);
            let r = soil.traction(s, 0.0).0 - soil.rolling_coefficient(n, v, s) - tan_gamma;
            if r < 0.0 {
                lo = s;
            } else {
                hi = s;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn calibration_reproduces_p2_and_p1_at_the_reference() {
        let spec = SoilSpec::table_4_1();
        let soil = Soil::from_spec(&spec, SoilReference::default()).unwrap();
        let s0 = steady_slip(&soil, 0.0);
        assert!((s0 - spec.rolling_slip).abs() < 1e-9, "flat slip {s0}");
        let h = 1e-4;
        let ds = (steady_slip(&soil, h) - steady_slip(&soil, -h)) / (2.0 * h);
        assert!((ds - spec.slope_slip).abs() < 1e-4, "d s / d tan γ = {ds}");
        // The law is nonlinear: at 15° uphill the slip exceeds the linear prediction.
        let t = 15f64.to_radians().tan();
        let s15 = steady_slip(&soil, t);
        let lin = spec.rolling_slip + spec.slope_slip * t;
        assert!(s15 > lin * 1.02, "15° slip {s15} vs linear {lin}");
    }

    #[test]
    fn traction_saturates_and_opposes_sliding() {
        let soil = Soil::from_spec(&SoilSpec::table_4_1(), SoilReference::default()).unwrap();
        let (mx, my) = soil.traction(5.0, -5.0);
        assert!((mx.hypot(my) - soil.peak_friction).abs() < 1e-6);
        assert!(mx > 0.0 && my < 0.0);
        assert_eq!(soil.traction(0.0, 0.0), (0.0, 0.0));
    }

    #[test]
    fn too_low_friction_is_refused() {
        let spec = SoilSpec {
            peak_friction: 0.1,
            ..SoilSpec::table_4_1()
        };
        let err = Soil::from_spec(&spec, SoilReference::default()).unwrap_err();
        assert!(err.0.contains("peak_friction"), "{err}");
    }
}
