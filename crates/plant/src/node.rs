//! The plant on the bus, sans I/O: CAN frames in, CAN frames out, one control period at a
//! time. [`PlantNode`] wraps the [`Plant`] with the frame layer the real devices have: the
//! sensors' SSI2 and stroke frames, the joystick's BJM1 (driven by the scripted operator),
//! the valve driver's status and command check, the lock-step clock frame and the
//! fault-injection command. The clock loops of [`super::runtime`] drive it; tests drive it by
//! hand.
//!
//! One cycle is: [`PlantNode::emit`] (the frames due now, SimSync last) → the daemon answers
//! → [`PlantNode::on_frame`] for every frame received → [`PlantNode::advance`] (exactly one
//! period). Every frame goes through the codec, so the DBC describes all of them.
//!
//! Sensor frames carry no checksum in the DBC. The fault "corrupt-checksum" on a sensor
//! therefore sends its frame one byte short (a wrong-length frame), which every receiver
//! must reject just like a bad checksum.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use sheetpiler_can::{
    self as can, Addresses, Button, CylinderPressures, DecodeError, FaultKind, FaultTarget,
    FigureOfMerit, Frame, Inclination, IntegrityProfile, JoystickState, Message, PressureStatus,
    PropBFeedback, RxCounter, SimFaultCmd, SimSync, Stroke, StrokeStatus, TxCounter,
    ValveDriverProfile, ValveStatus, spec,
};

use super::driver::{self, DriverStatus};
use super::faults::{CounterMode, Fault, FaultCommand, PressureFault};
use super::operator::{Operator, OperatorScript};
use super::params::PlantParams;
use super::sensors::{SensorId, SensorReading, SensorSample};
use super::trace::TraceRecord;
use super::{Plant, PlantError, StepReport};

/// What a received frame did.
#[derive(Debug, Clone, PartialEq)]
pub enum PlantFrameEvent {
    /// A valve command from the daemon arrived (the daemon answered this cycle);
    /// `accepted` says whether the driver obeyed it (false for a bad checksum, a counter
    /// that did not advance, or a stopped driver; the status frame's reason says why).
    ValveCommand {
        /// The driver obeyed the command.
        accepted: bool,
    },
    /// Profile `axiomatic-propb`: the boom or arm section's command of this cycle (the
    /// cycle is answered by the tilt's, the last the daemon sends).
    ValveCommandPart {
        /// The driver obeyed it.
        accepted: bool,
    },
    /// A SimFaultCmd changed the faults; these commands were applied.
    Fault(Vec<FaultCommand>),
    /// A frame of ours (ValveCmd or SimFaultCmd) that is malformed or asks for something
    /// the plant cannot do; nothing changed.
    Rejected(String),
    /// The daemon's first J1939 address claim after a silence (its start): it answers
    /// this cycle and sends no valve command for the 250 ms J1939-81 asks.
    DaemonClaim,
    /// A frame the plant does not consume.
    Ignored,
}

/// Lock-step period and the plant's time step: the DBC's SimSync cycle time (10 ms).
fn period_ms() -> u32 {
    spec::sim_sync::MESSAGE.cycle_time_ms.max(1)
}

/// The plant with its frame layer.
#[derive(Debug, Clone)]
pub struct PlantNode {
    plant: Plant,
    script: Operator,
    addrs: Addresses,
    /// Cycles advanced so far: the index of the cycle the next [`PlantNode::emit`] starts.
    cycle_index: u32,
    /// Samples and driver status that fell due at the end of the last step (sent by emit).
    pending: StepReport,
    /// The ValveCmd integrity profile the valve driver checks (`[driver] integrity`).
    integrity: IntegrityProfile,
    /// The valve driver's protocol (`[driver] profile`).
    profile: ValveDriverProfile,
    valve_cmd_rx: RxCounter,
    valve_status_tx: TxCounter,
    joystick_dropped: bool,
    /// The cycle of the daemon's last start (its address claim after a silence).
    daemon_claim_cycle: Option<u32>,
    /// The last cycle a valve command arrived in.
    last_command_cycle: Option<u32>,
    /// Run-time faults from the command line: (simulated time, command), sorted by time.
    scheduled: Vec<(f64, FaultCommand)>,
    encode_failures: u64,
    /// The chamber pressure transmitters' noise stream (its own, so the other sensors'
    /// draws do not depend on it).
    pressure_rng: ChaCha8Rng,
    /// Rolling counter of the pressure frame.
    pressure_tx: TxCounter,
    /// The pressure frame last sent (what a frozen module repeats).
    pressure_last: Option<CylinderPressures>,
}

