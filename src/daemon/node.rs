//! The daemon as a sans-I/O state machine: frames and times in, frames out.
//!
//! [`DaemonNode::on_frame`] files each received frame (decoded, source address and counter
//! checked) into the latest-value table with its arrival time. [`DaemonNode::cycle`] runs one
//! control cycle: read the table → supervise → compute → encode. It never blocks, allocates
//! only its small output list, and has no clock of its own, so tests drive it with any
//! timeline, and the async runtime ([`super::runtime`]) is the only place that knows about
//! tokio, sockets and signals.
//!
//! Safety: whatever the supervisor or the control core say, the valve command carries zero
//! current and every channel disabled unless the supervisor enables the valves this very
//! cycle and every current is finite.
//!
//! Commissioning ([`DaemonNode::start_commissioning`], `sheetpilerd calibrate valves`): the
//! same node with the control law off. The supervisor watches every input as in Standby (it
//! never engages), the core's [`crate::core::commission::Sequencer`] steps one valve at a time
//! while enable is held, and any fault while a valve is stepped aborts it with zero current.

use crate::can::{
    self, CanControllerState, Cylinder, CylinderPressures, DaemonDiag, DaemonErrorCounts,
    DaemonSetpoints, DaemonStatus, DaemonTracking, DecodeError, Dm1, Frame, Inclination,
    JoystickState, Link, Message, PropBFeedback, ReachStatus, RxCounter, Stroke, TxCounter,
    ValveCommand, ValveDriverProfile, ValveStatus,
};
use crate::core::commission::Sequencer;
use crate::core::sensor_zero::{ZeroInput, Zeroing};
use crate::core::supervisor::{
    self, BusInput, ControllerReport, JoystickInput, LeverInput, LoopErrors, PerJoint, SensorInput,
    StrokeInput, Supervisor, SupervisorInput, SupervisorOutput, ValveDriverInput,
};
use crate::core::{
    ControlInput, ControlOutput, Controller, Joint, Measurement, Reachability, Setpoints,
};

use super::config::{DaemonConfig, InclCal, SensorCal};

/// What a received frame meant to the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameEvent {
    /// A sensor, joystick or valve-driver value was stored.
    Stored,
    /// The plant's lock-step clock frame: in trigger mode, run a cycle now, at this
    /// simulated time (µs).
    SimSync {
        /// Simulated time of the cycle whose sensor frames preceded this frame, µs.
        sim_time_us: u64,
    },
    /// A J1939 network-management frame (an address claim, a request) was handled; any
    /// answer goes out with the next cycle's frames.
    Network,
    /// A frame of the contract the daemon does not consume (its own diagnostics echoed, ...).
    Ignored,
    /// The frame was rejected (bad length, source address, range, counter, checksum).
    Rejected,
}

/// Receive-side counters for diagnostics; never reset while the daemon runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Frames accepted.
    pub accepted: u64,
    /// Frames rejected by the decoder (length, range, reserved bits, checksum, address).
    pub decode_errors: u64,
    /// Frames with an identifier outside the contract (filtered out by the kernel on
    /// SocketCAN; seen on the in-memory bus).
    pub foreign: u64,
    /// Frames rejected because their rolling counter went backwards or jumped.
    pub counter_errors: u64,
    /// Stroke frames whose rolling counter repeated: a frozen sensor, judged by the
    /// supervisor's freeze detection (not counted as decode errors).
    pub counter_repeats: u64,
    /// Frames lost in transit, from gaps in rolling counters.
    pub counter_gaps: u64,
    /// Link-down events (reads or writes failing because the interface went down).
    pub bus_down_events: u64,
    /// CAN error frames received, per class.
    pub error_frames: ErrorCounts,
    /// The CAN controller's state as its error frames last reported it.
    pub can_state: CanState,
    /// The controller's (TX, RX) error counters as an error frame last reported them.
    pub error_counters: Option<(u8, u8)>,
}

/// One cycle's result for the runtime.
#[derive(Debug, Clone)]
pub struct CycleReport {
    /// Frames to write, in order: the valve command first.
    pub frames: Vec<Frame>,
    /// Every sensor has delivered a valid value (READY=1 may be sent).
    pub sensors_valid: bool,
    /// One-line state for systemd STATUS= and the operator display.
    pub status_line: String,
    /// The supervisor's decision (mode, faults, events).
    pub supervisor: SupervisorOutput,
    /// The control core's output.
    pub control: ControlOutput,
    /// The valve currents actually commanded, mA (zero unless enabled).
    pub commanded_ma: PerJoint<f64>,
    /// Commissioning only: the sequence has finished or was aborted (the runtime stops).
    pub commissioning_over: bool,
}

#[derive(Debug, Clone, Copy)]
struct Sample<T> {
    value: T,
    at_us: u64,
}

/// The latest value of every input with its arrival time.
#[derive(Debug, Default)]
struct Inputs {
    incl: [Option<Sample<Inclination>>; 3],
    stroke: [Option<Sample<Stroke>>; 3],
    stroke_counter: [RxCounter; 3],
    stroke_counter_advanced: [bool; 3],
    pressure: Option<Sample<CylinderPressures>>,
    pressure_counter: RxCounter,
    pressure_counter_advanced: bool,
    joystick: Option<Sample<JoystickState>>,
    valve_status: Option<Sample<ValveStatus>>,
    valve_status_counter: RxCounter,
    /// Profile `axiomatic-propb`: each output's latest feedback [section][extend, retract].
    ax_feedback: [[Option<Sample<PropBFeedback>>; 2]; 3],
    /// Profile `axiomatic-propb`: the output's latest feedback names a setpoint the daemon
    /// did not command while its command stood still (the driver is not following).
    ax_not_following: [[bool; 2]; 3],
}

/// Cycles of commanded currents kept to judge the Axiomatic feedback: a feedback reflects
/// commands up to the driver's command timeout old (50 ms, 5 cycles at 10 ms) plus the
/// frame in flight.
const COMMAND_HISTORY_CYCLES: usize = 8;

/// A peer the daemon may follow to its claimed source address by its NAME
/// (`[j1939.peers]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Peer {
    Incl(Link),
    Stroke(Cylinder),
    Joystick,
    ValveDriver,
    PressureIo,
}

impl Peer {
    const ALL: [Peer; 9] = [
        Peer::Incl(Link::Boom),
        Peer::Incl(Link::Arm),
        Peer::Incl(Link::Piler),
        Peer::Stroke(Cylinder::Boom),
        Peer::Stroke(Cylinder::Arm),
        Peer::Stroke(Cylinder::Tilt),
        Peer::Joystick,
        Peer::ValveDriver,
        Peer::PressureIo,
    ];

    fn name(self, peers: &super::config::PeerNames) -> Option<can::J1939Name> {
        match self {
            Peer::Incl(Link::Boom) => peers.boom_incl,
            Peer::Incl(Link::Arm) => peers.arm_incl,
            Peer::Incl(Link::Piler) => peers.piler_incl,
            Peer::Stroke(Cylinder::Boom) => peers.boom_stroke,
            Peer::Stroke(Cylinder::Arm) => peers.arm_stroke,
            Peer::Stroke(Cylinder::Tilt) => peers.tilt_stroke,
            Peer::Joystick => peers.joystick,
            Peer::ValveDriver => peers.valve_driver,
            Peer::PressureIo => peers.pressure_io,
        }
    }

    fn address(self, a: &mut can::Addresses) -> &mut u8 {
        match self {
            Peer::Incl(Link::Boom) => &mut a.boom_incl,
            Peer::Incl(Link::Arm) => &mut a.arm_incl,
            Peer::Incl(Link::Piler) => &mut a.piler_incl,
            Peer::Stroke(Cylinder::Boom) => &mut a.boom_stroke,
            Peer::Stroke(Cylinder::Arm) => &mut a.arm_stroke,
            Peer::Stroke(Cylinder::Tilt) => &mut a.tilt_stroke,
            Peer::Joystick => &mut a.joystick,
            Peer::ValveDriver => &mut a.valve_driver,
            Peer::PressureIo => &mut a.pressure_io,
        }
    }

    /// The PGNs the peer sends the daemon (in the valve driver profile `profile`).
    fn pgns(self, profile: ValveDriverProfile) -> Vec<u32> {
        match (self, profile) {
            (Peer::Incl(link), _) => vec![can::codec::incl_spec(link).pgn],
            (Peer::Stroke(cyl), _) => vec![can::codec::stroke_spec(cyl).pgn],
            (Peer::Joystick, _) => vec![can::spec::joystick::MESSAGE.pgn],
            (Peer::PressureIo, _) => vec![can::spec::cylinder_pressures::MESSAGE.pgn],
            (Peer::ValveDriver, ValveDriverProfile::ValveCmd) => {
                vec![can::spec::valve_status::MESSAGE.pgn]
            }
            (Peer::ValveDriver, ValveDriverProfile::AxiomaticPropB) => Cylinder::ALL
                .iter()
                .flat_map(|&c| can::CoilSide::ALL.map(|side| can::codec::ax_fb_spec(c, side).pgn))
                .collect(),
        }
    }
}

/// What the node commissions instead of running the control law.
enum Commission {
    /// `calibrate valves`.
    Valves(Sequencer),
    /// `calibrate linkage`: the same hold-to-run sequencer, sweeping.
    Linkage(Sequencer),
    /// `calibrate sensors`, and the cycle times (µs) its window started and ended in.
    Sensors(Box<Zeroing>, Option<u64>, Option<u64>),
}

/// Commissioning's readings of one cycle ([`DaemonNode::commission_readings`]).
struct CommissionReadings {
    /// Per cylinder: (speed m/s, + extends; length m).
    strokes: [Option<(f64, f64)>; 3],
    /// Per sensor (boom, arm, piler inclinometer, boom, arm, tilt stroke): sign applied, no
    /// offset; degrees or mm.
    raw: [Option<f64>; 6],
    /// Per joint: the relative joint angle from the (calibrated) inclinometers, rad, when
    /// both of its inclinometers are fresh.
    angles_rad: [Option<f64>; 3],
    /// Per valve channel: the chamber pressures (boom, arm; the tilt has none), when heard,
    /// fresh and good.
    pressures: [Option<crate::core::flow_id::ChamberPressures>; 3],
}

/// The daemon's whole state between cycles.
pub struct DaemonNode {
    config: DaemonConfig,
    controller: Controller,
    supervisor: Supervisor,
    inputs: Inputs,
    rx: RxStats,
    bus_up: bool,
    valve_counter: TxCounter,
    status_counter: TxCounter,
    cycles: u64,
    overruns_total: u64,
    last_control: ControlOutput,
    last_supervisor_enabled: bool,
    /// Active and previously active DTCs (DM1, DM2) with their occurrence counts.
    dtc: DtcBook,
    /// The J1939-81 address claim: nothing but network management goes out until it holds.
    claimer: AddressClaimer,
    /// Multi-packet messages (DM1/DM2 with several DTCs, identification) by BAM.
    bam: BamSender,
    /// Address-claim frames to send in the next cycle whatever the claim's state.
    nm_out: Vec<Frame>,
    /// Answers to requests, sent in the next cycle once the address is ours.
    answers: Vec<Frame>,
    /// The address was lost: the last zero-current valve command has gone out.
    silenced: bool,
    valve_command_not_encoded: bool,
    /// The signed currents of the latest valve commands sent, newest last (profile
    /// `axiomatic-propb` judges the driver's feedback against them).
    commanded_history: std::collections::VecDeque<[f64; 3]>,
    diag_counter: TxCounter,
    /// Per rate bucket (decode, bus error, overrun): "held past its cause" already logged.
    held_past_cause_logged: [bool; 3],
    /// The link watch (netlink) reports the interface's state to this node.
    link_watched: bool,
    /// The driver's statistics: the latest reading, and what they counted since the first
    /// one (what happened before the daemon started is not the daemon's to count).
    link_stats: Option<(CanDeviceStats, CanDeviceStats)>,
    /// The statistics counted a bus-off or a restart since the previous reading: the next
    /// cycle's supervisor input has bus-off (a latched fault) whatever the state is now.
    bus_off_between_readings: bool,
    /// The last cycle's mode was Standby (DM3/DM11 may clear).
    last_mode_standby: bool,
    /// `calibrate valves` or `calibrate sensors` on the live bus: the control law is off.
    commission: Option<Commission>,
}

