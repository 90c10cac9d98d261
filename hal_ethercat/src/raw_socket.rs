//! EtherCAT frames on a network interface: a Linux packet socket
//! (`AF_PACKET`, `SOCK_RAW`) bound to one interface, and
//! [`RawSocketBus`], the adapter's [`Transport`] over it, which is what
//! runs on the robot (the MainDevice's frames on the NIC wired to the
//! drives) and against the emulator on a veth pair.
//!
//! The socket takes every frame of the interface and keeps those of
//! EtherType 0x88A4 that arrived (not the ones this host sent, which a
//! packet socket also sees): the frames coming back around the ring, or,
//! on the emulator's side of a veth pair, the MainDevice's. It needs
//! CAP_NET_RAW. Non-blocking: the cycle never waits in the kernel.

use crate::hardware::Transport;
use ethercrab::{PduRx, PduTx};
use nix::poll::{ppoll, PollFd, PollFlags};
use nix::sys::socket::{
    bind, recvfrom, send, socket, AddressFamily, LinkAddr, MsgFlags, SockFlag, SockProtocol,
    SockType,
};
use nix::sys::time::TimeSpec;
use std::io;
use std::os::fd::{AsFd, AsRawFd, OwnedFd};
use std::time::Duration;

/// EtherType of EtherCAT frames.
pub const ETHERCAT_ETHERTYPE: u16 = 0x88A4;
/// `sll_pkttype` of a frame this host sent (`PACKET_OUTGOING`).
const PACKET_OUTGOING: u8 = 4;
/// The longest Ethernet frame without FCS.
pub const MAX_FRAME: usize = 1514;

/// A packet socket bound to one network interface.
#[derive(Debug)]
pub struct RawSocket {
    fd: OwnedFd,
    interface: String,
}

impl RawSocket {
    /// Opens a packet socket on `interface`; the error names the interface
    /// and, for a missing capability, says which.
    pub fn open(interface: &str) -> io::Result<Self> {
        let named = |e: nix::Error, what: &str| {
            let hint = if e == nix::Error::EPERM {
                " (raw sockets need CAP_NET_RAW: run as root or `setcap cap_net_raw+ep`)"
            } else {
                ""
            };
            io::Error::new(
                io::Error::from(e).kind(),
                format!("{what} on interface `{interface}`: {e}{hint}"),
            )
        };
        let fd = socket(
            AddressFamily::Packet,
            SockType::Raw,
            SockFlag::SOCK_NONBLOCK | SockFlag::SOCK_CLOEXEC,
            SockProtocol::EthAll,
        )
        .map_err(|e| named(e, "cannot open a packet socket"))?;
        let addr = link_address(interface)?;
        bind(fd.as_raw_fd(), &addr).map_err(|e| named(e, "cannot bind a packet socket"))?;
        Ok(Self {
            fd,
            interface: interface.to_string(),
        })
    }

    /// The interface.
    pub fn interface(&self) -> &str {
        &self.interface
    }

    /// Sends one Ethernet frame.
    pub fn send(&self, frame: &[u8]) -> io::Result<()> {
        let n = send(self.fd.as_raw_fd(), frame, MsgFlags::empty()).map_err(|e| {
            io::Error::new(
                io::Error::from(e).kind(),
                format!("send on `{}`: {e}", self.interface),
            )
        })?;
        if n != frame.len() {
            return Err(io::Error::other(format!(
                "send on `{}`: {n} of {} bytes",
                self.interface,
                frame.len()
            )));
        }
        Ok(())
    }

    /// The next EtherCAT frame that arrived, into `buf`: its length, or
    /// `None` if none is waiting. Frames of other EtherTypes and the ones
    /// this host sent are skipped.
    pub fn recv(&self, buf: &mut [u8]) -> io::Result<Option<usize>> {
        loop {
            match recvfrom::<LinkAddr>(self.fd.as_raw_fd(), buf) {
                Ok((n, addr)) => {
                    if addr.is_some_and(|a| a.pkttype() == PACKET_OUTGOING) {
                        continue;
                    }
                    if n >= 14 && u16::from_be_bytes([buf[12], buf[13]]) == ETHERCAT_ETHERTYPE {
                        return Ok(Some(n));
                    }
                }
                Err(nix::Error::EAGAIN) => return Ok(None),
                Err(nix::Error::EINTR) => {}
                Err(e) => {
                    return Err(io::Error::new(
                        io::Error::from(e).kind(),
                        format!("receive on `{}`: {e}", self.interface),
                    ))
                }
            }
        }
    }

