//! The platform body on the terrain: planar coordinates q = (x, y, θ) with a
//! quasi-static suspension.
//!
//! **Quasi-static suspension assumption.** The bogies and their series-elastic
//! actuators are not simulated as dynamic bodies: at every step the chassis
//! takes the least-squares plane through the four wheel contact points
//! (terrain height under each steering axis at its horizontal position
//! ξ + R(θ) l_i), the front and rear bogie angles absorb the remaining twist,
//! and the normal loads follow from a static force/moment balance with the
//! minimum-norm (bogie-equalised) distribution. The chassis height above the
//! terrain is therefore a holonomic function z_c(q), the mean height of the
//! plane at the centre, and its kinetic energy enters the dynamics exactly:
//!
//! T = ½ m (ẋ² + ẏ² + ż_c²) + ½ I_z θ̇²,  ż_c = G(q) q̇,  V = m g z_c(q),
//!
//! so M(q) = diag(m, m, I_z) + m G Gᵀ and the Euler–Lagrange equations are
//! M q̈ + m G (q̇ᵀ ∇²z_c q̇) + m g G = Q, the terrain counterpart of
//! (2.26) for the platform coordinates ξ. Neglected: roll/pitch kinetic
//! energy and the suspension's own dynamics (a few Hz, small inertia), the
//! horizontal foreshortening of the wheel base on slopes, and the vertical
//! acceleration in the normal loads.

use super::terrain::{Terrain, TerrainSample};
use etna_model::{PlatformModel, N_WHEELS};
use nalgebra::{Matrix3, SMatrix};

use etna_model::STANDARD_GRAVITY;

/// Pose-dependent quantities of the platform at one configuration q.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyGeometry {
    /// Terrain under each steering axis.
    pub wheel_terrain: [TerrainSample; N_WHEELS],
    /// Horizontal wheel positions in the world, m.
    pub wheel_world: [[f64; 2]; N_WHEELS],
    /// ∂p_i/∂θ, the horizontal velocity of wheel i per unit yaw rate, m/rad.
    pub wheel_dtheta: [[f64; 2]; N_WHEELS],
    /// Height of the contact plane at the centre z_c, m.
    pub centre_height: f64,
    /// Plane slopes (a, b) along the body-horizontal x and y axes.
    pub plane_slope: [f64; 2],
    /// G = ∂z_c/∂q.
    pub height_gradient: [f64; 3],
    /// Body axes (x, y, z) in the world frame (columns of R).
    pub axes: [[f64; 3]; 3],
    /// Roll, pitch, yaw, rad.
    pub rpy: [f64; 3],
    /// Front and rear bogie angles relative to the chassis, rad (positive: left wheel up).
    pub bogie: [f64; 2],
}

impl BodyGeometry {
    /// Body-frame velocity of a point at (l_x, l_y) in the contact plane per unit q̇:
    /// rows (x, y) of the contact Jacobian J, so that v = J q̇.
    pub fn point_jacobian(&self, l: [f64; 2]) -> [[f64; 3]; 2] {
        let g = self.height_gradient;
        let [ex, ey, _] = self.axes;
        [
            [
                ex[0] + ex[2] * g[0],
                ex[1] + ex[2] * g[1],
                ex[2] * g[2] - l[1],
            ],
            [
                ey[0] + ey[2] * g[0],
                ey[1] + ey[2] * g[1],
                ey[2] * g[2] + l[0],
            ],
        ]
    }

    /// World velocity (ẋ, ẏ, ż_c) of the chassis centre.
    pub fn centre_velocity(&self, qd: [f64; 3]) -> [f64; 3] {
        let g = self.height_gradient;
        [qd[0], qd[1], g[0] * qd[0] + g[1] * qd[1] + g[2] * qd[2]]
    }

    /// Gravity vector expressed in the body frame, m/s².
    pub fn gravity_body(&self) -> [f64; 3] {
        let [ex, ey, ez] = self.axes;
        [
            -STANDARD_GRAVITY * ex[2],
            -STANDARD_GRAVITY * ey[2],
            -STANDARD_GRAVITY * ez[2],
        ]
    }
}

/// Immutable body model: mass, inertia and the precomputed least-squares
/// matrices of the wheel layout.
#[derive(Debug, Clone, PartialEq)]
pub struct PlatformBody {
    /// Mass, kg.
    pub mass: f64,
    /// Yaw inertia, kg m².
    pub yaw_inertia: f64,
    /// Steering-axis positions in the body frame, m.
    pub wheels: [[f64; 2]; N_WHEELS],
    /// (AᵀA)⁻¹Aᵀ with rows A_i = (1, l_x,i, l_y,i): plane fit and minimum-norm load distribution.
    fit: SMatrix<f64, 3, N_WHEELS>,
}

