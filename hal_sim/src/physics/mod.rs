//! The physics core of hal_sim: a dynamic simulation of the LRU wheeled
//! mobile manipulator on terrain, behind [`crate::RobotSimulator`].
//!
//! * [`terrain`]: analytic height field with slope regions and soil patches
//!   (`Terrain::pel()`, `Terrain::etna()`, `config/terrain/*.toml`);
//! * [`soil`]: saturating combined-slip force law and nonlinear rolling
//!   resistance, calibrated to the body-level slip model (4.2);
//! * [`platform_body`]: planar body with quasi-static terrain-following
//!   suspension, its inertia, curvature and gravity terms;
//! * [`drives`]: steering position loop with elastic spokes (Fig. 4.5 b),
//!   propulsion drives in velocity or torque mode through a current loop;
//! * [`arm_dynamics`]: the arm on the moving planar base (M̄, C̄ q̇, ḡ of
//!   Eq. (2.26) for the arm's share, end-effector Jacobian, joint friction
//!   and end stops);
//! * [`arm_coupling`]: dynamic (jointly integrated) or held arm;
//! * [`wrench_schedule`]: scripted wrenches on the platform or the end effector;
//! * [`sim`]: [`PhysicsSim`], the integrator.

pub mod arm_coupling;
pub mod arm_dynamics;
pub mod drives;
pub mod params;
pub mod platform_body;
pub mod sim;
pub mod soil;
pub mod terrain;
pub mod terrain_file;
pub mod wrench_schedule;

pub use params::PhysicsParams;
pub use sim::{EnergyParts, PhysicsSim, WheelContact};
pub use terrain::Terrain;
