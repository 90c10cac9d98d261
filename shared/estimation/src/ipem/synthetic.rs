//! Test-support generator: calibration campaigns with known slip
//! parameters, for tests and benchmarks (not for field use).
//!
//! The truth integrates the exact Eq. (4.2) slip: the body moves with
//! v = v̄ − v_slip(v̄, p, F) (Eq. 4.1, [`slip_aware_velocity`]) where v̄ is
//! the commanded (noise-free measured) twist, and the planar pose follows
//! Eq. (4.23) at a fine step. The attitude comes from a smooth analytic
//! terrain ([`SlopedTerrain`]) at the true pose. The odometry samples record
//! v̄, the attitude and ρ̄ at the sample period; the measured start and end
//! poses get Gaussian noise of the given standard deviation.
//!
//! [`etna_campaign`] is a 19-drive campaign in the spirit of Fig. 4.2 b–t:
//! drives of 5–40 m, car-like and crab-like, each slip effect dominant in
//! some of them (b–p), combinations in the long ones (q–t), o) and s)
//! weighted 0.5.

use super::drive::{CalibrationDrive, OdometrySample};
use super::integration::Pose2;
use etna_model::slip::{slip_aware_velocity, Attitude, BodySlipParams};

/// One constant-command piece of a drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Distance driven in this piece, m.
    pub distance_m: f64,
    /// Path curvature κ (car-like: ω = κ ν), 1/m.
    pub curvature: f64,
    /// Direction of travel in the body frame, β (0: car-like, ±π/2: crab sideways), rad.
    pub crab_angle: f64,
}

impl Segment {
    /// Car-like: v_y = 0, ω = κ v_x.
    pub const fn car(distance_m: f64, curvature: f64) -> Self {
        Self {
            distance_m,
            curvature,
            crab_angle: 0.0,
        }
    }

    /// Crab-like: translation along `crab_angle`, ω = 0.
    pub const fn crab(distance_m: f64, crab_angle: f64) -> Self {
        Self {
            distance_m,
            curvature: 0.0,
            crab_angle,
        }
    }
}

/// A planned calibration drive.
#[derive(Debug, Clone, PartialEq)]
pub struct DrivePlan {
    /// Name (Fig. 4.2 letter).
    pub name: &'static str,
    /// True start pose (x, y, θ).
    pub start: Pose2,
    /// The pieces, in order.
    pub segments: Vec<Segment>,
    /// Weight in the calibration.
    pub weight: f64,
    /// The bogies level the body in roll (§4.1.1: the body stays aligned
    /// with gravity, the wheel plane is rolled by ρ̄) instead of the body
    /// lying in the wheel plane (ρ̄ = 0).
    pub bogie_levelling: bool,
}

/// Length of the blend between pieces, and of the start and stop ramps, s.
pub const BLEND_S: f64 = 1.0;

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl DrivePlan {
    /// Duration at `speed` m/s (the pieces plus the stop ramp), s.
    pub fn duration(&self, speed: f64) -> f64 {
        self.segments
            .iter()
            .map(|s| s.distance_m / speed)
            .sum::<f64>()
            + BLEND_S
    }

    /// The commanded body twist (v_x, v_y, ω) at time `t` for `speed` m/s:
    /// each piece's twist, blended over [`BLEND_S`] at the piece boundaries,
    /// with a smooth start from and stop to rest.
    pub fn twist_at(&self, t: f64, speed: f64) -> [f64; 3] {
        let piece = |s: &Segment| {
            let (sb, cb) = s.crab_angle.sin_cos();
            [speed * cb, speed * sb, s.curvature * speed]
        };
        let mut start = 0.0;
        let mut twist = piece(&self.segments[0]);
        for w in self.segments.windows(2) {
            let boundary = start + w[0].distance_m / speed;
            let a = smoothstep((t - boundary + 0.5 * BLEND_S) / BLEND_S);
            if a > 0.0 {
                let next = piece(&w[1]);
                twist = std::array::from_fn(|i| twist[i] + a * (next[i] - twist[i]));
            }
            start = boundary;
        }
        let end = self.duration(speed) - BLEND_S;
        let envelope = smoothstep(t / BLEND_S) * (1.0 - smoothstep((t - end) / BLEND_S));
        twist.map(|x| x * envelope)
    }
}