use crate::bus::socketcan::IdFilter;
use crate::bus::{CanDeviceStats, CanState, ErrorCounts, ErrorFrame, LinkStatus};
use crate::core::fault as supervisor_fault;

use super::dtc::{DmPayload, DtcBook};
use crate::can::nm::{AddressClaimer, BamSender, ClaimEvent, ClaimState};
use crate::can::{AckControl, Acknowledgment, Request};

/// PGNs the daemon answers a Request for (J1939-21, -71, -73, -81).
mod pgn {
    pub const ADDRESS_CLAIMED: u32 = 60_928;
    pub const DM1: u32 = 65_226;
    pub const DM2: u32 = 65_227;
    pub const DM3: u32 = 65_228;
    pub const DM11: u32 = 65_235;
    pub const SOFTWARE_ID: u32 = 65_242;
    pub const COMPONENT_ID: u32 = 65_259;
    pub const ECU_ID: u32 = 64_965;
}

/// Every how many cycles a diagnostic message goes out: its DBC `GenMsgCycleTime` over the
/// configured cycle period (at least every cycle), so the cadences follow the period.
fn cycles_per_message(spec: &can::spec::MessageSpec, period_ms: u32) -> u64 {
    u64::from((spec.cycle_time_ms / period_ms.max(1)).max(1))
}

impl DaemonNode {
    /// Builds the node from a validated configuration.
    ///
    /// # Errors
    /// The control core's or the supervisor's own validation error.
    pub fn new(config: DaemonConfig) -> Result<Self, super::config::ConfigError> {
        let controller =
            Controller::new(config.controller.clone()).map_err(|e| e.within("controller"))?;
        let supervisor =
            Supervisor::new(config.supervisor.clone()).map_err(|e| e.within("supervisor"))?;
        let valve_counter = TxCounter::with_modulus(config.bus.valve_integrity.counter_modulus());
        let claimer =
            AddressClaimer::new(config.j1939.name, config.addresses.daemon).map_err(|e| {
                crate::core::validate::ConfigError::NotAllowed {
                    key: "j1939.name".to_owned(),
                    value: format!("{:?}", config.j1939.name),
                    allowed: format!("fields within their J1939-81 widths ({e})"),
                }
            })?;
        Ok(Self {
            config,
            controller,
            supervisor,
            inputs: Inputs::default(),
            rx: RxStats::default(),
            bus_up: true,
            valve_counter,
            status_counter: TxCounter::default(),
            cycles: 0,
            overruns_total: 0,
            last_control: ControlOutput::default(),
            last_supervisor_enabled: false,
            dtc: DtcBook::default(),
            claimer,
            bam: BamSender::default(),
            nm_out: Vec::new(),
            answers: Vec::new(),
            silenced: false,
            last_mode_standby: true,
            valve_command_not_encoded: false,
            commanded_history: std::collections::VecDeque::with_capacity(COMMAND_HISTORY_CYCLES),
            diag_counter: TxCounter::default(),
            held_past_cause_logged: [false; 3],
            link_watched: false,
            link_stats: None,
            bus_off_between_readings: false,
            commission: None,
        })
    }

    /// Puts the node in commissioning (`calibrate valves`): from the next cycle the control
    /// law is off, the supervisor watches every input as in Standby (it never engages),
    /// `sequencer` drives one valve at a time while enable is held, and DaemonStatus says
    /// Commissioning.
    pub fn start_commissioning(&mut self, sequencer: Sequencer) {
        tracing::info!(
            directions = sequencer.tasks().len(),
            "commissioning: the control law is off; valves are stepped only while enable is held"
        );
        self.commission = Some(Commission::Valves(sequencer));
    }

    /// Puts the node in the linkage sweep (`calibrate linkage`): as commissioning, with
    /// `sequencer` sweeping one joint at a time; the inclinometer/stroke plausibility checks
    /// do not stop it (a wrong pin geometry is what makes them disagree, and what the sweep
    /// measures).
    pub fn start_linkage(&mut self, sequencer: Sequencer) {
        tracing::info!(
            sweeps = sequencer.tasks().len(),
            "linkage sweep: the control law is off; joints move only while enable is held"
        );
        self.commission = Some(Commission::Linkage(sequencer));
    }

    /// The commissioning sequence, in `calibrate valves` or `calibrate linkage`.
    #[must_use]
    pub fn commissioning(&self) -> Option<&Sequencer> {
        match &self.commission {
            Some(Commission::Valves(seq) | Commission::Linkage(seq)) => Some(seq),
            _ => None,
        }
    }

    /// Puts the node in sensor zeroing (`calibrate sensors`): as commissioning, but nothing
    /// is ever driven; `zeroing` averages the sensors while enable is held.
    pub fn start_zeroing(&mut self, zeroing: Zeroing) {
        tracing::info!("sensor zeroing: the control law is off; nothing is driven");
        self.commission = Some(Commission::Sensors(Box::new(zeroing), None, None));
    }

    /// The sensor zeroing, in `calibrate sensors`.
    #[must_use]
    pub fn zeroing(&self) -> Option<&Zeroing> {
        match &self.commission {
            Some(Commission::Sensors(z, ..)) => Some(z),
            _ => None,
        }
    }

    /// The cycle times (µs on the node's clock) of the zeroing's averaging window, once it is
    /// full: the readings of the cycles after the first and up to the second were averaged.
    #[must_use]
    pub fn zeroing_window_us(&self) -> Option<(u64, u64)> {
        match &self.commission {
            Some(Commission::Sensors(_, Some(start), Some(end))) => Some((*start, *end)),
            _ => None,
        }
    }

    /// The configuration the node runs with.
    #[must_use]
    pub fn config(&self) -> &DaemonConfig {
        &self.config
    }

    /// Receive statistics.
    #[must_use]
    pub fn rx_stats(&self) -> RxStats {
        self.rx
    }

    /// The kernel's receive filters: the identifiers the daemon consumes, and the J1939
    /// network management from any node (Address Claimed to global; Requests to the daemon
    /// and to global).
    #[must_use]
    pub fn accept_filters(&self) -> Vec<IdFilter> {
        let a = &self.config.addresses;
        let id =
            |spec: &can::spec::MessageSpec, sa: u8| can::j1939::id(spec.priority, spec.pgn, sa);
        let mut ids = vec![
            id(can::codec::incl_spec(Link::Boom), a.boom_incl),
            id(can::codec::incl_spec(Link::Arm), a.arm_incl),
            id(can::codec::incl_spec(Link::Piler), a.piler_incl),
            id(can::codec::stroke_spec(Cylinder::Boom), a.boom_stroke),
            id(can::codec::stroke_spec(Cylinder::Arm), a.arm_stroke),
            id(can::codec::stroke_spec(Cylinder::Tilt), a.tilt_stroke),
            id(&can::spec::joystick::MESSAGE, a.joystick),
        ];
        // The chamber pressures only where the pressure feedback or commissioning uses them.
        if self.hears_pressures() {
            ids.push(id(&can::spec::cylinder_pressures::MESSAGE, a.pressure_io));
        }
        match self.config.bus.valve_driver_profile {
            ValveDriverProfile::ValveCmd => {
                ids.push(id(&can::spec::valve_status::MESSAGE, a.valve_driver));
            }
            ValveDriverProfile::AxiomaticPropB => {
                for section in Cylinder::ALL {
                    for side in can::CoilSide::ALL {
                        ids.push(id(can::codec::ax_fb_spec(section, side), a.valve_driver));
                    }
                }
            }
        }
        if self.config.cycle.trigger == super::config::CycleTrigger::SimSync {
            ids.push(id(&can::spec::sim_sync::MESSAGE, a.sim_clock));
        }
        let mut filters: Vec<IdFilter> = ids.into_iter().map(IdFilter::exact).collect();
        // A peer followed by its NAME may claim any address: its PGNs from any sender.
        for peer in Peer::ALL {
            if peer.name(&self.config.j1939.peers).is_some() && self.hears(peer) {
                for pgn in peer.pgns(self.config.bus.valve_driver_profile) {
                    let filter = IdFilter::pdu2_from_any(pgn);
                    if !filters.contains(&filter) {
                        filters.push(filter);
                    }
                }
            }
        }
        let claim = can::spec::address_claimed::MESSAGE.pgn;
        let request = can::spec::request::MESSAGE.pgn;
        filters.extend([
            IdFilter::pdu1_to(claim, can::addresses::GLOBAL_ADDRESS),
            IdFilter::pdu1_to(request, a.daemon),
            IdFilter::pdu1_to(request, can::addresses::GLOBAL_ADDRESS),
        ]);
        filters
    }

