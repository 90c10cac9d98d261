//! A 1 kHz platform pose from slower pose fixes (ground truth at 60 Hz, the
//! EKF at 100 Hz) and the wheel odometry of every cycle in between.

use crate::odometry_pose::se2_body_displacement;
use etna_model::platform::odometry::{DegenerateGeometry, WheelOdometry};
use etna_model::{PlatformModel, N_WHEELS};

/// Pose of the newest fix propagated with wheel-odometry twists (2.9).
///
/// A fix resets the pose (its stamp is the tick it was taken; the
/// odometry since then is not replayed, an error of at most one cycle of
/// motion per fix at 1 kHz); between fixes the body velocity of (2.9) is
/// integrated exactly on SE(2).
#[derive(Debug, Clone, PartialEq)]
pub struct PoseBetweenFixes {
    odometry: WheelOdometry,
    pose: Option<[f64; 3]>,
    last_fix_tick: Option<u64>,
    velocity: [f64; 3],
    residual: f64,
}

impl PoseBetweenFixes {
    /// For a platform geometry.
    pub fn new(model: &PlatformModel) -> Result<Self, DegenerateGeometry> {
        Ok(Self {
            odometry: WheelOdometry::new(model)?,
            pose: None,
            last_fix_tick: None,
            velocity: [0.0; 3],
            residual: 0.0,
        })
    }

    /// Takes a fix taken at `tick`; a fix already seen is ignored.
    pub fn fix(&mut self, tick: u64, pose: [f64; 3]) {
        if self.last_fix_tick.is_some_and(|t| tick <= t) {
            return;
        }
        self.last_fix_tick = Some(tick);
        self.pose = Some(pose);
    }

    /// Advances by `dt` with the measured steering angles and wheel speeds;
    /// returns the odometry body velocity (v_x, v_y, ω).
    pub fn advance(
        &mut self,
        steering: &[f64; N_WHEELS],
        wheel_speed: &[f64; N_WHEELS],
        dt: f64,
    ) -> [f64; 3] {
        let est = self.odometry.estimate(steering, wheel_speed);
        self.velocity = est.velocity;
        self.residual = est.residual;
        if let Some(p) = self.pose.as_mut() {
            let d = se2_body_displacement(&est.velocity, dt);
            let (s, c) = p[2].sin_cos();
            p[0] += c * d[0] - s * d[1];
            p[1] += s * d[0] + c * d[1];
            p[2] += d[2];
        }
        self.velocity
    }

    /// The pose, once a fix has arrived.
    pub fn pose(&self) -> Option<[f64; 3]> {
        self.pose
    }

    /// Tick of the newest fix.
    pub fn last_fix_tick(&self) -> Option<u64> {
        self.last_fix_tick
    }

    /// The last odometry body velocity.
    pub fn velocity(&self) -> [f64; 3] {
        self.velocity
    }

    /// Residual of the last odometry solution, m/s.
    pub fn residual(&self) -> f64 {
        self.residual
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use etna_model::platform::velocity_kinematics::wheel_steering;

    #[test]
    fn integrates_a_constant_twist_between_fixes_and_resets_on_a_fix() {
        let model = PlatformModel::lru();
        let mut p = PoseBetweenFixes::new(&model).unwrap();
        let twist = [0.2, 0.05, 0.1];
        let ws = wheel_steering(&model, &twist);
        let phi = ws.map(|w| w.angle);
        let omega = ws.map(|w| w.speed / model.wheel_radius);
        p.advance(&phi, &omega, 0.001);
        assert!(p.pose().is_none(), "no pose before the first fix");
        p.fix(10, [1.0, 2.0, 0.3]);
        for _ in 0..1000 {
            p.advance(&phi, &omega, 0.001);
        }
        // Exact constant-twist motion over 1 s from (1, 2, 0.3).
        let d = se2_body_displacement(&twist, 1.0);
        let (s, c) = 0.3f64.sin_cos();
        let expected = [
            1.0 + c * d[0] - s * d[1],
            2.0 + s * d[0] + c * d[1],
            0.3 + d[2],
        ];
        let pose = p.pose().unwrap();
        for i in 0..3 {
            assert!(
                (pose[i] - expected[i]).abs() < 1e-9,
                "{i}: {pose:?} vs {expected:?}"
            );
        }
        assert!(p.residual() < 1e-12);
        p.fix(10, [0.0; 3]);
        assert_eq!(p.pose().unwrap(), pose, "a repeated fix is ignored");
        p.fix(20, [5.0, 5.0, 0.0]);
        assert_eq!(p.pose().unwrap(), [5.0, 5.0, 0.0]);
    }
}
