//! A scripted machine (sensor frames of a fixed posture) around the sans-I/O daemon node,
//! shared by the daemon-level tests (daemon_cycle, daemon_diag, daemon_fault_walk,
//! daemon_freshness), and the daemon node in lock-step with the plant node without a runtime
//! ([`lock_step_with_plant`]: valve_integrity, valve_driver_profile).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::float_cmp,
    dead_code
)]

use sheetpiler::can::{
    self, Addresses, Button, Cylinder, CylinderPressures, DriverState, FigureOfMerit, Frame,
    Inclination, InclinationAxis, JoystickState, Link, Message, PressureStatus, ReasonCode, Stroke,
    StrokeStatus, ValveCommand, ValveStatus,
};
use sheetpiler::core::{Controller, Joint};
use sheetpiler::daemon::config::DaemonConfig;
use sheetpiler::daemon::node::{CycleReport, DaemonNode};
use sheetpiler::plant::{OperatorScript, PlantNode, PlantParams};

pub const PERIOD_US: u64 = 10_000;

/// The sensors of a machine standing still in one posture, as frames.
pub struct Machine {
    pub addrs: Addresses,
    pub phi_deg: [f64; 3],
    pub lengths_m: [f64; 3],
    pub retracted_m: [f64; 3],
    pub counters: [u8; 4],
    pub joystick: JoystickState,
    pub silent: Option<usize>,
    /// More frames (by index, as `silent`) that are not sent.
    pub also_silent: Vec<usize>,
    /// The joystick sends every this many steps (1: every 10 ms step).
    pub joystick_every: u32,
    /// Of its frames, every this many-th is lost on the way (0: none).
    pub joystick_lose_every: u32,
    steps: u32,
    pub valve_state: DriverState,
    /// Figure of merit each inclinometer reports.
    pub incl_fom: [FigureOfMerit; 3],
    /// Status each stroke sensor reports.
    pub stroke_status: [StrokeStatus; 3],
    /// Added to each inclinometer's absolute pitch, degrees.
    pub incl_bias_deg: [f64; 3],
    /// Added to each stroke sensor's position, mm.
    pub stroke_bias_mm: [f64; 3],
    /// The axis each inclinometer reports its angle on (the other: not available).
    pub incl_axis: [InclinationAxis; 3],
    /// Each inclinometer sends its angle as J1939 "not available".
    pub incl_not_available: [bool; 3],
    /// Chamber pressures (cap, rod) of the boom and arm cylinders, bar: a steady load.
    pub pressure_bar: [(f64, f64); 2],
    /// Status the pressure module reports.
    pub pressure_status: PressureStatus,
    /// Rolling counter of the pressure frame.
    pub pressure_counter: u8,
}

impl Machine {
    pub fn new(config: &DaemonConfig) -> Self {
        let controller = Controller::new(config.controller.clone()).unwrap();
        // Boom 35°, arm −100°, piler 1° off vertical: alignment has work to do.
        let phi_deg: [f64; 3] = [35.0, -100.0, 66.0];
        let lengths_m = [Joint::Boom, Joint::Arm, Joint::Tilt].map(|j| {
            controller
                .joint(j)
                .length_m(phi_deg[j.index()].to_radians())
                .unwrap()
        });
        let j = &config.controller.joints;
        Self {
            addrs: config.addresses,
            phi_deg,
            lengths_m,
            retracted_m: [
                j.boom.cylinder.retracted_m,
                j.arm.cylinder.retracted_m,
                j.tilt.cylinder.retracted_m,
            ],
            counters: [0; 4],
            joystick: JoystickState {
                feed_axis: 0.0,
                boom_axis: 0.0,
                feed_neutral: true,
                boom_neutral: true,
                enable: Button::Released,
                boom_not_available: false,
            },
            silent: None,
            also_silent: Vec::new(),
            joystick_every: 1,
            joystick_lose_every: 0,
            steps: 0,
            valve_state: DriverState::Active,
            incl_fom: [FigureOfMerit::FullyFunctional; 3],
            stroke_status: [StrokeStatus::Ok; 3],
            incl_bias_deg: [0.0; 3],
            stroke_bias_mm: [0.0; 3],
            incl_axis: [InclinationAxis::Pitch; 3],
            incl_not_available: [false; 3],
            pressure_bar: [(120.0, 20.0), (90.0, 30.0)],
            pressure_status: PressureStatus::Ok,
            pressure_counter: 0,
        }
    }