/// Offset of the pressure transmitters' noise seed from the plant's seed.
const PRESSURE_SEED_OFFSET: u64 = 0x5052_4553; // "PRES"

impl PlantNode {
    /// Builds the plant (see [`Plant::new`]) with its operator script and the bus
    /// addressing. The noise seed is `params.seed`, so a run is reproducible from it.
    pub fn new(
        params: PlantParams,
        script: OperatorScript,
        addrs: Addresses,
    ) -> Result<Self, PlantError> {
        Self::with_operator(params, Operator::Script(script), addrs)
    }

    /// As [`PlantNode::new`] with any [`Operator`] (e.g. one who holds the lever until the
    /// stroke is done).
    pub fn with_operator(
        params: PlantParams,
        script: Operator,
        addrs: Addresses,
    ) -> Result<Self, PlantError> {
        script.validate()?;
        addrs.validate()?;
        let integrity = params.driver.integrity;
        let profile = params.driver.profile;
        let pressure_rng = ChaCha8Rng::seed_from_u64(params.seed ^ PRESSURE_SEED_OFFSET);
        Ok(Self {
            pressure_rng,
            pressure_tx: TxCounter::new(),
            pressure_last: None,
            plant: Plant::new(params)?,
            integrity,
            profile,
            script,
            addrs,
            cycle_index: 0,
            pending: StepReport {
                samples: Vec::new(),
                driver_status: None,
            },
            valve_cmd_rx: RxCounter::with_modulus(
                integrity.counter_modulus(),
                RxCounter::DEFAULT_WINDOW,
            ),
            valve_status_tx: TxCounter::new(),
            joystick_dropped: false,
            daemon_claim_cycle: None,
            last_command_cycle: None,
            scheduled: Vec::new(),
            encode_failures: 0,
        })
    }

    /// Simulated time now.
    pub fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    /// The period [`PlantNode::advance`] steps by.
    pub fn period_s(&self) -> f64 {
        f64::from(period_ms()) / 1000.0
    }

    /// Whether the daemon, in this cycle, is inside the 250 ms after its address claim in
    /// which J1939-81 keeps it silent: the lock-step clock does not wait for its command.
    pub fn daemon_claiming(&self) -> bool {
        self.daemon_claim_cycle.is_some_and(|start| {
            u64::from(self.cycle_index.saturating_sub(start)) * u64::from(period_ms()) * 1000
                < can::nm::CLAIM_WAIT_US
        })
    }

    /// Whether the daemon has been heard at all (an address claim or a valve command): until
    /// then a lock-step cycle without a command is a daemon still starting, not a missed one.
    pub fn daemon_heard(&self) -> bool {
        self.daemon_claim_cycle.is_some() || self.last_command_cycle.is_some()
    }

    /// Index of the cycle the next [`PlantNode::emit`] belongs to (= cycles advanced).
    pub fn cycle_index(&self) -> u32 {
        self.cycle_index
    }

    /// The true state now.
    pub fn truth(&self) -> TraceRecord {
        self.plant.truth()
    }

    /// The operator (its state: when a stroke operator centred the lever).
    pub fn operator(&self) -> &Operator {
        &self.script
    }

    /// Whether the operator has nothing more to do (the clock loops stop then).
    pub fn operator_finished(&self) -> bool {
        self.script.finished(self.time_s())
    }

    /// The plant model.
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The plant model, mutable (faults, vibrator).
    pub fn plant_mut(&mut self) -> &mut Plant {
        &mut self.plant
    }

    /// The bus addressing.
    pub fn addresses(&self) -> &Addresses {
        &self.addrs
    }

