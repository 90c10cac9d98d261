//! Reduced dynamics (2.33) of the platform subsystem in the (β, κ)
//! parameterisation.

use etna_model::PlatformModel;

/// M(φ) and C(φ, φ̇) of Eq. (2.33) for q = ξ, M̄ = diag(m, m, I_z), C̄ = 0
/// and S = R_z(θ) Σ(β, κ):
///
/// * M = SᵀM̄S = m (cos²β + sin²β) + I_z κ² = m + I_z κ²;
/// * C = SᵀM̄Ṡ with Ṡ = θ̇ J R_z Σ + R_z Σ̇ (J the 90° rotation in the plane):
///   the θ̇ part is orthogonal to S in the M̄ metric, and Σᵀ diag(m, m, I_z) Σ̇
///   = m (−cos β sin β + sin β cos β) β̇ + I_z κ κ̇, so C = I_z κ κ̇.
///
/// Ṁ − 2C = 2 I_z κ κ̇ − 2 I_z κ κ̇ = 0, the (scalar) skew-symmetry of (2.33).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReducedPlatformDynamics {
    /// Platform mass m, kg.
    pub mass: f64,
    /// Yaw inertia I_z about the platform centre, kg m².
    pub yaw_inertia: f64,
}

impl ReducedPlatformDynamics {
    /// From the platform model.
    pub fn new(platform: &PlatformModel) -> Self {
        Self {
            mass: platform.mass,
            yaw_inertia: platform.yaw_inertia,
        }
    }

    /// M(κ) = m + I_z κ², kg.
    pub fn mass_matrix(&self, kappa: f64) -> f64 {
        self.mass + self.yaw_inertia * kappa * kappa
    }

    /// C(κ, κ̇) = I_z κ κ̇, kg/s.
    pub fn coriolis(&self, kappa: f64, kappa_dot: f64) -> f64 {
        self.yaw_inertia * kappa * kappa_dot
    }

    /// The constraint-consistent ν closest to a body velocity in the kinetic
    /// energy metric: ν = Σᵀ M̄ ᵇv / Σᵀ M̄ Σ (exact when ᵇv = Σ ν).
    pub fn project_velocity(&self, beta: f64, kappa: f64, body_velocity: &[f64; 3]) -> f64 {
        let (s, c) = beta.sin_cos();
        let num = self.mass * (c * body_velocity[0] + s * body_velocity[1])
            + self.yaw_inertia * kappa * body_velocity[2];
        num / self.mass_matrix(kappa)
    }

    /// Kinetic energy ½ ᵇvᵀ M̄ ᵇv of a body velocity, J.
    pub fn kinetic_energy(&self, body_velocity: &[f64; 3]) -> f64 {
        0.5 * self.mass * (body_velocity[0].powi(2) + body_velocity[1].powi(2))
            + 0.5 * self.yaw_inertia * body_velocity[2].powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_model::platform::constraints::{velocity_basis, velocity_basis_rate};
    use nalgebra::{Matrix3, Rotation2, Vector3};

    fn s_world(theta: f64, beta: f64, kappa: f64) -> Vector3<f64> {
        let sigma = velocity_basis(beta, kappa);
        let xy = Rotation2::new(theta) * nalgebra::Vector2::new(sigma.x, sigma.y);
        Vector3::new(xy.x, xy.y, sigma.z)
    }

    #[test]
    fn matches_s_transpose_m_bar_s_and_its_rate() {
        let platform = PlatformModel::lru();
        let d = ReducedPlatformDynamics::new(&platform);
        let m_bar = Matrix3::from_diagonal(&Vector3::new(d.mass, d.mass, d.yaw_inertia));
        let states = [
            (0.3, 0.2, 0.7, 0.5, -0.4, 0.9, 0.05),
            (-2.0, -1.1, -1.5, -0.2, 0.3, -0.6, 0.2),
        ];
        let h = 1e-6;
        for (theta, beta, kappa, theta_dot, beta_dot, kappa_dot, _) in states {
            let s = s_world(theta, beta, kappa);
            assert!((s.dot(&(m_bar * s)) - d.mass_matrix(kappa)).abs() < 1e-12);
            // Ṡ by finite differences of S along (θ̇, β̇, κ̇).
            let s1 = s_world(
                theta + h * theta_dot,
                beta + h * beta_dot,
                kappa + h * kappa_dot,
            );
            let s0 = s_world(
                theta - h * theta_dot,
                beta - h * beta_dot,
                kappa - h * kappa_dot,
            );
            let s_dot = (s1 - s0) / (2.0 * h);
            let c = s.dot(&(m_bar * s_dot));
            assert!((c - d.coriolis(kappa, kappa_dot)).abs() < 1e-7, "{c}");
            // Σ̇ of the model crate agrees with the body-frame part of Ṡ.
            let sigma_dot = velocity_basis_rate(beta, beta_dot, kappa_dot);
            assert!((sigma_dot.z - kappa_dot).abs() < 1e-15);
            // Ṁ − 2C = 0.
            let m_dot = (d.mass_matrix(kappa + h * kappa_dot)
                - d.mass_matrix(kappa - h * kappa_dot))
                / (2.0 * h);
            assert!((m_dot - 2.0 * d.coriolis(kappa, kappa_dot)).abs() < 1e-7);
        }
    }

    #[test]
    fn projection_recovers_a_consistent_velocity() {
        let d = ReducedPlatformDynamics::new(&PlatformModel::lru());
        let (beta, kappa, nu) = (0.4, -0.8, 0.23);
        let v = velocity_basis(beta, kappa) * nu;
        let p = d.project_velocity(beta, kappa, &[v.x, v.y, v.z]);
        assert!((p - nu).abs() < 1e-14);
    }
}
