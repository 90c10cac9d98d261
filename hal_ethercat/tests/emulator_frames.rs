//! The emulator answering hand-built frames: addressing, working
//! counters and the registers behind them (ETG.1000.4 §5.4, ETG.1000.6
//! §6.4), independently of any MainDevice.

use etna_hal_ethercat::emulator::esc::reg;
use etna_hal_ethercat::emulator::frame::{self, build_single, Cmd, FrameError};
use etna_hal_ethercat::emulator::{AlState, Emulator, Identity, IntegratingAxes};

const SRC: [u8; 6] = [0x10; 6];

fn bus(n: usize) -> Emulator {
    let ids: Vec<_> = (0..n)
        .map(|i| Identity {
            vendor_id: 0x9a,
            product_code: 0x30924,
            revision: 1,
            serial: i as u32,
        })
        .collect();
    Emulator::with_plant(&ids, 1_000_000, IntegratingAxes::new(n))
}

/// Sends one datagram; returns (ADP, data, working counter) of the answer.
fn send(e: &mut Emulator, cmd: Cmd, adp: u16, ado: u16, data: &[u8]) -> (u16, Vec<u8>, u16) {
    send_to(e, cmd, u32::from(adp) | (u32::from(ado) << 16), data)
}

/// As [`send`], with the 32-bit address field (logical commands).
fn send_to(e: &mut Emulator, cmd: Cmd, address: u32, data: &[u8]) -> (u16, Vec<u8>, u16) {
    let f = build_single(cmd, address, data, SRC);
    let mut out = vec![0u8; f.len()];
    let n = e.process(&f, &mut out).unwrap();
    assert_eq!(n, f.len());
    assert_eq!(out[6], 0x12, "the first ESC marks the source address");
    let p = &out[frame::ETHERNET_HEADER + frame::ECAT_HEADER..];
    let mut got = None;
    frame::for_each_datagram(p, |d| {
        got = Some((
            frame::adp(p, &d),
            p[d.data()..d.wkc()].to_vec(),
            frame::wkc(p, &d),
        ));
        Ok(())
    })
    .unwrap();
    got.unwrap()
}

/// Gives the SubDevice at ring position `i` station address 0x1000 + i.
fn address(e: &mut Emulator, i: u16) {
    let v = (0x1000 + i).to_le_bytes();
    assert_eq!(
        send(e, Cmd::Apwr, 0u16.wrapping_sub(i), reg::STATION_ADDRESS, &v).2,
        1
    );
}

fn fpwr16(e: &mut Emulator, station: u16, ado: u16, v: u16) -> u16 {
    send(e, Cmd::Fpwr, station, ado, &v.to_le_bytes()).2
}

fn fprd16(e: &mut Emulator, station: u16, ado: u16) -> (u16, u16) {
    let (_, d, w) = send(e, Cmd::Fprd, station, ado, &[0, 0]);
    (u16::from_le_bytes([d[0], d[1]]), w)
}

#[test]
fn a_broadcast_read_is_answered_by_every_subdevice() {
    let mut e = bus(8);
    let (adp, data, wkc) = send(&mut e, Cmd::Brd, 0, reg::TYPE, &[0]);
    assert_eq!(wkc, 8);
    assert_eq!(adp, 8, "each SubDevice counts the position up");
    assert_eq!(data, vec![0x04]);
}

#[test]
fn auto_increment_addresses_the_nth_subdevice_and_configured_addresses_stick() {
    let mut e = bus(8);
    // Position 3 is addressed with ADP = −3.
    let (adp, _, wkc) = send(
        &mut e,
        Cmd::Apwr,
        0u16.wrapping_sub(3),
        reg::STATION_ADDRESS,
        &0x1003u16.to_le_bytes(),
    );
    assert_eq!((adp, wkc), (5, 1));
    assert_eq!(e.slave(3).station_address(), 0x1003);
    assert!(e
        .slaves()
        .iter()
        .enumerate()
        .all(|(i, s)| i == 3 || s.station_address() == 0));
    assert_eq!(fprd16(&mut e, 0x1003, reg::AL_STATUS), (0x0001, 1));
    assert_eq!(
        fprd16(&mut e, 0x1004, reg::AL_STATUS).1,
        0,
        "no one at 0x1004"
    );
    // Read-write returns the old value and counts 3.
    let (_, old, wkc) = send(
        &mut e,
        Cmd::Fprw,
        0x1003,
        reg::STATION_ALIAS,
        &0xBEEFu16.to_le_bytes(),
    );
    assert_eq!((old, wkc), (vec![0, 0], 3));
    assert_eq!(fprd16(&mut e, 0x1003, reg::STATION_ALIAS).0, 0xBEEF);
    // Read-only registers keep their value; the write still counts.
    assert_eq!(fpwr16(&mut e, 0x1003, reg::AL_STATUS, 0x0008), 1);
    assert_eq!(fprd16(&mut e, 0x1003, reg::AL_STATUS).0, 0x0001);
}