    /// Frames that could not be encoded so far (a value the DBC cannot carry); 0 in a
    /// healthy run, every such frame is also logged.
    pub fn encode_failures(&self) -> u64 {
        self.encode_failures
    }

    /// The identifiers the plant consumes: ValveCmd and Address Claimed from the daemon
    /// (its start, for the lock-step clock), SimFaultCmd from the service tool (the kernel
    /// filter of the SocketCAN socket).
    pub fn accept_ids(&self) -> Vec<u32> {
        let id = |m: &spec::MessageSpec, sa| {
            let pgn = m.pgn | m.destination.map_or(0, u32::from);
            can::j1939::id(m.priority, pgn, sa)
        };
        let mut ids = match self.profile {
            ValveDriverProfile::ValveCmd => vec![id(&spec::valve_cmd::MESSAGE, self.addrs.daemon)],
            ValveDriverProfile::AxiomaticPropB => can::Cylinder::ALL
                .iter()
                .map(|&section| id(can::codec::ax_cmd_spec(section), self.addrs.daemon))
                .collect(),
        };
        ids.extend([
            id(&spec::address_claimed::MESSAGE, self.addrs.daemon),
            id(&spec::sim_fault_cmd::MESSAGE, self.addrs.service_tool),
        ]);
        ids
    }

    /// Applies `cmd` once simulated time reaches `at_s`: from the frames of the cycle at
    /// `at_s` on (immediately if that is now or past).
    pub fn schedule_fault(&mut self, at_s: f64, cmd: FaultCommand) {
        let at_s = if at_s.is_finite() { at_s } else { f64::MAX };
        let pos = self.scheduled.partition_point(|(t, _)| *t <= at_s);
        self.scheduled.insert(pos, (at_s, cmd));
    }

    /// Applies a fault command now.
    pub fn apply_fault(&mut self, cmd: &FaultCommand) {
        self.plant.apply_fault(cmd);
    }

    /// The frames due at the current simulated time, in a fixed order: the inclinometer
    /// SSI2 frames (boom, arm, piler), the stroke frames (boom, arm, tilt), the cylinder
    /// pressures (every 20 ms, the DBC's cycle time, from the first step on), the joystick
    /// BJM1 (every 20 ms, the DBC's cycle time), the valve driver status (every
    /// `driver.status_period_s` of the parameters, silent while the driver is stopped) and
    /// last SimSync `{cycle_index, sim_time_ms}` of this cycle. Faults are
    /// already applied (dropped sensors send nothing, see the module docs for "corrupt").
    pub fn emit(&mut self) -> Vec<Frame> {
        let pending = std::mem::replace(
            &mut self.pending,
            StepReport {
                samples: Vec::new(),
                driver_status: None,
            },
        );
        let mut frames = Vec::with_capacity(pending.samples.len() + 3);
        for sample in &pending.samples {
            if let Some(frame) = self.sensor_frame(sample) {
                frames.push(frame);
            }
        }
        let pressure_every = (spec::cylinder_pressures::MESSAGE.cycle_time_ms / period_ms()).max(1);
        // Like the other sensors, nothing before the first step.
        if self.cycle_index > 0 && self.cycle_index.is_multiple_of(pressure_every) {
            let fault = self.plant.faults().pressure;
            let fresh = self.cylinder_pressures();
            let pressures = match fault {
                Some(PressureFault::Frozen) => *self.pressure_last.get_or_insert(fresh),
                Some(PressureFault::OpenCircuit) => CylinderPressures {
                    status: PressureStatus::OpenCircuit,
                    ..fresh
                },
                None | Some(PressureFault::Silent) => fresh,
            };
            if fault != Some(PressureFault::Frozen) {
                self.pressure_last = Some(pressures);
            }
            if fault != Some(PressureFault::Silent)
                && let Some(frame) = self.encode(&Message::CylinderPressures(pressures))
            {
                frames.push(frame);
            }
        }
        let joystick_every = (spec::joystick::MESSAGE.cycle_time_ms / period_ms()).max(1);
        if self.cycle_index.is_multiple_of(joystick_every) && !self.joystick_dropped {
            let msg = Message::Joystick(self.joystick_state());
            if let Some(frame) = self.encode(&msg) {
                frames.push(frame);
            }
        }
        match self.profile {
            ValveDriverProfile::ValveCmd => {
                if let Some(status) = pending.driver_status {
                    let msg = Message::ValveStatus(self.valve_status(&status));
                    if let Some(frame) = self.encode(&msg) {
                        frames.push(frame);
                    }
                }
            }
            ValveDriverProfile::AxiomaticPropB => {
                // Each output's setpoint at the feedback's DBC period (its Repetition Rate);
                // a stopped driver is silent.
                let spec = can::codec::ax_fb_spec(can::Cylinder::Boom, can::CoilSide::Extend);
                let every = (spec.cycle_time_ms / period_ms()).max(1);
                if self.cycle_index.is_multiple_of(every) && !self.plant.driver().is_stopped() {
                    for msg in self.ax_feedback() {
                        if let Some(frame) = self.encode(&msg) {
                            frames.push(frame);
                        }
                    }
                }
            }
        }
        let sync = SimSync {
            cycle_index: self.cycle_index,
            sim_time_ms: self.cycle_index.saturating_mul(period_ms()),
        };
        if let Some(frame) = self.encode(&Message::SimSync(sync)) {
            frames.push(frame);
        }
        frames
    }

