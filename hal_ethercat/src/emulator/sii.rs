//! The SubDevice Information Interface (SII) EEPROM of an emulated drive
//! (ETG.2010, "EtherCAT Slave Information Interface"): the image built
//! from the drive's identity — the 64-word header (ETG.2010 Table 2:
//! identity, mailbox configuration, size) and the categories strings (10),
//! general (30), FMMU (40), SyncManager (41), TxPDO (50), RxPDO (51), end
//! — and the EEPROM interface through registers 0x0500–0x050F
//! (ETG.1000.4 §6.4).

use super::esc::{reg, EscMemory};
use crate::pdo::{RX_SIZE, TX_SIZE};

/// Who identifies the SubDevice (SII words 0x08–0x0F, object 0x1018).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identity {
    /// Vendor ID.
    pub vendor_id: u32,
    /// Product code.
    pub product_code: u32,
    /// Revision number.
    pub revision: u32,
    /// Serial number.
    pub serial: u32,
}

/// The process-data and mailbox layout the emulated drives share: SM0
/// mailbox in, SM1 mailbox out, SM2 outputs (RxPDO 0x1600), SM3 inputs
/// (TxPDO 0x1A00), at these ESC RAM addresses.
pub mod layout {
    /// SM0: MainDevice → SubDevice mailbox.
    pub const MBX_OUT: u16 = 0x1000;
    /// SM1: SubDevice → MainDevice mailbox.
    pub const MBX_IN: u16 = 0x1080;
    /// Mailbox size, bytes (both directions).
    pub const MBX_SIZE: u16 = 128;
    /// SM2: outputs.
    pub const OUTPUTS: u16 = 0x1100;
    /// SM3: inputs.
    pub const INPUTS: u16 = 0x1180;
    /// SM control bytes (ETG.1000.4 Table 58): mailbox write / read,
    /// buffered write / read with the interrupt in PDI.
    pub const SM_CONTROL: [u8; 4] = [0x26, 0x22, 0x64, 0x20];
}

/// Mailbox protocols word (SII 0x1C): CoE.
pub const MAILBOX_COE: u16 = 0x0004;

/// Strings category entries: 1 the order code (device name), 2 the name.
const STRINGS: [&str; 2] = ["Elmo Gold Twitter (emulated)", "etna CiA402 drive emulator"];

/// The PDO entries (index, subindex, bits) of RxPDO 0x1600 and TxPDO
/// 0x1A00, as `pdo.rs` packs them (index 0: padding).
pub const RX_ENTRIES: [(u16, u8, u8); 7] = [
    (0x6040, 0, 16),
    (0x6060, 0, 8),
    (0, 0, 8),
    (0x607A, 0, 32),
    (0x60FF, 0, 32),
    (0x6071, 0, 16),
    (0, 0, 16),
];
/// See [`RX_ENTRIES`].
pub const TX_ENTRIES: [(u16, u8, u8); 8] = [
    (0x6041, 0, 16),
    (0x6061, 0, 8),
    (0, 0, 8),
    (0x6064, 0, 32),
    (0x606C, 0, 32),
    (0x6077, 0, 16),
    (0x6078, 0, 16),
    (0x603F, 0, 16),
];

/// CRC-8 of the first seven SII words (polynomial x⁸+x²+x+1, initial
/// 0xFF; ETG.2010 §2.1 "checksum").
pub fn header_crc(bytes: &[u8]) -> u8 {
    let mut crc = 0xFFu8;
    for &b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x07
            } else {
                crc << 1
            };
        }
    }
    crc
}

fn category(image: &mut Vec<u8>, kind: u16, mut data: Vec<u8>) {
    if data.len() % 2 == 1 {
        data.push(0);
    }
    image.extend_from_slice(&kind.to_le_bytes());
    image.extend_from_slice(&((data.len() / 2) as u16).to_le_bytes());
    image.extend_from_slice(&data);
}

fn pdo_category(index: u16, sm: u8, entries: &[(u16, u8, u8)]) -> Vec<u8> {
    let mut d = vec![];
    d.extend_from_slice(&index.to_le_bytes());
    d.push(entries.len() as u8);
    d.push(sm);
    d.push(0); // DC sync
    d.push(0); // name
    d.extend_from_slice(&0u16.to_le_bytes()); // flags
    for &(i, s, bits) in entries {
        d.extend_from_slice(&i.to_le_bytes());
        d.push(s);
        d.push(0); // name
        d.push(if i == 0 { 0 } else { data_type(i) });
        d.push(bits);
        d.extend_from_slice(&0u16.to_le_bytes());
    }
    d
}

