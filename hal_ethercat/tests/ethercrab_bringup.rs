//! ethercrab's MainDevice against the SubDevice emulator in process,
//! through ethercrab's PDU hooks (`PduTx::next_sendable_frame` →
//! `send_blocking` into the emulator, its answer → `PduRx::receive_frame`),
//! no sockets. The loop is lockstep: poll the MainDevice's future, carry
//! every frame it has queued through the emulator and back, poll again.

use ethercrab::{
    MainDevice, MainDeviceConfig, PduRx, PduStorage, PduTx, RetryBehaviour, SubDeviceGroup,
    Timeouts,
};
use etna_hal_ethercat::bus_config::{BusConfig, DiscoveredSlave};
use etna_hal_ethercat::emulator::{AlState, Emulator};
use etna_hal_ethercat::pdo::{RX_SIZE, TX_SIZE};
use std::cell::Cell;
use std::future::Future;
use std::path::Path;
use std::pin::pin;
use std::task::{Context, Poll, Waker};
use std::time::Duration;

const MAX_SUBDEVICES: usize = 16;
const MAX_PDU_DATA: usize = PduStorage::element_size(1100);
const MAX_FRAMES: usize = 16;
/// The whole process image: 8 × (16 B out + 18 B in).
const MAX_PDI: usize = 8 * (RX_SIZE + TX_SIZE);

type SafeOpGroup = SubDeviceGroup<
    MAX_SUBDEVICES,
    MAX_PDI,
    ethercrab::DefaultLock,
    ethercrab::subdevice_group::SafeOp,
>;

fn config() -> BusConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/ethercat/lru2.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    BusConfig::parse(&path, &text).unwrap()
}

/// The wire between ethercrab and the emulator.
struct Link<'sto> {
    tx: PduTx<'sto>,
    rx: PduRx<'sto>,
    emulator: Emulator,
    answer: Vec<u8>,
    /// The MainDevice's clock: the emulator's time.
    clock: &'sto Cell<u64>,
    frames: u64,
}

impl Link<'_> {
    /// Carries every queued frame through the emulator and back; whether
    /// there was one.
    fn pump(&mut self) -> bool {
        let mut any = false;
        while let Some(frame) = self.tx.next_sendable_frame() {
            let emulator = &mut self.emulator;
            let answer = &mut self.answer;
            let mut len = 0;
            frame
                .send_blocking(|bytes| {
                    len = emulator
                        .process(bytes, answer)
                        .expect("the emulator answers");
                    Ok(bytes.len())
                })
                .expect("sent");
            self.rx
                .receive_frame(&self.answer[..len])
                .expect("received");
            self.frames += 1;
            self.clock.set(self.emulator.now_ns());
            any = true;
        }
        any
    }

    /// Runs `fut` to completion in lockstep with the emulator.
    fn run<F: Future>(&mut self, fut: F) -> F::Output {
        let mut fut = pin!(fut);
        let mut cx = Context::from_waker(Waker::noop());
        loop {
            if let Poll::Ready(v) = fut.as_mut().poll(&mut cx) {
                return v;
            }
            if !self.pump() {
                // Only a timer (a wait-loop tick) can be pending.
                std::thread::yield_now();
            }
        }
    }
}

fn timeouts() -> Timeouts {
    Timeouts {
        // Generous: the lockstep loop shares the machine with builds.
        state_transition: Duration::from_secs(20),
        pdu: Duration::from_secs(5),
        eeprom: Duration::from_secs(5),
        wait_loop_delay: Duration::ZERO,
        mailbox_echo: Duration::from_secs(5),
        mailbox_response: Duration::from_secs(5),
    }
}

fn main_device_config() -> MainDeviceConfig {
    MainDeviceConfig {
        dc_static_sync_iterations: 100,
        retry_behaviour: RetryBehaviour::None,
    }
}

/// What the scan found, as `bus_config` checks it.
fn scan(group: &SafeOpGroup, md: &MainDevice<'_>) -> Vec<DiscoveredSlave> {
    group
        .iter(md)
        .enumerate()
        .map(|(i, sd)| DiscoveredSlave {
            position: i as u16,
            vendor_id: sd.identity().vendor_id,
            product_code: sd.identity().product_id,
            output_bytes: sd.outputs_raw().len(),
            input_bytes: sd.inputs_raw().len(),
        })
        .collect()
}

#[test]
fn the_lru2_bus_is_discovered_and_its_identities_pass_the_bus_check() {
    let c = config();
    let storage = PduStorage::<MAX_FRAMES, MAX_PDU_DATA>::new();
    let (tx, rx, pdu_loop) = storage.try_split().unwrap();
    let clock = Cell::new(0);
    let md = MainDevice::new(pdu_loop, timeouts(), main_device_config());
    let mut link = Link {
        tx,
        rx,
        emulator: Emulator::new(&c),
        answer: vec![0; 1600],
        clock: &clock,
        frames: 0,
    };
    clock.set(link.emulator.now_ns());
    let group = link
        .run(md.init_single_group::<MAX_SUBDEVICES, MAX_PDI>(|| clock.get()))
        .expect("init");
    let init_frames = link.frames;
    assert_eq!(group.len(), 8);
    for (i, sd) in group.iter(&md).enumerate() {
        let e = c
            .slave
            .iter()
            .find(|e| usize::from(e.position) == i)
            .unwrap();
        assert_eq!(sd.identity().vendor_id, e.vendor_id, "{}", e.name);
        assert_eq!(sd.identity().product_id, e.product_code, "{}", e.name);
        assert_eq!(sd.identity().serial, 1000 + i as u32);
        assert_eq!(sd.configured_address(), 0x1000 + i as u16);
        assert_eq!(sd.name(), "Elmo Gold Twitter (emulated)");
    }
    assert!(link
        .emulator
        .slaves()
        .iter()
        .all(|s| s.al_state() == AlState::PreOp));
    let group = link.run(group.into_safe_op(&md)).expect("SAFE-OP");
    assert!(link
        .emulator
        .slaves()
        .iter()
        .all(|s| s.al_state() == AlState::SafeOp));
    let found = scan(&group, &md);
    assert!(found
        .iter()
        .all(|d| (d.output_bytes, d.input_bytes) == (RX_SIZE, TX_SIZE)));
    c.check_against(&found)
        .expect("the emulated bus is the configured one");
    let group = link.run(group.into_op(&md)).expect("OP");
    assert!(link
        .emulator
        .slaves()
        .iter()
        .all(|s| s.al_state() == AlState::Op));
    println!(
        "bring-up: {init_frames} frames to PRE-OP, {} to OP, {} datagrams",
        link.frames,
        link.emulator.stats().datagrams
    );
    drop(group);
}