impl PlatformBody {
    /// From the platform model.
    pub fn new(model: &PlatformModel) -> Self {
        let mut a = SMatrix::<f64, N_WHEELS, 3>::zeros();
        for (i, l) in model.wheel_positions.iter().enumerate() {
            a[(i, 0)] = 1.0;
            a[(i, 1)] = l[0];
            a[(i, 2)] = l[1];
        }
        let ata: Matrix3<f64> = a.transpose() * a;
        let inv = ata
            .try_inverse()
            .expect("wheel layout spans the plane (validated by PlatformModel)");
        Self {
            mass: model.mass,
            yaw_inertia: model.yaw_inertia,
            wheels: model.wheel_positions,
            fit: inv * a.transpose(),
        }
    }

    /// Quasi-static pose on the terrain at q = (x, y, θ).
    pub fn geometry(&self, terrain: &Terrain, q: [f64; 3]) -> BodyGeometry {
        let (s, c) = q[2].sin_cos();
        let mut geo = BodyGeometry::default();
        let mut h = [0.0; N_WHEELS];
        let mut g = [0.0; 3];
        for (i, l) in self.wheels.iter().enumerate() {
            let p = [q[0] + c * l[0] - s * l[1], q[1] + s * l[0] + c * l[1]];
            let dp = [-s * l[0] - c * l[1], c * l[0] - s * l[1]];
            let t = terrain.sample(p);
            h[i] = t.height;
            let w = self.fit[(0, i)];
            g[0] += w * t.gradient[0];
            g[1] += w * t.gradient[1];
            g[2] += w * (t.gradient[0] * dp[0] + t.gradient[1] * dp[1]);
            geo.wheel_terrain[i] = t;
            geo.wheel_world[i] = p;
            geo.wheel_dtheta[i] = dp;
        }
        let fit_row = |r: usize| (0..N_WHEELS).map(|i| self.fit[(r, i)] * h[i]).sum::<f64>();
        let (z0, a, b) = (fit_row(0), fit_row(1), fit_row(2));
        let nx = (1.0 + a * a).sqrt();
        let ex = [c / nx, s / nx, a / nx];
        let nz = (1.0 + a * a + b * b).sqrt();
        let ez = [(-a * c + b * s) / nz, (-a * s - b * c) / nz, 1.0 / nz];
        let ey = [
            ez[1] * ex[2] - ez[2] * ex[1],
            ez[2] * ex[0] - ez[0] * ex[2],
            ez[0] * ex[1] - ez[1] * ex[0],
        ];
        geo.centre_height = z0;
        geo.plane_slope = [a, b];
        geo.height_gradient = g;
        geo.axes = [ex, ey, ez];
        geo.rpy = [(b / nx).atan(), (-a).atan(), q[2]];
        // Residual twist of the wheel heights about the plane goes to the bogies.
        let resid = |i: usize| h[i] - (z0 + a * self.wheels[i][0] + b * self.wheels[i][1]);
        let bogie = |l: usize, r: usize| {
            ((resid(l) - resid(r)) / (self.wheels[l][1] - self.wheels[r][1])).atan()
        };
        geo.bogie = [bogie(0, 1), bogie(2, 3)];
        geo
    }

    /// q̇ᵀ ∇²z_c q̇: the curvature term of the Lagrangian, from the terrain
    /// Hessians under the wheels and the yaw-induced wheel path curvature.
    pub fn height_curvature(&self, geo: &BodyGeometry, qd: [f64; 3]) -> f64 {
        let (s, c) = geo.rpy[2].sin_cos();
        let mut k = 0.0;
        for (i, l) in self.wheels.iter().enumerate() {
            let t = &geo.wheel_terrain[i];
            let dp = geo.wheel_dtheta[i];
            let pd = [qd[0] + dp[0] * qd[2], qd[1] + dp[1] * qd[2]];
            let hess = t.hessian;
            let quad = pd[0] * (hess[0][0] * pd[0] + hess[0][1] * pd[1])
                + pd[1] * (hess[1][0] * pd[0] + hess[1][1] * pd[1]);
            // ∂²p/∂θ² = −R(θ) l.
            let ddp = [-(c * l[0] - s * l[1]), -(s * l[0] + c * l[1])];
            let centripetal = (t.gradient[0] * ddp[0] + t.gradient[1] * ddp[1]) * qd[2] * qd[2];
            k += self.fit[(0, i)] * (quad + centripetal);
        }
        k
    }