    /// Handles one received frame: a ValveCmd goes to the valve driver with the codec's
    /// checksum verdict and this node's rolling-counter verdict (an invalid one is not
    /// obeyed and shows in the driver's reason code); a SimFaultCmd changes the faults;
    /// anything else is ignored.
    pub fn on_frame(&mut self, frame: &Frame) -> PlantFrameEvent {
        let is = |m: &spec::MessageSpec| can::j1939::pgn(frame.id) == m.pgn;
        match can::decode_with(frame, &self.addrs, self.integrity) {
            Ok(Message::AddressClaimed(claim)) if claim.source_address == self.addrs.daemon => {
                // A claim while commands flow answers a request or a contender; one after a
                // silence is the daemon starting.
                let cycle = self.cycle_index;
                if self.last_command_cycle.is_none_or(|c| cycle > c + 1) {
                    self.daemon_claim_cycle = Some(cycle);
                    PlantFrameEvent::DaemonClaim
                } else {
                    PlantFrameEvent::Ignored
                }
            }
            Ok(Message::AxValveCommand(section, cmd))
                if self.profile == ValveDriverProfile::AxiomaticPropB =>
            {
                self.last_command_cycle = Some(self.cycle_index);
                let channel = match section {
                    can::Cylinder::Boom => driver::Channel::Boom,
                    can::Cylinder::Arm => driver::Channel::Arm,
                    can::Cylinder::Tilt => driver::Channel::Tilt,
                };
                let accepted = self
                    .plant
                    .command_section(channel, cmd.signed_ma(), cmd.enabled);
                if section == can::Cylinder::Tilt {
                    PlantFrameEvent::ValveCommand { accepted }
                } else {
                    PlantFrameEvent::ValveCommandPart { accepted }
                }
            }
            Ok(Message::ValveCommand(cmd)) if self.profile == ValveDriverProfile::ValveCmd => {
                self.last_command_cycle = Some(self.cycle_index);
                let counter_ok = self.valve_cmd_rx.accept(cmd.counter).is_ok();
                let accepted = self.plant.command_valves(&driver::ValveCommand {
                    current_ma: cmd.current_ma,
                    enable: cmd.enabled,
                    counter_ok,
                    checksum_ok: true,
                });
                PlantFrameEvent::ValveCommand { accepted }
            }
            // Only ValveCmd carries a check: a corrupt command, or one of another integrity
            // profile, still counts as the daemon's answer, and the driver records the fault
            // in its reason code.
            Err(DecodeError::BadChecksum { .. } | DecodeError::WrongIntegrityLayout { .. })
                if is(&spec::valve_cmd::MESSAGE) =>
            {
                let accepted = self.plant.command_valves(&driver::ValveCommand {
                    current_ma: [0.0; 3],
                    enable: [false; 3],
                    counter_ok: true,
                    checksum_ok: false,
                });
                PlantFrameEvent::ValveCommand { accepted }
            }
            Ok(Message::SimFaultCmd(cmd)) => match self.fault_commands(&cmd) {
                Ok(cmds) => {
                    for c in &cmds {
                        self.plant.apply_fault(c);
                    }
                    tracing::info!(?cmd, "fault injected from the bus");
                    PlantFrameEvent::Fault(cmds)
                }
                Err(reason) => PlantFrameEvent::Rejected(reason),
            },
            // The operator watches the cab display: a stroke operator gives up on a fault.
            Ok(Message::DaemonStatus(status)) => {
                if status.mode == can::DaemonMode::Fault {
                    let t = self.time_s();
                    self.script.notice_fault(t);
                }
                PlantFrameEvent::Ignored
            }
            Err(e)
                if (is(&spec::valve_cmd::MESSAGE) || is(&spec::sim_fault_cmd::MESSAGE))
                    && !matches!(e, DecodeError::WrongSourceAddress { .. }) =>
            {
                PlantFrameEvent::Rejected(e.to_string())
            }
            Ok(_) | Err(_) => PlantFrameEvent::Ignored,
        }
    }