    /// Files one received frame. Bad frames are counted and dropped: they never reach the
    /// control law, and a sensor whose frames are all bad times out in the supervisor.
    pub fn on_frame(&mut self, frame: &Frame, now_us: u64) -> FrameEvent {
        self.bus_up = true;
        let message = match can::decode_with(
            frame,
            &self.config.addresses,
            self.config.bus.valve_integrity,
        ) {
            Ok(message) => message,
            Err(DecodeError::UnknownId { .. }) => {
                self.rx.foreign += 1;
                return FrameEvent::Ignored;
            }
            // A followed peer's PGN from a sender that is none of ours: another node's (the
            // kernel filter admits the PGN from any sender), not a bad frame.
            Err(DecodeError::WrongSourceAddress { .. }) if self.followed_pgn(frame.id) => {
                self.rx.foreign += 1;
                return FrameEvent::Ignored;
            }
            Err(error) => {
                self.rx.decode_errors += 1;
                tracing::debug!(id = format_args!("{:08X}", frame.id), %error, "frame rejected");
                return FrameEvent::Rejected;
            }
        };
        let event = match message {
            Message::Inclination(link, value) => {
                if let Some(slot) = self.inputs.incl.get_mut(link_index(link)) {
                    *slot = Some(Sample {
                        value,
                        at_us: now_us,
                    });
                }
                FrameEvent::Stored
            }
            Message::Stroke(cylinder, value) => {
                let i = cylinder_index(cylinder);
                let (Some(counter), Some(slot), Some(advanced)) = (
                    self.inputs.stroke_counter.get_mut(i),
                    self.inputs.stroke.get_mut(i),
                    self.inputs.stroke_counter_advanced.get_mut(i),
                ) else {
                    return FrameEvent::Ignored;
                };
                let count = value.counter;
                let sample = Sample {
                    value,
                    at_us: now_us,
                };
                accept_counted(&mut self.rx, counter, slot, advanced, sample, count)
            }
            Message::CylinderPressures(value) => {
                let count = value.counter;
                let sample = Sample {
                    value,
                    at_us: now_us,
                };
                let i = &mut self.inputs;
                accept_counted(
                    &mut self.rx,
                    &mut i.pressure_counter,
                    &mut i.pressure,
                    &mut i.pressure_counter_advanced,
                    sample,
                    count,
                )
            }
            Message::Joystick(value) => {
                self.inputs.joystick = Some(Sample {
                    value,
                    at_us: now_us,
                });
                FrameEvent::Stored
            }
            Message::ValveStatus(value) => {
                match self.inputs.valve_status_counter.accept(value.counter) {
                    Ok(step) => {
                        self.rx.counter_gaps += u64::from(step.lost_frames());
                        self.inputs.valve_status = Some(Sample {
                            value,
                            at_us: now_us,
                        });
                        FrameEvent::Stored
                    }
                    Err(_) => {
                        self.rx.counter_errors += 1;
                        FrameEvent::Rejected
                    }
                }
            }
            Message::AxValveFeedback(section, side, value)
                if self.config.bus.valve_driver_profile == ValveDriverProfile::AxiomaticPropB =>
            {
                self.on_ax_feedback(section, side, value, now_us);
                FrameEvent::Stored
            }
            Message::SimSync(sync) => FrameEvent::SimSync {
                sim_time_us: u64::from(sync.sim_time_ms) * 1000,
            },
            Message::AddressClaimed(claim) => {
                self.on_address_claim(&claim);
                FrameEvent::Network
            }
            Message::Request(request) => {
                self.on_request(&request);
                FrameEvent::Network
            }
            _ => FrameEvent::Ignored,
        };
        if event == FrameEvent::Stored {
            self.rx.accepted += 1;
        }
        event
    }

    /// Whether `id` carries the PGN of a peer followed by its NAME.
    fn followed_pgn(&self, id: u32) -> bool {
        let pgn = can::j1939::pgn(id);
        Peer::ALL.iter().any(|&p| {
            p.name(&self.config.j1939.peers).is_some()
                && self.hears(p)
                && p.pgns(self.config.bus.valve_driver_profile).contains(&pgn)
        })
    }

    /// Whether the daemon listens to `peer` at all: the pressure module only where its frame
    /// is used ([`Self::hears_pressures`]).
    fn hears(&self, peer: Peer) -> bool {
        peer != Peer::PressureIo || self.hears_pressures()
    }

    /// Whether the chamber pressures are used: by the pressure feedback, or by `calibrate
    /// valves` for the flow gain when `[commissioning] supply_bar` is set.
    fn hears_pressures(&self) -> bool {
        self.config.controller.pressure_feedback.is_on()
            || (matches!(self.commission, Some(Commission::Valves(_)))
                && self.config.commissioning.supply_bar.is_some())
    }

    /// A claim by a peer listed in `[j1939.peers]`: from now on it is heard at the address
    /// it claimed, unless that address belongs to another role or to the daemon (then the
    /// claim is refused with an error in the log, and the peer's frames time out). A peer the
    /// daemon does not listen to (the pressure module with the feedback off) is not followed.
    fn follow_peer(&mut self, claim: &can::AddressClaim) {
        let Some(peer) = Peer::ALL
            .into_iter()
            .find(|p| p.name(&self.config.j1939.peers) == Some(claim.name))
            .filter(|&p| self.hears(p))
        else {
            return;
        };
        let mut addrs = self.config.addresses;
        let current = *peer.address(&mut addrs);
        let to = claim.source_address;
        if to == current {
            return;
        }
        if to == can::addresses::NULL_ADDRESS {
            tracing::error!(peer = ?peer, name = ?claim.name, "a followed peer cannot claim an address: its frames will time out");
            return;
        }
        *peer.address(&mut addrs) = to;
        match addrs.validate() {
            Ok(()) => {
                tracing::warn!(
                    peer = ?peer,
                    from = format_args!("{current:#04X}"),
                    to = format_args!("{to:#04X}"),
                    "a followed peer claimed another address (by its NAME): heard there from now on"
                );
                self.config.addresses = addrs;
            }
            Err(error) => tracing::error!(
                peer = ?peer,
                to = format_args!("{to:#04X}"),
                %error,
                "a followed peer claimed an address of another role: not followed"
            ),
        }
    }

    /// Profile `axiomatic-propb`: files one output's feedback and judges it against what was
    /// commanded. Only while the command to that coil stood still over the whole history
    /// (a feedback may reflect any command of the last few cycles) must the feedback equal
    /// it, to the bus's 1 mA; before any command it must be zero.
    fn on_ax_feedback(
        &mut self,
        section: Cylinder,
        side: can::CoilSide,
        value: PropBFeedback,
        now_us: u64,
    ) {
        let (i, j) = (
            cylinder_index(section),
            usize::from(side == can::CoilSide::Retract),
        );
        let mut commanded = self
            .commanded_history
            .iter()
            .filter_map(|c| c.get(i).map(|&signed| side.current_ma(signed)));
        let expected = match commanded.next() {
            None => Some(0.0),
            Some(first) => commanded.all(|c| (c - first).abs() < 0.5).then_some(first),
        };
        let not_following = expected.is_some_and(|e| (value.setpoint_ma - e).abs() > 1.0);
        if let (Some(slot), Some(flag)) = (
            self.inputs
                .ax_feedback
                .get_mut(i)
                .and_then(|s| s.get_mut(j)),
            self.inputs
                .ax_not_following
                .get_mut(i)
                .and_then(|s| s.get_mut(j)),
        ) {
            if not_following && !*flag {
                tracing::error!(
                    section = ?section,
                    coil = side.name(),
                    feedback_ma = value.setpoint_ma,
                    commanded_ma = expected.unwrap_or(f64::NAN),
                    "valve driver output does not follow its command (output mapping, ramp or lost commands): valve_driver_fault"
                );
            }
            if !value.enabled && slot.is_none_or(|s| s.value.enabled) {
                tracing::error!(section = ?section, coil = side.name(), "valve driver reports the output off");
            }
            *flag = not_following;
            *slot = Some(Sample {
                value,
                at_us: now_us,
            });
        }
    }

    /// Another node's Address Claimed: defend the address, or lose it to a NAME of higher
    /// priority (J1939-81). On losing: a last zero-current valve command, then Cannot Claim,
    /// then silence; `address_claim_lost` (46) from the next cycle on.
    fn on_address_claim(&mut self, claim: &can::AddressClaim) {
        self.follow_peer(claim);
        let commanded = self.claimer.state() == ClaimState::Claimed;
        match self.claimer.on_claim(claim) {
            ClaimEvent::None => {}
            ClaimEvent::Defended(ours) => {
                tracing::warn!(
                    address = format_args!("{:#04X}", claim.source_address),
                    their_name = ?claim.name,
                    "another node claimed the daemon's address with a lower-priority NAME; claim repeated"
                );
                self.nm_out.extend(self.encode_diag(&ours));
            }
            ClaimEvent::Lost(cannot_claim) => {
                tracing::error!(
                    address = format_args!("{:#04X}", claim.source_address),
                    their_name = ?claim.name,
                    our_name = ?self.claimer.name(),
                    "address claim lost to a higher-priority NAME: valves to zero, Cannot Claim sent, no further frames until restart"
                );
                // The valves go to zero before the address is given up (the driver still
                // listens to this source address); within the claim's 250 ms nothing was
                // commanded, and nothing is.
                if commanded {
                    let zero = self.valve_frames([0.0; 3], false);
                    self.nm_out.extend(zero);
                }
                self.nm_out.extend(self.encode_diag(&cannot_claim));
                self.answers.clear();
                self.bam = BamSender::default();
                self.silenced = true;
            }
        }
    }

    /// A Request (PGN 59904) to the daemon or to everyone: the answer goes out with the next
    /// cycle (a multi-packet one by BAM); a PGN the daemon does not have gets a NACK when the
    /// request was the daemon's alone.
    fn on_request(&mut self, request: &Request) {
        let for_us = request.destination == self.config.addresses.daemon;
        tracing::debug!(
            pgn = request.pgn,
            from = format_args!("{:#04X}", request.source_address),
            global = !for_us,
            "J1939 request"
        );
        if request.pgn == pgn::ADDRESS_CLAIMED {
            if let Some(m) = self.claimer.on_request() {
                self.nm_out.extend(self.encode_diag(&m));
            }
            return;
        }
        if self.silenced {
            return;
        }
        let ack = |control: AckControl| {
            Message::Acknowledgment(Acknowledgment {
                control,
                group_function: 0xFF,
                address: request.source_address,
                pgn: request.pgn,
            })
        };
        match request.pgn {
            pgn::DM1 => {
                let payload = self.dtc.dm1();
                self.answer_dm(pgn::DM1, payload, Message::Dm1);
            }
            pgn::DM2 => {
                let payload = self.dtc.dm2();
                self.answer_dm(pgn::DM2, payload, Message::Dm2);
            }
            pgn::DM3 | pgn::DM11 => {
                // Clearing is a service action: only with the machine at rest.
                let control = if self.last_mode_standby {
                    self.dtc.clear_previously_active();
                    tracing::info!(
                        pgn = request.pgn,
                        from = format_args!("{:#04X}", request.source_address),
                        "previously active DTCs cleared on request"
                    );
                    AckControl::Ack
                } else {
                    tracing::warn!(
                        pgn = request.pgn,
                        "request to clear DTCs refused: only in standby"
                    );
                    AckControl::AccessDenied
                };
                if for_us {
                    self.answers.extend(self.encode_diag(&ack(control)));
                }
            }
            pgn::SOFTWARE_ID | pgn::COMPONENT_ID | pgn::ECU_ID => {
                let j = &self.config.j1939;
                let version = concat!("sheetpilerd ", env!("CARGO_PKG_VERSION"));
                let data = match request.pgn {
                    pgn::SOFTWARE_ID => can::nm::identification(request.pgn, true, &[version]),
                    pgn::COMPONENT_ID => {
                        can::nm::identification(request.pgn, false, &j.component_id())
                    }
                    _ => can::nm::identification(request.pgn, false, &j.ecu_id()),
                };
                match data.map(|d| self.bam.send(request.pgn, d)) {
                    Ok(Ok(())) => {}
                    Ok(Err(e)) | Err(e) => {
                        tracing::warn!(%e, "identification not sent");
                        if for_us {
                            self.answers
                                .extend(self.encode_diag(&ack(AckControl::CannotRespond)));
                        }
                    }
                }
            }
            _ if for_us => self
                .answers
                .extend(self.encode_diag(&ack(AckControl::Nack))),
            _ => {}
        }
    }

    fn answer_dm(
        &mut self,
        pgn: u32,
        payload: Result<DmPayload, can::EncodeError>,
        single: fn(Dm1) -> Message,
    ) {
        match payload {
            Ok(DmPayload::Single(d)) => self.answers.extend(self.encode_diag(&single(d))),
            Ok(DmPayload::Multi(data)) => {
                if let Err(e) = self.bam.send(pgn, data) {
                    tracing::warn!(%e, "DTC list not sent");
                }
            }
            Err(error) => tracing::warn!(%error, pgn, "DTC list not encoded"),
        }
    }

