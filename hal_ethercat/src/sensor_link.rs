//! The robot's sensors that are not on the EtherCAT bus (IMU, visual
//! odometry, ground truth, bogie angles): their driver processes publish
//! them on `etna/sensors/*` ([`SENSOR_IMU`], [`SENSOR_VO`],
//! [`SENSOR_GROUND_TRUTH`], [`SENSOR_BOGIE`], the HAL contract's sample
//! types), and the EtherCAT HAL takes the newest of each into the
//! measurements of its tick ([`SensorSubscriber`], a [`SensorFeed`]), so
//! that the EKF reads them on `etna/hal/*` as from hal_sim. The emulator
//! process publishes its simulator's sensors the same way
//! ([`SensorPublisher`]).
//!
//! The bogie angles ρ_1, ρ_2 have no sample of their own on `etna/hal/*`:
//! they are a field of every tick's `PlatformState` (`bogie_angle`), which
//! the EKF (ρ̄ of the driving frame, Eq. (4.3)) and the LB-MPC (π_s,
//! Eq. (4.59)) read as a measurement: the feed keeps the last valid one
//! for the ticks without a new sample (0, flat ground, before the first).
//!
//! These services are outside the bus (like `etna/hal/reset`): the HAL
//! republishes what it took, stamped with its own tick. They use
//! iceoryx2's thread-safe IPC flavour because a [`SensorFeed`] lives in the
//! HAL's `Hardware`, which is `Send`; both ends open them through this
//! module's one `open`, with the same QoS, so they agree.

use etna_contracts::services::{SENSOR_BOGIE, SENSOR_GROUND_TRUTH, SENSOR_IMU, SENSOR_VO};
use etna_contracts::{
    flags, BogieAngle, GroundTruth, Imu, Sample, SourceId, VisualOdometry, TICK_NS,
};
use etna_hal::{GroundTruthMeasurement, HardwareState, ImuMeasurement, VoMeasurement};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::fmt::Debug;

type Service = ipc_threadsafe::Service;
type SensorNode = iceoryx2::node::Node<Service>;

/// Samples a subscriber keeps per publisher: the fastest sensor (the
/// bogie angles, published with every step of the emulator's bus cycle)
/// publishes one between two HAL ticks, so four leave room for a HAL tick
/// that was late.
const QUEUE: usize = 4;

/// Where the HAL's measurements of the off-bus sensors come from.
pub trait SensorFeed: Send {
    /// Sets `state`'s IMU, VO and ground truth to the samples that arrived
    /// since the last call (the newest of each); leaves the others `None`.
    /// Sets `state.platform.bogie_angle` every call: to the newest valid
    /// bogie sample, or, when none arrived, to the last valid one (0
    /// before any): the HAL publishes the platform state every tick, and
    /// a 0 on a tick without a sample would read as flat ground, not as
    /// "no news".
    fn read(&mut self, state: &mut HardwareState);
    /// Samples refused so far (invalid: NaN, out of range, not flagged valid).
    fn refused(&self) -> u64;
}