/// A smooth terrain: flat for x ≪ 0, a slope of 0.2 (≈ 11°) rising along +x
/// for x ≫ 0, with undulations on the slope that vary the longitudinal and
/// lateral inclination.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlopedTerrain;

impl SlopedTerrain {
    /// Height at (x, y), m.
    pub fn height(&self, x: f64, y: f64) -> f64 {
        let ramp = 5.0 * (1.0 + (x / 5.0).exp()).ln();
        let on_slope = 1.0 / (1.0 + (-x / 5.0).exp());
        0.2 * ramp + on_slope * 0.8 * (0.3 * x).sin() * (0.25 * y).sin()
    }

    /// Gradient (∂h/∂x, ∂h/∂y) by central differences.
    pub fn gradient(&self, x: f64, y: f64) -> [f64; 2] {
        let d = 1e-4;
        [
            (self.height(x + d, y) - self.height(x - d, y)) / (2.0 * d),
            (self.height(x, y + d) - self.height(x, y - d)) / (2.0 * d),
        ]
    }

    /// The wheel plane's attitude (roll, pitch) at pose (x, y, θ): x along
    /// the heading in the tangent plane, z along the surface normal.
    pub fn wheel_plane_attitude(&self, pose: &Pose2) -> Attitude {
        let [hx, hy] = self.gradient(pose[0], pose[1]);
        let (s, c) = pose[2].sin_cos();
        let forward_slope = hx * c + hy * s;
        let nx = 1.0 / (1.0 + forward_slope * forward_slope).sqrt();
        let xb = [c * nx, s * nx, forward_slope * nx];
        let nn = 1.0 / (1.0 + hx * hx + hy * hy).sqrt();
        let zb = [-hx * nn, -hy * nn, nn];
        let yb = [
            zb[1] * xb[2] - zb[2] * xb[1],
            zb[2] * xb[0] - zb[0] * xb[2],
            zb[0] * xb[1] - zb[1] * xb[0],
        ];
        Attitude::from_gravity_direction([-xb[2], -yb[2], -zb[2]])
    }

    /// Body attitude and bogie angle ρ̄: with bogie levelling the body has no
    /// roll and the wheel plane is rolled against it by ρ̄ = −roll (so that
    /// R_x(ρ̄) of Eq. 4.3 maps the body's gravity onto the wheel plane's).
    pub fn body_attitude(&self, pose: &Pose2, bogie_levelling: bool) -> (Attitude, f64) {
        let wheel = self.wheel_plane_attitude(pose);
        if bogie_levelling {
            (Attitude::new(0.0, wheel.pitch), -wheel.roll)
        } else {
            (wheel, 0.0)
        }
    }
}

/// Settings of a synthetic campaign.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CampaignSpec {
    /// True slip parameters.
    pub params: BodySlipParams,
    /// Standard deviation of the start and end measurement (x, y, θ), m, m, rad.
    pub endpoint_std: [f64; 3],
    /// Seed of the endpoint noise.
    pub seed: u64,
    /// Commanded speed, m/s.
    pub speed_m_s: f64,
    /// Period of the odometry samples, s (not the IPEM step: the
    /// calibration resamples).
    pub sample_period_s: f64,
    /// Step of the truth integration, s.
    pub truth_step_s: f64,
}

impl Default for CampaignSpec {
    fn default() -> Self {
        Self {
            params: BodySlipParams::TABLE_4_1,
            endpoint_std: [0.01, 0.01, 0.002],
            seed: 1,
            speed_m_s: 0.2,
            sample_period_s: 0.02,
            truth_step_s: 0.002,
        }
    }
}

/// A generated campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticCampaign {
    /// The drives with noisy measured endpoints.
    pub drives: Vec<CalibrationDrive>,
    /// The true end pose of each drive.
    pub true_end: Vec<Pose2>,
}

/// Deterministic standard normal numbers (xorshift64* with Box–Muller).
#[derive(Debug, Clone)]
pub struct Gaussian(u64);

