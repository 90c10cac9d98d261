//! The calibration drives of a directory: `endpoints.csv` plus the recording
//! of each drive, turned into IPEM's [`CalibrationDrive`]s.
//!
//! The odometry samples are taken at the IMU's rate (100 Hz, the 0.01 s
//! step of §4.1.3): each sample holds the mean wheel-odometry twist v̄
//! (Eq. 2.9 from the measured steering angles and wheel speeds, trapezoid
//! over the 1 kHz platform states) over the interval between two IMU
//! samples, placed at the interval's middle with the mean roll and pitch of
//! its two IMU samples and the mean bogie angle ρ̄ = (ρ₁ + ρ₂)/2.

use crate::drive_recording::DriveRecording;
use crate::endpoints::{read_endpoints, MeasuredDrive};
use etna_estimation::ipem::{CalibrationDrive, OdometrySample};
use etna_model::platform::odometry::WheelOdometry;
use etna_model::slip::Attitude;
use etna_model::PlatformModel;
use std::path::{Path, PathBuf};

/// File name of the endpoints in a campaign directory.
pub const ENDPOINTS_FILE: &str = "endpoints.csv";

/// A drive with everything read.
#[derive(Debug, Clone)]
pub struct LoadedDrive {
    /// The endpoints row.
    pub measured: MeasuredDrive,
    /// The recording.
    pub recording: DriveRecording,
    /// What IPEM gets.
    pub drive: CalibrationDrive,
}

/// The odometry samples of `recording` between `t_start` and `t_end`.
pub fn odometry_samples(
    odometry: &WheelOdometry,
    recording: &DriveRecording,
    t_start: f64,
    t_end: f64,
) -> Vec<OdometrySample> {
    let wheels = &recording.wheels;
    let twist = |i: usize| {
        odometry
            .estimate(&wheels[i].steering_angle, &wheels[i].wheel_speed)
            .velocity
    };
    let mut samples = Vec::new();
    let mut j = 0;
    let mut previous_twist = wheels.first().map(|_| twist(0)).unwrap_or([0.0; 3]);
    for pair in recording.attitude.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        if b.t <= t_start || a.t >= t_end {
            continue;
        }
        let mut sum = [0.0; 3];
        let mut rho = 0.0;
        let mut n = 0usize;
        while j < wheels.len() && wheels[j].t <= b.t {
            let current = twist(j);
            if wheels[j].t > a.t {
                for k in 0..3 {
                    sum[k] += 0.5 * (previous_twist[k] + current[k]);
                }
                rho += 0.5 * (wheels[j].bogie_angle[0] + wheels[j].bogie_angle[1]);
                n += 1;
            }
            previous_twist = current;
            j += 1;
        }
        if n == 0 {
            continue;
        }
        let n = n as f64;
        samples.push(OdometrySample {
            t: 0.5 * (a.t + b.t),
            twist: sum.map(|s| s / n),
            attitude: Attitude::new(0.5 * (a.roll + b.roll), 0.5 * (a.pitch + b.pitch)),
            rho_bar: rho / n,
        });
    }
    samples
}

/// Reads `dir/endpoints.csv` and every recording it names.
pub fn load_drives(dir: &Path, platform: &PlatformModel) -> Result<Vec<LoadedDrive>, String> {
    let csv = dir.join(ENDPOINTS_FILE);
    let measured = read_endpoints(&csv).map_err(|e| e.to_string())?;
    let odometry = WheelOdometry::new(platform).map_err(|e| e.to_string())?;
    let mut out = Vec::with_capacity(measured.len());
    for m in measured {
        let path: PathBuf = dir.join(&m.recording);
        let source = format!("{}:{}", csv.display(), m.line);
        let recording = DriveRecording::read(&path)
            .map_err(|e| format!("{source}: drive `{}`: {e}", m.name))?;
        let samples = odometry_samples(&odometry, &recording, m.t_start, m.t_end);
        if samples.len() < 2 {
            return Err(format!(
                "{source}: drive `{}`: {} has fewer than two odometry samples between t_start = {} s and t_end = {} s",
                m.name,
                path.display(),
                m.t_start,
                m.t_end
            ));
        }
        let drive = CalibrationDrive {
            name: m.name.clone(),
            source,
            samples,
            start: m.start,
            end: m.end,
            endpoint_std: [m.position_std, m.position_std, m.heading_std],
            weight: m.weight,
        };
        out.push(LoadedDrive {
            measured: m,
            recording,
            drive,
        });
    }
    Ok(out)
}
