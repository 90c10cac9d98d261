//! ethercat_emulator: the SubDevice emulator ([`etna_hal_ethercat::emulator`])
//! on a network interface, answering the EtherCAT frames that arrive
//! there, as the ring of drives would: run it on one end of a veth pair
//! (in a network namespace of its own) and the adapter on the other, and
//! the adapter uses its real raw-socket path.
//!
//! Faults are injected on stdin, one command per line:
//! `fault <slave> <error code>` (the drive goes to Fault through its fault
//! reaction; a fault reset clears it), `persistent <slave> <code>` (the
//! cause stays until `clear <slave>`), `cut <n>` (the cable pulled after
//! the first n SubDevices; `cut 8` restores it). It prints `ready` once
//! its socket is bound and, on stdout, a line per command applied.
//!
//! It ends when killed, at end of `--duration-s`, or after `--idle-s`
//! without a frame (an emulator left behind by a test ends by itself).

use clap::Parser;
use etna_hal_ethercat::bus_config::BusConfig;
use etna_hal_ethercat::emulator::Emulator;
use etna_hal_ethercat::raw_socket::{RawSocket, MAX_FRAME};
use std::io::BufRead;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc::{channel, Receiver};
use std::time::{Duration, Instant};

/// Command line of the emulator.
#[derive(Debug, Parser)]
#[command(
    name = "ethercat_emulator",
    about = "Answer EtherCAT frames on a network interface as the LRU's ring of eight CiA402 drives"
)]
struct Args {
    /// Network interface to answer on (one end of a veth pair).
    #[arg(long)]
    interface: String,
    /// The bus file whose SubDevices are emulated.
    #[arg(long, default_value = "config/ethercat/lru2.toml")]
    bus: PathBuf,
    /// Stop after this many seconds (0: run until killed).
    #[arg(long, default_value_t = 0.0)]
    duration_s: f64,
    /// Stop after this many seconds without a frame (0: never).
    #[arg(long, default_value_t = 30.0)]
    idle_s: f64,
}

/// A fault-injection command of stdin.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Injection {
    Fault { slave: usize, code: u16 },
    Persistent { slave: usize, code: u16 },
    Clear { slave: usize },
    Cut { after: usize },
}

fn parse_injection(line: &str, slaves: usize) -> Result<Injection, String> {
    let words: Vec<&str> = line.split_whitespace().collect();
    let slave = |w: Option<&&str>| -> Result<usize, String> {
        let s: usize = w
            .ok_or("missing slave")?
            .parse()
            .map_err(|_| "slave must be a ring position")?;
        if s >= slaves {
            return Err(format!("slave {s} beyond the ring of {slaves}"));
        }
        Ok(s)
    };
    let code = |w: Option<&&str>| -> Result<u16, String> {
        let w = w.ok_or("missing error code")?;
        let t = w.trim_start_matches("0x");
        u16::from_str_radix(t, if t.len() < w.len() { 16 } else { 10 })
            .map_err(|_| format!("error code `{w}` is not a u16"))
    };
    match words.first().copied() {
        Some("fault") => Ok(Injection::Fault {
            slave: slave(words.get(1))?,
            code: code(words.get(2))?,
        }),
        Some("persistent") => Ok(Injection::Persistent {
            slave: slave(words.get(1))?,
            code: code(words.get(2))?,
        }),
        Some("clear") => Ok(Injection::Clear {
            slave: slave(words.get(1))?,
        }),
        Some("cut") => Ok(Injection::Cut {
            after: words
                .get(1)
                .ok_or("missing n")?
                .parse()
                .map_err(|_| "n must be a count of SubDevices")?,
        }),
        _ => Err("expected fault | persistent | clear | cut".into()),
    }
}

fn stdin_lines() -> Receiver<String> {
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    rx
}

fn run(args: &Args) -> Result<(), String> {
    let text =
        std::fs::read_to_string(&args.bus).map_err(|e| format!("{}: {e}", args.bus.display()))?;
    let config = BusConfig::parse(&args.bus, &text).map_err(|e| e.to_string())?;
    let mut emulator = Emulator::new(&config);
    let slaves = emulator.slaves().len();
    let socket = RawSocket::open(&args.interface).map_err(|e| e.to_string())?;
    let injections = stdin_lines();
    println!(
        "ethercat-emulator: {slaves} SubDevices on {}, ready",
        args.interface
    );
    let start = Instant::now();
    let mut last_frame = Instant::now();
    let mut frame = vec![0u8; MAX_FRAME + 64];
    let mut answer = vec![0u8; MAX_FRAME + 64];
    let (mut frames, mut refused) = (0u64, 0u64);
    loop {
        if args.duration_s > 0.0 && start.elapsed().as_secs_f64() >= args.duration_s {
            break;
        }
        if args.idle_s > 0.0 && last_frame.elapsed().as_secs_f64() >= args.idle_s {
            eprintln!(
                "ethercat-emulator: no frame for {} s, stopping",
                args.idle_s
            );
            break;
        }
        while let Ok(line) = injections.try_recv() {
            match parse_injection(&line, slaves) {
                Ok(i) => {
                    match i {
                        Injection::Fault { slave, code } => emulator.inject_fault(slave, code),
                        Injection::Persistent { slave, code } => {
                            emulator.inject_persistent_fault(slave, code)
                        }
                        Injection::Clear { slave } => emulator.clear_fault(slave),
                        Injection::Cut { after } => emulator.cut_after(after),
                    }
                    println!("ethercat-emulator: applied {i:?}");
                }
                Err(e) => println!("ethercat-emulator: refused `{line}`: {e}"),
            }
        }
        // Bounded wait: the loop comes back for stdin and the time limits.
        socket
            .wait_readable(Duration::from_millis(50))
            .map_err(|e| e.to_string())?;
        while let Some(n) = socket.recv(&mut frame).map_err(|e| e.to_string())? {
            last_frame = Instant::now();
            match emulator.process(&frame[..n], &mut answer) {
                Ok(len) => {
                    frames += 1;
                    // The interface may be down (a test pulling the link):
                    // the frame is lost, as on a cut cable.
                    let _ = socket.send(&answer[..len]);
                }
                Err(_) => refused += 1,
            }
        }
    }
    let stats = emulator.stats();
    println!(
        "ethercat-emulator: answered {frames} frames ({refused} not EtherCAT to us), {} process-data cycles",
        stats.cycles
    );
    Ok(())
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("ethercat-emulator: error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn injections_parse_and_refusals_say_why() {
        assert_eq!(
            parse_injection("fault 3 0x2310", 8),
            Ok(Injection::Fault {
                slave: 3,
                code: 0x2310
            })
        );
        assert_eq!(parse_injection("cut 4", 8), Ok(Injection::Cut { after: 4 }));
        assert_eq!(
            parse_injection("clear 0", 8),
            Ok(Injection::Clear { slave: 0 })
        );
        assert!(parse_injection("fault 9 1", 8)
            .unwrap_err()
            .contains("beyond"));
        assert!(parse_injection("fault 1 0xzz", 8)
            .unwrap_err()
            .contains("0xzz"));
        assert!(parse_injection("reboot", 8)
            .unwrap_err()
            .contains("expected"));
    }
}
