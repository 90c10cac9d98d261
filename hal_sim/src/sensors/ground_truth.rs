//! Ground truth: the exact pose and body velocity (what a motion-capture
//! system or the simulator's oracle reports).

use crate::simulator::RobotState;

/// Exact platform pose and velocity at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundTruthReading {
    /// Simulated time, s.
    pub time: f64,
    /// Platform centre (x, y, z) in the world frame, m.
    pub position: [f64; 3],
    /// Orientation (roll, pitch, yaw θ), rad.
    pub orientation_rpy: [f64; 3],
    /// Same orientation as unit quaternion (x, y, z, w), w ≥ 0.
    pub orientation_xyzw: [f64; 4],
    /// Body velocity v_plf = (v_x, v_y, ω), Eq. (2.3).
    pub body_velocity: [f64; 3],
}

impl GroundTruthReading {
    /// Reads the true state.
    pub fn from_state(state: &RobotState) -> Self {
        Self {
            time: state.time,
            position: state.position,
            orientation_rpy: state.orientation_rpy,
            orientation_xyzw: quaternion_from_rpy(&state.orientation_rpy),
            body_velocity: state.body_velocity,
        }
    }
}

/// Quaternion (x, y, z, w) of R = R_z(yaw) R_y(pitch) R_x(roll), with w ≥ 0.
pub fn quaternion_from_rpy(rpy: &[f64; 3]) -> [f64; 4] {
    let (sr, cr) = (0.5 * rpy[0]).sin_cos();
    let (sp, cp) = (0.5 * rpy[1]).sin_cos();
    let (sy, cy) = (0.5 * rpy[2]).sin_cos();
    let q = [
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    ];
    if q[3] < 0.0 {
        q.map(|c| -c)
    } else {
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, UnitQuaternion, Vector3};

    #[test]
    fn quaternion_matches_the_zyx_rotation_matrix() {
        let rpy = [0.3, -0.4, 2.9];
        let [x, y, z, w] = quaternion_from_rpy(&rpy);
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let r = Rotation3::from_axis_angle(&Vector3::z_axis(), rpy[2])
            * Rotation3::from_axis_angle(&Vector3::y_axis(), rpy[1])
            * Rotation3::from_axis_angle(&Vector3::x_axis(), rpy[0]);
        assert!((q.to_rotation_matrix().matrix() - r.matrix()).norm() < 1e-12);
        assert!((x * x + y * y + z * z + w * w - 1.0).abs() < 1e-12);
        assert!(w >= 0.0);
    }
}