    /// Counts one CAN error frame per class and follows the controller state it reports
    /// (bus-off and error-passive are faults in the next cycle; see [`RxStats::can_state`]).
    pub fn on_error_frame(&mut self, error: &ErrorFrame) {
        self.rx.error_frames.count(error);
        if let (Some(tx), Some(rx)) = (error.tx_errors, error.rx_errors) {
            self.rx.error_counters = Some((tx, rx));
        }
        if let Some(state) = error.state()
            && state != self.rx.can_state
        {
            tracing::warn!(
                from = self.rx.can_state.name(),
                to = state.name(),
                tx_errors = error.tx_errors,
                rx_errors = error.rx_errors,
                "CAN controller state changed"
            );
            self.rx.can_state = state;
        }
        tracing::debug!(class_bits = format_args!("{:#05X}", error.class_bits), counts = ?self.rx.error_frames, "CAN error frame");
    }

    /// Takes one reading of the link watch (netlink): a link that is down counts as a bus
    /// loss like a failed read (the next cycle holds, `bus_down`), the controller state it
    /// reports is followed like an error frame's (bus-off and error-passive are faults), its
    /// error counters replace the last ones, and a bus-off or controller restart that the
    /// driver's statistics counted since the previous reading is a bus-off in the next cycle
    /// (the controller may be error-active again, and its error frames may have been lost).
    pub fn on_link_status(&mut self, status: &LinkStatus) {
        if !self.link_watched {
            tracing::info!(
                up = status.up,
                carrier = ?status.carrier,
                can_state = status.can_state.map(CanState::name),
                "link watch (netlink) on"
            );
        }
        self.link_watched = true;
        if !status.up {
            if self.bus_up {
                self.rx.bus_down_events += 1;
                tracing::warn!(
                    carrier = ?status.carrier,
                    "CAN interface down or without carrier (netlink link watch)"
                );
            }
            self.bus_up = false;
        }
        if let Some((tx, rx)) = status.error_counters {
            self.rx.error_counters = Some((saturate_u8(tx), saturate_u8(rx)));
        }
        if let Some(state) = status.can_state
            && state != self.rx.can_state
        {
            tracing::warn!(
                from = self.rx.can_state.name(),
                to = state.name(),
                error_counters = ?status.error_counters,
                "CAN controller state changed (netlink link watch)"
            );
            self.rx.can_state = state;
        }
        if let Some(stats) = status.device_stats {
            self.on_device_stats(stats);
        }
    }

    fn on_device_stats(&mut self, stats: CanDeviceStats) {
        let Some((last, counted)) = self.link_stats else {
            if stats.bus_off > 0 || stats.restarts > 0 {
                tracing::info!(
                    bus_off = stats.bus_off,
                    restarts = stats.restarts,
                    "the CAN controller went bus-off before the daemon started (driver statistics)"
                );
            }
            self.link_stats = Some((stats, CanDeviceStats::default()));
            return;
        };
        let new = stats.counted_since(&last);
        if stats.bus_off_since(&last) {
            tracing::error!(
                bus_off = new.bus_off,
                restarts = new.restarts,
                state = self.rx.can_state.name(),
                "the CAN controller went bus-off since the last reading (driver statistics, netlink link watch)"
            );
            self.bus_off_between_readings = true;
        }
        self.link_stats = Some((stats, counted.plus(&new)));
    }

    /// The link watch cannot read the interface's state: the link is judged by reads, writes
    /// and error frames only; logged with the reason and shown in DaemonDiag (`LinkWatched` 0).
    pub fn on_link_unwatched(&mut self, reason: &str) {
        tracing::warn!(
            reason,
            "link watch (netlink) off: the CAN link is judged by reads, writes and error frames only"
        );
        self.link_watched = false;
    }

    /// Records that the bus failed (the interface went down); the next cycle holds.
    pub fn on_bus_error(&mut self, error: &crate::bus::BusError) {
        if self.bus_up {
            self.rx.bus_down_events += 1;
            tracing::warn!(%error, "CAN bus lost");
        }
        self.bus_up = false;
    }

    /// Runs one control cycle at `now_us`: supervise, compute, encode. `overruns_total` is
    /// the runtime's count of late cycles so far (the supervisor faults on their rate).
    ///
    /// The law integrates with the nominal period as dt: the feed advances by ḋ·period per
    /// cycle whatever the scheduling jitter, and late cycles are the supervisor's business.
    pub fn cycle(&mut self, now_us: u64, overruns_total: u64) -> CycleReport {
        let dt_s = f64::from(self.config.cycle.period_ms) / 1000.0;
        self.overruns_total = overruns_total;
        if self.claimer.state() == ClaimState::Idle {
            // J1939-81: the address claim is the daemon's first frame on the bus.
            let claim = self.claimer.start(now_us);
            tracing::info!(
                address = format_args!("{:#04X}", self.config.addresses.daemon),
                name = ?self.claimer.name(),
                "J1939 address claim sent"
            );
            self.nm_out.extend(self.encode_diag(&claim));
        }
        let may_send = self.claimer.may_send(now_us);

        let measurement = self.measurement();
        let mut sup_input = self.supervisor_input(now_us, &measurement);
        // Commissioning: the supervisor never engages (enable is the sequencer's), but it
        // judges every input as in Standby.
        let mut commission_enable = None;
        if self.commission.is_some() {
            let fresh = sup_input.joystick.last_rx_us.is_some_and(|at| {
                can::spec::joystick::MESSAGE.timeout().is_some_and(|t| {
                    now_us.saturating_sub(at) <= u64::try_from(t.as_micros()).unwrap_or(u64::MAX)
                })
            });
            commission_enable = match sup_input.joystick.enable {
                supervisor::ButtonState::Pressed if fresh => Some(true),
                supervisor::ButtonState::Released if fresh => Some(false),
                _ => None,
            };
            if sup_input.joystick.enable == supervisor::ButtonState::Pressed {
                sup_input.joystick.enable = supervisor::ButtonState::Released;
            }
        }
        let mut sup = self.supervisor.step(&sup_input);
        if matches!(self.claimer.state(), ClaimState::Lost { .. }) {
            // Silent on the bus: the fault is in the log, STATUS= and the pile log.
            self.supervisor
                .raise_now(supervisor_fault::Fault::AddressClaimLost, &mut sup);
        }
        if self.commission.is_some() {
            return self.commission_cycle(
                now_us,
                sup,
                &measurement,
                commission_enable.filter(|_| may_send),
                dt_s,
                may_send,
            );
        }

        let mode = sup.mode.control_mode();
        let depth = (self.last_control.d_m - self.last_control.d_i_m).max(0.0);
        let control_input = ControlInput {
            mode,
            theta_d_rad: self.config.operator.line_angle_deg.to_radians(),
            d_dot_m_per_s: sup.feed_rate_m_per_s,
            boom_lever: sup.boom_command,
            dt_s,
            measurement,
            pile_depth_m: depth.is_finite().then_some(depth),
        };
        let control = self.controller.step(&control_input);
        if let Some(r) = control.engagement_refused
            && sup.valves_enabled
        {
            // Refused by the law in this cycle: the fault and zero current in this cycle.
            tracing::error!(
                joint = ?r.joint,
                step_deg = r.step_rad.to_degrees(),
                bound_deg = r.bound_rad.to_degrees(),
                "engagement refused: the first setpoint lies too far from the measured posture"
            );
            self.supervisor
                .raise_now(supervisor_fault::Fault::EngagementSetpointJump, &mut sup);
        }
        if control.feed_withheld != self.last_control.feed_withheld {
            // Logged once per change of reason: a withheld feed is never silent.
            match control.feed_withheld {
                Some(crate::core::FeedWithheld::Refusal) => tracing::warn!(
                    reason = "refusal",
                    code = crate::core::FeedWithheld::Refusal.code(),
                    fed_m = control.d_m - control.d_i_m,
                    "feed withheld: refusal, the pile stopped following the feed (a boulder or a \
                     layer the machine cannot push through); the boom and arm stop pushing and \
                     hold the pile; release the lever, then lift and re-drive it or stop here"
                ),
                Some(reason) => tracing::warn!(
                    reason = reason.name(),
                    code = reason.code(),
                    "feed withheld"
                ),
                None if self.last_control.feed_withheld.is_some() => {
                    tracing::info!("feed resumed or no longer asked for");
                }
                None => {}
            }
        }
        let branch = |c: &ControlOutput| {
            matches!(c.reach, Reachability::BranchPointAhead { .. })
                && matches!(c.setpoints, Setpoints::Angular { .. })
        };
        if branch(&control) && !branch(&self.last_control) {
            // Not a fault in the angular law (eq 13 is exact through it), but said once: the
            // arm crosses the line normal, and the ReachStatus on the bus says so too.
            tracing::info!("passing the branch point: the arm crosses the line normal");
        }
        self.dtc.update(sup.faults);
        self.last_mode_standby = sup.mode == supervisor::Mode::Standby;
        self.last_control = control;
        self.last_supervisor_enabled = sup.valves_enabled;

        let enabled = sup.valves_enabled
            && !control.non_finite
            && control.valve_ma.iter().all(|i| i.is_finite());
        let commanded_ma = if enabled {
            control.valve_ma
        } else {
            PerJoint::splat(0.0)
        };

        self.assemble(
            now_us,
            sup,
            control,
            &measurement,
            commanded_ma,
            enabled,
            may_send,
        )
    }