/// CoE data type of a mapped object (ETG.1000.6 Table 64: 0x0002
/// INTEGER8, 0x0003 INTEGER16, 0x0004 INTEGER32, 0x0006 UNSIGNED16), as
/// CiA402 defines the objects of the PDOs.
fn data_type(index: u16) -> u8 {
    match index {
        0x6060 | 0x6061 => 0x02,
        0x6071 | 0x6077 | 0x6078 => 0x03,
        0x607A | 0x60FF | 0x6064 | 0x606C => 0x04,
        _ => 0x06, // 0x6040, 0x6041, 0x603F
    }
}

/// The EEPROM image of a drive with `identity`, words little-endian.
pub fn image(identity: &Identity) -> Vec<u8> {
    let mut img = vec![0u8; 128];
    let w = |img: &mut Vec<u8>, word: usize, v: u16| {
        img[2 * word..2 * word + 2].copy_from_slice(&v.to_le_bytes());
    };
    let d = |img: &mut Vec<u8>, word: usize, v: u32| {
        img[2 * word..2 * word + 4].copy_from_slice(&v.to_le_bytes());
    };
    w(&mut img, 0x00, 0x0C08); // PDI control: SPI-less µC, device emulation off
    let crc = header_crc(&img[0..14]);
    w(&mut img, 0x07, u16::from(crc));
    d(&mut img, 0x08, identity.vendor_id);
    d(&mut img, 0x0A, identity.product_code);
    d(&mut img, 0x0C, identity.revision);
    d(&mut img, 0x0E, identity.serial);
    w(&mut img, 0x18, layout::MBX_OUT);
    w(&mut img, 0x19, layout::MBX_SIZE);
    w(&mut img, 0x1A, layout::MBX_IN);
    w(&mut img, 0x1B, layout::MBX_SIZE);
    w(&mut img, 0x1C, MAILBOX_COE);
    w(&mut img, 0x3E, 15); // 16 kbit - 1
    w(&mut img, 0x3F, 1); // version

    let mut strings = vec![STRINGS.len() as u8];
    for s in STRINGS {
        strings.push(s.len() as u8);
        strings.extend_from_slice(s.as_bytes());
    }
    category(&mut img, 10, strings);

    let mut general = vec![0u8; 32];
    general[2] = 1; // order string: the device name
    general[3] = 2; // name string
    general[5] = 0x01 | 0x04 | 0x08; // CoE: SDO, PDO assign, PDO config
    general[12..14].copy_from_slice(&0i16.to_le_bytes()); // E-bus current
    category(&mut img, 30, general);

    category(&mut img, 40, vec![0x01, 0x02]); // FMMU0 outputs, FMMU1 inputs

    let mut sms = vec![];
    let lens = [
        layout::MBX_SIZE,
        layout::MBX_SIZE,
        RX_SIZE as u16,
        TX_SIZE as u16,
    ];
    let starts = [
        layout::MBX_OUT,
        layout::MBX_IN,
        layout::OUTPUTS,
        layout::INPUTS,
    ];
    for i in 0..4 {
        sms.extend_from_slice(&starts[i].to_le_bytes());
        sms.extend_from_slice(&lens[i].to_le_bytes());
        sms.push(layout::SM_CONTROL[i]);
        sms.push(0);
        sms.push(0x01); // enable
        sms.push(i as u8 + 1); // type: mbx out, mbx in, outputs, inputs
    }
    category(&mut img, 41, sms);
    category(&mut img, 50, pdo_category(0x1A00, 3, &TX_ENTRIES));
    category(&mut img, 51, pdo_category(0x1600, 2, &RX_ENTRIES));
    img.extend_from_slice(&0xFFFFu16.to_le_bytes());
    img.extend_from_slice(&0u16.to_le_bytes());
    img.resize(2048, 0xFF);
    img
}