    /// Puts the machine in another posture (joint angles, degrees), sensors consistent.
    pub fn pose(&mut self, config: &DaemonConfig, phi_deg: [f64; 3]) {
        let controller = Controller::new(config.controller.clone()).unwrap();
        self.phi_deg = phi_deg;
        self.lengths_m = [Joint::Boom, Joint::Arm, Joint::Tilt].map(|j| {
            controller
                .joint(j)
                .length_m(phi_deg[j.index()].to_radians())
                .unwrap()
        });
    }

    /// The frames of one 10 ms period; index 0..=7 = boom/arm/piler incl, boom/arm/tilt
    /// stroke, joystick, valve status, 8 cylinder pressures (every 20 ms, on odd steps;
    /// `silent` suppresses one of them).
    pub fn frames(&mut self) -> Vec<Frame> {
        let abs = [
            self.phi_deg[0],
            self.phi_deg[0] + self.phi_deg[1],
            self.phi_deg.iter().sum::<f64>(),
        ];
        let mut messages = Vec::new();
        for (i, link) in Link::ALL.into_iter().enumerate() {
            messages.push(Message::Inclination(link, {
                // The angle on the axis the sensor is mounted for; the other axis "not
                // available", as a single-axis sensor sends it, when roll carries it.
                let angle = (!self.incl_not_available[i]).then_some(abs[i] + self.incl_bias_deg[i]);
                match self.incl_axis[i] {
                    InclinationAxis::Pitch => Inclination {
                        pitch_deg: angle,
                        roll_deg: Some(0.0),
                        pitch_compensation: 1,
                        pitch_fom: self.incl_fom[i],
                        roll_fom: FigureOfMerit::FullyFunctional,
                        latency_ms: Some(1.0),
                    },
                    InclinationAxis::Roll => Inclination {
                        pitch_deg: None,
                        roll_deg: angle,
                        pitch_compensation: 1,
                        pitch_fom: FigureOfMerit::NotAvailable,
                        roll_fom: self.incl_fom[i],
                        latency_ms: None,
                    },
                }
            }));
        }
        for (i, cylinder) in [Cylinder::Boom, Cylinder::Arm, Cylinder::Tilt]
            .into_iter()
            .enumerate()
        {
            self.counters[i] = (self.counters[i] + 1) % 16;
            messages.push(Message::Stroke(
                cylinder,
                Stroke {
                    position_mm: (self.lengths_m[i] - self.retracted_m[i]) * 1000.0
                        + self.stroke_bias_mm[i],
                    speed_mm_per_s: 0.0,
                    status: self.stroke_status[i],
                    error_code: 0,
                    counter: self.counters[i],
                },
            ));
        }
        self.steps += 1;
        let every = self.joystick_every.max(1);
        let nth = (self.steps - 1) / every + 1;
        let lost = self.joystick_lose_every > 0 && nth.is_multiple_of(self.joystick_lose_every);
        let joystick_due = (self.steps - 1).is_multiple_of(every) && !lost;
        if joystick_due {
            messages.push(Message::Joystick(self.joystick));
        }
        self.counters[3] = (self.counters[3] + 1) % 16;
        messages.push(Message::ValveStatus(ValveStatus {
            measured_ma: [0.0; 3],
            state: self.valve_state,
            reason: ReasonCode::None,
            counter: self.counters[3],
        }));
        // The pressure module's 20 ms.
        if (self.steps - 1).is_multiple_of(2) {
            self.pressure_counter = (self.pressure_counter + 1) % 16;
            let [(boom_cap_bar, boom_rod_bar), (arm_cap_bar, arm_rod_bar)] = self.pressure_bar;
            messages.push(Message::CylinderPressures(CylinderPressures {
                boom_cap_bar,
                boom_rod_bar,
                arm_cap_bar,
                arm_rod_bar,
                status: self.pressure_status,
                counter: self.pressure_counter,
            }));
        }
        messages
            .iter()
            .enumerate()
            .filter(|(i, _)| {
                // Indices as listed in `frames` (the joystick's slot counts when it is due).
                let i = if joystick_due || *i < 6 { *i } else { *i + 1 };
                Some(i) != self.silent && !self.also_silent.contains(&i)
            })
            .map(|(_, m)| can::encode(m, &self.addrs).unwrap())
            .collect()
    }
}

pub struct Rig {
    pub node: DaemonNode,
    pub machine: Machine,
    pub now_us: u64,
    /// Cycle overruns the runtime would report (the node faults on their rate).
    pub overruns_total: u64,
}