    /// Waits until a frame may be read, at most `timeout` (to the
    /// microsecond: `ppoll`); whether one may.
    pub fn wait_readable(&self, timeout: Duration) -> io::Result<bool> {
        let mut fds = [PollFd::new(self.fd.as_fd(), PollFlags::POLLIN)];
        match ppoll(&mut fds, Some(TimeSpec::from_duration(timeout)), None) {
            Ok(n) => Ok(n > 0),
            Err(nix::Error::EINTR) => Ok(false),
            Err(e) => Err(io::Error::from(e)),
        }
    }
}

/// The link-layer address (interface index) of `interface`.
fn link_address(interface: &str) -> io::Result<LinkAddr> {
    let addrs = nix::ifaddrs::getifaddrs().map_err(io::Error::from)?;
    let mut names = Vec::new();
    for a in addrs {
        if let Some(link) = a.address.as_ref().and_then(|s| s.as_link_addr()) {
            if a.interface_name == interface {
                return Ok(*link);
            }
            names.push(a.interface_name.clone());
        }
    }
    Err(io::Error::new(
        io::ErrorKind::NotFound,
        format!(
            "no network interface `{interface}` (there are: {})",
            names.join(", ")
        ),
    ))
}

/// The MainDevice's frames on a [`RawSocket`]: each queued frame sent,
/// every frame that came back handed to ethercrab.
pub struct RawSocketBus<'sto> {
    tx: PduTx<'sto>,
    rx: PduRx<'sto>,
    socket: RawSocket,
    buf: Vec<u8>,
    /// Frames sent, received, and send or receive errors.
    pub stats: RawSocketStats,
}

/// Counters of a [`RawSocketBus`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RawSocketStats {
    /// Frames sent.
    pub sent: u64,
    /// EtherCAT frames received.
    pub received: u64,
    /// Send or receive errors (the interface down, for one).
    pub errors: u64,
}

impl<'sto> RawSocketBus<'sto> {
    /// ethercrab's PDU hooks `tx`, `rx` on `socket`.
    pub fn new(tx: PduTx<'sto>, rx: PduRx<'sto>, socket: RawSocket) -> Self {
        Self {
            tx,
            rx,
            socket,
            buf: vec![0; MAX_FRAME + 64],
            stats: RawSocketStats::default(),
        }
    }

    /// The socket.
    pub fn socket(&self) -> &RawSocket {
        &self.socket
    }
}

impl Transport for RawSocketBus<'_> {
    fn carry(&mut self) -> bool {
        let mut any = false;
        // Bounded: a frame whose send failed is sendable again at once
        // (the interface down), and is retried at the next call, not here.
        for _ in 0..crate::hardware::MAX_FRAMES {
            let Some(frame) = self.tx.next_sendable_frame() else {
                break;
            };
            let socket = &self.socket;
            let sent = frame.send_blocking(|bytes| {
                socket
                    .send(bytes)
                    .map(|_| bytes.len())
                    .map_err(|_| ethercrab::error::Error::SendFrame)
            });
            any = true;
            match sent {
                Ok(_) => self.stats.sent += 1,
                Err(_) => {
                    // Its PDUs then time out: the exchange fails.
                    self.stats.errors += 1;
                    break;
                }
            }
        }
        loop {
            match self.socket.recv(&mut self.buf) {
                Ok(Some(n)) => {
                    self.stats.received += 1;
                    // A frame ethercrab does not recognise (not its own
                    // answer) is ignored, as a NIC's stray traffic.
                    let _ = self.rx.receive_frame(&self.buf[..n]);
                    any = true;
                }
                Ok(None) => break,
                Err(_) => {
                    self.stats.errors += 1;
                    break;
                }
            }
        }
        any
    }

    fn now_ns(&self) -> u64 {
        ethercrab::std::ethercat_now()
    }

    fn simulated(&self) -> bool {
        false
    }

    /// Blocks on the socket rather than spinning, so that the kernel's
    /// receive path on this CPU runs.
    fn wait(&mut self, at_most: Duration) {
        let _ = self.socket.wait_readable(at_most);
    }
}