    /// The cycle's frames once the currents are decided: the valve command first, then
    /// network management, answers, status, and the diagnostics whose period is due.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        &mut self,
        now_us: u64,
        sup: SupervisorOutput,
        control: ControlOutput,
        measurement: &Measurement,
        commanded_ma: PerJoint<f64>,
        enabled: bool,
        may_send: bool,
    ) -> CycleReport {
        let mut frames = Vec::with_capacity(5);
        self.log_events(&sup);
        if !may_send {
            // Claiming (the 250 ms of J1939-81) or silenced after losing the address: only
            // the address-claim frames go out; the valve driver, without commands, holds
            // its outputs at zero (never commanded, or its command timeout).
            frames.append(&mut self.nm_out);
            self.cycles += 1;
            return self.report(frames, sup, control, measurement, PerJoint::splat(0.0));
        }
        frames.extend(self.valve_frames(commanded_ma.into_array(), enabled));
        frames.append(&mut self.nm_out);
        frames.append(&mut self.answers);
        frames.extend(self.status_frames(&sup, &control, enabled));
        let period_ms = self.config.cycle.period_ms;
        if self.cycles.is_multiple_of(cycles_per_message(
            &can::spec::daemon_setpoints::MESSAGE,
            period_ms,
        )) {
            frames.extend(self.setpoints_frame(&control));
        }
        // DM1 every second and on a change of the reported DTC (J1939-73), so a new fault is
        // on the bus in the cycle it is detected, not up to a second later.
        let dm1_period = cycles_per_message(&can::spec::dm1::MESSAGE, period_ms);
        if self.cycles.is_multiple_of(dm1_period) || self.dtc.change_due(self.cycles, dm1_period) {
            frames.extend(self.dm1_frame());
        }
        self.log_held_past_cause(&sup);
        if self.cycles.is_multiple_of(cycles_per_message(
            &can::spec::daemon_diag::MESSAGE,
            period_ms,
        )) {
            frames.extend(self.diag_frame(&sup, &control));
        }
        if self.cycles.is_multiple_of(cycles_per_message(
            &can::spec::daemon_error_counts::MESSAGE,
            period_ms,
        )) {
            frames.extend(self.error_counts_frame());
        }
        // One transport-protocol frame per cycle at most, 50 ms apart within a transfer.
        if let Some(m) = self.bam.poll(now_us) {
            frames.extend(self.encode_diag(&m));
        }
        self.cycles += 1;
        self.report(frames, sup, control, measurement, commanded_ma)
    }

    /// What commissioning reads this cycle from the samples the supervisor holds usable
    /// (no timeout, error or frozen fault of that sensor in `faults`: one judge of freshness)
    /// and finite: each cylinder's (speed m/s, length m), and each sensor's reading with its
    /// configured sign and without its offset (inclinometers in degrees, strokes in mm).
    fn commission_readings(
        &self,
        now_us: u64,
        faults: supervisor_fault::FaultSet,
        measurement: &Measurement,
    ) -> CommissionReadings {
        let cal = &self.config.calibration;
        let incl = [cal.boom_incl, cal.arm_incl, cal.piler_incl];
        let stroke = [cal.boom_stroke, cal.arm_stroke, cal.tilt_stroke];
        let lengths = measurement.cylinder_length_m.into_array();
        let mut out = CommissionReadings {
            strokes: [None; 3],
            raw: [None; 6],
            angles_rad: [None; 3],
            pressures: [None; 3],
        };
        // The chamber pressures within the supervisor's receive timeout, status good.
        let s = &self.config.supervisor;
        let timeout_us =
            supervisor::detect::timeout_us(s.pressure_period_ms, s.sensor_timeout_periods);
        if let Some(p) = self.inputs.pressure.filter(|p| {
            self.hears_pressures()
                && p.value.status == can::PressureStatus::Ok
                && now_us.saturating_sub(p.at_us) <= timeout_us
        }) {
            let v = p.value;
            // A sample that is not finite is refused by the identification's dwell.
            let pair = |cap_bar: f64, rod_bar: f64| {
                Some(crate::core::flow_id::ChamberPressures {
                    cap_pa: cap_bar * 1e5,
                    rod_pa: rod_bar * 1e5,
                })
            };
            out.pressures = [
                pair(v.boom_cap_bar, v.boom_rod_bar),
                pair(v.arm_cap_bar, v.arm_rod_bar),
                None,
            ];
        }
        for (i, c) in incl.into_iter().enumerate() {
            let Some(s) = self.inputs.incl.get(i).copied().flatten() else {
                continue;
            };
            if supervisor::detect::inclinometer_usable(faults, i)
                && let Some(slot) = out.raw.get_mut(i)
            {
                *slot = s
                    .value
                    .angle(c.axis)
                    .map(|deg| c.sign * deg)
                    .filter(|v| v.is_finite());
            }
        }
        for (i, c) in stroke.into_iter().enumerate() {
            let Some(s) = self.inputs.stroke.get(i).copied().flatten() else {
                continue;
            };
            if !supervisor::detect::stroke_usable(faults, i) {
                continue;
            }
            let speed_m_per_s = c.sign * s.value.speed_mm_per_s / 1000.0;
            let length_m = lengths.get(i).copied().unwrap_or(f64::NAN);
            if let Some(slot) = out.strokes.get_mut(i)
                && speed_m_per_s.is_finite()
                && length_m.is_finite()
            {
                *slot = Some((speed_m_per_s, length_m));
            }
            if let Some(slot) = out.raw.get_mut(3 + i) {
                *slot = Some(c.sign * s.value.position_mm).filter(|v| v.is_finite());
            }
        }
        let m = measurement;
        let fresh_incl = |i: usize| out.raw.get(i).copied().flatten().is_some();
        let relative = |a: usize, b: Option<usize>, angle_rad: f64| {
            (fresh_incl(a) && b.is_none_or(fresh_incl) && angle_rad.is_finite())
                .then_some(angle_rad)
        };
        out.angles_rad = [
            relative(0, None, m.boom_angle_rad),
            relative(1, Some(0), m.arm_angle_rad - m.boom_angle_rad),
            relative(2, Some(1), m.piler_angle_rad - m.arm_angle_rad),
        ];
        out
    }

    /// A commissioning cycle: the sequencer's currents instead of the control law's, zero
    /// unless enable is held, no fault stands and the stroke sample of the valve's cylinder
    /// is fresh and finite; in sensor zeroing, zero throughout.
    fn commission_cycle(
        &mut self,
        now_us: u64,
        sup: SupervisorOutput,
        measurement: &Measurement,
        enable: Option<bool>,
        dt_s: f64,
        may_send: bool,
    ) -> CycleReport {
        self.dtc.update(sup.faults);
        self.last_mode_standby = sup.mode == supervisor::Mode::Standby;
        self.last_supervisor_enabled = false;
        // Sensor zeroing and the linkage sweep run with the plausibility check masked in the
        // supervisor's input (`plausibility_masked`): any fault that stands aborts them.
        let fault = sup
            .faults
            .most_severe()
            .map(supervisor_fault::Fault::name)
            .or((sup.mode == supervisor::Mode::Fault).then_some("fault"));
        let readings = self.commission_readings(now_us, sup.faults, measurement);
        let (current_ma, over) = match self.commission.as_mut() {
            Some(Commission::Valves(seq) | Commission::Linkage(seq)) => {
                let input = crate::core::commission::Input {
                    enable,
                    fault,
                    strokes: readings.strokes,
                    angles_rad: readings.angles_rad,
                    pressures: readings.pressures,
                    dt_s,
                };
                let out = seq.step(&input);
                if let Some(event) = out.event {
                    super::calibrate::log_event(seq, &event);
                }
                (out.current_ma, seq.is_over())
            }
            Some(Commission::Sensors(z, start_us, end_us)) => {
                let input = ZeroInput {
                    enable,
                    fault,
                    readings: readings.raw,
                    dt_s,
                };
                if let Some(event) = z.step(&input) {
                    super::calibrate::log_zero_event(z, &event);
                    match event {
                        crate::core::sensor_zero::ZeroEvent::Started => *start_us = Some(now_us),
                        crate::core::sensor_zero::ZeroEvent::Finished => *end_us = Some(now_us),
                        _ => {}
                    }
                }
                ([0.0; 3], z.is_over())
            }
            None => ([0.0; 3], true),
        };
        // A positive coil current extends the cylinder (the configured polarity relates the
        // cylinder to the joint angle, not the coil to the cylinder): a valve wired the other
        // way shows as an inverted polarity.
        let enabled =
            current_ma.iter().all(|i| i.is_finite()) && current_ma.iter().any(|&i| i != 0.0);
        let commanded_ma = if enabled {
            PerJoint::from(current_ma)
        } else {
            PerJoint::splat(0.0)
        };
        let mut report = self.assemble(
            now_us,
            sup,
            ControlOutput::default(),
            measurement,
            commanded_ma,
            enabled,
            may_send,
        );
        report.commissioning_over = over;
        report
    }

    fn report(
        &self,
        frames: Vec<Frame>,
        sup: SupervisorOutput,
        control: ControlOutput,
        measurement: &Measurement,
        commanded_ma: PerJoint<f64>,
    ) -> CycleReport {
        let sensors_valid = self.inputs.incl.iter().all(Option::is_some)
            && self.inputs.stroke.iter().all(Option::is_some)
            && measurement_is_finite(measurement);
        let status_line = match sup.dm1 {
            Some(fault) => format!("{}: {}", sup.mode.name(), fault.name()),
            None => sup.mode.name().to_owned(),
        };
        CycleReport {
            frames,
            sensors_valid,
            status_line,
            supervisor: sup,
            control,
            commanded_ma,
            commissioning_over: false,
        }
    }

    /// The frames that put the machine in its safe state: a zero-current, all-disabled valve
    /// command with the rolling counter advanced (so the driver accepts it).
    /// Nothing while the address is not ours (claiming, or lost: J1939-81 silence; the
    /// driver's command timeout holds its outputs at zero then).
    pub fn safe_state_frames(&mut self) -> Vec<Frame> {
        if self.claimer.state() != ClaimState::Claimed {
            return Vec::new();
        }
        self.valve_frames([0.0; 3], false)
    }

    /// The frames of the valve command in the configured driver profile (one ValveCmd, or
    /// the three AxValveCmd). If they cannot be encoded, a zero-current command is sent
    /// instead; if even that fails, nothing (the driver's command timeout zeroes its outputs).
    /// Either way `valve_command_not_encoded` is raised in the next cycle: no path puts an
    /// identifier on the bus that the DBC does not define.
    fn valve_frames(&mut self, current_ma: [f64; 3], enabled: bool) -> Vec<Frame> {
        let command = ValveCommand {
            current_ma,
            enabled: [enabled; 3],
            counter: self.valve_counter.next(),
        };
        self.valve_command_not_encoded = false;
        let sent = match self.encode_valve_command(&command) {
            Ok(frames) => Some((frames, command)),
            Err(error) => {
                self.valve_command_not_encoded = true;
                tracing::error!(%error, "valve command encoding failed; sending zero current");
                let zero = ValveCommand {
                    current_ma: [0.0; 3],
                    enabled: [false; 3],
                    counter: command.counter,
                };
                match self.encode_valve_command(&zero) {
                    Ok(frames) => Some((frames, zero)),
                    Err(error) => {
                        tracing::error!(%error, "zero valve command not encoded; sending nothing");
                        None
                    }
                }
            }
        };
        let Some((frames, command)) = sent else {
            return Vec::new();
        };
        if self.commanded_history.len() >= COMMAND_HISTORY_CYCLES {
            self.commanded_history.pop_front();
        }
        // What each section was sent: zero where disabled (no allocation in the cycle).
        let mut signed = command.current_ma;
        for (current, enabled) in signed.iter_mut().zip(command.enabled) {
            if !enabled {
                *current = 0.0;
            }
        }
        self.commanded_history.push_back(signed);
        frames
    }

    /// All frames of one command, or the first encoding error (then none is sent).
    fn encode_valve_command(&self, command: &ValveCommand) -> Result<Vec<Frame>, can::EncodeError> {
        self.config
            .bus
            .valve_driver_profile
            .command_messages(command)
            .iter()
            .map(|m| can::encode_with(m, &self.config.addresses, self.config.bus.valve_integrity))
            .collect()
    }

    fn status_frames(
        &mut self,
        sup: &SupervisorOutput,
        control: &ControlOutput,
        enabled: bool,
    ) -> Vec<Frame> {
        let joystick = self.inputs.joystick.map(|s| s.value);
        let status = DaemonStatus {
            mode: if self.commission.is_some() {
                can::DaemonMode::Commissioning
            } else {
                super::mode::bus_mode(sup.mode)
            },
            counter: self.status_counter.next(),
            active_fault: sup.dm1.map_or(0, supervisor_fault::Fault::code),
            feed_coordinate_mm: clamp_finite(control.d_m * 1000.0, 800_000.0),
            feed_rate_mm_per_s: clamp_finite(control.d_dot_m_per_s * 1000.0, 327.67),
            reach_status: reach_status(&control.reach),
            enable_held: joystick.is_some_and(|j| j.enable == can::Button::Pressed),
            joystick_neutral: joystick.is_some_and(|j| j.feed_neutral && j.boom_neutral),
            aligned: control.aligned,
            valves_enabled: enabled,
        };
        let (e1, e2, e3) = match control.setpoints {
            Setpoints::Actuator { .. } => (0.0, 0.0, control.errors.piler.to_degrees()),
            _ => (
                control.errors.boom.to_degrees(),
                control.errors.arm.to_degrees(),
                control.errors.piler.to_degrees(),
            ),
        };
        let tracking = DaemonTracking {
            lateral_deviation_mm: clamp_finite(control.lateral_m * 1000.0, 327.67),
            orientation_error_deg: clamp_finite(e3, 32.767),
            boom_error_deg: clamp_finite(e1, 32.767),
            arm_error_deg: clamp_finite(e2, 32.767),
        };
        [
            Message::DaemonStatus(status),
            Message::DaemonTracking(tracking),
        ]
        .iter()
        .filter_map(|m| self.encode_diag(m))
        .collect()
    }

    fn setpoints_frame(&self, control: &ControlOutput) -> Option<Frame> {
        let (boom, arm) = match control.setpoints {
            Setpoints::Angular {
                theta1_rad,
                theta2_rad,
                ..
            } => (theta1_rad.to_degrees(), theta2_rad.to_degrees()),
            Setpoints::Actuator { phi_rad, .. } => {
                (phi_rad.boom.to_degrees(), phi_rad.arm.to_degrees())
            }
            Setpoints::None => (0.0, 0.0),
        };
        let setpoints = DaemonSetpoints {
            boom_angle_deg: clamp_finite(boom, 327.67),
            arm_angle_deg: clamp_finite(arm, 327.67),
            line_angle_deg: clamp_finite(self.config.operator.line_angle_deg, 327.67),
            line_normal_distance_mm: clamp_finite(control.s_i_m * 1000.0, 13_000.0).max(0.0),
        };
        self.encode_diag(&Message::DaemonSetpoints(setpoints))
    }

    /// DM1: the active DTCs, in one frame or (several) by BAM.
    fn dm1_frame(&mut self) -> Option<Frame> {
        self.dtc.mark_sent();
        match self.dtc.dm1() {
            Ok(DmPayload::Single(dm1)) => self.encode_diag(&Message::Dm1(dm1)),
            Ok(DmPayload::Multi(data)) => {
                if let Err(error) = self.bam.send(pgn::DM1, data) {
                    tracing::warn!(%error, "DM1 not sent");
                }
                None
            }
            Err(error) => {
                tracing::warn!(%error, "DM1 not encoded");
                None
            }
        }
    }

    /// DaemonDiag: CAN state and counters, link, the rate buckets, the feed-withheld reason.
    fn diag_frame(&mut self, sup: &SupervisorOutput, control: &ControlOutput) -> Option<Frame> {
        let b = &sup.rate_buckets;
        let diag = DaemonDiag {
            can_state: match self.rx.can_state {
                CanState::ErrorActive => CanControllerState::ErrorActive,
                CanState::Warning => CanControllerState::Warning,
                CanState::ErrorPassive => CanControllerState::ErrorPassive,
                CanState::BusOff => CanControllerState::BusOff,
            },
            link_up: self.bus_up,
            error_counters: self.rx.error_counters,
            decode_rate_held_past_cause: b.decode_errors.held_past_cause,
            bus_error_rate_held_past_cause: b.bus_errors.held_past_cause,
            overrun_rate_held_past_cause: b.overruns.held_past_cause,
            link_watched: self.link_watched,
            feed_withheld: feed_withheld_reason(control.feed_withheld),
            counter: self.diag_counter.next(),
            decode_bucket_level: saturate(
                b.decode_errors.level,
                &can::spec::daemon_diag::DECODE_BUCKET_LEVEL,
            ),
            rate_fault_clear_s: saturate(
                b.clear_in_s(),
                &can::spec::daemon_diag::RATE_FAULT_CLEAR_TIME,
            ),
            decode_errors: saturate_u8(self.rx.decode_errors + self.rx.counter_errors),
            bus_down_events: saturate_u8(self.rx.bus_down_events),
        };
        self.encode_diag(&Message::DaemonDiag(diag))
    }

    /// DaemonErrorCounts: the CAN error frames per class, saturating; where the driver's
    /// statistics (netlink) counted more of a class since the daemon started (error frames
    /// lost in an overflowing queue, a bus-off and restart between two of them), their count.
    fn error_counts_frame(&self) -> Option<Frame> {
        let e = &self.rx.error_frames;
        let k = self
            .link_stats
            .map(|(_, counted)| counted)
            .unwrap_or_default();
        let most = |frames: u64, kernel: u32| saturate_u8(frames.max(u64::from(kernel)));
        let counts = DaemonErrorCounts {
            bus_off: most(e.bus_off, k.bus_off),
            error_passive: most(e.error_passive, k.error_passive),
            warning: most(e.warning, k.error_warning),
            protocol: saturate_u8(e.protocol),
            ack: saturate_u8(e.ack),
            lost_arbitration: most(e.lost_arbitration, k.arbitration_lost),
            overflow: saturate_u8(e.overflow),
            restarted: most(e.restarted, k.restarts),
        };
        self.encode_diag(&Message::DaemonErrorCounts(counts))
    }

    /// Warns once per episode when a rate fault's bucket still holds the fault although its
    /// events have stopped, with the time until it clears (it is in DaemonDiag as well).
    fn log_held_past_cause(&mut self, sup: &SupervisorOutput) {
        let b = &sup.rate_buckets;
        let buckets = [
            (supervisor_fault::Fault::DecodeErrorRate, b.decode_errors),
            (supervisor_fault::Fault::BusErrorRate, b.bus_errors),
            (supervisor_fault::Fault::CycleOverrun, b.overruns),
        ];
        for ((fault, state), logged) in buckets
            .into_iter()
            .zip(self.held_past_cause_logged.iter_mut())
        {
            if state.held_past_cause && !*logged {
                tracing::warn!(
                    fault = fault.name(),
                    clears_in_s = format_args!("{:.1}", state.clear_in_s),
                    bucket_level = format_args!("{:.1}", state.level),
                    "the cause has ended but the rate limit still holds the fault"
                );
                *logged = true;
            } else if !state.holding {
                *logged = false;
            }
        }
    }

    fn encode_diag(&self, message: &Message) -> Option<Frame> {
        match can::encode(message, &self.config.addresses) {
            Ok(frame) => Some(frame),
            Err(error) => {
                tracing::warn!(%error, "diagnostic frame not encoded");
                None
            }
        }
    }

    fn log_events(&self, sup: &SupervisorOutput) {
        if let Some(change) = sup.mode_change {
            tracing::info!(from = %change.from, to = %change.to, cause = change.cause.name(), "mode change");
        }
        for fault in sup.faults_raised.iter() {
            tracing::warn!(
                fault = fault.name(),
                spn = fault.spn(),
                fmi = fault.fmi().code(),
                "{}",
                fault.description()
            );
        }
        for fault in sup.faults_cleared.iter() {
            tracing::info!(fault = fault.name(), "fault cleared");
        }
    }

    fn measurement(&self) -> Measurement {
        let cal = &self.config.calibration;
        // An angle the sensor does not vouch for is NaN here, like a missing one: the cycle
        // is invalid (and the sensor's status is bad, see supervisor_input).
        let incl = |i: usize, c: InclCal| {
            self.inputs
                .incl
                .get(i)
                .copied()
                .flatten()
                .and_then(|s| s.value.angle(c.axis))
                .map_or(f64::NAN, |deg| (c.sign * deg + c.offset).to_radians())
        };
        let joints = &self.config.controller.joints;
        let stroke = |i: usize, c: SensorCal, retracted_m: f64| {
            self.inputs
                .stroke
                .get(i)
                .copied()
                .flatten()
                .map_or(f64::NAN, |s| {
                    retracted_m + (c.sign * s.value.position_mm + c.offset) / 1000.0
                })
        };
        // Each cylinder's load pressure, from its areas as the controller has them. The
        // tilt has no transmitters.
        let load = |j: Joint, cap_bar: f64, rod_bar: f64| {
            self.controller
                .cylinder(j)
                .load_pressure_pa(cap_bar * 1e5, rod_bar * 1e5)
        };
        let (boom_pa, arm_pa) = self.inputs.pressure.map_or((f64::NAN, f64::NAN), |s| {
            let v = s.value;
            (
                load(Joint::Boom, v.boom_cap_bar, v.boom_rod_bar),
                load(Joint::Arm, v.arm_cap_bar, v.arm_rod_bar),
            )
        });
        Measurement {
            boom_angle_rad: incl(0, cal.boom_incl),
            arm_angle_rad: incl(1, cal.arm_incl),
            piler_angle_rad: incl(2, cal.piler_incl),
            cylinder_length_m: PerJoint {
                boom: stroke(0, cal.boom_stroke, joints.boom.cylinder.retracted_m),
                arm: stroke(1, cal.arm_stroke, joints.arm.cylinder.retracted_m),
                piler: stroke(2, cal.tilt_stroke, joints.tilt.cylinder.retracted_m),
            },
            load_pressure_pa: PerJoint {
                boom: boom_pa,
                arm: arm_pa,
                piler: f64::NAN,
            },
        }
    }

    /// Profile `axiomatic-propb`: the driver as its six output feedbacks show it. It is as
    /// fresh as its stalest output (none before every output has reported once); it is
    /// faulted when an output reports itself off or does not follow its command.
    fn ax_driver_input(&self) -> ValveDriverInput {
        let outputs = self.inputs.ax_feedback.iter().flatten();
        let last_rx_us = outputs
            .clone()
            .map(|s| s.map(|s| s.at_us))
            .try_fold(u64::MAX, |oldest, at| at.map(|at| oldest.min(at)));
        let off = outputs.flatten().any(|s| !s.value.enabled);
        let not_following = self.inputs.ax_not_following.iter().flatten().any(|&b| b);
        ValveDriverInput {
            last_rx_us,
            faulted: off || not_following,
            // AVnC style: 9 = function fault.
            reason_code: if off || not_following { 9 } else { 0 },
        }
    }

    fn supervisor_input(&mut self, now_us: u64, m: &Measurement) -> SupervisorInput {
        let bus_off_between_readings = std::mem::take(&mut self.bus_off_between_readings);
        let cal = &self.config.calibration;
        let axes = [cal.boom_incl.axis, cal.arm_incl.axis, cal.piler_incl.axis];
        let incl = |i: usize, value: f64| -> SensorInput {
            match (self.inputs.incl.get(i).copied().flatten(), axes.get(i)) {
                (Some(s), Some(&axis)) => SensorInput {
                    last_rx_us: Some(s.at_us),
                    // The angle used: reported, and judged fully functional by the sensor.
                    status_ok: s.value.angle(axis).is_some(),
                    value,
                },
                _ => SensorInput::default(),
            }
        };
        let stroke = |i: usize, value: f64| -> StrokeInput {
            match self.inputs.stroke.get(i).copied().flatten() {
                Some(s) => StrokeInput {
                    sensor: SensorInput {
                        last_rx_us: Some(s.at_us),
                        status_ok: s.value.status == can::StrokeStatus::Ok
                            && s.value.error_code == 0,
                        value,
                    },
                    counter_advanced: self
                        .inputs
                        .stroke_counter_advanced
                        .get(i)
                        .copied()
                        .unwrap_or(false),
                },
                None => StrokeInput::default(),
            }
        };
        // The pressures are judged only where the pressure feedback uses them.
        let pressures =
            self.config
                .controller
                .pressure_feedback
                .is_on()
                .then(|| match self.inputs.pressure {
                    Some(s) => StrokeInput {
                        sensor: SensorInput {
                            last_rx_us: Some(s.at_us),
                            status_ok: s.value.status == can::PressureStatus::Ok,
                            value: m.load_pressure_pa.boom + m.load_pressure_pa.arm,
                        },
                        counter_advanced: self.inputs.pressure_counter_advanced,
                    },
                    None => StrokeInput::default(),
                });
        let joystick = match self.inputs.joystick {
            Some(s) => JoystickInput {
                last_rx_us: Some(s.at_us),
                enable: match s.value.enable {
                    can::Button::Released => supervisor::ButtonState::Released,
                    can::Button::Pressed => supervisor::ButtonState::Pressed,
                    can::Button::Error => supervisor::ButtonState::Error,
                    can::Button::NotAvailable => supervisor::ButtonState::NotAvailable,
                },
                feed: LeverInput {
                    position: s.value.feed_axis,
                    neutral: s.value.feed_neutral,
                },
                boom: LeverInput {
                    position: s.value.boom_axis,
                    neutral: s.value.boom_neutral,
                },
                boom_not_available: s.value.boom_not_available,
            },
            None => JoystickInput::default(),
        };
        let valve_driver = match (
            self.config.bus.valve_driver_profile,
            self.inputs.valve_status,
        ) {
            (ValveDriverProfile::AxiomaticPropB, _) => self.ax_driver_input(),
            (ValveDriverProfile::ValveCmd, Some(s)) => ValveDriverInput {
                last_rx_us: Some(s.at_us),
                // A driver that dropped a bad command frame (checksum, counter) protects
                // itself and says so; only its own fault state and coil faults stop us.
                // A command timeout zeroed its outputs: the driver is not following us. Nor
                // is one still in standby that refused our last command: it has obeyed none
                // so far (e.g. set up for another `bus.valve_integrity` profile).
                faulted: matches!(
                    s.value.state,
                    can::DriverState::Fault | can::DriverState::Timeout
                ) || matches!(
                    s.value.reason,
                    can::ReasonCode::CoilOpen | can::ReasonCode::CoilShort
                ) || (s.value.state == can::DriverState::Standby
                    && matches!(
                        s.value.reason,
                        can::ReasonCode::ChecksumFault | can::ReasonCode::CounterFault
                    )),
                reason_code: s.value.reason.raw(),
            },
            (ValveDriverProfile::ValveCmd, None) => ValveDriverInput::default(),
        };
        let c = &self.last_control;
        let report = ControllerReport {
            aligned: c.aligned,
            feed_withheld: c
                .feed_withheld
                .is_some_and(crate::core::FeedWithheld::is_stall),
            feed_taken_back_s: c.feed_taken_back_s,
            unreachable: matches!(
                c.reach,
                Reachability::Unreachable { .. } | Reachability::OutsideWorkingRange { .. }
            ),
            // Only the actuator-space follower (eq 7, one branch at a time) cannot pass the
            // branch point; the angular law's eq 13 (atan2 form) is exact through it, so in
            // Align/Feed it is the reach status on the bus, not a fault.
            branch_ahead: matches!(c.reach, Reachability::BranchPointAhead { .. })
                && matches!(c.setpoints, Setpoints::Actuator { .. }),
            near_end_stop: matches!(c.reach, Reachability::NearEndStop { .. }),
            loop_errors: match c.setpoints {
                Setpoints::Actuator { .. } => LoopErrors::ActuatorM(c.errors.map(f64::abs)),
                _ => LoopErrors::AngularRad(c.errors.map(f64::abs)),
            },
            orientation_error_rad: c.errors.piler,
            non_finite: c.non_finite,
            engagement_refused: c.engagement_refused.is_some(),
        };
        SupervisorInput {
            now_us,
            joystick,
            mode_request: None,
            inclinometers: PerJoint {
                boom: incl(0, m.boom_angle_rad),
                arm: incl(1, m.arm_angle_rad),
                piler: incl(2, m.piler_angle_rad),
            },
            strokes: PerJoint {
                boom: stroke(0, m.cylinder_length_m.boom),
                arm: stroke(1, m.cylinder_length_m.arm),
                piler: stroke(2, m.cylinder_length_m.piler),
            },
            pressures,
            valve_driver,
            plausibility_rad: supervisor::detect::plausibility_rad(
                |j| self.controller.joint(j),
                m,
                self.inputs.incl.iter().all(Option::is_some)
                    && self.inputs.stroke.iter().all(Option::is_some),
            ),
            // Sensor zeroing and the linkage sweep correct what the check compares.
            plausibility_masked: matches!(
                self.commission,
                Some(Commission::Sensors(..) | Commission::Linkage(_))
            ),
            controller: report,
            bus: BusInput {
                up: self.bus_up,
                down_events_total: self.rx.bus_down_events,
                error_frames_total: self.rx.error_frames.total,
                bus_off: self.rx.can_state == CanState::BusOff || bus_off_between_readings,
                error_passive: self.rx.can_state == CanState::ErrorPassive,
                decode_errors_total: self.rx.decode_errors + self.rx.counter_errors,
            },
            cycle_overruns_total: self.overruns_total,
            measurement_out_of_range: !supervisor::detect::measurement_in_range(
                &self.config.controller,
                m,
                self.config.supervisor.range_margin_rad,
                self.config.supervisor.range_margin_m,
            ) && measurement_is_finite(m),
            valve_command_not_encoded: self.valve_command_not_encoded,
        }
    }
}