impl Rig {
    pub fn new() -> Self {
        Self::with_config(DaemonConfig::embedded_default().unwrap())
    }

    /// A rig past the daemon's J1939 address claim: the first cycle sent Address Claimed
    /// alone, and the 250 ms of J1939-81 without any other frame are over.
    pub fn with_config(config: DaemonConfig) -> Self {
        let mut rig = Self::unclaimed(config);
        rig.claim();
        rig
    }

    /// A rig whose daemon has sent nothing yet.
    pub fn unclaimed(config: DaemonConfig) -> Self {
        let machine = Machine::new(&config);
        Self {
            node: DaemonNode::new(config).unwrap(),
            machine,
            now_us: 0,
            overruns_total: 0,
        }
    }

    /// Runs the cycles of the address claim: Address Claimed first and alone, then nothing
    /// until 250 ms have passed, then the valve command in the cycle that follows.
    pub fn claim(&mut self) {
        let first = self.step();
        let daemon = self.machine.addrs.daemon;
        match first.frames.as_slice() {
            [claim] => assert!(
                matches!(can::decode(claim, &self.machine.addrs), Ok(Message::AddressClaimed(a)) if a.source_address == daemon),
                "first frame {claim:?}"
            ),
            other => panic!("the first cycle sends the address claim alone: {other:?}"),
        }
        let claimed_at = self.now_us;
        while self.now_us + PERIOD_US < claimed_at + can::nm::CLAIM_WAIT_US {
            let r = self.step();
            assert!(
                r.frames.is_empty(),
                "a frame within the claim's 250 ms: {:?}",
                r.frames
            );
        }
    }

    /// One period: the machine's frames arrive, then the cycle runs.
    pub fn step(&mut self) -> CycleReport {
        self.now_us += PERIOD_US;
        for frame in self.machine.frames() {
            self.node.on_frame(&frame, self.now_us);
        }
        self.node.cycle(self.now_us, self.overruns_total)
    }

    pub fn steps(&mut self, n: usize) -> CycleReport {
        let mut last = self.step();
        for _ in 1..n {
            last = self.step();
        }
        last
    }

    /// Engages: released and neutral for a while, then enable pressed; returns the first
    /// cycle that drives the valves.
    pub fn engage(&mut self) -> CycleReport {
        self.steps(20);
        self.machine.joystick.enable = Button::Pressed;
        for _ in 0..10 {
            let r = self.step();
            if r.supervisor.valves_enabled {
                return r;
            }
        }
        panic!("no engagement");
    }
}

pub fn valve_command(report: &CycleReport) -> ValveCommand {
    let cmd_id = can::spec::valve_cmd::MESSAGE.id;
    let frame = report
        .frames
        .iter()
        .find(|f| f.id == cmd_id)
        .expect("every cycle writes a valve command");
    match can::decode(frame, &Addresses::default()).unwrap() {
        Message::ValveCommand(cmd) => cmd,
        other => panic!("{other:?}"),
    }
}

pub fn is_zero(cmd: &ValveCommand) -> bool {
    cmd.current_ma == [0.0; 3] && cmd.enabled == [false; 3]
}

/// The daemon node and the plant node (its built-in operator script) in lock-step without a
/// runtime (the in-process simulation waits out a real-time command timeout for every
/// refused command): per 10 ms, the plant's frames reach the daemon, its cycle runs, its
/// frames reach the plant, the plant steps. Runs `cycles` periods; returns per cycle the
/// daemon's report, the plant's true coil currents and the plant's frames.
pub fn lock_step_with_plant(
    config: DaemonConfig,
    params: PlantParams,
    cycles: u64,
) -> Vec<(CycleReport, [f64; 3], Vec<Frame>)> {
    let mut node = DaemonNode::new(config).unwrap();
    let mut plant =
        PlantNode::new(params, OperatorScript::default(), Addresses::default()).unwrap();
    let mut out = Vec::new();
    for k in 1..=cycles {
        let now_us = k * PERIOD_US;
        let plant_frames = plant.emit();
        for f in &plant_frames {
            node.on_frame(f, now_us);
        }
        let report = node.cycle(now_us, 0);
        for f in &report.frames {
            plant.on_frame(f);
        }
        let record = plant.advance().unwrap();
        let currents = [
            record.valve_current_ma.boom,
            record.valve_current_ma.arm,
            record.valve_current_ma.piler,
        ];
        out.push((report, currents, plant_frames));
    }
    out
}
