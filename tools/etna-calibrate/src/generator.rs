//! The calibration campaign generator (`etna-calibrate generate`): the 19
//! drives b)–t) of Fig. 4.2 as open-loop velocity profiles, each placed on a
//! terrain where the slip effect it is meant to excite dominates (§4.1.3):
//!
//! - straight up or down the slope → p1 (F_x⃗/F_z⃗),
//! - straight across the slope → p3 (F_y⃗/F_z⃗),
//! - straight on the flattest ground → p2 (rolling resistance),
//! - curves on flat ground → p5, p6 (asymmetry, skidding), on a slope → p4,
//! - longer drives combining all of them (q–t),
//!
//! car-like (v_y = 0) and crab-like (ω = 0), 5–40 m, none closing a loop.
//! A drive is a list of segments at one speed; the profile steps to the
//! first segment's velocity (the rover pre-steers), blends linearly between
//! segments and ramps to zero at the end. Its start pose is searched on a
//! 2.5 m grid and 15° headings so that the whole path stays on the map and
//! the terrain grades along and across the path best serve its purpose.

use crate::campaign::LOOP_CLOSURE_RATIO;
use etna_control::velocity_profile::VelocityProfile;
use etna_hal_sim::physics::Terrain;

/// Blend between two segments, s.
pub const SEGMENT_BLEND_S: f64 = 1.0;
/// Ramp to standstill at the end, s.
pub const STOP_RAMP_S: f64 = 1.0;

/// A piece of a drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    /// Car-like (v_y = 0): `length` m on a circle of signed `radius` m
    /// (positive: left turn), or straight for `radius` = ∞.
    Car {
        /// Path length, m.
        length: f64,
        /// Signed turn radius, m.
        radius: f64,
    },
    /// Crab-like (ω = 0): `length` m in the body direction `direction_deg` (β).
    Crab {
        /// Path length, m.
        length: f64,
        /// Driving direction in the body frame, deg.
        direction_deg: f64,
    },
}

impl Segment {
    fn length(&self) -> f64 {
        match *self {
            Segment::Car { length, .. } | Segment::Crab { length, .. } => length,
        }
    }

    fn velocity(&self, speed: f64) -> [f64; 3] {
        match *self {
            Segment::Car { radius, .. } => [speed, 0.0, speed / radius],
            Segment::Crab { direction_deg, .. } => {
                let (s, c) = direction_deg.to_radians().sin_cos();
                [speed * c, speed * s, 0.0]
            }
        }
    }
}

/// What the placement of a drive optimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Purpose {
    /// Steepest mean uphill grade along the path (p1).
    Uphill,
    /// Steepest mean downhill grade (p1).
    Downhill,
    /// Largest cross grade with little along grade (p3, with curves p4).
    Across,
    /// Smallest slope (p2; with curves p5, p6).
    Flat,
    /// Widest range of grades along and across (all effects).
    Mixed,
}

/// One drive of the campaign.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveDesign {
    /// Name (letter of Fig. 4.2 and what it does).
    pub name: &'static str,
    /// The effect it is meant to excite.
    pub purpose: Purpose,
    /// Segments.
    pub segments: Vec<Segment>,
    /// Weight in (4.17) (0.5 for o and s, as in §4.1.3).
    pub weight: f64,
}

const STRAIGHT: f64 = f64::INFINITY;

/// A car-like segment (radius ∞: straight).
pub fn car(length: f64, radius: f64) -> Segment {
    Segment::Car { length, radius }
}

/// A crab-like segment.
pub fn crab(length: f64, direction_deg: f64) -> Segment {
    Segment::Crab {
        length,
        direction_deg,
    }
}