impl Gaussian {
    /// Seeded (0 is replaced by a fixed odd constant).
    pub fn new(seed: u64) -> Self {
        Self(if seed == 0 {
            0x9e37_79b9_7f4a_7c15
        } else {
            seed
        })
    }

    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11;
        (x as f64 + 0.5) / (1u64 << 53) as f64
    }

    /// One N(0, 1) sample.
    pub fn sample(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// Drives `plan` on `terrain` with the exact Eq. (4.2) slip of `spec.params`;
/// returns the odometry samples and the true end pose.
pub fn simulate_drive(
    plan: &DrivePlan,
    terrain: &SlopedTerrain,
    spec: &CampaignSpec,
) -> (Vec<OdometrySample>, Pose2) {
    let duration = plan.duration(spec.speed_m_s);
    let mut pose = plan.start;
    let mut samples = Vec::with_capacity((duration / spec.sample_period_s) as usize + 2);
    let sample_at = |t: f64, pose: &Pose2| {
        let (attitude, rho_bar) = terrain.body_attitude(pose, plan.bogie_levelling);
        OdometrySample {
            t,
            twist: plan.twist_at(t, spec.speed_m_s),
            attitude,
            rho_bar,
        }
    };
    let fine_per_sample = (spec.sample_period_s / spec.truth_step_s).round().max(1.0) as usize;
    let h = spec.sample_period_s / fine_per_sample as f64;
    let n_samples = (duration / spec.sample_period_s).ceil() as usize;
    samples.push(sample_at(0.0, &pose));
    for k in 0..n_samples {
        for j in 0..fine_per_sample {
            let t_mid = (k * fine_per_sample + j) as f64 * h + 0.5 * h;
            let measured = plan.twist_at(t_mid, spec.speed_m_s);
            // Midpoint rule: attitude and heading at the half step.
            let half = {
                let (attitude, rho_bar) = terrain.body_attitude(&pose, plan.bogie_levelling);
                let v = slip_aware_velocity(&measured, &attitude, rho_bar, &spec.params);
                let th = pose[2] + 0.5 * h * v[2];
                let (s, c) = th.sin_cos();
                [
                    pose[0] + 0.5 * h * (c * v[0] - s * v[1]),
                    pose[1] + 0.5 * h * (s * v[0] + c * v[1]),
                    th,
                ]
            };
            let (attitude, rho_bar) = terrain.body_attitude(&half, plan.bogie_levelling);
            let v = slip_aware_velocity(&measured, &attitude, rho_bar, &spec.params);
            let (s, c) = half[2].sin_cos();
            pose[0] += h * (c * v[0] - s * v[1]);
            pose[1] += h * (s * v[0] + c * v[1]);
            pose[2] += h * v[2];
        }
        samples.push(sample_at((k + 1) as f64 * spec.sample_period_s, &pose));
    }
    (samples, pose)
}

/// The 19 drives b)–t) of the synthetic campaign. Flat ground is x < −15 m,
/// the slope x > 10 m.
pub fn etna_drive_plans() -> Vec<DrivePlan> {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};
    let plan = |name, start: Pose2, segments: Vec<Segment>, weight, bogie_levelling| DrivePlan {
        name,
        start,
        segments,
        weight,
        bogie_levelling,
    };
    vec![
        // b–c: longitudinal slope (p1) against rolling resistance (p2).
        plan(
            "b",
            [15.0, 0.0, 0.0],
            vec![Segment::car(10.0, 0.0)],
            1.0,
            false,
        ),
        plan(
            "c",
            [30.0, 2.0, PI],
            vec![Segment::car(10.0, 0.0)],
            1.0,
            false,
        ),
        // d–e: car-like across the slope: lateral slip p3, understeer p4.
        plan(
            "d",
            [20.0, -10.0, FRAC_PI_2],
            vec![Segment::car(12.0, 0.0)],
            1.0,
            true,
        ),
        plan(
            "e",
            [25.0, 10.0, -FRAC_PI_2],
            vec![Segment::car(12.0, 0.0)],
            1.0,
            false,
        ),
        // f–g: crab-like across the slope: lateral slip p3 dominant.
        plan(
            "f",
            [20.0, -4.0, 0.0],
            vec![Segment::crab(8.0, FRAC_PI_2)],
            1.0,
            false,
        ),
        plan(
            "g",
            [28.0, 4.0, 0.0],
            vec![Segment::crab(8.0, -FRAC_PI_2)],
            1.0,
            true,
        ),
        // h: straight on flat ground: p2 and wheel asymmetry p5.
        plan(
            "h",
            [-45.0, 0.0, 0.0],
            vec![Segment::car(20.0, 0.0)],
            1.0,
            false,
        ),
        // i–j: arcs on flat ground: skidding p6.
        plan(
            "i",
            [-40.0, 10.0, 0.0],
            vec![Segment::car(12.0, 0.2)],
            1.0,
            false,
        ),
        plan(
            "j",
            [-40.0, -10.0, PI],
            vec![Segment::car(12.0, -0.2)],
            1.0,
            false,
        ),
        // k–l: arcs on the slope (p1 with p6, p4 with p6).
        plan(
            "k",
            [14.0, -6.0, 0.3],
            vec![Segment::car(15.0, 0.08)],
            1.0,
            false,
        ),
        plan(
            "l",
            [22.0, 12.0, -FRAC_PI_2],
            vec![Segment::car(15.0, -0.06)],
            1.0,
            true,
        ),
        // m–n: crab-like up and down the slope (p1, p2 with β ≠ 0).
        plan(
            "m",
            [32.0, -2.0, FRAC_PI_2],
            vec![Segment::crab(8.0, FRAC_PI_2)],
            1.0,
            false,
        ),
        plan(
            "n",
            [14.0, 2.0, FRAC_PI_2],
            vec![Segment::crab(8.0, -FRAC_PI_2)],
            1.0,
            false,
        ),
        // o: slalom on the slope (weighted 0.5 like the thesis' o).
        plan(
            "o",
            [12.0, 0.0, 0.0],
            vec![
                Segment::car(5.0, 0.25),
                Segment::car(5.0, -0.25),
                Segment::car(5.0, 0.25),
                Segment::car(5.0, -0.25),
            ],
            0.5,
            false,
        ),
        // p: diagonal crab up the slope, short.
        plan(
            "p",
            [16.0, -8.0, FRAC_PI_2],
            vec![Segment::crab(5.0, -FRAC_PI_4)],
            1.0,
            false,
        ),
        // q–t: long drives combining the effects.
        plan(
            "q",
            [-30.0, 0.0, 0.0],
            vec![
                Segment::car(30.0, 0.0),
                Segment::car(8.0, 0.12),
                Segment::crab(6.0, FRAC_PI_2),
            ],
            1.0,
            false,
        ),
        plan(
            "r",
            [40.0, -15.0, PI],
            vec![
                Segment::car(10.0, 0.0),
                Segment::car(10.0, -0.1),
                Segment::crab(8.0, -FRAC_PI_2),
                Segment::car(7.0, 0.05),
            ],
            1.0,
            true,
        ),
        plan(
            "s",
            [-20.0, 20.0, 0.0],
            vec![
                Segment::car(25.0, 0.0),
                Segment::car(10.0, -0.1),
                Segment::crab(5.0, FRAC_PI_4),
            ],
            0.5,
            false,
        ),
        plan(
            "t",
            [35.0, 15.0, -2.5],
            vec![
                Segment::crab(8.0, FRAC_PI_2),
                Segment::car(10.0, 0.1),
                Segment::car(7.0, -0.15),
            ],
            1.0,
            false,
        ),
    ]
}

