//! Linearised closed-loop error dynamics of the NLC, Eq. (4.47)–(4.49):
//! ᵇξ̃̇ = A(k_x, k_y, k_θ, v_x,des, ω_des) ᵇξ̃ + B u_mpc, the linearisation of
//! (4.46) at ᵇξ̃ = 0, and the NLC law (4.44) linearised the same way (the
//! MPC's input constraints bound u_nlc + u_mpc along the prediction).

use crate::nlc::NlcConfig;

/// NLC gains as the error dynamics need them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NlcGains {
    /// k_x, 1/s.
    pub k_x: f64,
    /// k_y, 1/m².
    pub k_y: f64,
    /// k_θ.
    pub k_theta: f64,
    /// The heading term is k_θ v_x,des sin θ̃ instead of k_θ sin θ̃
    /// ([`NlcConfig::heading_gain_scales_with_speed`]).
    pub heading_gain_scales_with_speed: bool,
}

impl NlcGains {
    /// The gains of an NLC configuration.
    pub fn of(nlc: &NlcConfig) -> Self {
        Self {
            k_x: nlc.k_x,
            k_y: nlc.k_y,
            k_theta: nlc.k_theta,
            heading_gain_scales_with_speed: nlc.heading_gain_scales_with_speed,
        }
    }

    /// Effective heading gain at the reference speed v_x,des.
    pub fn heading_gain(&self, v_des: f64) -> f64 {
        if self.heading_gain_scales_with_speed {
            self.k_theta * v_des
        } else {
            self.k_theta
        }
    }
}

/// A of Eq. (4.48) at the reference (v_x,des, ω_des).
pub fn error_system_matrix(gains: &NlcGains, v_des: f64, omega_des: f64) -> [[f64; 3]; 3] {
    [
        [-gains.k_x, omega_des, 0.0],
        [-omega_des, 0.0, v_des],
        [0.0, -gains.k_y * v_des, -gains.heading_gain(v_des)],
    ]
}

/// B of Eq. (4.49): v_x,mpc acts on ᵇx̃, ω_mpc on θ̃.
pub const ERROR_INPUT_MATRIX: [[f64; 2]; 3] = [[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]];

/// The NLC law (4.44) linearised at ᵇξ̃ = 0: u_nlc ≈ u_ff + K ᵇξ̃ with
/// u_ff = (v_x,des, ω_des) and K of [`linearised_nlc_gain`].
pub fn linearised_nlc_feedforward(v_des: f64, omega_des: f64) -> [f64; 2] {
    [v_des, omega_des]
}

/// K = ∂u_nlc/∂ᵇξ̃ at ᵇξ̃ = 0, from Eq. (4.44).
pub fn linearised_nlc_gain(gains: &NlcGains, v_des: f64) -> [[f64; 3]; 2] {
    [
        [-gains.k_x, 0.0, 0.0],
        [0.0, -gains.k_y * v_des, -gains.heading_gain(v_des)],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Right-hand side of the closed-loop error dynamics (4.46) with the
    /// heading gain as in the NLC.
    fn closed_loop_rhs(g: &NlcGains, v: f64, w: f64, e: [f64; 3], u: [f64; 2]) -> [f64; 3] {
        let [x, y, th] = e;
        let kt = g.heading_gain(v);
        let wn = w - kt * th.sin() - g.k_y * v * y;
        [
            wn * y - g.k_x * x + y * u[1] + u[0],
            -wn * x + v * th.sin() - x * u[1],
            -kt * th.sin() - g.k_y * v * y + u[1],
        ]
    }

    #[test]
    fn a_and_b_are_the_jacobians_of_4_46() {
        for scales in [false, true] {
            let g = NlcGains {
                k_x: 0.045,
                k_y: 3.529,
                k_theta: 1.258,
                heading_gain_scales_with_speed: scales,
            };
            let (v, w) = (0.3, -0.4);
            let a = error_system_matrix(&g, v, w);
            let h = 1e-6;
            for j in 0..3 {
                let mut ep = [0.0; 3];
                let mut em = [0.0; 3];
                ep[j] = h;
                em[j] = -h;
                let fp = closed_loop_rhs(&g, v, w, ep, [0.0; 2]);
                let fm = closed_loop_rhs(&g, v, w, em, [0.0; 2]);
                for i in 0..3 {
                    let d = (fp[i] - fm[i]) / (2.0 * h);
                    assert!(
                        (d - a[i][j]).abs() < 1e-8,
                        "A[{i}][{j}] = {} vs {d}",
                        a[i][j]
                    );
                }
            }
            for j in 0..2 {
                let mut up = [0.0; 2];
                up[j] = h;
                let fp = closed_loop_rhs(&g, v, w, [0.0; 3], up);
                for i in 0..3 {
                    let d = fp[i] / h;
                    assert!((d - ERROR_INPUT_MATRIX[i][j]).abs() < 1e-8);
                }
            }
        }
    }

    #[test]
    fn linearised_law_is_the_jacobian_of_4_44() {
        let g = NlcGains::of(&NlcConfig::default());
        let (v, w) = (0.3, 0.2);
        let law = |e: [f64; 3]| {
            [
                v * e[2].cos() - g.k_x * e[0],
                w - g.k_y * v * e[1] - g.heading_gain(v) * e[2].sin(),
            ]
        };
        assert_eq!(law([0.0; 3]), linearised_nlc_feedforward(v, w));
        let k = linearised_nlc_gain(&g, v);
        for j in 0..3 {
            let mut e = [0.0; 3];
            e[j] = 1e-7;
            let u = law(e);
            for i in 0..2 {
                let d = (u[i] - law([0.0; 3])[i]) / 1e-7;
                assert!((d - k[i][j]).abs() < 1e-6);
            }
        }
    }
}