/// The 19 drives b)–t): b–p short (5–15 m), one effect each; q–t long
/// (25–40 m), combined.
pub fn thesis_drives() -> Vec<DriveDesign> {
    use Purpose::*;
    let d = |name, purpose, segments: Vec<Segment>| DriveDesign {
        name,
        purpose,
        segments,
        weight: 1.0,
    };
    let mut drives = vec![
        d("b_uphill_car", Uphill, vec![car(10.0, STRAIGHT)]),
        d("c_downhill_car", Downhill, vec![car(12.0, STRAIGHT)]),
        d("d_uphill_crab", Uphill, vec![crab(8.0, 90.0)]),
        d("e_downhill_crab", Downhill, vec![crab(8.0, -45.0)]),
        d("f_across_car", Across, vec![car(12.0, STRAIGHT)]),
        d("g_across_crab", Across, vec![crab(10.0, 90.0)]),
        d("h_flat_car", Flat, vec![car(12.0, STRAIGHT)]),
        d("i_flat_crab", Flat, vec![crab(8.0, -90.0)]),
        d("j_flat_left", Flat, vec![car(9.0, 5.0)]),
        d("k_flat_right", Flat, vec![car(9.0, -4.0)]),
        d("l_slope_left", Across, vec![car(10.0, 6.0)]),
        d("m_slope_right", Across, vec![car(10.0, -6.0)]),
        d(
            "n_crab_diagonal",
            Mixed,
            vec![crab(6.0, 45.0), crab(5.0, -45.0)],
        ),
        d(
            "o_s_curve",
            Mixed,
            vec![car(5.0, 5.0), car(5.0, -5.0), car(4.0, STRAIGHT)],
        ),
        d(
            "p_downhill_curve",
            Downhill,
            vec![car(6.0, STRAIGHT), car(8.0, 10.0)],
        ),
        d(
            "q_long_car",
            Mixed,
            vec![car(10.0, STRAIGHT), car(10.0, 8.0), car(10.0, STRAIGHT)],
        ),
        d(
            "r_long_crab",
            Mixed,
            vec![crab(10.0, 0.0), crab(10.0, 90.0), crab(8.0, 45.0)],
        ),
        d(
            "s_long_s_curve",
            Mixed,
            vec![
                car(8.0, STRAIGHT),
                car(9.0, 7.0),
                car(9.0, -7.0),
                car(9.0, STRAIGHT),
            ],
        ),
        d(
            "t_long_mixed",
            Mixed,
            vec![
                car(9.0, STRAIGHT),
                car(8.0, -8.0),
                car(8.0, STRAIGHT),
                car(7.0, 9.0),
                car(6.0, STRAIGHT),
            ],
        ),
    ];
    for dr in &mut drives {
        if dr.name.starts_with("o_") || dr.name.starts_with("s_") {
            dr.weight = 0.5;
        }
    }
    drives
}

/// The profile rows of a drive at `speed` m/s.
pub fn profile_rows(design: &DriveDesign, speed: f64) -> Vec<(f64, [f64; 3])> {
    let mut rows = Vec::new();
    let mut t = 0.0;
    for (i, s) in design.segments.iter().enumerate() {
        if i > 0 {
            t += SEGMENT_BLEND_S;
        }
        let v = s.velocity(speed);
        rows.push((t, v));
        t += s.length() / speed;
        rows.push((t, v));
    }
    rows.push((t + STOP_RAMP_S, [0.0; 3]));
    rows
}

/// Grades along a nominal path: mean along grade (uphill positive), mean
/// |cross grade|, mean slope, and the ranges of both grades (all tan).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathGrades {
    /// Mean of ∇h · d (d the direction of travel).
    pub along: f64,
    /// Mean |∇h · d⊥|.
    pub across: f64,
    /// Mean |∇h|.
    pub slope: f64,
    /// max − min of the along grade.
    pub along_range: f64,
    /// max − min of the cross grade.
    pub across_range: f64,
}

/// The grades of the terrain along `path` (poses at small spacing).
pub fn path_grades(terrain: &Terrain, path: &[[f64; 3]]) -> PathGrades {
    let (mut along, mut across, mut slope, mut n) = (0.0, 0.0, 0.0, 0.0);
    let (mut a_lo, mut a_hi, mut c_lo, mut c_hi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for w in path.windows(2) {
        let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
        let ds = dx.hypot(dy);
        if ds < 1e-6 {
            continue;
        }
        let g = terrain.sample([w[0][0], w[0][1]]).gradient;
        let a = (g[0] * dx + g[1] * dy) / ds;
        let c = (-g[0] * dy + g[1] * dx) / ds;
        along += a * ds;
        across += c.abs() * ds;
        slope += g[0].hypot(g[1]) * ds;
        n += ds;
        (a_lo, a_hi, c_lo, c_hi) = (a_lo.min(a), a_hi.max(a), c_lo.min(c), c_hi.max(c));
    }
    let n = n.max(1e-9);
    PathGrades {
        along: along / n,
        across: across / n,
        slope: slope / n,
        along_range: (a_hi - a_lo).max(0.0),
        across_range: (c_hi - c_lo).max(0.0),
    }
}

fn score(purpose: Purpose, g: &PathGrades) -> f64 {
    match purpose {
        Purpose::Uphill => g.along,
        Purpose::Downhill => -g.along,
        Purpose::Across => g.across - 2.0 * g.along.abs(),
        Purpose::Flat => -g.slope,
        Purpose::Mixed => g.along_range + g.across_range,
    }
}

/// A placed drive.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacedDrive {
    /// The design.
    pub design: DriveDesign,
    /// Profile rows.
    pub rows: Vec<(f64, [f64; 3])>,
    /// Start pose (x, y, θ) with θ in rad.
    pub start: [f64; 3],
    /// Terrain grades along the nominal path.
    pub grades: PathGrades,
    /// Nominal path length, m.
    pub length: f64,
}