fn measurement_is_finite(m: &Measurement) -> bool {
    m.boom_angle_rad.is_finite()
        && m.arm_angle_rad.is_finite()
        && m.piler_angle_rad.is_finite()
        && m.cylinder_length_m.iter().all(|z| z.is_finite())
}

/// A count, or a kernel error counter (0..=256 and beyond at bus-off), on an 8-bit saturating
/// signal.
fn saturate_u8(n: impl Into<u64>) -> u8 {
    u8::try_from(n.into()).unwrap_or(u8::MAX)
}

/// A non-negative value clamped into its signal's range (NaN → 0, +inf → max).
fn saturate(value: f64, sig: &can::spec::SignalSpec) -> f64 {
    if value.is_nan() {
        0.0
    } else {
        value.clamp(sig.min.max(0.0), sig.max)
    }
}

fn feed_withheld_reason(reason: Option<crate::core::FeedWithheld>) -> can::FeedWithheldReason {
    use crate::core::FeedWithheld as W;
    match reason {
        None => can::FeedWithheldReason::None,
        Some(W::NotAligned) => can::FeedWithheldReason::NotAligned,
        Some(W::Settling) => can::FeedWithheldReason::Settling,
        Some(W::Reach) => can::FeedWithheldReason::Reach,
        Some(W::InvalidCommand) => can::FeedWithheldReason::InvalidCommand,
        Some(W::StrokeComplete) => can::FeedWithheldReason::StrokeComplete,
        Some(W::Refusal) => can::FeedWithheldReason::Refusal,
    }
}