    /// Advances the plant by exactly one period and returns the true state after the step.
    /// Faults scheduled up to the end of the period take effect first, so they shape the
    /// frames sent at that time.
    pub fn advance(&mut self) -> Result<TraceRecord, PlantError> {
        let period_s = self.period_s();
        let next_s = f64::from(self.cycle_index.saturating_add(1)) * period_s;
        while let Some(&(at_s, cmd)) = self.scheduled.first() {
            if at_s > next_s + 1e-9 {
                break;
            }
            self.scheduled.remove(0);
            tracing::info!(at_s, fault = %cmd, "scheduled fault applied");
            self.plant.apply_fault(&cmd);
        }
        let report = self.plant.step(period_s)?;
        self.pending = report;
        self.cycle_index = self.cycle_index.saturating_add(1);
        let truth = self.plant.truth();
        self.script.observe(truth.time_s, truth.grip_m);
        Ok(truth)
    }

    /// Encodes a message, counting and logging a failure instead of sending garbage.
    fn encode(&mut self, msg: &Message) -> Option<Frame> {
        match can::encode(msg, &self.addrs) {
            Ok(frame) => Some(frame),
            Err(error) => {
                self.encode_failures += 1;
                tracing::warn!(%error, message = msg.spec().name, "plant frame not encodable");
                None
            }
        }
    }

