//! The EtherCAT bus of the LRU in TOML (`config/ethercat/*.toml`): the
//! network interface and cycle, and per SubDevice its ring position,
//! identity, the axis it drives and that axis' units. Refused at load with
//! file:line when inconsistent, and checked against the SubDevices the bus
//! scan finds before any goes to operation, naming the slave.
//!
//! ```toml
//! [bus]
//! interface = "eth1"
//! cycle_us = 1000
//! frame_timeout_us = 2000   # optional: a frame not back by then fails the cycle
//! sync0_shift_us = 500      # optional: where in the SYNC0 cycle the frames pass
//!
//! [[slave]]
//! name = "wheel_fl"
//! position = 0
//! vendor_id = 0x9a          # Elmo Motion Control
//! product_code = 0x30924
//! axis = "wheel"            # or "steering"
//! index = 0                 # wheel / steering 0…3 (FL, FR, RL, RR)
//! counts_per_revolution = 4096
//! gear_ratio = 100.0
//! rated_torque_nm = 0.05
//! rated_current_a = 2.0
//! efficiency = 0.9
//! direction = 1.0
//! ```

use crate::axis::AxisUnits;
use crate::pdo::{RX_SIZE, TX_SIZE};
use etna_config::ConfigError;
use etna_contracts::TICK_NS;
use serde::Deserialize;
use std::path::Path;

/// Number of drives of the LRU: four wheels and four steering axes.
pub const DRIVES: usize = 8;

/// The only bus cycle accepted, µs: the HAL's tick ([`TICK_NS`]), since
/// the HAL exchanges one process-data frame per tick.
pub const CYCLE_US: u64 = TICK_NS / 1000;

/// `[bus]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {
    /// The network interface of the MainDevice.
    pub interface: String,
    /// Bus cycle, µs: must be [`CYCLE_US`] (1000, the HAL's 1 kHz tick),
    /// the period of SYNC0 and of the frames the HAL exchanges.
    pub cycle_us: u32,
    /// How long the MainDevice waits for a frame to come back, µs, before
    /// the exchange fails (the robot's safe state follows). Default 2000:
    /// two cycles, so that a pulled cable is noticed within three.
    #[serde(default = "default_frame_timeout_us")]
    pub frame_timeout_us: u32,
    /// Where in the SYNC0 cycle the cyclic frame passes the DC reference
    /// clock, µs after SYNC0 (ethercrab's `sync0_shift`): the drives take
    /// its outputs at the next SYNC0, `cycle_us − sync0_shift_us` later.
    /// Default half the cycle, which leaves the HAL half a cycle of
    /// lateness before a frame misses its SYNC0. 0 … `cycle_us` − 1.
    #[serde(default)]
    pub sync0_shift_us: Option<u32>,
}

impl BusSection {
    /// `sync0_shift_us`, or its default of half the cycle.
    pub fn sync0_shift_us(&self) -> u32 {
        self.sync0_shift_us.unwrap_or(self.cycle_us / 2)
    }
}

fn default_frame_timeout_us() -> u32 {
    2_000
}

/// What a drive moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AxisKind {
    /// A wheel's propulsion (CSV or CST).
    Wheel,
    /// A wheel's steering (CSP).
    Steering,
}

/// One `[[slave]]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlaveEntry {
    /// Name in diagnostics and errors.
    pub name: String,
    /// Position in the ring, 0 = next to the MainDevice.
    pub position: u16,
    /// Vendor ID (SII / 0x1018:1).
    pub vendor_id: u32,
    /// Product code (0x1018:2).
    pub product_code: u32,
    /// The axis it drives.
    pub axis: AxisKind,
    /// Which wheel or steering axis, 0…3 (FL, FR, RL, RR).
    pub index: usize,
    /// Encoder counts per motor revolution.
    pub counts_per_revolution: f64,
    /// Gear ratio.
    pub gear_ratio: f64,
    /// Rated motor torque (0x6076), N m.
    pub rated_torque_nm: f64,
    /// Rated motor current (0x6075), A.
    pub rated_current_a: f64,
    /// Gear efficiency.
    pub efficiency: f64,
    /// ±1.
    pub direction: f64,
}

impl SlaveEntry {
    /// The axis units of the entry.
    pub fn units(&self) -> AxisUnits {
        AxisUnits {
            counts_per_revolution: self.counts_per_revolution,
            gear_ratio: self.gear_ratio,
            rated_torque_nm: self.rated_torque_nm,
            rated_current_a: self.rated_current_a,
            efficiency: self.efficiency,
            direction: self.direction,
        }
    }
}

/// A whole bus file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusConfig {
    /// `[bus]`.
    pub bus: BusSection,
    /// `[[slave]]`, in file order.
    pub slave: Vec<SlaveEntry>,
}

/// What the bus scan reports of one SubDevice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DiscoveredSlave {
    /// Ring position.
    pub position: u16,
    /// Vendor ID.
    pub vendor_id: u32,
    /// Product code.
    pub product_code: u32,
    /// Bytes of its output (RxPDO) process data.
    pub output_bytes: usize,
    /// Bytes of its input (TxPDO) process data.
    pub input_bytes: usize,
}

/// 1-based line of the `n`-th (0-based) `[[slave]]` header in `text`.
fn slave_line(text: &str, n: usize) -> Option<usize> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim() == "[[slave]]")
        .nth(n)
        .map(|(i, _)| i + 1)
}