fn clamp_finite(value: f64, limit: f64) -> f64 {
    if value.is_finite() {
        value.clamp(-limit, limit)
    } else {
        0.0
    }
}

fn link_index(link: Link) -> usize {
    match link {
        Link::Boom => 0,
        Link::Arm => 1,
        Link::Piler => 2,
    }
}

/// Stores a sensor frame with a rolling counter (a stroke sensor, the pressure module): a
/// counter that advanced stores it; a repeated one is a frozen sensor, whose frame is fresh
/// but says nothing new, so its arrival is kept (the sensor is alive) and the supervisor
/// judges the freeze (the frozen fault, not a decoding error); any other counter error
/// rejects it.
fn accept_counted<T>(
    rx: &mut RxStats,
    counter: &mut RxCounter,
    slot: &mut Option<Sample<T>>,
    advanced: &mut bool,
    sample: Sample<T>,
    count: u8,
) -> FrameEvent {
    match counter.accept(count) {
        Ok(step) => {
            rx.counter_gaps += u64::from(step.lost_frames());
            *advanced = true;
            *slot = Some(sample);
            FrameEvent::Stored
        }
        Err(can::CounterError::Repeated { .. }) => {
            rx.counter_repeats += 1;
            *advanced = false;
            *slot = Some(sample);
            FrameEvent::Rejected
        }
        Err(_) => {
            rx.counter_errors += 1;
            FrameEvent::Rejected
        }
    }
}

fn cylinder_index(cylinder: Cylinder) -> usize {
    match cylinder {
        Cylinder::Boom => 0,
        Cylinder::Arm => 1,
        Cylinder::Tilt => 2,
    }
}