/// Places every design on `terrain` (map `bounds` shrunk by a margin), starts
/// at least 3 m apart.
pub fn place_drives(
    terrain: &Terrain,
    designs: &[DriveDesign],
    speed: f64,
) -> Result<Vec<PlacedDrive>, String> {
    const MARGIN: f64 = 2.0;
    const GRID: f64 = 2.5;
    const MIN_START_SEPARATION: f64 = 3.0;
    let [x0, x1, y0, y1] = terrain.bounds;
    let inside = |p: &[f64; 3]| {
        p[0] >= x0 + MARGIN && p[0] <= x1 - MARGIN && p[1] >= y0 + MARGIN && p[1] <= y1 - MARGIN
    };
    let mut placed: Vec<PlacedDrive> = Vec::new();
    for design in designs {
        let rows = profile_rows(design, speed);
        let profile = VelocityProfile::from_rows(design.name, &rows).map_err(|e| e.to_string())?;
        // About 0.5 m between the poses the placement search scores.
        let stride = ((0.5 / (speed * 0.05)) as usize).max(1);
        let reference: Vec<[f64; 3]> = profile
            .nominal_path([0.0; 3], 0.05)
            .into_iter()
            .step_by(stride)
            .collect();
        let mut best: Option<(f64, [f64; 3])> = None;
        let nx = ((x1 - x0) / GRID) as usize;
        let ny = ((y1 - y0) / GRID) as usize;
        for i in 0..=nx {
            for j in 0..=ny {
                let (x, y) = (x0 + i as f64 * GRID, y0 + j as f64 * GRID);
                if placed
                    .iter()
                    .any(|p| (p.start[0] - x).hypot(p.start[1] - y) < MIN_START_SEPARATION)
                {
                    continue;
                }
                for k in 0..24 {
                    let theta = (k as f64 * 15.0).to_radians();
                    let (s, c) = theta.sin_cos();
                    let path: Vec<[f64; 3]> = reference
                        .iter()
                        .map(|p| {
                            [
                                x + c * p[0] - s * p[1],
                                y + s * p[0] + c * p[1],
                                theta + p[2],
                            ]
                        })
                        .collect();
                    if !path.iter().all(inside) {
                        continue;
                    }
                    let value = score(design.purpose, &path_grades(terrain, &path));
                    if best.is_none_or(|(b, _)| value > b) {
                        best = Some((value, [x, y, theta]));
                    }
                }
            }
        }
        let (_, start) =
            best.ok_or_else(|| format!("drive {} does not fit on the map", design.name))?;
        let path = profile.nominal_path(start, 0.05);
        let end = path[path.len() - 1];
        let length = profile.path_length();
        if (end[0] - start[0]).hypot(end[1] - start[1]) < LOOP_CLOSURE_RATIO * length {
            return Err(format!("drive {} closes a loop", design.name));
        }
        placed.push(PlacedDrive {
            design: design.clone(),
            rows,
            start,
            grades: path_grades(terrain, &path),
            length,
        });
    }
    Ok(placed)
}

/// Options of a generated campaign file.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignOptions {
    /// Name of the campaign.
    pub name: String,
    /// Terrain name (built-in) the drives are placed on.
    pub terrain: String,
    /// The true slip parameters the simulator injects.
    pub truth: [f64; 6],
    /// Drive speed, m/s.
    pub speed: f64,
    /// 1σ of a measured coordinate, m.
    pub position_noise: f64,
    /// 1σ of a measured heading, deg.
    pub heading_noise_deg: f64,
    /// Seed of the endpoint noise.
    pub seed: u64,
    /// Profile directory relative to the campaign file.
    pub profile_dir: String,
}

