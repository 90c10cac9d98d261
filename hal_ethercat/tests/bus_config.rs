//! The bus file of the LRU2 (`config/ethercat/lru2.toml`) loads; an
//! inconsistent one is refused at load with file:line naming the slave; a
//! bus scan that does not match is refused before operation, naming the
//! slave.

use etna_hal_ethercat::bus_config::{AxisKind, BusConfig, DiscoveredSlave, DRIVES};
use etna_hal_ethercat::pdo::{RX_SIZE, TX_SIZE};
use std::path::Path;

fn shipped() -> (String, &'static Path) {
    let path = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/ethercat/lru2.toml"
    ));
    (std::fs::read_to_string(path).unwrap(), path)
}

fn scan(c: &BusConfig) -> Vec<DiscoveredSlave> {
    c.slave
        .iter()
        .map(|s| DiscoveredSlave {
            position: s.position,
            vendor_id: s.vendor_id,
            product_code: s.product_code,
            output_bytes: RX_SIZE,
            input_bytes: TX_SIZE,
        })
        .collect()
}

#[test]
fn the_lru2_bus_loads_with_every_wheel_and_steering_axis_once() {
    let (text, path) = shipped();
    let c = BusConfig::parse(path, &text).unwrap();
    assert_eq!(c.slave.len(), DRIVES);
    assert_eq!(c.bus.cycle_us, 1000);
    for kind in [AxisKind::Wheel, AxisKind::Steering] {
        let mut idx: Vec<usize> = c
            .slave
            .iter()
            .filter(|s| s.axis == kind)
            .map(|s| s.index)
            .collect();
        idx.sort();
        assert_eq!(idx, [0, 1, 2, 3], "{kind:?}");
    }
    // The rated 1000 ‰ is 0.9 · 100 · 0.05 N m = 4.5 N m at the wheel.
    let w = c.slave[0].units();
    assert_eq!(w.torque_to_permille(4.5).unwrap(), 1000);
    c.check_against(&scan(&c)).unwrap();
}

