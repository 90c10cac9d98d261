//! The WMM description file: which platform, which arm, where it is mounted.
//!
//! ```toml
//! platform = "../platform/lru.toml"   # paths relative to this file
//! urdf = "j2n6s300.urdf"
//! tip = "ee"                          # optional, default: deepest leaf link
//! [mount]                             # optional, default (0.3, 0, 0.25) m
//! xyz = [0.3, 0.0, 0.25]              # m, in the platform body frame
//! rpy = [0.0, 0.0, 0.0]               # rad
//! ```

use super::model::WmmModel;
use crate::arm::{ArmModel, Pose};
use crate::platform::PlatformModel;
use etna_config::ConfigError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MountFile {
    xyz: [f64; 3],
    #[serde(default)]
    rpy: [f64; 3],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WmmFile {
    platform: PathBuf,
    urdf: PathBuf,
    tip: Option<String>,
    mount: Option<MountFile>,
}

impl WmmModel {
    /// Loads a WMM description (see the module documentation); errors name
    /// the file, line and key, or the platform / URDF file at fault.
    pub fn from_file(path: &Path) -> Result<WmmModel, ConfigError> {
        let (raw, text): (WmmFile, String) = etna_config::load_toml_with_text(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let platform = PlatformModel::from_file(&dir.join(&raw.platform))?;
        let arm = ArmModel::from_urdf_file(&dir.join(&raw.urdf), raw.tip.as_deref())?;
        let mount = match raw.mount {
            None => WmmModel::default_mount(),
            Some(m) => {
                if !m.xyz.iter().chain(m.rpy.iter()).all(|v| v.is_finite()) {
                    return Err(ConfigError::at_key(
                        path,
                        &text,
                        "mount",
                        "`mount` xyz/rpy must be finite",
                    ));
                }
                Pose::from_xyz_rpy(m.xyz, m.rpy)
            }
        };
        Ok(WmmModel::new(platform, arm, mount))
    }
}