#[test]
fn armw_reads_at_the_addressed_subdevice_and_writes_the_others() {
    let mut e = bus(4);
    for i in 0..4u16 {
        address(&mut e, i);
        // Distinct alias values to see who read and who was written.
        fpwr16(&mut e, 0x1000 + i, reg::STATION_ALIAS, 0x0A00 + i);
    }
    let (_, data, wkc) = send(&mut e, Cmd::Frmw, 0x1001, reg::STATION_ALIAS, &[0xFF, 0xFF]);
    assert_eq!(data, vec![0x01, 0x0A], "0x1001's value travels on");
    assert_eq!(wkc, 4);
    assert_eq!(
        fprd16(&mut e, 0x1000, reg::STATION_ALIAS).0,
        0xFFFF,
        "before the reader: written with what came"
    );
    assert_eq!(fprd16(&mut e, 0x1002, reg::STATION_ALIAS).0, 0x0A01);
    assert_eq!(fprd16(&mut e, 0x1003, reg::STATION_ALIAS).0, 0x0A01);
}

#[test]
fn the_al_state_machine_refuses_what_a_real_esc_refuses() {
    let mut e = bus(2);
    address(&mut e, 0);
    // INIT → OP is not a transition.
    fpwr16(&mut e, 0x1000, reg::AL_CONTROL, 0x0008);
    assert_eq!(fprd16(&mut e, 0x1000, reg::AL_STATUS).0, 0x0011);
    assert_eq!(fprd16(&mut e, 0x1000, reg::AL_STATUS_CODE).0, 0x0011);
    // PRE-OP without the mailbox SyncManagers: invalid mailbox configuration.
    fpwr16(&mut e, 0x1000, reg::AL_CONTROL, 0x0012);
    assert_eq!(fprd16(&mut e, 0x1000, reg::AL_STATUS).0, 0x0011);
    assert_eq!(fprd16(&mut e, 0x1000, reg::AL_STATUS_CODE).0, 0x0016);
    // Configure SM0/SM1 as the SII says, then PRE-OP works.
    let sm0 = [0x00, 0x10, 0x80, 0x00, 0x26, 0x00, 0x01, 0x00];
    let sm1 = [0x80, 0x10, 0x80, 0x00, 0x22, 0x00, 0x01, 0x00];
    send(&mut e, Cmd::Fpwr, 0x1000, 0x0800, &sm0);
    send(&mut e, Cmd::Fpwr, 0x1000, 0x0808, &sm1);
    fpwr16(&mut e, 0x1000, reg::AL_CONTROL, 0x0012);
    assert_eq!(fprd16(&mut e, 0x1000, reg::AL_STATUS).0, 0x0002);
    assert_eq!(e.slave(0).al_state(), AlState::PreOp);
    // SAFE-OP without the process-data SyncManagers: invalid output config.
    fpwr16(&mut e, 0x1000, reg::AL_CONTROL, 0x0004);
    assert_eq!(fprd16(&mut e, 0x1000, reg::AL_STATUS_CODE).0, 0x001D);
    assert_eq!(
        e.slave(1).al_state(),
        AlState::Init,
        "the other one untouched"
    );
}

