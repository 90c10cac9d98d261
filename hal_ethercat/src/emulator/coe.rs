//! The mailbox (ETG.1000.6 §5.5: 6-byte header — length, address,
//! channel/priority, type and counter) and CANopen over EtherCAT SDO
//! services (ETG.1000.6 §5.6.2: upload and download, expedited and
//! normal; abort with the CiA 301 codes) the emulated drive answers in its
//! SM0 → SM1 mailbox.

/// Mailbox type CoE (ETG.1000.6 Table 29).
pub const MAILBOX_COE: u8 = 3;
/// CoE service: SDO request (ETG.1000.6 Table 31).
pub const SDO_REQUEST: u8 = 2;
/// CoE service: SDO response.
pub const SDO_RESPONSE: u8 = 3;
/// The 6-byte mailbox header.
pub const MAILBOX_HEADER: usize = 6;

/// SDO abort codes (CiA 301 Table 22, ETG.1000.6 Table 41).
pub mod abort {
    /// Client/server command specifier not valid or unknown.
    pub const COMMAND: u32 = 0x0504_0001;
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: u32 = 0x0601_0000;
    /// Attempt to read a write-only object.
    pub const WRITE_ONLY: u32 = 0x0601_0001;
    /// Attempt to write a read-only object.
    pub const READ_ONLY: u32 = 0x0601_0002;
    /// Object does not exist in the object dictionary.
    pub const NO_OBJECT: u32 = 0x0602_0000;
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH: u32 = 0x0607_0010;
    /// Subindex does not exist.
    pub const NO_SUBINDEX: u32 = 0x0609_0011;
    /// Value range of parameter exceeded.
    pub const RANGE: u32 = 0x0609_0030;
    /// Data cannot be transferred in the present device state.
    pub const STATE: u32 = 0x0800_0022;
}