    /// The frame of one sensor sample; out-of-range values are clamped to the DBC range and
    /// flagged as the device would (stroke status "out of range").
    fn sensor_frame(&mut self, sample: &SensorSample) -> Option<Frame> {
        let msg = match sample.reading {
            SensorReading::Inclinometer {
                pitch_deg,
                figure_of_merit,
                latency_ms,
            } => {
                let link = match sample.sensor {
                    SensorId::BoomIncl => can::Link::Boom,
                    SensorId::ArmIncl => can::Link::Arm,
                    _ => can::Link::Piler,
                };
                let m = can::codec::incl_spec(link);
                let pitch = m.signal("PitchAngle");
                let (lo, hi) = pitch.map_or((-250.0, 252.0), |s| (s.min, s.max));
                Message::Inclination(
                    link,
                    Inclination {
                        pitch_deg: Some(clamp_finite(pitch_deg, lo, hi)),
                        // A single-axis sensor, as many on these machines are: roll "not
                        // available" (0xFFFFFF) with its figure of merit to match.
                        roll_deg: None,
                        pitch_compensation: 1,
                        pitch_fom: FigureOfMerit::from_raw(figure_of_merit)
                            .unwrap_or(FigureOfMerit::Error),
                        roll_fom: FigureOfMerit::NotAvailable,
                        latency_ms: Some(clamp_finite(latency_ms, 0.0, 125.0)),
                    },
                )
            }
            SensorReading::Stroke {
                position_m,
                speed_m_per_s,
            } => {
                let cyl = match sample.sensor {
                    SensorId::BoomStroke => can::Cylinder::Boom,
                    SensorId::ArmStroke => can::Cylinder::Arm,
                    _ => can::Cylinder::Tilt,
                };
                let m = can::codec::stroke_spec(cyl);
                let range = |name: &str, lo: f64, hi: f64| {
                    m.signal(name).map_or((lo, hi), |s| (s.min, s.max))
                };
                let (p_lo, p_hi) = range("Position", 0.0, 2000.0);
                let (v_lo, v_hi) = range("Speed", -3000.0, 3000.0);
                let position_mm = position_m * 1e3;
                let inside = position_mm.is_finite() && (p_lo..=p_hi).contains(&position_mm);
                Message::Stroke(
                    cyl,
                    Stroke {
                        position_mm: clamp_finite(position_mm, p_lo, p_hi),
                        speed_mm_per_s: clamp_finite(speed_m_per_s * 1e3, v_lo, v_hi),
                        status: if inside {
                            StrokeStatus::Ok
                        } else {
                            StrokeStatus::OutOfRange
                        },
                        error_code: 0,
                        counter: sample.counter,
                    },
                )
            }
        };
        let frame = self.encode(&msg)?;
        if sample.checksum_ok {
            return Some(frame);
        }
        // "Corrupt": the frame loses its last byte (see the module docs).
        let short = frame
            .payload()
            .split_last()
            .map_or(&[][..], |(_, rest)| rest);
        Frame::new(frame.id, short).ok()
    }

    /// The boom's and arm's chamber pressures now: the true pressures with the transmitters'
    /// noise, clamped to the DBC range and flagged "out of range" above it (below it a
    /// transmitter reads its zero, 4 mA).
    fn cylinder_pressures(&mut self) -> CylinderPressures {
        let truth = self.plant.truth();
        let noise_bar = self.plant.params().sensors.pressure.noise_bar;
        let sig = &spec::cylinder_pressures::BOOM_CAP_PRESSURE;
        let (lo, hi) = (sig.min, sig.max);
        let mut over = false;
        let mut read = |p_pa: f64| {
            let n: f64 = StandardNormal.sample(&mut self.pressure_rng);
            let bar = p_pa * 1e-5 + noise_bar * n;
            over |= !(bar.is_finite() && bar <= hi);
            clamp_finite(bar, lo, hi)
        };
        let boom_cap_bar = read(truth.p_cap_pa.boom);
        let boom_rod_bar = read(truth.p_rod_pa.boom);
        let arm_cap_bar = read(truth.p_cap_pa.arm);
        let arm_rod_bar = read(truth.p_rod_pa.arm);
        CylinderPressures {
            boom_cap_bar,
            boom_rod_bar,
            arm_cap_bar,
            arm_rod_bar,
            status: if over {
                PressureStatus::OutOfRange
            } else {
                PressureStatus::Ok
            },
            counter: self.pressure_tx.next(),
        }
    }

    /// The scripted operator's joystick now. Inside the neutral band the axis reads 0 with
    /// the neutral switch set, as a real joystick's detent does.
    fn joystick_state(&self) -> JoystickState {
        let input = self.script.at(self.time_s());
        let axis = |pct: f64, neutral: bool| {
            if neutral {
                0.0
            } else {
                clamp_finite(pct / 100.0, -1.0, 1.0)
            }
        };
        JoystickState {
            feed_axis: axis(input.feed_axis_pct, input.feed_neutral),
            boom_axis: axis(input.boom_axis_pct, input.boom_neutral),
            feed_neutral: input.feed_neutral,
            boom_neutral: input.boom_neutral,
            enable: if input.enable {
                Button::Pressed
            } else {
                Button::Released
            },
            boom_not_available: false,
        }
    }