/// The campaign file text for `drives`.
pub fn campaign_text(options: &CampaignOptions, drives: &[PlacedDrive]) -> String {
    let o = options;
    let total: f64 = drives.iter().map(|d| d.length).sum();
    let mut text = format!(
        "# Calibration campaign (§4.1.3, Fig. 4.2): {n} drives of {lo:.0}–{hi:.0} m ({total:.0} m in all) on the\n\
         # `{terrain}` map, car-like and crab-like, none closing a loop, on the kinematic simulator with the\n\
         # exact Eq. (4.2) body slip of known parameters. Endpoints are measured with {pn} m (1σ per\n\
         # coordinate) and {hn}° (1σ heading) of noise, like a total station on fiducial markers.\n\
         # Generated by `etna-calibrate generate` (tools/etna-calibrate/src/generator.rs): edit the\n\
         # generator, not this file. Grades per drive: mean along-track grade (uphill +), mean |cross grade|.\n\
         #\n\
         #   etna-calibrate campaign deploy/scenarios/{name}.toml --out out/{name}\n\
         #   etna-calibrate fit out/{name}\n\n\
         [campaign]\n\
         name = \"{name}\"\n\
         description = \"19 calibration drives on the {terrain} map, Eq. (4.2) slip with known p\"\n\
         seed = {seed}\n\
         position_noise = {pn}\n\
         heading_noise_deg = {hn}\n\
         settle_s = 2.0\n\n\
         [simulator]\n\
         kind = \"kinematic\"\n\
         seed = 1\n\n\
         [simulator.kinematic]\n\
         terrain = \"{terrain}\"\n\n\
         [simulator.body_slip]\n\
         p = [{p}]\n\n\
         [controller]\n\
         rate_hz = 50\n",
        n = drives.len(),
        lo = drives.iter().map(|d| d.length).fold(f64::MAX, f64::min),
        hi = drives.iter().map(|d| d.length).fold(0.0, f64::max),
        terrain = o.terrain,
        pn = o.position_noise,
        hn = o.heading_noise_deg,
        name = o.name,
        seed = o.seed,
        p = o.truth.map(|v| format!("{v}")).join(", "),
    );
    for d in drives {
        text.push_str(&format!(
            "\n[[drive]]   # {:.1} m, along {:+.1}°, across {:.1}°\nname = \"{}\"\nprofile = \"{}/{}.csv\"\nstart = [{:.2}, {:.2}, {:.1}]\nweight = {:.1}\n",
            d.length,
            d.grades.along.atan().to_degrees(),
            d.grades.across.atan().to_degrees(),
            d.design.name,
            o.profile_dir,
            d.design.name,
            d.start[0],
            d.start[1],
            d.start[2].to_degrees(),
            d.design.weight,
        ));
    }
    text
}

/// The CSV text of a placed drive's profile.
pub fn profile_text(drive: &PlacedDrive, speed: f64) -> String {
    format!(
        "# {} ({:?}, {:.1} m at {speed} m/s): generated by `etna-calibrate generate`\n{}",
        drive.design.name,
        drive.design.purpose,
        drive.length,
        VelocityProfile::csv_of(&drive.rows)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_thesis_drives_are_5_to_40_m_and_each_sits_where_its_effect_dominates() {
        let terrain = Terrain::etna();
        let drives = place_drives(&terrain, &thesis_drives(), 0.25).unwrap();
        assert_eq!(drives.len(), 19);
        for d in &drives {
            assert!(
                (5.0..=40.0).contains(&d.length),
                "{} {:.1} m",
                d.design.name,
                d.length
            );
            let g = d.grades;
            let deg = |t: f64| t.atan().to_degrees();
            match d.design.purpose {
                Purpose::Uphill => assert!(deg(g.along) > 7.0, "{} {g:?}", d.design.name),
                Purpose::Downhill => assert!(deg(g.along) < -7.0, "{} {g:?}", d.design.name),
                Purpose::Across => {
                    assert!(
                        deg(g.across) > 7.0 && deg(g.along.abs()) < 3.0,
                        "{} {g:?}",
                        d.design.name
                    )
                }
                Purpose::Flat => assert!(deg(g.slope) < 4.0, "{} {g:?}", d.design.name),
                Purpose::Mixed => assert!(
                    g.along_range + g.across_range > 0.1,
                    "{} {g:?}",
                    d.design.name
                ),
            }
        }
        let car_like = drives
            .iter()
            .filter(|d| d.rows.iter().all(|(_, v)| v[1] == 0.0))
            .count();
        let crab_like = drives
            .iter()
            .filter(|d| d.rows.iter().all(|(_, v)| v[2] == 0.0))
            .count();
        assert!(
            car_like >= 10 && crab_like >= 5,
            "{car_like} car, {crab_like} crab"
        );
    }
}
