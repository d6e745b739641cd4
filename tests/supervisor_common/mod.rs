//! Shared test rig for the supervisor tests: a healthy machine stepped at 10 ms.
#![allow(dead_code)] // each test file uses its own subset of the rig

use sheetpiler::core::supervisor::{
    BusInput, ButtonState, ControllerReport, JoystickInput, LeverInput, Mode, PerJoint,
    SensorInput, StrokeInput, Supervisor, SupervisorConfig, SupervisorInput, SupervisorOutput,
    ValveDriverInput,
};

/// The control period of the daemon.
pub const PERIOD_US: u64 = 10_000;

/// Start time of every rig (an arbitrary non-zero monotonic clock reading).
pub const T0_US: u64 = 5_000_000;

/// A healthy input at `now_us`: every sensor sent a good frame just now, counters advance,
/// enable released, levers neutral, bus up, controller quiet.
pub fn healthy(now_us: u64) -> SupervisorInput {
    let sensor = SensorInput {
        last_rx_us: Some(now_us),
        status_ok: true,
        value: 0.3,
    };
    SupervisorInput {
        now_us,
        joystick: JoystickInput {
            last_rx_us: Some(now_us),
            enable: ButtonState::Released,
            feed: LeverInput {
                position: 0.0,
                neutral: true,
            },
            boom: LeverInput {
                position: 0.0,
                neutral: true,
            },
            boom_not_available: false,
        },
        mode_request: None,
        inclinometers: PerJoint::splat(sensor),
        strokes: PerJoint::splat(StrokeInput {
            sensor,
            counter_advanced: true,
        }),
        // The pressure frame in use (the pressure feedback on).
        pressures: Some(StrokeInput {
            sensor,
            counter_advanced: true,
        }),
        valve_driver: ValveDriverInput {
            last_rx_us: Some(now_us),
            faulted: false,
            reason_code: 0,
        },
        plausibility_rad: PerJoint::splat(0.001),
        plausibility_masked: false,
        controller: ControllerReport::default(),
        bus: BusInput {
            up: true,
            ..BusInput::default()
        },
        cycle_overruns_total: 0,
        measurement_out_of_range: false,
        valve_command_not_encoded: false,
    }
}

/// A supervisor driven cycle by cycle. `base` carries the persistent operator state (enable,
/// levers, mode request, report flags); each step refreshes the time and the frames.
pub struct Rig {
    pub sup: Supervisor,
    pub now_us: u64,
    /// Time between two steps, µs.
    pub period_us: u64,
    pub base: SupervisorInput,
    pub last: Option<SupervisorOutput>,
}

impl Rig {
    pub fn new() -> Self {
        Self::with_config(SupervisorConfig::default())
    }

    pub fn with_config(config: SupervisorConfig) -> Self {
        Self {
            sup: Supervisor::new(config).unwrap(),
            now_us: T0_US,
            period_us: PERIOD_US,
            base: healthy(T0_US),
            last: None,
        }
    }

    /// One cycle at the current time with fresh frames, modified by `f`; then time advances.
    pub fn step_with(&mut self, f: impl FnOnce(&mut SupervisorInput)) -> SupervisorOutput {
        let mut input = self.base;
        let fresh = healthy(self.now_us);
        input.now_us = self.now_us;
        input.joystick.last_rx_us = fresh.joystick.last_rx_us;
        input.valve_driver.last_rx_us = fresh.valve_driver.last_rx_us;
        input.inclinometers.boom.last_rx_us = Some(self.now_us);
        input.inclinometers.arm.last_rx_us = Some(self.now_us);
        input.inclinometers.piler.last_rx_us = Some(self.now_us);
        input.strokes.boom.sensor.last_rx_us = Some(self.now_us);
        input.strokes.arm.sensor.last_rx_us = Some(self.now_us);
        input.strokes.piler.sensor.last_rx_us = Some(self.now_us);
        if let Some(p) = input.pressures.as_mut() {
            p.sensor.last_rx_us = Some(self.now_us);
        }
        f(&mut input);
        let out = self.sup.step(&input);
        self.now_us += self.period_us;
        self.last = Some(out);
        out
    }

    pub fn step(&mut self) -> SupervisorOutput {
        self.step_with(|_| {})
    }

    pub fn set_enable(&mut self, state: ButtonState) {
        self.base.joystick.enable = state;
    }

    pub fn set_feed_lever(&mut self, position: f64) {
        self.base.joystick.feed = LeverInput {
            position,
            neutral: position.abs() < 1e-9,
        };
    }

    pub fn set_boom_lever(&mut self, position: f64) {
        self.base.joystick.boom = LeverInput {
            position,
            neutral: position.abs() < 1e-9,
        };
    }

    /// Release for a cycle, then press: returns the output of the press cycle.
    pub fn engage(&mut self) -> SupervisorOutput {
        self.set_enable(ButtonState::Released);
        self.step();
        self.set_enable(ButtonState::Pressed);
        self.step()
    }

    /// From a fresh rig: engage, let the controller report aligned, reach Feed (or SemiAuto).
    pub fn enter_running(&mut self) -> SupervisorOutput {
        let out = self.engage();
        assert_eq!(out.mode, Mode::Align);
        self.base.controller.aligned = true;
        let out = self.step();
        assert!(matches!(out.mode, Mode::Feed | Mode::SemiAuto), "{out:?}");
        out
    }
}