/// The EEPROM interface: on a write of the control word (0x0502) with the
/// read command (bit 8), the 8 bytes at the word address (0x0504) appear
/// in the data register (0x0508) and busy (bit 15) stays clear — the read
/// completes at once. The read size bit 6 tells the MainDevice it gets 8
/// bytes; write and reload commands are refused with the command error
/// bit (13): the image is read-only.
pub fn on_control_write(mem: &mut EscMemory, image: &[u8]) {
    let ctl = mem.u16(reg::SII_CONTROL);
    let mut status = 0x0040 | 0x0080; // 8-byte reads, 2-byte addresses
    if ctl & 0x0100 != 0 {
        let word = mem.u32(reg::SII_ADDRESS) as usize;
        for i in 0..8 {
            let b = image.get(2 * word + i).copied().unwrap_or(0xFF);
            mem.set_byte(reg::SII_DATA + i as u16, b);
        }
    } else if ctl & 0x0600 != 0 {
        status |= 0x2000;
    }
    mem.set_u16(reg::SII_CONTROL, status);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn id() -> Identity {
        Identity {
            vendor_id: 0x9a,
            product_code: 0x30924,
            revision: 0x0001_0002,
            serial: 7,
        }
    }

    /// Walks the categories as a MainDevice does (from word 0x40).
    fn find(img: &[u8], kind: u16) -> Option<&[u8]> {
        let mut at = 0x80;
        loop {
            let k = u16::from_le_bytes([img[at], img[at + 1]]);
            let len = usize::from(u16::from_le_bytes([img[at + 2], img[at + 3]])) * 2;
            if k == kind {
                return Some(&img[at + 4..at + 4 + len]);
            }
            if k == 0xFFFF {
                return None;
            }
            at += 4 + len;
        }
    }

    #[test]
    fn the_header_carries_identity_and_mailbox_where_etg2010_puts_them() {
        let img = image(&id());
        let u32_at = |w: usize| u32::from_le_bytes(img[2 * w..2 * w + 4].try_into().unwrap());
        let u16_at = |w: usize| u16::from_le_bytes(img[2 * w..2 * w + 2].try_into().unwrap());
        assert_eq!(u32_at(0x08), 0x9a);
        assert_eq!(u32_at(0x0A), 0x30924);
        assert_eq!(u32_at(0x0C), 0x0001_0002);
        assert_eq!(u32_at(0x0E), 7);
        assert_eq!(
            (u16_at(0x18), u16_at(0x19), u16_at(0x1A), u16_at(0x1B)),
            (0x1000, 128, 0x1080, 128)
        );
        assert_eq!(u16_at(0x1C), MAILBOX_COE);
        assert_eq!(u16_at(0x07), u16::from(header_crc(&img[0..14])));
        // (16 kbit / 8) = 2 KiB image.
        assert_eq!((usize::from(u16_at(0x3E)) + 1) * 128, img.len());
    }

    #[test]
    fn the_crc_is_the_sii_crc8() {
        // Check value of CRC-8 poly 0x07, init 0xFF, unreflected, over
        // "123456789" (computed independently, bit by bit).
        assert_eq!(header_crc(b"123456789"), 0xFB);
    }

    #[test]
    fn categories_describe_the_pdo_layout_of_pdo_rs() {
        let img = image(&id());
        let sm = find(&img, 41).unwrap();
        assert_eq!(sm.len(), 32);
        assert_eq!(u16::from_le_bytes([sm[18], sm[19]]) as usize, RX_SIZE);
        assert_eq!(u16::from_le_bytes([sm[26], sm[27]]) as usize, TX_SIZE);
        assert_eq!(&sm[7..8], &[1]);
        let rx = find(&img, 51).unwrap();
        let bits: usize = (0..usize::from(rx[2]))
            .map(|i| usize::from(rx[8 + 8 * i + 5]))
            .sum();
        assert_eq!(bits, 8 * RX_SIZE);
        let tx = find(&img, 50).unwrap();
        let bits: usize = (0..usize::from(tx[2]))
            .map(|i| usize::from(tx[8 + 8 * i + 5]))
            .sum();
        assert_eq!(bits, 8 * TX_SIZE);
        let strings = find(&img, 10).unwrap();
        assert_eq!(strings[0], 2);
        let n = usize::from(strings[1]);
        assert_eq!(&strings[2..2 + n], STRINGS[0].as_bytes());
        assert_eq!(find(&img, 40).unwrap(), &[0x01, 0x02]);
        assert_eq!(find(&img, 30).unwrap()[5], 0x0D);
    }

    #[test]
    fn a_read_command_puts_eight_bytes_into_the_data_register() {
        let img = image(&id());
        let mut mem = EscMemory::new();
        mem.set_u32(reg::SII_ADDRESS, 0x08);
        mem.set_u16(reg::SII_CONTROL, 0x0100);
        on_control_write(&mut mem, &img);
        assert_eq!(mem.slice(reg::SII_DATA, 8), &img[16..24]);
        let st = mem.u16(reg::SII_CONTROL);
        assert_eq!(st & 0x8000, 0, "not busy");
        assert_ne!(st & 0x0040, 0, "8-byte reads");
        mem.set_u16(reg::SII_CONTROL, 0x0200);
        on_control_write(&mut mem, &img);
        assert_ne!(mem.u16(reg::SII_CONTROL) & 0x2000, 0, "writes refused");
    }
}
