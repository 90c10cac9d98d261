//! Terrain: a smooth analytic height field (base plane, ramps, waves) with
//! soil regions, queried by horizontal position (x, y).
//!
//! The height field is a sum of C¹ features rather than a sampled grid so
//! that the gradient and curvature are defined everywhere: the platform's
//! quasi-static suspension (see `platform_body`) uses the height, gradient
//! and Hessian under each wheel, and the energy balance of the integrator
//! needs the curvature term exactly. Features:
//! * [`Ramp`]: a slope of angle γ starting at a foot line, with quadratic
//!   blends of width `transition` at foot and top (C¹);
//! * [`Wave`]: a plane wave `A cos(k·p + φ)` for rolling terrain.
//!
//! Soil: a default [`Soil`] and patches (rectangles, discs); the last patch
//! containing the point wins.

use super::soil::{Soil, SoilReference, SoilSpec};

/// Height, gradient and Hessian of the terrain at a point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TerrainSample {
    /// Height z, m.
    pub height: f64,
    /// (∂z/∂x, ∂z/∂y).
    pub gradient: [f64; 2],
    /// [[∂²z/∂x², ∂²z/∂x∂y], [∂²z/∂x∂y, ∂²z/∂y²]], 1/m.
    pub hessian: [[f64; 2]; 2],
}

impl TerrainSample {
    /// Unit surface normal (pointing up).
    pub fn normal(&self) -> [f64; 3] {
        let [gx, gy] = self.gradient;
        let n = (1.0 + gx * gx + gy * gy).sqrt();
        [-gx / n, -gy / n, 1.0 / n]
    }

    /// Slope angle of the surface, rad.
    pub fn slope_angle(&self) -> f64 {
        self.gradient[0].hypot(self.gradient[1]).atan()
    }
}

/// A planar slope rising along `direction` from the foot line through `start`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    /// A point on the foot line, m.
    pub start: [f64; 2],
    /// Unit uphill direction (horizontal).
    pub direction: [f64; 2],
    /// Slope angle γ, rad.
    pub slope: f64,
    /// Horizontal length of the sloped part, m (`f64::INFINITY`: no top).
    pub length: f64,
    /// Width of the quadratic blends at foot and top, m (> 0).
    pub transition: f64,
}

/// Smoothed ramp function max(d, 0) with a quadratic blend of width w: value, first, second derivative.
fn soft_relu(d: f64, w: f64) -> (f64, f64, f64) {
    let half = 0.5 * w;
    if d <= -half {
        (0.0, 0.0, 0.0)
    } else if d >= half {
        (d, 1.0, 0.0)
    } else {
        let t = d + half;
        (t * t / (2.0 * w), t / w, 1.0 / w)
    }
}

impl Ramp {
    fn add_to(&self, p: [f64; 2], out: &mut TerrainSample) {
        let [ux, uy] = self.direction;
        let d = (p[0] - self.start[0]) * ux + (p[1] - self.start[1]) * uy;
        let (mut f, mut df, mut ddf) = soft_relu(d, self.transition);
        if self.length.is_finite() {
            let (f2, df2, ddf2) = soft_relu(d - self.length, self.transition);
            f -= f2;
            df -= df2;
            ddf -= ddf2;
        }
        let t = self.slope.tan();
        out.height += t * f;
        out.gradient[0] += t * df * ux;
        out.gradient[1] += t * df * uy;
        out.hessian[0][0] += t * ddf * ux * ux;
        out.hessian[0][1] += t * ddf * ux * uy;
        out.hessian[1][0] += t * ddf * ux * uy;
        out.hessian[1][1] += t * ddf * uy * uy;
    }
}

/// A plane wave `amplitude · cos(k·p + phase)` with |k| = 2π/wavelength.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wave {
    /// Amplitude A, m.
    pub amplitude: f64,
    /// Wave vector k, rad/m.
    pub wave_vector: [f64; 2],
    /// Phase φ, rad.
    pub phase: f64,
}

impl Wave {
    /// A wave of `wavelength` travelling along `direction_rad`.
    pub fn new(amplitude: f64, wavelength: f64, direction_rad: f64, phase: f64) -> Self {
        let k = std::f64::consts::TAU / wavelength;
        Self {
            amplitude,
            wave_vector: [k * direction_rad.cos(), k * direction_rad.sin()],
            phase,
        }
    }

    /// Maximum slope magnitude A|k| this wave contributes.
    pub fn max_gradient(&self) -> f64 {
        self.amplitude * self.wave_vector[0].hypot(self.wave_vector[1])
    }