/// Generates the drives of `plans` with `spec`: exact Eq. (4.2) truth,
/// endpoint noise on the measured start and end.
pub fn campaign_of(plans: &[DrivePlan], spec: &CampaignSpec) -> SyntheticCampaign {
    let terrain = SlopedTerrain;
    let mut noise = Gaussian::new(spec.seed);
    let mut drives = Vec::with_capacity(plans.len());
    let mut true_end = Vec::with_capacity(plans.len());
    for plan in plans {
        let (samples, end) = simulate_drive(plan, &terrain, spec);
        let mut noisy = |pose: &Pose2| -> Pose2 {
            std::array::from_fn(|i| pose[i] + spec.endpoint_std[i] * noise.sample())
        };
        drives.push(CalibrationDrive {
            name: plan.name.to_string(),
            source: format!("synthetic drive {}", plan.name),
            samples,
            start: noisy(&plan.start),
            end: noisy(&end),
            endpoint_std: spec.endpoint_std,
            weight: plan.weight,
        });
        true_end.push(end);
    }
    SyntheticCampaign { drives, true_end }
}

/// The 19-drive campaign of [`etna_drive_plans`] with `spec`.
pub fn etna_campaign(spec: &CampaignSpec) -> SyntheticCampaign {
    campaign_of(&etna_drive_plans(), spec)
}