    /// Profile `axiomatic-propb`: each output's feedback (its setpoint; status 0x01, as the
    /// product always reports for an output).
    fn ax_feedback(&self) -> Vec<Message> {
        let setpoint = self.plant.driver().setpoint_ma();
        // The DBC's range of an output's setpoint (the six feedbacks share it).
        let sig = &spec::ax_valve_fb_boom_extend::OUTPUT_SETPOINT;
        let (lo, hi) = (sig.min, sig.max);
        can::Cylinder::ALL
            .iter()
            .zip(setpoint)
            .flat_map(|(&section, signed)| {
                can::CoilSide::ALL.into_iter().map(move |side| {
                    Message::AxValveFeedback(
                        section,
                        side,
                        PropBFeedback {
                            enabled: true,
                            setpoint_ma: clamp_finite(side.current_ma(signed), lo, hi),
                        },
                    )
                })
            })
            .collect()
    }

    /// The ValveStatus value of a driver report, with the next rolling counter.
    fn valve_status(&mut self, status: &DriverStatus) -> ValveStatus {
        let state = match status.state {
            driver::DriverState::Standby => can::DriverState::Standby,
            driver::DriverState::Active => can::DriverState::Active,
            driver::DriverState::Timeout => can::DriverState::Timeout,
            driver::DriverState::Fault => can::DriverState::Fault,
        };
        let reason = match status.reason {
            driver::Reason::None => can::ReasonCode::None,
            driver::Reason::CommandTimeout => can::ReasonCode::CommandTimeout,
            driver::Reason::ChecksumFault => can::ReasonCode::ChecksumFault,
            driver::Reason::CounterFault => can::ReasonCode::CounterFault,
            driver::Reason::CoilOpen => can::ReasonCode::CoilOpen,
            driver::Reason::CoilShort => can::ReasonCode::CoilShort,
            driver::Reason::DriverStopped => can::ReasonCode::DriverStopped,
        };
        let (lo, hi) = spec::valve_status::MESSAGE
            .signals
            .first()
            .map_or((-1500.0, 1500.0), |s| (s.min, s.max));
        ValveStatus {
            measured_ma: status.measured_ma.map(|c| clamp_finite(c, lo, hi)),
            state,
            reason,
            counter: self.valve_status_tx.next(),
        }
    }

    /// Maps a SimFaultCmd (DBC kind, target, value) to the plant's fault commands. Values
    /// are in degrees (inclinometers) or millimetres (stroke sensors), as in the text syntax.
    fn fault_commands(&mut self, cmd: &SimFaultCmd) -> Result<Vec<FaultCommand>, String> {
        let sensors: Vec<SensorId> = match cmd.target {
            FaultTarget::BoomIncl => vec![SensorId::BoomIncl],
            FaultTarget::ArmIncl => vec![SensorId::ArmIncl],
            FaultTarget::PilerIncl => vec![SensorId::PilerIncl],
            FaultTarget::BoomStroke => vec![SensorId::BoomStroke],
            FaultTarget::ArmStroke => vec![SensorId::ArmStroke],
            FaultTarget::TiltStroke => vec![SensorId::TiltStroke],
            FaultTarget::All => SensorId::ALL.to_vec(),
            FaultTarget::Joystick | FaultTarget::ValveDriver | FaultTarget::Soil => Vec::new(),
        };
        let unit = |id: SensorId| if id.is_inclinometer() { 1.0 } else { 1e-3 };
        let per_sensor = |f: &dyn Fn(SensorId) -> Fault| -> Result<Vec<FaultCommand>, String> {
            if sensors.is_empty() {
                Err(format!(
                    "SimFaultCmd {} needs a sensor target, not {}",
                    cmd.kind.name(),
                    cmd.target.name()
                ))
            } else {
                Ok(sensors.iter().map(|&id| FaultCommand::Set(f(id))).collect())
            }
        };
        let v = cmd.value;
        if !v.is_finite() {
            return Err("SimFaultCmd value is not finite".to_string());
        }
        match cmd.kind {
            FaultKind::ClearAll => {
                self.joystick_dropped = false;
                Ok(vec![FaultCommand::ClearAll])
            }
            FaultKind::Drop if cmd.target == FaultTarget::Joystick => {
                self.joystick_dropped = true;
                Ok(Vec::new())
            }
            FaultKind::Drop => per_sensor(&Fault::Drop),
            FaultKind::FreezeCounterRunning => {
                per_sensor(&|id| Fault::Freeze(id, CounterMode::Running))
            }
            FaultKind::FreezeCounterStopped => {
                per_sensor(&|id| Fault::Freeze(id, CounterMode::Stopped))
            }
            FaultKind::Bias => per_sensor(&|id| Fault::Bias(id, v * unit(id))),
            FaultKind::Noise if v < 0.0 => Err("SimFaultCmd noise sigma must be ≥ 0".to_string()),
            FaultKind::Noise => per_sensor(&|id| Fault::Noise(id, v * unit(id))),
            FaultKind::CorruptChecksum => per_sensor(&Fault::CorruptChecksum),
            FaultKind::StopValveDriver => Ok(vec![FaultCommand::Set(Fault::StopDriver)]),
            FaultKind::SoilStiffnessStep if v <= 0.0 => {
                Err("SimFaultCmd soil stiffness factor must be > 0".to_string())
            }
            FaultKind::SoilStiffnessStep => Ok(vec![FaultCommand::Set(Fault::Boulder(v))]),
            FaultKind::Clear => match cmd.target {
                FaultTarget::All => {
                    self.joystick_dropped = false;
                    Ok(vec![FaultCommand::ClearAll])
                }
                FaultTarget::Joystick => {
                    self.joystick_dropped = false;
                    Ok(Vec::new())
                }
                FaultTarget::ValveDriver => Ok(vec![FaultCommand::ClearDriver]),
                FaultTarget::Soil => Ok(vec![FaultCommand::ClearSoil]),
                _ => Ok(sensors.into_iter().map(FaultCommand::ClearSensor).collect()),
            },
        }
    }
}