    fn add_to(&self, p: [f64; 2], out: &mut TerrainSample) {
        let [kx, ky] = self.wave_vector;
        let arg = kx * p[0] + ky * p[1] + self.phase;
        let (s, c) = arg.sin_cos();
        let a = self.amplitude;
        out.height += a * c;
        out.gradient[0] -= a * s * kx;
        out.gradient[1] -= a * s * ky;
        out.hessian[0][0] -= a * c * kx * kx;
        out.hessian[0][1] -= a * c * kx * ky;
        out.hessian[1][0] -= a * c * kx * ky;
        out.hessian[1][1] -= a * c * ky * ky;
    }
}

/// Where a soil patch applies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Region {
    /// x ∈ [x_min, x_max], y ∈ [y_min, y_max].
    Rect {
        /// [x_min, x_max, y_min, y_max], m.
        bounds: [f64; 4],
    },
    /// |p − centre| ≤ radius.
    Disc {
        /// Centre, m.
        centre: [f64; 2],
        /// Radius, m.
        radius: f64,
    },
}

impl Region {
    /// Whether (x, y) lies in the region.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        match *self {
            Region::Rect { bounds } => {
                p[0] >= bounds[0] && p[0] <= bounds[1] && p[1] >= bounds[2] && p[1] <= bounds[3]
            }
            Region::Disc { centre, radius } => (p[0] - centre[0]).hypot(p[1] - centre[1]) <= radius,
        }
    }
}

/// A region with its own soil.
#[derive(Debug, Clone, PartialEq)]
pub struct SoilPatch {
    /// Where.
    pub region: Region,
    /// Which soil.
    pub soil: Soil,
    /// Name for diagnostics.
    pub name: String,
}

/// Terrain: height field plus soil map. Immutable after construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Terrain {
    /// Name (for logs and diagnostics).
    pub name: String,
    /// Nominal map extent [x_min, x_max, y_min, y_max], m (queries outside are
    /// answered by the same analytic field; the extent is informational).
    pub bounds: [f64; 4],
    /// Base height, m.
    pub base_height: f64,
    /// Slopes.
    pub ramps: Vec<Ramp>,
    /// Rolling undulations.
    pub waves: Vec<Wave>,
    /// Soil where no patch applies.
    pub default_soil: Soil,
    /// Soil patches (last match wins).
    pub patches: Vec<SoilPatch>,
}

impl Terrain {
    /// A flat, homogeneous plane (tests, passivity checks).
    pub fn flat(soil: Soil) -> Self {
        Self {
            name: "flat".into(),
            bounds: [-1e3, 1e3, -1e3, 1e3],
            base_height: 0.0,
            ramps: Vec::new(),
            waves: Vec::new(),
            default_soil: soil,
            patches: Vec::new(),
        }
    }

    /// The planetary exploration lab (PEL) sandbox: 10 m × 5 m (x ∈ [0, 10],
    /// y ∈ [0, 5]), flat for x < 7 m and rising at 15° along +x over the rear
    /// 3 m (0.3 m blend at the foot). Soil: EAC-1A-like lunar simulant,
    /// specified by Table 4.1's slip parameters with μ_max = 0.75 (the
    /// calibration soil of the physics defaults; placeholder nonlinearities
    /// of [`SoilSpec::table_4_1`]).
    pub fn pel() -> Self {
        let spec = SoilSpec {
            peak_friction: 0.75,
            ..SoilSpec::table_4_1()
        };
        let soil = Soil::from_spec(&spec, SoilReference::default())
            .expect("built-in PEL soil is realisable");
        Self {
            name: "pel".into(),
            bounds: [0.0, 10.0, 0.0, 5.0],
            base_height: 0.0,
            ramps: vec![Ramp {
                start: [7.0, 0.0],
                direction: [1.0, 0.0],
                slope: 15f64.to_radians(),
                length: f64::INFINITY,
                transition: 0.3,
            }],
            waves: Vec::new(),
            default_soil: soil,
            patches: Vec::new(),
        }
    }