/// `text` with the `n`-th `[[slave]]`'s `key = …` line replaced by `line`.
fn with(text: &str, n: usize, key: &str, line: &str) -> String {
    let mut slave = None;
    let mut seen = 0;
    text.lines()
        .map(|l| {
            if l.trim() == "[[slave]]" {
                slave = Some(seen);
                seen += 1;
            }
            if slave == Some(n) && l.starts_with(&format!("{key} =")) {
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

fn slave_header_line(text: &str, n: usize) -> usize {
    text.lines()
        .enumerate()
        .filter(|(_, l)| l.trim() == "[[slave]]")
        .nth(n)
        .unwrap()
        .0
        + 1
}

#[test]
fn an_inconsistent_bus_file_is_refused_with_the_line_of_its_slave() {
    let (text, path) = shipped();
    for (n, key, line, reason) in [
        (
            3,
            "position",
            "position = 0",
            "ring position 0 is `wheel_fl`'s",
        ),
        (
            5,
            "index",
            "index = 0",
            "Steering 0 is driven by `steering_fl`",
        ),
        (
            2,
            "gear_ratio",
            "gear_ratio = 0.0",
            "`gear_ratio` must be finite and > 0",
        ),
        (
            6,
            "name",
            "name = \"wheel_fl\"",
            "the name is used by slave 1",
        ),
        (7, "index", "index = 4", "`index` must be 0…3"),
        (
            1,
            "direction",
            "direction = 2.0",
            "`direction` must be 1 or -1",
        ),
    ] {
        let bad = with(&text, n, key, line);
        let e = BusConfig::parse(path, &bad).unwrap_err();
        assert_eq!(e.line, Some(slave_header_line(&bad, n)), "{line}: {e}");
        assert!(e.reason.contains(reason), "{line}: {e}");
        assert!(e.to_string().contains("lru2.toml:"), "{e}");
    }
    // Seven drives, an unknown key, a bad cycle: refused with their line.
    let seven = text[..text.rfind("[[slave]]").unwrap()].to_string();
    let e = BusConfig::parse(path, &seven).unwrap_err();
    assert!(e.reason.contains("7 `[[slave]]` given"), "{e}");
    let typo = text.replacen("gear_ratio =", "gear_ration =", 1);
    let e = BusConfig::parse(path, &typo).unwrap_err();
    assert!(e.reason.contains("gear_ration") && e.line.is_some(), "{e}");
    let slow = text.replace("cycle_us = 1000", "cycle_us = 50000");
    let e = BusConfig::parse(path, &slow).unwrap_err();
    assert_eq!(
        e.line,
        text.lines()
            .position(|l| l.starts_with("cycle_us"))
            .map(|i| i + 1)
    );
    // The frame timeout: 2 ms unless given, refused outside 100 µs…1 s at its line.
    assert_eq!(
        BusConfig::parse(path, &text).unwrap().bus.frame_timeout_us,
        2000
    );
    let patient = text.replace(
        "cycle_us = 1000",
        "cycle_us = 1000\nframe_timeout_us = 5000000",
    );
    let e = BusConfig::parse(path, &patient).unwrap_err();
    assert!(
        e.reason
            .contains("`frame_timeout_us` must be 100…1000000 µs, got 5000000"),
        "{e}"
    );
    assert_eq!(
        e.line,
        patient
            .lines()
            .position(|l| l.starts_with("frame_timeout_us"))
            .map(|i| i + 1)
    );
    // Where the frames pass in the SYNC0 cycle: half of it unless given,
    // refused beyond the cycle at its line.
    assert_eq!(
        BusConfig::parse(path, &text).unwrap().bus.sync0_shift_us(),
        500
    );
    let late = text.replace("cycle_us = 1000", "cycle_us = 1000\nsync0_shift_us = 1000");
    let e = BusConfig::parse(path, &late).unwrap_err();
    assert!(
        e.reason
            .contains("`sync0_shift_us` must be 0…999 µs (within the cycle), got 1000"),
        "{e}"
    );
    assert_eq!(
        e.line,
        late.lines()
            .position(|l| l.starts_with("sync0_shift_us"))
            .map(|i| i + 1)
    );
}

#[test]
fn a_bus_cycle_other_than_the_hal_tick_is_refused_at_its_line() {
    let (text, path) = shipped();
    let line = text
        .lines()
        .position(|l| l.starts_with("cycle_us"))
        .map(|i| i + 1);
    // Within what a drive could do, but not one frame per 1 ms HAL tick:
    // SYNC0, the DC phase lock and the emulator's plant step would drift
    // from the tick.
    for cycle in [250, 750, 999, 1001, 2000, 10_000] {
        let other = text.replace("cycle_us = 1000", &format!("cycle_us = {cycle}"));
        let e = BusConfig::parse(path, &other).unwrap_err();
        assert_eq!(e.line, line, "{cycle}: {e}");
        assert!(
            e.reason.contains(&format!(
                "`cycle_us` = {cycle} but the HAL ticks every 1000 µs"
            )) && e.reason.contains("set it to 1000"),
            "{e}"
        );
        assert!(e.to_string().contains("lru2.toml:"), "{e}");
    }
    assert_eq!(
        u64::from(BusConfig::parse(path, &text).unwrap().bus.cycle_us) * 1000,
        etna_contracts::TICK_NS
    );
}

#[test]
fn a_bus_scan_that_does_not_match_is_refused_naming_the_slave() {
    let (text, path) = shipped();
    let c = BusConfig::parse(path, &text).unwrap();
    let good = scan(&c);
    let mut short = good.clone();
    short.pop();
    let e = c.check_against(&short).unwrap_err();
    assert!(
        e.contains("`steering_rr`: nothing at ring position 7") && e.contains("7 SubDevices"),
        "{e}"
    );
    let mut identity = good.clone();
    identity[4].product_code = 0x1234;
    let e = c.check_against(&identity).unwrap_err();
    assert!(
        e.contains("`wheel_rl` at position 4") && e.contains("0x1234"),
        "{e}"
    );
    let mut pdo = good.clone();
    pdo[7].input_bytes = 14;
    let e = c.check_against(&pdo).unwrap_err();
    assert!(e.contains("`steering_rr`") && e.contains("14 B in"), "{e}");
    let mut moved = good;
    moved[0].position = 9;
    let e = c.check_against(&moved).unwrap_err();
    assert!(e.contains("`wheel_fl`: nothing at ring position 0"), "{e}");
}