/// `v` limited to `[lo, hi]`; a non-finite `v` becomes `lo.max(0.0).min(hi)` (0 if the
/// range holds it), so nothing non-finite reaches the encoder.
fn clamp_finite(v: f64, lo: f64, hi: f64) -> f64 {
    if v.is_finite() {
        v.clamp(lo, hi)
    } else {
        0.0_f64.clamp(lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node() -> PlantNode {
        PlantNode::new(
            PlantParams::default(),
            OperatorScript::default(),
            Addresses::default(),
        )
        .unwrap()
    }

    #[test]
    fn first_cycle_sends_joystick_then_sync() {
        let mut n = node();
        let frames = n.emit();
        // Nothing sampled before the first step: only the joystick and the clock.
        assert_eq!(frames.len(), 2);
        let a = Addresses::default();
        assert!(matches!(
            can::decode(&frames[0], &a),
            Ok(Message::Joystick(_))
        ));
        assert_eq!(
            can::decode(&frames[1], &a),
            Ok(Message::SimSync(SimSync {
                cycle_index: 0,
                sim_time_ms: 0
            }))
        );
    }

    #[test]
    fn fault_mapping_rejects_what_the_plant_cannot_do() {
        let mut n = node();
        let bad = SimFaultCmd {
            kind: FaultKind::Bias,
            target: FaultTarget::Soil,
            value: 1.0,
        };
        assert!(n.fault_commands(&bad).is_err());
        let all = SimFaultCmd {
            kind: FaultKind::Drop,
            target: FaultTarget::All,
            value: 0.0,
        };
        assert_eq!(n.fault_commands(&all).unwrap().len(), 6);
        let stroke_bias = SimFaultCmd {
            kind: FaultKind::Bias,
            target: FaultTarget::ArmStroke,
            value: 2.0,
        };
        assert_eq!(
            n.fault_commands(&stroke_bias).unwrap(),
            vec![FaultCommand::Set(Fault::Bias(SensorId::ArmStroke, 0.002))]
        );
    }

    #[test]
    fn clamp_finite_never_leaks_nan() {
        assert!((clamp_finite(f64::NAN, -1.0, 1.0)).abs() < 1e-12);
        assert!((clamp_finite(5.0, -1.0, 1.0) - 1.0).abs() < 1e-12);
        assert!((clamp_finite(f64::INFINITY, 10.0, 20.0) - 10.0).abs() < 1e-12);
    }
}
