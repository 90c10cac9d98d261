//! The terrain under the kinematic core: the planar motion stays horizontal
//! (x, y, θ integrate Eq. (4.23)); the terrain only lends the body its
//! attitude (roll, pitch) and its height, from the least-squares plane
//! through the four wheel contact points (the physics core's quasi-static
//! suspension, `physics::platform_body`).

use crate::physics::platform_body::PlatformBody;
use crate::physics::Terrain;
use etna_model::PlatformModel;

/// Attitude and height of the body at a planar pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainPose {
    /// Roll φ, rad (ZYX convention, R = R_z(θ) R_y(pitch) R_x(roll)).
    pub roll: f64,
    /// Pitch, rad (positive: nose down).
    pub pitch: f64,
    /// Height of the contact plane at the body centre, m.
    pub height: f64,
}

impl TerrainPose {
    /// Level ground at z = 0.
    pub const FLAT: Self = Self {
        roll: 0.0,
        pitch: 0.0,
        height: 0.0,
    };
}

/// A terrain with the wheel layout that rests on it. Immutable.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicTerrain {
    terrain: Terrain,
    body: PlatformBody,
}

impl KinematicTerrain {
    /// `terrain` under the wheels of `platform`.
    pub fn new(platform: &PlatformModel, terrain: Terrain) -> Self {
        Self {
            terrain,
            body: PlatformBody::new(platform),
        }
    }

    /// The terrain.
    pub fn terrain(&self) -> &Terrain {
        &self.terrain
    }

    /// Attitude and height of the body at the planar pose (x, y, θ).
    pub fn pose_at(&self, pose: [f64; 3]) -> TerrainPose {
        let geometry = self.body.geometry(&self.terrain, pose);
        TerrainPose {
            roll: geometry.rpy[0],
            pitch: geometry.rpy[1],
            height: geometry.centre_height,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn on_the_pel_ramp_facing_uphill_the_nose_is_up_by_the_slope_and_across_it_rolls() {
        let model = PlatformModel::lru();
        let t = KinematicTerrain::new(&model, Terrain::pel());
        let gamma = 15f64.to_radians();
        let up = t.pose_at([8.5, 2.5, 0.0]);
        assert!((up.pitch + gamma).abs() < 1e-9, "pitch {}", up.pitch);
        assert!(up.roll.abs() < 1e-9);
        assert!((up.height - 1.5 * gamma.tan()).abs() < 1e-9);
        // Facing +y the slope rises to the right: the left side is down (roll < 0).
        let across = t.pose_at([8.5, 2.5, std::f64::consts::FRAC_PI_2]);
        assert!((across.roll + gamma).abs() < 1e-9, "roll {}", across.roll);
        let flat = t.pose_at([3.0, 2.5, 0.7]);
        assert_eq!((flat.roll, flat.pitch, flat.height), (0.0, 0.0, 0.0));
    }
}