#[test]
fn the_sii_is_read_through_the_eeprom_interface() {
    let mut e = bus(1);
    address(&mut e, 0);
    // Read command (bit 8) at word 0x0A (product code): control + address.
    let mut req = [0u8; 6];
    req[0..2].copy_from_slice(&0x0100u16.to_le_bytes());
    req[2..4].copy_from_slice(&0x000Au16.to_le_bytes());
    assert_eq!(send(&mut e, Cmd::Fpwr, 0x1000, reg::SII_CONTROL, &req).2, 1);
    let (status, _) = fprd16(&mut e, 0x1000, reg::SII_CONTROL);
    assert_eq!(status & 0x8000, 0, "not busy");
    let (_, data, _) = send(&mut e, Cmd::Fprd, 0x1000, reg::SII_DATA, &[0; 8]);
    assert_eq!(u32::from_le_bytes(data[0..4].try_into().unwrap()), 0x30924);
    assert_eq!(
        u32::from_le_bytes(data[4..8].try_into().unwrap()),
        1,
        "revision follows"
    );
}

#[test]
fn a_dc_latch_records_receive_times_on_both_ports() {
    let mut e = bus(3);
    send(&mut e, Cmd::Bwr, 0, reg::DC_PORT0_TIME, &[0; 4]);
    let mut t = vec![];
    for i in 0..3u16 {
        address(&mut e, i);
        let (_, d, _) = send(&mut e, Cmd::Fprd, 0x1000 + i, reg::DC_PORT0_TIME, &[0; 8]);
        t.push((
            u32::from_le_bytes(d[0..4].try_into().unwrap()),
            u32::from_le_bytes(d[4..8].try_into().unwrap()),
        ));
    }
    assert!(t[0].1 - t[0].0 > t[1].1 - t[1].0, "{t:?}");
    assert_eq!(t[2].1, 0, "line end");
}

#[test]
fn logical_read_write_goes_through_the_fmmus_with_its_working_counter() {
    let mut e = bus(2);
    for i in 0..2u16 {
        address(&mut e, i);
        // FMMU0: logical 0x100 + 4 i, 4 bytes → physical 0x1100, write.
        let mut f = [0u8; 16];
        f[0..4].copy_from_slice(&(0x100u32 + 4 * u32::from(i)).to_le_bytes());
        f[4..6].copy_from_slice(&4u16.to_le_bytes());
        f[7] = 7;
        f[8..10].copy_from_slice(&0x1100u16.to_le_bytes());
        f[11] = 0x02;
        f[12] = 0x01;
        send(&mut e, Cmd::Fpwr, 0x1000 + i, 0x0600, &f);
        // FMMU1: logical 0x200 + 2 i, 2 bytes ← physical 0x0012 (alias), read.
        f[0..4].copy_from_slice(&(0x200u32 + 2 * u32::from(i)).to_le_bytes());
        f[4..6].copy_from_slice(&2u16.to_le_bytes());
        f[8..10].copy_from_slice(&0x0012u16.to_le_bytes());
        f[11] = 0x01;
        send(&mut e, Cmd::Fpwr, 0x1000 + i, 0x0610, &f);
        fpwr16(&mut e, 0x1000 + i, reg::STATION_ALIAS, 0x0A00 + i);
    }
    let mut data = vec![0u8; 0x110];
    data[0x100..0x108].copy_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8]);
    // Two writers (+2 each); the reads lie outside this datagram.
    assert_eq!(send_to(&mut e, Cmd::Lrw, 0, &data).2, 4);
    assert_eq!(e.slave(0).memory().slice(0x1100, 4), &[1, 2, 3, 4]);
    assert_eq!(e.slave(1).memory().slice(0x1100, 4), &[5, 6, 7, 8]);
    let (_, back, wkc) = send_to(&mut e, Cmd::Lrw, 0x200, &[0; 4]);
    assert_eq!(wkc, 2, "two readers, +1 each");
    assert_eq!(back, vec![0x00, 0x0A, 0x01, 0x0A]);
}

#[test]
fn frames_the_ring_would_not_carry_are_refused() {
    let mut e = bus(1);
    let mut f = build_single(Cmd::Brd, 0, &[0], SRC);
    let mut out = vec![0u8; f.len()];
    f[16] = 0x2A;
    assert_eq!(
        e.process(&f, &mut out),
        Err(FrameError::UnknownCommand(0x2A))
    );
    let f = build_single(Cmd::Brd, 0, &[0], SRC);
    assert_eq!(
        e.process(&f, &mut out[..10]),
        Err(FrameError::OutputTooSmall)
    );
    assert_eq!(e.process(&f[..20], &mut out), Err(FrameError::Truncated));
}