fn node(process: &str) -> Result<SensorNode, String> {
    let config = etna_runtime::ipc::ipc_config()?;
    let name: NodeName = process
        .try_into()
        .map_err(|e| format!("invalid node name `{process}`: {e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .map_err(|e| format!("cannot create iceoryx2 node `{process}`: {e:?}"))
}

/// Opens (or creates) sensor service `name` with the QoS both ends use.
fn open<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &SensorNode,
    name: &str,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, T, ()>, String>
{
    let service: ServiceName = name
        .try_into()
        .map_err(|e| format!("invalid service name `{name}`: {e:?}"))?;
    node.service_builder(&service)
        .publish_subscribe::<T>()
        .max_publishers(2)
        .max_subscribers(4)
        .subscriber_max_buffer_size(QUEUE)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| format!("cannot open service `{name}`: {e:?}"))
}

/// The emulator's (or a driver's) side: publishes the sensor samples of a
/// [`HardwareState`].
pub struct SensorPublisher {
    // Declared before the node: ports go first.
    imu: Publisher<Service, Imu, ()>,
    vo: Publisher<Service, VisualOdometry, ()>,
    ground_truth: Publisher<Service, GroundTruth, ()>,
    bogie: Publisher<Service, BogieAngle, ()>,
    _node: SensorNode,
    seq: u64,
}

impl SensorPublisher {
    /// Publishers on the four sensor services, as iceoryx2 node `process`.
    pub fn new(process: &str) -> Result<Self, String> {
        let node = node(process)?;
        let publisher = |e: iceoryx2::port::publisher::PublisherCreateError| {
            format!("cannot create a sensor publisher: {e:?}")
        };
        Ok(Self {
            imu: open::<Imu>(&node, SENSOR_IMU)?
                .publisher_builder()
                .create()
                .map_err(publisher)?,
            vo: open::<VisualOdometry>(&node, SENSOR_VO)?
                .publisher_builder()
                .create()
                .map_err(publisher)?,
            ground_truth: open::<GroundTruth>(&node, SENSOR_GROUND_TRUTH)?
                .publisher_builder()
                .create()
                .map_err(publisher)?,
            bogie: open::<BogieAngle>(&node, SENSOR_BOGIE)?
                .publisher_builder()
                .create()
                .map_err(publisher)?,
            _node: node,
            seq: 0,
        })
    }

    fn header(&mut self, h: &mut etna_contracts::Header, tick: u64) {
        self.seq += 1;
        h.seq = self.seq;
        h.tick = tick;
        h.stamp_ns = etna_runtime::monotonic_ns();
        h.source_id = SourceId::Hal as u32;
        h.flags = flags::VALID;
    }

    /// Publishes the IMU, VO and ground-truth samples `state` holds, and
    /// its bogie angles (`state.platform.bogie_angle`, measured at every
    /// step, so every time), stamped with the sensor's own `tick`.
    pub fn publish(&mut self, tick: u64, state: &HardwareState) -> Result<(), String> {
        let send = |e| format!("sensor sample not sent: {e:?}");
        if let Some(r) = &state.imu {
            let mut s = Imu::zeroed();
            self.header(&mut s.header, tick);
            s.angular_velocity = r.angular_velocity;
            s.linear_acceleration = r.linear_acceleration;
            s.orientation_rpy = r.orientation_rpy;
            self.imu.send_copy(s).map_err(send)?;
        }
        if let Some(r) = &state.vo {
            let mut s = VisualOdometry::zeroed();
            self.header(&mut s.header, tick);
            s.interval_ns = r.interval_ticks * TICK_NS;
            s.delta_position = r.delta_position;
            s.delta_rpy = r.delta_rpy;
            s.variance = r.variance;
            s.valid = u32::from(r.valid);
            self.vo.send_copy(s).map_err(send)?;
        }
        if let Some(g) = &state.ground_truth {
            let mut s = GroundTruth::zeroed();
            self.header(&mut s.header, tick);
            s.position = g.position;
            s.orientation_rpy = g.orientation_rpy;
            s.orientation_xyzw = g.orientation_xyzw;
            s.body_velocity = g.body_velocity;
            self.ground_truth.send_copy(s).map_err(send)?;
        }
        let mut s = BogieAngle::zeroed();
        self.header(&mut s.header, tick);
        s.angle = state.platform.bogie_angle;
        self.bogie.send_copy(s).map_err(send)?;
        Ok(())
    }
}

/// The HAL's side: the newest valid sample of each sensor service.
pub struct SensorSubscriber {
    imu: Subscriber<Service, Imu, ()>,
    vo: Subscriber<Service, VisualOdometry, ()>,
    ground_truth: Subscriber<Service, GroundTruth, ()>,
    bogie: Subscriber<Service, BogieAngle, ()>,
    /// The last valid bogie angles ρ_1, ρ_2 received (0 before any: flat
    /// ground), held for the ticks without a new sample.
    bogie_angle: [f64; 2],
    _node: SensorNode,
    refused: u64,
}

impl SensorSubscriber {
    /// Subscribers on the four sensor services, as iceoryx2 node `process`.
    pub fn new(process: &str) -> Result<Self, String> {
        let node = node(process)?;
        let subscriber = |e: iceoryx2::port::subscriber::SubscriberCreateError| {
            format!("cannot create a sensor subscriber: {e:?}")
        };
        Ok(Self {
            imu: open::<Imu>(&node, SENSOR_IMU)?
                .subscriber_builder()
                .create()
                .map_err(subscriber)?,
            vo: open::<VisualOdometry>(&node, SENSOR_VO)?
                .subscriber_builder()
                .create()
                .map_err(subscriber)?,
            ground_truth: open::<GroundTruth>(&node, SENSOR_GROUND_TRUTH)?
                .subscriber_builder()
                .create()
                .map_err(subscriber)?,
            bogie: open::<BogieAngle>(&node, SENSOR_BOGIE)?
                .subscriber_builder()
                .create()
                .map_err(subscriber)?,
            bogie_angle: [0.0; 2],
            _node: node,
            refused: 0,
        })
    }
}

/// The newest valid sample in `sub`'s queue; invalid ones are counted.
fn newest<T: Sample + Debug + ZeroCopySend + Copy>(
    sub: &Subscriber<Service, T, ()>,
    refused: &mut u64,
) -> Option<T> {
    let mut newest = None;
    // Bounded: the queue holds at most QUEUE samples per publisher.
    for _ in 0..4 * QUEUE {
        match sub.receive() {
            Ok(Some(s)) => {
                let v: T = *s.payload();
                if v.header().is_valid() && v.validate().is_ok() {
                    newest = Some(v);
                } else {
                    *refused += 1;
                }
            }
            _ => break,
        }
    }
    newest
}

impl SensorFeed for SensorSubscriber {
    fn read(&mut self, state: &mut HardwareState) {
        state.imu = newest(&self.imu, &mut self.refused).map(|s| ImuMeasurement {
            angular_velocity: s.angular_velocity,
            linear_acceleration: s.linear_acceleration,
            orientation_rpy: s.orientation_rpy,
        });
        state.vo = newest(&self.vo, &mut self.refused).map(|s| VoMeasurement {
            interval_ticks: s.interval_ns / TICK_NS,
            delta_position: s.delta_position,
            delta_rpy: s.delta_rpy,
            variance: s.variance,
            valid: s.valid != 0,
        });
        state.ground_truth =
            newest(&self.ground_truth, &mut self.refused).map(|s| GroundTruthMeasurement {
                position: s.position,
                orientation_rpy: s.orientation_rpy,
                orientation_xyzw: s.orientation_xyzw,
                body_velocity: s.body_velocity,
            });
        if let Some(s) = newest(&self.bogie, &mut self.refused) {
            self.bogie_angle = s.angle;
        }
        state.platform.bogie_angle = self.bogie_angle;
    }

    fn refused(&self) -> u64 {
        self.refused
    }
}
