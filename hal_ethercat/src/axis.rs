//! Units of one drive axis: the HAL speaks SI at the joint (rad, rad/s,
//! N m at the wheel or steering axis), the drive speaks encoder counts at
//! the motor and per mille of the motor's rated torque. The LRU's drive
//! trains are RoboDrive ILM motors behind Harmonic Drive gears (§2.1.3,
//! HFUC11-100: ratio 100).

/// One axis' drive train.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisUnits {
    /// Encoder counts per motor revolution.
    pub counts_per_revolution: f64,
    /// Motor revolutions per output revolution.
    pub gear_ratio: f64,
    /// The motor's rated torque (0x6076), N m.
    pub rated_torque_nm: f64,
    /// The motor's rated current (0x6075), A: 0x6078 is per mille of it.
    pub rated_current_a: f64,
    /// Gear efficiency in (0, 1]: output torque = η · ratio · motor torque.
    pub efficiency: f64,
    /// +1, or −1 where the drive counts against the axis' positive sense.
    pub direction: f64,
}

/// A value that does not fit the drive's integer range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutOfRange {
    /// The value in drive units, before conversion to the integer type.
    pub value: f64,
}

impl AxisUnits {
    /// Checks the parameters: positive and finite, efficiency ≤ 1,
    /// direction ±1. The error names the field.
    pub fn validate(&self) -> Result<(), String> {
        for (key, v) in [
            ("counts_per_revolution", self.counts_per_revolution),
            ("gear_ratio", self.gear_ratio),
            ("rated_torque_nm", self.rated_torque_nm),
            ("rated_current_a", self.rated_current_a),
            ("efficiency", self.efficiency),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("`{key}` must be finite and > 0, got {v}"));
            }
        }
        if self.efficiency > 1.0 {
            return Err(format!("`efficiency` must be ≤ 1, got {}", self.efficiency));
        }
        if self.direction != 1.0 && self.direction != -1.0 {
            return Err(format!(
                "`direction` must be 1 or -1, got {}",
                self.direction
            ));
        }
        Ok(())
    }

    fn counts_per_radian(&self) -> f64 {
        self.direction * self.counts_per_revolution * self.gear_ratio / std::f64::consts::TAU
    }

    /// Output torque of the rated motor torque, N m (1000 ‰).
    fn rated_output_torque(&self) -> f64 {
        self.efficiency * self.gear_ratio * self.rated_torque_nm
    }

    /// 0x6078 (per mille of the rated current) → motor current, A.
    pub fn current_from_per_mille(&self, per_mille: i16) -> f64 {
        f64::from(per_mille) * 1e-3 * self.rated_current_a
    }

    /// Motor current, A → 0x6078 per mille of the rated current.
    pub fn per_mille_from_current(&self, current_a: f64) -> Result<i16, OutOfRange> {
        let v = 1000.0 * current_a / self.rated_current_a;
        if v.is_finite() && (f64::from(i16::MIN)..=f64::from(i16::MAX)).contains(&v.round()) {
            Ok(v.round() as i16)
        } else {
            Err(OutOfRange { value: v })
        }
    }

    /// Output angle, rad → 0x607A / 0x6064 counts.
    pub fn position_to_counts(&self, rad: f64) -> Result<i32, OutOfRange> {
        to_i32(rad * self.counts_per_radian())
    }

    /// Counts → output angle, rad.
    pub fn counts_to_position(&self, counts: i32) -> f64 {
        f64::from(counts) / self.counts_per_radian()
    }

    /// Output speed, rad/s → 0x60FF / 0x606C counts/s.
    pub fn velocity_to_counts(&self, rad_s: f64) -> Result<i32, OutOfRange> {
        to_i32(rad_s * self.counts_per_radian())
    }

    /// Counts/s → output speed, rad/s.
    pub fn counts_to_velocity(&self, counts_s: i32) -> f64 {
        f64::from(counts_s) / self.counts_per_radian()
    }

    /// Output torque, N m → 0x6071 / 0x6077 per mille of the rated torque.
    pub fn torque_to_permille(&self, nm: f64) -> Result<i16, OutOfRange> {
        let v = self.direction * 1000.0 * nm / self.rated_output_torque();
        if v.is_finite() && (f64::from(i16::MIN)..=f64::from(i16::MAX)).contains(&v.round()) {
            Ok(v.round() as i16)
        } else {
            Err(OutOfRange { value: v })
        }
    }

    /// Per mille → output torque, N m.
    pub fn permille_to_torque(&self, permille: i16) -> f64 {
        self.direction * f64::from(permille) * self.rated_output_torque() / 1000.0
    }
}

fn to_i32(v: f64) -> Result<i32, OutOfRange> {
    let r = v.round();
    if r.is_finite() && (f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&r) {
        Ok(r as i32)
    } else {
        Err(OutOfRange { value: v })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wheel drive: 4096-count encoder, HFUC11-100, ILM38 0.05 N m rated
    /// (5 N m nominal at the output, §2.1.3).
    fn wheel() -> AxisUnits {
        AxisUnits {
            counts_per_revolution: 4096.0,
            gear_ratio: 100.0,
            rated_torque_nm: 0.05,
            rated_current_a: 2.0,
            efficiency: 1.0,
            direction: 1.0,
        }
    }

    #[test]
    fn si_values_round_trip_through_drive_units_within_one_count() {
        for dir in [1.0, -1.0] {
            let a = AxisUnits {
                direction: dir,
                ..wheel()
            };
            a.validate().unwrap();
            let one_count = std::f64::consts::TAU / (4096.0 * 100.0);
            for rad in [-3.0, -0.1, 0.0, 0.7, 2.5] {
                let c = a.position_to_counts(rad).unwrap();
                assert!((a.counts_to_position(c) - rad).abs() <= 0.5 * one_count);
                let v = a.velocity_to_counts(rad * 4.0).unwrap();
                assert!((a.counts_to_velocity(v) - rad * 4.0).abs() <= 0.5 * one_count);
            }
            // One output revolution is 409 600 counts at the motor.
            assert_eq!(
                a.position_to_counts(std::f64::consts::TAU).unwrap(),
                (dir * 409_600.0) as i32
            );
            // 5 N m at the output is the rated torque: 1000 ‰.
            assert_eq!(a.torque_to_permille(5.0).unwrap(), (dir * 1000.0) as i16);
            assert!(
                (a.permille_to_torque(a.torque_to_permille(-1.234).unwrap()) + 1.234).abs() < 0.005
            );
        }
    }

    #[test]
    fn values_beyond_the_integer_range_and_bad_parameters_are_refused() {
        let a = wheel();
        assert!(a.position_to_counts(1e9).is_err());
        assert!(a.velocity_to_counts(f64::NAN).is_err());
        assert!(a.torque_to_permille(1e6).is_err());
        let bad = AxisUnits {
            efficiency: 1.2,
            ..wheel()
        };
        assert!(bad.validate().unwrap_err().contains("efficiency"));
        let bad = AxisUnits {
            direction: 0.5,
            ..wheel()
        };
        assert!(bad.validate().unwrap_err().contains("direction"));
        let bad = AxisUnits {
            gear_ratio: 0.0,
            ..wheel()
        };
        assert!(bad.validate().unwrap_err().contains("gear_ratio"));
    }
}
