//! A node sees only the inputs it declares (plus `platform_state`), in the
//! process graph and in process alike: a toy graph runs once through
//! [`InProcessGraph`] and once through `run_hal` + `run_node` on the lockstep
//! clock over iceoryx2 (one thread per host, the graph's own iceoryx2 prefix),
//! and the reader node logs the same thing in both — the declared topic from
//! the previous tick, the undeclared one never.

use etna_contracts::{flags, PlatformState, Pose, Sample, SourceId, VelocityCmd};
use etna_runtime::ipc::PREFIX_ENV;
use etna_runtime::ipc_files::PrefixFiles;
use etna_runtime::{
    run_hal, run_node, Bus, ClockMode, CommonArgs, Exit, HalOptions, InProcessGraph, Node, Outbox,
    SampleVisitor, Side, StepContext, Topic, TopicSet,
};
use std::sync::{Arc, Mutex};

/// Last tick of the toy runs.
const TICKS: u64 = 30;

/// Publishes the platform state (with the tick) every tick.
struct ToyHal {
    finished: bool,
}

impl Node for ToyHal {
    fn name(&self) -> &'static str {
        "toy_hal"
    }
    fn source(&self) -> SourceId {
        SourceId::Hal
    }
    fn side(&self) -> Side {
        Side::Hal
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::EMPTY
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::platform_state])
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn step(&mut self, ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
        let mut s = PlatformState::zeroed();
        s.header.flags = flags::VALID;
        out.platform_state = Some(s);
        self.finished = ctx.tick >= TICKS;
    }
    fn finished(&self) -> bool {
        self.finished
    }
}

/// Publishes a velocity command and a pose carrying the tick (with the
/// source of the velocity command's producer, so that only the declaration
/// decides what the reader sees).
struct Writer {
    last_tick: u64,
}

impl Node for Writer {
    fn name(&self) -> &'static str {
        "toy_writer"
    }
    fn source(&self) -> SourceId {
        SourceId::Lbmpc
    }
    fn side(&self) -> Side {
        Side::Rtc
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::EMPTY
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::velocity_cmd, Topic::pose])
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn step(&mut self, ctx: &StepContext, _bus: &Bus, out: &mut Outbox) {
        let mut v = VelocityCmd::zeroed();
        v.header.flags = flags::VALID;
        v.velocity = [ctx.tick as f64, 0.0, 0.0];
        out.velocity_cmd = Some(v);
        let mut p = Pose::zeroed();
        p.header.flags = flags::VALID;
        p.pose = [ctx.tick as f64, 0.0, 0.0];
        out.pose = Some(p);
        self.last_tick = ctx.tick;
    }
    fn finished(&self) -> bool {
        self.last_tick >= TICKS
    }
}

/// What the reader saw at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    tick: u64,
    /// Tick of the platform state (delivered to every node).
    platform_state: Option<u64>,
    /// The declared input: the writer's tick in the velocity command.
    declared: Option<f64>,
    /// The undeclared input: the writer's tick in the pose.
    undeclared: Option<f64>,
}

/// Declares `velocity_cmd` only, and also reads `pose`.
struct Reader {
    log: Arc<Mutex<Vec<Seen>>>,
    last_tick: u64,
}

impl Node for Reader {
    fn name(&self) -> &'static str {
        "toy_reader"
    }
    fn source(&self) -> SourceId {
        SourceId::WheelTorqueInterface
    }
    fn side(&self) -> Side {
        Side::Rtc
    }
    fn inputs(&self) -> TopicSet {
        TopicSet::of(&[Topic::velocity_cmd])
    }
    fn outputs(&self) -> TopicSet {
        TopicSet::EMPTY
    }
    fn period_ticks(&self) -> u64 {
        1
    }
    fn step(&mut self, ctx: &StepContext, bus: &Bus, _out: &mut Outbox) {
        self.log.lock().unwrap().push(Seen {
            tick: ctx.tick,
            platform_state: bus.platform_state.map(|s| s.header.tick),
            declared: bus.velocity_cmd.map(|v| v.velocity[0]),
            undeclared: bus.pose.map(|p| p.pose[0]),
        });
        self.last_tick = ctx.tick;
    }
    fn finished(&self) -> bool {
        self.last_tick >= TICKS
    }
}

struct Discard;

impl SampleVisitor for Discard {
    fn visit<T: Sample>(&mut self, _topic: Topic, _sample: &T) {}
}

fn in_process() -> Vec<Seen> {
    let log = Arc::new(Mutex::new(Vec::new()));
    let mut hal = ToyHal { finished: false };
    let mut writer = Writer { last_tick: 0 };
    let mut reader = Reader {
        log: Arc::clone(&log),
        last_tick: 0,
    };
    InProcessGraph::new(&mut hal, vec![&mut writer, &mut reader])
        .run(TICKS, &mut Discard, |_| Ok(()))
        .unwrap();
    let seen = log.lock().unwrap().clone();
    seen
}

fn lockstep_args() -> CommonArgs {
    CommonArgs {
        clock: ClockMode::Lockstep,
        scenario: None,
        cpu: None,
        priority: None,
        no_mlock: true,
        stall_timeout_s: 20.0,
    }
}

fn in_a_graph() -> Result<Vec<Seen>, String> {
    let log = Arc::new(Mutex::new(Vec::new()));
    let reader_log = Arc::clone(&log);
    let writer = std::thread::spawn(|| run_node(&mut Writer { last_tick: 0 }, &lockstep_args()));
    let reader = std::thread::spawn(move || {
        run_node(
            &mut Reader {
                log: reader_log,
                last_tick: 0,
            },
            &lockstep_args(),
        )
    });
    let hal = run_hal(
        &mut ToyHal { finished: false },
        &lockstep_args(),
        &HalOptions {
            ticks: TICKS,
            participants: 2,
            startup_timeout_s: 20.0,
        },
    );
    let writer = writer.join().map_err(|_| "writer host panicked")?;
    let reader = reader.join().map_err(|_| "reader host panicked")?;
    for (who, exit) in [("hal", hal), ("writer", writer), ("reader", reader)] {
        if exit != Exit::Clean {
            return Err(format!("{who}: {exit:?}"));
        }
    }
    let seen = log.lock().unwrap().clone();
    Ok(seen)
}

#[test]
fn an_undeclared_input_reads_nothing_in_both_runners() {
    // The only test of this binary: the prefix is set before any iceoryx2
    // node exists and no other test reads the environment meanwhile.
    let prefix = format!("etundecl{}_", std::process::id());
    std::env::set_var(PREFIX_ENV, &prefix);
    let _cleanup = PrefixFiles::new(prefix);

    let local = in_process();
    assert_eq!(local.len() as u64, TICKS + 1);
    for s in &local {
        assert_eq!(s.platform_state, Some(s.tick), "{s:?}");
        // Node outputs of tick k are visible from k + 1.
        let expected = s.tick.checked_sub(1).map(|k| k as f64);
        assert_eq!(s.declared, expected, "{s:?}");
        assert_eq!(s.undeclared, None, "{s:?}");
    }

    let graph = in_a_graph().unwrap();
    assert_eq!(graph, local);
}