impl BusConfig {
    /// Parses and checks a bus file; errors name the file, the line of the
    /// offending `[[slave]]` (or key) and the reason.
    pub fn parse(file: &Path, text: &str) -> Result<Self, ConfigError> {
        let c: BusConfig = etna_config::parse_toml(file, text)?;
        let at_slave = |n: usize, reason: String| ConfigError {
            file: file.to_path_buf(),
            line: slave_line(text, n),
            column: slave_line(text, n).map(|_| 1),
            reason,
        };
        // The HAL releases one process-data frame per tick, and `cycle_us`
        // sets SYNC0, the DC phase lock and the emulator's plant step: any
        // other cycle than the tick's drifts them apart (as hal_sim refuses
        // a `tick_rate_hz` other than the tick's).
        if u64::from(c.bus.cycle_us) != CYCLE_US {
            return Err(ConfigError::at_key(
                file,
                text,
                "cycle_us",
                format!(
                    "`cycle_us` = {} but the HAL ticks every {CYCLE_US} µs \
                     (etna_contracts::TICK_NS) and sends one frame per tick; set it to {CYCLE_US}",
                    c.bus.cycle_us
                ),
            ));
        }
        if !(100..=1_000_000).contains(&c.bus.frame_timeout_us) {
            return Err(ConfigError::at_key(
                file,
                text,
                "frame_timeout_us",
                format!(
                    "`frame_timeout_us` must be 100…1000000 µs, got {}",
                    c.bus.frame_timeout_us
                ),
            ));
        }
        if c.bus.sync0_shift_us() >= c.bus.cycle_us {
            return Err(ConfigError::at_key(
                file,
                text,
                "sync0_shift_us",
                format!(
                    "`sync0_shift_us` must be 0…{} µs (within the cycle), got {}",
                    c.bus.cycle_us - 1,
                    c.bus.sync0_shift_us()
                ),
            ));
        }
        if c.bus.interface.trim().is_empty() {
            return Err(ConfigError::at_key(
                file,
                text,
                "interface",
                "`interface` must name a network interface",
            ));
        }
        if c.slave.len() != DRIVES {
            return Err(ConfigError::at_key(
                file,
                text,
                "slave",
                format!(
                    "the LRU has {DRIVES} drives (4 wheels, 4 steering); {} `[[slave]]` given",
                    c.slave.len()
                ),
            ));
        }
        for (n, s) in c.slave.iter().enumerate() {
            let name = &s.name;
            s.units()
                .validate()
                .map_err(|e| at_slave(n, format!("slave `{name}`: {e}")))?;
            if s.index >= 4 {
                return Err(at_slave(
                    n,
                    format!("slave `{name}`: `index` must be 0…3, got {}", s.index),
                ));
            }
            if let Some(m) = c.slave[..n].iter().position(|o| o.name == s.name) {
                return Err(at_slave(
                    n,
                    format!("slave `{name}`: the name is used by slave {} too", m + 1),
                ));
            }
            if let Some(o) = c.slave[..n].iter().find(|o| o.position == s.position) {
                return Err(at_slave(
                    n,
                    format!(
                        "slave `{name}`: ring position {} is `{}`'s already",
                        s.position, o.name
                    ),
                ));
            }
            if let Some(o) = c.slave[..n]
                .iter()
                .find(|o| o.axis == s.axis && o.index == s.index)
            {
                return Err(at_slave(
                    n,
                    format!(
                        "slave `{name}`: {:?} {} is driven by `{}` already",
                        s.axis, s.index, o.name
                    ),
                ));
            }
            if usize::from(s.position) >= DRIVES {
                return Err(at_slave(
                    n,
                    format!(
                        "slave `{name}`: ring position {} beyond the {DRIVES} drives",
                        s.position
                    ),
                ));
            }
        }
        Ok(c)
    }

    /// Checks the bus scan against the file before any SubDevice goes to
    /// operation: count, identity and process-data sizes; the error names
    /// the slave.
    pub fn check_against(&self, found: &[DiscoveredSlave]) -> Result<(), String> {
        if found.len() != self.slave.len() {
            let count = format!(
                "the bus has {} SubDevices, the configuration {}",
                found.len(),
                self.slave.len()
            );
            if let Some(s) = self
                .slave
                .iter()
                .find(|s| !found.iter().any(|d| d.position == s.position))
            {
                return Err(format!(
                    "slave `{}`: nothing at ring position {} ({count})",
                    s.name, s.position
                ));
            }
            if let Some(d) = found
                .iter()
                .find(|d| !self.slave.iter().any(|s| s.position == d.position))
            {
                return Err(format!(
                    "the SubDevice at ring position {} (vendor {:#x} product {:#x}) \
                     is not configured ({count})",
                    d.position, d.vendor_id, d.product_code
                ));
            }
            return Err(count);
        }
        for s in &self.slave {
            let Some(d) = found.iter().find(|d| d.position == s.position) else {
                return Err(format!(
                    "slave `{}`: nothing at ring position {}",
                    s.name, s.position
                ));
            };
            if (d.vendor_id, d.product_code) != (s.vendor_id, s.product_code) {
                return Err(format!(
                    "slave `{}` at position {}: vendor {:#x} product {:#x} found, \
                     {:#x} / {:#x} configured",
                    s.name, s.position, d.vendor_id, d.product_code, s.vendor_id, s.product_code
                ));
            }
            if (d.output_bytes, d.input_bytes) != (RX_SIZE, TX_SIZE) {
                return Err(format!(
                    "slave `{}` at position {}: process data {} B out / {} B in, \
                     the mapping needs {RX_SIZE} / {TX_SIZE}",
                    s.name, s.position, d.output_bytes, d.input_bytes
                ));
            }
        }
        Ok(())
    }
}