    /// Generalised inertia M(q) = diag(m, m, I_z) + m G Gᵀ.
    pub fn mass_matrix(&self, geo: &BodyGeometry) -> Matrix3<f64> {
        let g = nalgebra::Vector3::from(geo.height_gradient);
        Matrix3::from_diagonal(&nalgebra::Vector3::new(
            self.mass,
            self.mass,
            self.yaw_inertia,
        )) + self.mass * g * g.transpose()
    }

    /// Kinetic plus potential energy of the body, J.
    pub fn energy(&self, geo: &BodyGeometry, qd: [f64; 3]) -> f64 {
        let v = nalgebra::Vector3::from(qd);
        0.5 * v.dot(&(self.mass_matrix(geo) * v)) + self.mass * STANDARD_GRAVITY * geo.centre_height
    }

    /// Normal wheel loads from the static force and moment balance about the
    /// contact-plane centre, minimum-norm over the four wheels (the bogies
    /// equalise the diagonal twist mode), lift-off clamped to zero.
    ///
    /// `normal_force`: total load N (gravity and external, normal to the
    /// plane); `moment`: (Σ l_y N_i, Σ l_x N_i) required by the balance.
    pub fn normal_loads(&self, normal_force: f64, moment: [f64; 2]) -> [f64; N_WHEELS] {
        let rhs = [normal_force, moment[1], moment[0]];
        let mut n = [0.0; N_WHEELS];
        for (i, ni) in n.iter_mut().enumerate() {
            *ni = (0..3)
                .map(|r| self.fit[(r, i)] * rhs[r])
                .sum::<f64>()
                .max(0.0);
        }
        n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_a_slope_the_chassis_tilts_with_the_plane_and_rear_wheels_carry_more() {
        let body = PlatformBody::new(&PlatformModel::lru());
        let t = Terrain::pel();
        let gamma = 15f64.to_radians();
        // Facing uphill (+x) in the middle of the slope.
        let geo = body.geometry(&t, [8.5, 2.5, 0.0]);
        assert!((geo.rpy[1] + gamma).abs() < 1e-12, "pitch {}", geo.rpy[1]);
        assert!(geo.rpy[0].abs() < 1e-12);
        assert!((geo.height_gradient[0] - gamma.tan()).abs() < 1e-12);
        let gb = geo.gravity_body();
        assert!((gb[0] + STANDARD_GRAVITY * gamma.sin()).abs() < 1e-12);
        // Force balance for climbing at constant speed: h F_x with F_x = m g_x.
        let m = body.mass;
        let n = body.normal_loads(-m * gb[2], [0.0, 0.25 * m * gb[0]]);
        let total: f64 = n.iter().sum();
        assert!((total - m * STANDARD_GRAVITY * gamma.cos()).abs() < 1e-9);
        assert!(n[2] > n[0] && (n[2] - n[3]).abs() < 1e-12);
        let moment: f64 = n.iter().zip(body.wheels).map(|(ni, l)| ni * l[0]).sum();
        assert!((moment - 0.25 * m * gb[0]).abs() < 1e-9);
        // Facing along +y, the slope rises to the right: roll is negative (left side down).
        let geo = body.geometry(&t, [8.5, 2.5, std::f64::consts::FRAC_PI_2]);
        assert!((geo.rpy[0] + gamma).abs() < 1e-9, "roll {}", geo.rpy[0]);
        assert!(geo.bogie[0].abs() < 1e-12);
    }

    #[test]
    fn curvature_term_matches_the_second_derivative_of_the_centre_height() {
        let body = PlatformBody::new(&PlatformModel::lru());
        let t = Terrain::etna();
        let q = [13.0, 31.0, 0.7];
        let qd = [0.4, -0.3, 0.5];
        let h = 1e-4;
        let z = |e: f64| {
            body.geometry(&t, [q[0] + e * qd[0], q[1] + e * qd[1], q[2] + e * qd[2]])
                .centre_height
        };
        let fd = (z(h) - 2.0 * z(0.0) + z(-h)) / (h * h);
        let geo = body.geometry(&t, q);
        let an = body.height_curvature(&geo, qd);
        assert!((fd - an).abs() < 1e-5, "fd {fd} vs analytic {an}");
        let dz = (z(h) - z(-h)) / (2.0 * h);
        let g = geo.height_gradient;
        assert!((dz - (g[0] * qd[0] + g[1] * qd[1] + g[2] * qd[2])).abs() < 1e-8);
    }
}