fn reach_status(reach: &Reachability) -> ReachStatus {
    match reach {
        Reachability::Ok => ReachStatus::Ok,
        Reachability::InvalidMeasurement { .. } | Reachability::InvalidCommand { .. } => {
            ReachStatus::InvalidMeasurement
        }
        Reachability::Unreachable { .. } | Reachability::OutsideWorkingRange { .. } => {
            ReachStatus::Unreachable
        }
        Reachability::NearEndStop { .. } => ReachStatus::NearEndStop,
        Reachability::BranchPointAhead { .. } => ReachStatus::BranchPointAhead,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::config::PressureFeedbackConfig;

    #[test]
    fn feed_withheld_reasons_keep_their_codes_on_the_bus() {
        use crate::core::FeedWithheld as W;
        assert_eq!(feed_withheld_reason(None).raw(), 0);
        for w in [
            W::NotAligned,
            W::Settling,
            W::Reach,
            W::InvalidCommand,
            W::StrokeComplete,
            W::Refusal,
        ] {
            let bus = feed_withheld_reason(Some(w));
            assert_eq!(bus.raw(), w.code(), "{}", w.name());
        }
    }

    fn propb_node() -> DaemonNode {
        let mut config = DaemonConfig::embedded_default().unwrap_or_else(|e| panic!("{e}"));
        config.bus.valve_driver_profile = ValveDriverProfile::AxiomaticPropB;
        config.supervisor.valve_status_period_ms = 1000;
        config.validate().unwrap_or_else(|e| panic!("{e}"));
        DaemonNode::new(config).unwrap_or_else(|e| panic!("{e}"))
    }

    fn feedback(node: &mut DaemonNode, section: Cylinder, side: can::CoilSide, ma: f64, at: u64) {
        let msg = Message::AxValveFeedback(
            section,
            side,
            PropBFeedback {
                enabled: true,
                setpoint_ma: ma,
            },
        );
        let frame = can::encode(&msg, &node.config.addresses).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(node.on_frame(&frame, at), FrameEvent::Stored);
    }

    fn all_feedback(node: &mut DaemonNode, ma: [f64; 3], at: u64) {
        for (section, signed) in Cylinder::ALL.into_iter().zip(ma) {
            for side in can::CoilSide::ALL {
                feedback(node, section, side, side.current_ma(signed), at);
            }
        }
    }

    #[test]
    fn propb_driver_is_fresh_as_its_stalest_output_and_faulted_when_not_following() {
        let mut node = propb_node();
        // Nothing until every output has reported once.
        assert_eq!(node.ax_driver_input().last_rx_us, None);
        for (k, section) in Cylinder::ALL.into_iter().enumerate() {
            for side in can::CoilSide::ALL {
                feedback(&mut node, section, side, 0.0, 1000 + k as u64);
            }
        }
        let input = node.ax_driver_input();
        assert_eq!(input.last_rx_us, Some(1000));
        assert!(!input.faulted);
        // Steady commands: the boom extends at 600 mA, the arm retracts at 450 mA.
        for _ in 0..COMMAND_HISTORY_CYCLES {
            node.valve_frames([600.0, -450.0, 0.0], true);
        }
        all_feedback(&mut node, [600.0, -450.0, 0.0], 2000);
        assert!(!node.ax_driver_input().faulted);
        // The driver swapped the arm's coils (an output mapped to the wrong data index).
        feedback(&mut node, Cylinder::Arm, can::CoilSide::Extend, 450.0, 2100);
        let input = node.ax_driver_input();
        assert!(input.faulted);
        assert_eq!(input.reason_code, 9);
        // While the command moves, a feedback may show any recent value: not judged.
        node.valve_frames([610.0, -450.0, 0.0], true);
        feedback(
            &mut node,
            Cylinder::Boom,
            can::CoilSide::Extend,
            600.0,
            2200,
        );
        feedback(&mut node, Cylinder::Arm, can::CoilSide::Extend, 0.0, 2200);
        assert!(!node.ax_driver_input().faulted);
        // A driver that reports an output off is faulted.
        let off = Message::AxValveFeedback(
            Cylinder::Tilt,
            can::CoilSide::Retract,
            PropBFeedback {
                enabled: false,
                setpoint_ma: 0.0,
            },
        );
        let frame = can::encode(&off, &node.config.addresses).unwrap_or_else(|e| panic!("{e}"));
        node.on_frame(&frame, 2300);
        assert!(node.ax_driver_input().faulted);
    }

    #[test]
    fn propb_commands_go_out_as_three_frames_and_fall_back_to_zero() {
        let mut node = propb_node();
        let addrs = node.config.addresses;
        let frames = node.valve_frames([700.0, -300.0, 20.0], true);
        let decoded: Vec<_> = frames
            .iter()
            .map(|f| can::decode(f, &addrs).unwrap_or_else(|e| panic!("{e}")))
            .collect();
        assert_eq!(
            decoded,
            ValveDriverProfile::AxiomaticPropB.command_messages(&ValveCommand {
                current_ma: [700.0, -300.0, 20.0],
                enabled: [true; 3],
                counter: 0,
            })
        );
        // Beyond the DBC's 1500 mA: not encodable, so all three go out as zero, disabled.
        let frames = node.valve_frames([2000.0, 0.0, 0.0], true);
        assert!(node.valve_command_not_encoded);
        assert_eq!(frames.len(), 3);
        for f in &frames {
            let Ok(Message::AxValveCommand(_, c)) = can::decode(f, &addrs) else {
                panic!("{f:?}");
            };
            assert_eq!((c.enabled, c.extend_ma, c.retract_ma), (false, 0.0, 0.0));
        }
    }

    fn incl_frame(sa: u8) -> Frame {
        let msg = Message::Inclination(
            Link::Boom,
            Inclination {
                pitch_deg: Some(30.0),
                roll_deg: None,
                pitch_compensation: 0,
                pitch_fom: can::FigureOfMerit::FullyFunctional,
                roll_fom: can::FigureOfMerit::NotAvailable,
                latency_ms: None,
            },
        );
        let addrs = can::Addresses {
            boom_incl: sa,
            ..can::Addresses::default()
        };
        can::encode(&msg, &addrs).unwrap_or_else(|e| panic!("{e}"))
    }

    fn claim_frame(sa: u8, name: can::J1939Name) -> Frame {
        let msg = Message::AddressClaimed(can::AddressClaim {
            source_address: sa,
            name,
        });
        can::encode(&msg, &can::Addresses::default()).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn a_peer_listed_by_name_is_followed_to_the_address_it_claims() {
        let boom_incl_name = can::J1939Name {
            identity_number: 4242,
            manufacturer_code: 229,
            function: 138,
            industry_group: 3,
            arbitrary_address_capable: true,
            ..can::J1939Name::default()
        };
        let mut config = DaemonConfig::embedded_default().unwrap_or_else(|e| panic!("{e}"));
        config.j1939.peers.boom_incl = Some(boom_incl_name);
        config.validate().unwrap_or_else(|e| panic!("{e}"));
        let mut node = DaemonNode::new(config).unwrap_or_else(|e| panic!("{e}"));
        // The kernel admits SSI2 from any sender now.
        assert!(
            node.accept_filters()
                .iter()
                .any(|f| f.passes(incl_frame(0x93).id))
        );
        // Before its claim, SSI2 from 0x93 is another node's: ignored, not a decode error.
        assert_eq!(node.on_frame(&incl_frame(0x93), 10), FrameEvent::Ignored);
        assert_eq!(node.rx_stats().decode_errors, 0);
        assert_eq!(node.on_frame(&incl_frame(0x90), 20), FrameEvent::Stored);
        // It claims 0x93 with its NAME: heard there, no longer at 0x90.
        assert_eq!(
            node.on_frame(&claim_frame(0x93, boom_incl_name), 30),
            FrameEvent::Network
        );
        assert_eq!(node.config().addresses.boom_incl, 0x93);
        assert_eq!(node.on_frame(&incl_frame(0x93), 40), FrameEvent::Stored);
        assert_eq!(node.on_frame(&incl_frame(0x90), 50), FrameEvent::Ignored);
        // A claim of the arm inclinometer's address is not followed; another NAME at 0x94
        // moves nothing.
        node.on_frame(&claim_frame(0x91, boom_incl_name), 60);
        assert_eq!(node.config().addresses.boom_incl, 0x93);
        let other = can::J1939Name {
            identity_number: 7,
            ..boom_incl_name
        };
        node.on_frame(&claim_frame(0x94, other), 70);
        assert_eq!(node.config().addresses.boom_incl, 0x93);
        assert_eq!(node.rx_stats().decode_errors, 0);
    }

    fn pressure_frame(sa: u8, counter: u8) -> Frame {
        let msg = Message::CylinderPressures(can::CylinderPressures {
            boom_cap_bar: 120.0,
            boom_rod_bar: 20.0,
            arm_cap_bar: 60.0,
            arm_rod_bar: 90.0,
            status: can::PressureStatus::Ok,
            counter,
        });
        let addrs = can::Addresses {
            pressure_io: sa,
            ..can::Addresses::default()
        };
        can::encode(&msg, &addrs).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn calibrate_valves_hears_the_chamber_pressures_where_the_supply_pressure_is_configured() {
        let home = can::Addresses::default().pressure_io;
        let config = DaemonConfig::embedded_default().unwrap_or_else(|e| panic!("{e}"));
        assert!(!config.controller.pressure_feedback.is_on());
        let hears = |config: DaemonConfig| {
            let node = super::super::calibrate::commissioning_node(config, &[0])
                .unwrap_or_else(|e| panic!("{e}"));
            node.accept_filters()
                .iter()
                .any(|f| f.passes(pressure_frame(home, 0).id))
        };
        assert!(config.commissioning.supply_bar.is_some());
        assert!(hears(config.clone()), "the flow balance needs them");
        let mut speeds_only = config.clone();
        speeds_only.commissioning.supply_bar = None;
        assert!(!hears(speeds_only));
        // Running, not commissioning: the feedback is off, so not heard.
        let node = DaemonNode::new(config).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            !node
                .accept_filters()
                .iter()
                .any(|f| f.passes(pressure_frame(home, 0).id))
        );
    }

    #[test]
    fn the_pressure_module_is_followed_by_its_name_where_the_pressure_feedback_hears_it() {
        let name = can::J1939Name {
            identity_number: 5150,
            manufacturer_code: 229,
            function: 138,
            industry_group: 3,
            arbitrary_address_capable: true,
            ..can::J1939Name::default()
        };
        let home = can::Addresses::default().pressure_io;
        let mut config = DaemonConfig::embedded_default().unwrap_or_else(|e| panic!("{e}"));
        config.j1939.peers.pressure_io = Some(name);
        // With the feedback off (as shipped) the module is not heard, whatever its NAME, and
        // its claim moves nothing.
        let mut off = DaemonNode::new(config.clone()).unwrap_or_else(|e| panic!("{e}"));
        off.on_frame(&claim_frame(0x9D, name), 5);
        assert_eq!(off.config().addresses.pressure_io, home);
        assert!(
            !off.accept_filters()
                .iter()
                .any(|f| f.passes(pressure_frame(0x9D, 0).id)
                    || f.passes(pressure_frame(home, 0).id))
        );
        config.controller.pressure_feedback = PressureFeedbackConfig::measured();
        config.validate().unwrap_or_else(|e| panic!("{e}"));
        let mut node = DaemonNode::new(config).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            node.accept_filters()
                .iter()
                .any(|f| f.passes(pressure_frame(0x9D, 0).id))
        );
        assert_eq!(
            node.on_frame(&pressure_frame(home, 0), 10),
            FrameEvent::Stored
        );
        assert_eq!(
            node.on_frame(&pressure_frame(0x9D, 1), 20),
            FrameEvent::Ignored
        );
        assert_eq!(
            node.on_frame(&claim_frame(0x9D, name), 30),
            FrameEvent::Network
        );
        assert_eq!(node.config().addresses.pressure_io, 0x9D);
        assert_eq!(
            node.on_frame(&pressure_frame(0x9D, 1), 40),
            FrameEvent::Stored
        );
        assert_eq!(
            node.on_frame(&pressure_frame(home, 2), 50),
            FrameEvent::Ignored
        );
        assert_eq!(node.rx_stats().decode_errors, 0);
    }

    #[test]
    fn two_roles_with_one_name_are_refused() {
        let name = can::J1939Name {
            identity_number: 9,
            ..can::J1939Name::default()
        };
        let mut config = DaemonConfig::embedded_default().unwrap_or_else(|e| panic!("{e}"));
        config.j1939.peers.arm_stroke = Some(name);
        config.j1939.peers.joystick = Some(name);
        let e = config.validate().unwrap_err().to_string();
        assert!(e.contains("j1939.peers.joystick"), "{e}");
    }

    #[test]
    fn diagnostic_cadences_follow_the_cycle_period() {
        let setpoints = &can::spec::daemon_setpoints::MESSAGE;
        let dm1 = &can::spec::dm1::MESSAGE;
        // DaemonSetpoints every 200 ms (the DBC), DM1 every second.
        assert_eq!(cycles_per_message(setpoints, 10), 20);
        assert_eq!(cycles_per_message(dm1, 10), 100);
        assert_eq!(cycles_per_message(setpoints, 20), 10);
        assert_eq!(cycles_per_message(dm1, 20), 50);
        assert_eq!(cycles_per_message(setpoints, 200), 1);
        assert_eq!(cycles_per_message(setpoints, 500), 1);
    }
}