    /// A Mt. Etna-like test site: 60 m × 60 m (x, y ∈ [0, 60]) of loose volcanic
    /// gravel on a 3.4° mean incline with two undulations (0.92 m over 30 m,
    /// 0.15 m over 12 m, nearly perpendicular): rolling slopes up to 14.9°
    /// (the steepest point of the map, checked by a test), and a 10 m × 8 m patch of loosened soil around
    /// (20, 20) m. Per §4.1.3 the Table 4.1 calibration site was loosened
    /// (p2 = 0.1089 there) while elsewhere p2 ≈ 0.036 fits better (Fig. 4.6 a);
    /// the gravel is therefore specified with p2 = 0.036, the patch with 0.1089
    /// and a stronger load/slip nonlinearity.
    pub fn etna() -> Self {
        let reference = SoilReference::default();
        let gravel = SoilSpec {
            rolling_slip: 0.036,
            ..SoilSpec::table_4_1()
        };
        let loosened = SoilSpec {
            peak_friction: 0.7,
            load_exponent: 0.5,
            slip_sinkage: 1.0,
            ..SoilSpec::table_4_1()
        };
        let gravel = Soil::from_spec(&gravel, reference).expect("built-in gravel is realisable");
        let loosened =
            Soil::from_spec(&loosened, reference).expect("built-in loosened soil is realisable");
        Self {
            name: "etna".into(),
            bounds: [0.0, 60.0, 0.0, 60.0],
            base_height: 0.0,
            ramps: vec![Ramp {
                start: [0.0, 0.0],
                direction: [
                    std::f64::consts::FRAC_1_SQRT_2,
                    std::f64::consts::FRAC_1_SQRT_2,
                ],
                slope: 0.06f64.atan(),
                length: f64::INFINITY,
                transition: 1.0,
            }],
            waves: vec![
                Wave::new(0.92, 30.0, 0.3, 0.0),
                Wave::new(0.15, 12.0, 1.9, 1.0),
            ],
            default_soil: gravel,
            patches: vec![SoilPatch {
                region: Region::Rect {
                    bounds: [15.0, 25.0, 16.0, 24.0],
                },
                soil: loosened,
                name: "loosened".into(),
            }],
        }
    }

    /// Height, gradient and Hessian at (x, y).
    pub fn sample(&self, p: [f64; 2]) -> TerrainSample {
        let mut out = TerrainSample {
            height: self.base_height,
            ..TerrainSample::default()
        };
        for r in &self.ramps {
            r.add_to(p, &mut out);
        }
        for w in &self.waves {
            w.add_to(p, &mut out);
        }
        out
    }

    /// Height at (x, y), m.
    pub fn height(&self, p: [f64; 2]) -> f64 {
        self.sample(p).height
    }

    /// Unit normal at (x, y).
    pub fn normal(&self, p: [f64; 2]) -> [f64; 3] {
        self.sample(p).normal()
    }

    /// Soil at (x, y).
    pub fn soil(&self, p: [f64; 2]) -> &Soil {
        self.patches
            .iter()
            .rev()
            .find(|patch| patch.region.contains(p))
            .map(|patch| &patch.soil)
            .unwrap_or(&self.default_soil)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_derivatives(t: &Terrain, p: [f64; 2]) {
        let s = t.sample(p);
        let h = 1e-5;
        for k in 0..2 {
            let mut a = p;
            let mut b = p;
            a[k] += h;
            b[k] -= h;
            let (sa, sb) = (t.sample(a), t.sample(b));
            let g = (sa.height - sb.height) / (2.0 * h);
            assert!(
                (g - s.gradient[k]).abs() < 1e-6,
                "gradient {k} at {p:?}: {g} vs {:?}",
                s.gradient
            );
            for j in 0..2 {
                let hj = (sa.gradient[j] - sb.gradient[j]) / (2.0 * h);
                assert!((hj - s.hessian[k][j]).abs() < 1e-4, "hessian at {p:?}");
            }
        }
    }

    #[test]
    fn pel_is_flat_then_fifteen_degrees() {
        let t = Terrain::pel();
        assert_eq!(t.height([3.0, 2.5]), 0.0);
        let s = t.sample([8.5, 1.0]);
        assert!((s.slope_angle() - 15f64.to_radians()).abs() < 1e-12);
        assert!((s.height - 1.5 * 15f64.to_radians().tan()).abs() < 1e-12);
        let n = s.normal();
        assert!(n[0] < 0.0 && (n[2] - 15f64.to_radians().cos()).abs() < 1e-12);
        for x in [6.8, 6.9, 7.0, 7.1, 7.2, 8.0] {
            check_derivatives(&t, [x, 1.0]);
        }
    }

    #[test]
    fn etna_slopes_reach_but_stay_below_fifteen_degrees_and_have_a_loosened_patch() {
        let t = Terrain::etna();
        let mut max_slope: f64 = 0.0;
        for i in 0..=120 {
            for j in 0..=120 {
                let p = [i as f64 * 0.5, j as f64 * 0.5];
                max_slope = max_slope.max(t.sample(p).slope_angle());
            }
        }
        let max_deg = max_slope.to_degrees();
        assert!(max_deg <= 15.0 && max_deg > 14.5, "max slope {max_deg}°");
        check_derivatives(&t, [13.3, 41.7]);
        assert!(
            t.soil([20.0, 20.0]).rolling_resistance > 2.0 * t.soil([40.0, 40.0]).rolling_resistance
        );
    }
}