/// What answers SDO requests: the object dictionary of a SubDevice.
pub trait ObjectDictionary {
    /// Writes the value of `index:sub` into `out` and returns its length,
    /// or an abort code.
    fn upload(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, u32>;
    /// Stores `data` into `index:sub`, or an abort code.
    fn download(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32>;
}

/// Fills `response` (the whole SM1 buffer) with the answer to the
/// mailbox `request` (the whole SM0 buffer); returns whether there is an
/// answer (a non-CoE or non-SDO request gets none).
pub fn serve(request: &[u8], od: &mut impl ObjectDictionary, response: &mut [u8]) -> bool {
    if request.len() < MAILBOX_HEADER + 2 + 8 || response.len() < MAILBOX_HEADER + 2 + 8 {
        return false;
    }
    let len = usize::from(u16::from_le_bytes([request[0], request[1]]));
    let mtype = request[5] & 0x0F;
    let counter = request[5] & 0x70;
    if mtype != MAILBOX_COE || len < 10 || MAILBOX_HEADER + len > request.len() {
        return false;
    }
    let body = &request[MAILBOX_HEADER..MAILBOX_HEADER + len];
    let service = body[1] >> 4;
    if service != SDO_REQUEST {
        return false;
    }
    let cmd = body[2];
    let index = u16::from_le_bytes([body[3], body[4]]);
    let sub = body[5];
    response.fill(0);
    let ccs = cmd >> 5;
    let complete_access = cmd & 0x10 != 0;
    let answer_len = if complete_access {
        abort_into(response, index, sub, abort::UNSUPPORTED_ACCESS)
    } else {
        match ccs {
            // Initiate upload request.
            2 => upload(od, index, sub, response),
            // Initiate download request.
            1 => {
                let expedited = cmd & 0x02 != 0;
                let sized = cmd & 0x01 != 0;
                let data: Option<&[u8]> = if expedited {
                    let n = if sized {
                        4 - usize::from((cmd >> 2) & 0x03)
                    } else {
                        4
                    };
                    Some(&body[6..6 + n])
                } else if sized {
                    let n = u32::from_le_bytes([body[6], body[7], body[8], body[9]]) as usize;
                    body.get(10..10 + n)
                } else {
                    None
                };
                match data.map(|d| od.download(index, sub, d)) {
                    Some(Ok(())) => {
                        response[MAILBOX_HEADER + 2] = 3 << 5;
                        response[MAILBOX_HEADER + 3..MAILBOX_HEADER + 5]
                            .copy_from_slice(&index.to_le_bytes());
                        response[MAILBOX_HEADER + 5] = sub;
                        10
                    }
                    Some(Err(code)) => abort_into(response, index, sub, code),
                    None => abort_into(response, index, sub, abort::LENGTH),
                }
            }
            _ => abort_into(response, index, sub, abort::COMMAND),
        }
    };
    response[0..2].copy_from_slice(&(answer_len as u16).to_le_bytes());
    response[2..4].copy_from_slice(&0u16.to_le_bytes());
    response[4] = 0;
    response[5] = MAILBOX_COE | counter;
    response[MAILBOX_HEADER] = 0;
    response[MAILBOX_HEADER + 1] = SDO_RESPONSE << 4;
    true
}

fn upload(od: &impl ObjectDictionary, index: u16, sub: u8, response: &mut [u8]) -> usize {
    let room = response.len() - MAILBOX_HEADER - 2 - 8;
    let mut buf = [0u8; 64];
    let room = room.min(buf.len());
    match od.upload(index, sub, &mut buf[..room]) {
        Err(code) => abort_into(response, index, sub, code),
        Ok(n) => {
            let h = MAILBOX_HEADER + 2;
            response[h + 1..h + 3].copy_from_slice(&index.to_le_bytes());
            response[h + 3] = sub;
            if n <= 4 {
                // Expedited, size indicated: bits 2–3 = 4 − n.
                response[h] = (2 << 5) | (((4 - n) as u8) << 2) | 0x02 | 0x01;
                response[h + 4..h + 4 + n].copy_from_slice(&buf[..n]);
                10
            } else {
                // Normal: the complete size, then the data.
                response[h] = (2 << 5) | 0x01;
                response[h + 4..h + 8].copy_from_slice(&(n as u32).to_le_bytes());
                response[h + 8..h + 8 + n].copy_from_slice(&buf[..n]);
                10 + n
            }
        }
    }
}

fn abort_into(response: &mut [u8], index: u16, sub: u8, code: u32) -> usize {
    let h = MAILBOX_HEADER + 2;
    response[h] = 4 << 5;
    response[h + 1..h + 3].copy_from_slice(&index.to_le_bytes());
    response[h + 3] = sub;
    response[h + 4..h + 8].copy_from_slice(&code.to_le_bytes());
    10
}

/// Builds an SDO request into a mailbox buffer (for tests and tools):
/// upload when `data` is `None`, else download (expedited up to 4 bytes,
/// normal above).
pub fn request(buf: &mut [u8], counter: u8, index: u16, sub: u8, data: Option<&[u8]>) {
    buf.fill(0);
    let h = MAILBOX_HEADER + 2;
    let len = match data {
        None => {
            buf[h] = 2 << 5;
            10
        }
        Some(d) if d.len() <= 4 => {
            buf[h] = (1 << 5) | (((4 - d.len()) as u8) << 2) | 0x03;
            buf[h + 4..h + 4 + d.len()].copy_from_slice(d);
            10
        }
        Some(d) => {
            buf[h] = (1 << 5) | 0x01;
            buf[h + 4..h + 8].copy_from_slice(&(d.len() as u32).to_le_bytes());
            buf[h + 8..h + 8 + d.len()].copy_from_slice(d);
            10 + d.len()
        }
    };
    buf[0..2].copy_from_slice(&(len as u16).to_le_bytes());
    buf[5] = MAILBOX_COE | ((counter & 0x07) << 4);
    buf[MAILBOX_HEADER + 1] = SDO_REQUEST << 4;
    buf[h + 1..h + 3].copy_from_slice(&index.to_le_bytes());
    buf[h + 3] = sub;
}

/// An SDO answer decoded from a mailbox buffer.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Answer {
    /// Upload data.
    Data(Vec<u8>),
    /// Download confirmed.
    Written,
    /// Aborted with this code.
    Abort(u32),
}

/// Decodes an SDO answer (for tests and tools).
pub fn answer(buf: &[u8]) -> Option<Answer> {
    let h = MAILBOX_HEADER + 2;
    if buf[5] & 0x0F != MAILBOX_COE || buf[MAILBOX_HEADER + 1] >> 4 != SDO_RESPONSE {
        return None;
    }
    let cmd = buf[h];
    Some(match cmd >> 5 {
        4 => Answer::Abort(u32::from_le_bytes(buf[h + 4..h + 8].try_into().ok()?)),
        3 => Answer::Written,
        2 if cmd & 0x02 != 0 => {
            let n = 4 - usize::from((cmd >> 2) & 0x03);
            Answer::Data(buf[h + 4..h + 4 + n].to_vec())
        }
        2 => {
            let n = u32::from_le_bytes(buf[h + 4..h + 8].try_into().ok()?) as usize;
            Answer::Data(buf[h + 8..h + 8 + n].to_vec())
        }
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 0x2000:1 u16 rw, 0x2000:2 u32 ro, 0x2001 a 12-byte string.
    struct Od {
        a: u16,
        b: u32,
    }

    impl ObjectDictionary for Od {
        fn upload(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, u32> {
            let v: &[u8] = match (index, sub) {
                (0x2000, 0) => &[2],
                (0x2000, 1) => &self.a.to_le_bytes(),
                (0x2000, 2) => &self.b.to_le_bytes(),
                (0x2001, 0) => b"twelve bytes",
                (0x2000, _) => return Err(abort::NO_SUBINDEX),
                _ => return Err(abort::NO_OBJECT),
            };
            out[..v.len()].copy_from_slice(v);
            Ok(v.len())
        }
        fn download(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), u32> {
            match (index, sub) {
                (0x2000, 1) => {
                    self.a = u16::from_le_bytes(data.try_into().map_err(|_| abort::LENGTH)?);
                    Ok(())
                }
                (0x2000, 2) => Err(abort::READ_ONLY),
                _ => Err(abort::NO_OBJECT),
            }
        }
    }

    fn ask(od: &mut Od, index: u16, sub: u8, data: Option<&[u8]>) -> Answer {
        let mut req = [0u8; 128];
        let mut resp = [0u8; 128];
        request(&mut req, 3, index, sub, data);
        assert!(serve(&req, od, &mut resp));
        assert_eq!(resp[5] >> 4, 3, "the counter is echoed");
        answer(&resp).unwrap()
    }

    #[test]
    fn expedited_and_normal_transfers_both_ways() {
        let mut od = Od {
            a: 0x1234,
            b: 0xDEAD_BEEF,
        };
        assert_eq!(ask(&mut od, 0x2000, 0, None), Answer::Data(vec![2]));
        assert_eq!(
            ask(&mut od, 0x2000, 1, None),
            Answer::Data(vec![0x34, 0x12])
        );
        assert_eq!(
            ask(&mut od, 0x2000, 2, None),
            Answer::Data(0xDEAD_BEEFu32.to_le_bytes().to_vec())
        );
        assert_eq!(
            ask(&mut od, 0x2001, 0, None),
            Answer::Data(b"twelve bytes".to_vec())
        );
        assert_eq!(
            ask(&mut od, 0x2000, 1, Some(&[0x78, 0x56])),
            Answer::Written
        );
        assert_eq!(od.a, 0x5678);
        // A normal (not expedited) download of the same two bytes.
        let mut req = [0u8; 128];
        let mut resp = [0u8; 128];
        request(&mut req, 1, 0x2000, 1, Some(&[0x11, 0x22]));
        req[8] = (1 << 5) | 0x01;
        req[12..16].copy_from_slice(&2u32.to_le_bytes());
        req[16..18].copy_from_slice(&[0x11, 0x22]);
        req[0..2].copy_from_slice(&12u16.to_le_bytes());
        assert!(serve(&req, &mut od, &mut resp));
        assert_eq!(answer(&resp), Some(Answer::Written));
        assert_eq!(od.a, 0x2211);
    }

    #[test]
    fn refusals_carry_their_cia301_abort_code() {
        let mut od = Od { a: 0, b: 0 };
        assert_eq!(
            ask(&mut od, 0x3000, 0, None),
            Answer::Abort(abort::NO_OBJECT)
        );
        assert_eq!(
            ask(&mut od, 0x2000, 9, None),
            Answer::Abort(abort::NO_SUBINDEX)
        );
        assert_eq!(
            ask(&mut od, 0x2000, 2, Some(&[0; 4])),
            Answer::Abort(abort::READ_ONLY)
        );
        assert_eq!(
            ask(&mut od, 0x2000, 1, Some(&[0; 4])),
            Answer::Abort(abort::LENGTH)
        );
        let mut req = [0u8; 128];
        let mut resp = [0u8; 128];
        request(&mut req, 1, 0x2000, 1, None);
        req[5] = 0x04; // EoE: not served
        assert!(!serve(&req, &mut od, &mut resp));
    }
}
