//! The hydraulic plant model: the excavator with its sheet piler as tests and the simulation
//! mode see it: rigid-body dynamics of boom, arm and piler with the gripped pile, three
//! hydraulic functions (cylinders, chambers, relief valves, pump), proportional valves, a
//! valve driver, the ground, sensors and fault injection.
//!
//! This layer works on plain values: [`Plant::command_valves`] takes a decoded valve command,
//! [`Plant::step`] advances one control period and returns the sensor samples and driver
//! status due in it. The CAN frame glue, the lock-step / real-time clock loop and the
//! `sheetpiler-plant` binary sit on top of this API.
//!
//! Map: [`params`] (all numbers, by concept: machine, hydraulics, valves, soil, sensors, start;
//! validated with the core's one `ConfigError`), [`geometry`] (kinematics, cylinder pins), [`mechanics`]
//! (mass model), [`hydraulics`] (chambers, reliefs, pump), [`valve`] (orifice law, spool),
//! [`soil`] (ground reaction), [`sensors`], [`driver`] (valve driver), [`faults`] (fault
//! injection and its text syntax), [`operator`] (scripted operator), [`trace`] (CSV truth),
//! [`variants`] (seeded plant variants and operating points for the robustness matrix),
//! [`swing`] (the hanging pile's open-loop response to a valve pulse),
//! [`human`] (a manual operator driving the three levers by eye, the baseline).
//!
//! Integration: each period is split into sub-steps of at most `integration.substep_s`. In a
//! sub-step the joint rates are updated semi-implicitly (mass matrix plus the velocity
//! derivative of every damper, friction and soil term, solved as one linear system), the
//! angles follow with the new rates (symplectic Euler), and then every pressure is advanced
//! linearly implicitly with the new piston speeds. Everything is deterministic: the same
//! parameters, seed and command sequence give bit-identical results.

pub mod driver;
pub mod faults;
pub mod geometry;
pub mod human;
pub mod hydraulics;
pub mod mechanics;
pub mod node;
pub mod operator;
pub mod params;
pub mod runtime;
pub mod sensors;
pub mod soil;
pub mod swing;
pub mod trace;
pub mod valve;
pub mod variants;

pub use node::PlantNode;
pub use operator::{Operator, OperatorScript, StrokeOperator};
pub use params::PlantParams;
pub use trace::{TraceRecord, TraceWriter};

use nalgebra::{Matrix3, Vector2, Vector3};
use sheetpiler_core::per_joint::PerJoint;
use thiserror::Error;

use driver::{DriverStatus, ValveCommand, ValveDriver};
use faults::{FaultCommand, FaultSet};
use geometry::{CylinderPins, PilePoints, Posture};
use hydraulics::Cylinder;
use mechanics::MassModel;
use params::ConfigError;
use sensors::{SensorBank, SensorSample, SensorTruth};
use soil::Soil;
use valve::Valve;

/// Errors of the plant.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlantError {
    /// The parameters are invalid.
    #[error("plant parameters: {0}")]
    Params(#[from] ConfigError),
    /// The initial posture cannot be reached or puts a cylinder outside its stroke.
    #[error("initial posture: {0}")]
    InitialPosture(&'static str),
    /// `step` was called with a non-finite, non-positive or too long period.
    #[error("invalid step period {dt_s} s (must be finite, > 0 and ≤ 1 s)")]
    InvalidStep {
        /// The period given.
        dt_s: f64,
    },
    /// The operator script is invalid.
    #[error(transparent)]
    Script(#[from] operator::ScriptError),
    /// The CAN source addresses are unusable.
    #[error("plant CAN addresses: {0}")]
    Addresses(#[from] sheetpiler_can::AddressError),
    /// The state became non-finite or the mass matrix singular; the step was undone.
    #[error("plant integration failed at t = {time_s} s; the step was undone")]
    Diverged {
        /// Simulated time at the start of the failed step.
        time_s: f64,
    },
}

/// What one period produced.
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    /// Sensor samples due in this period (already faulted; dropped sensors are absent).
    pub samples: Vec<SensorSample>,
    /// Valve driver status, when its report period elapsed and the driver is not stopped.
    pub driver_status: Option<DriverStatus>,
}

/// Energy audit of the plant (for passivity tests).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Energy {
    /// Kinetic energy of the bodies.
    pub kinetic_j: f64,
    /// Gravitational potential energy (relative to y = 0).
    pub potential_j: f64,
    /// Compression energy stored in the cylinder chambers.
    pub hydraulic_j: f64,
    /// Elastic energy of the lateral soil springs.
    pub soil_j: f64,
}

impl Energy {
    /// Sum of all parts.
    pub fn total_j(&self) -> f64 {
        self.kinetic_j + self.potential_j + self.hydraulic_j + self.soil_j
    }
}

/// The dynamic state that a failed step restores.
#[derive(Debug, Clone, PartialEq)]
struct DynState {
    phi: Vector3<f64>,
    phi_dot: Vector3<f64>,
    cylinders: [Cylinder; 3],
    valves: [Valve; 3],
    p_supply_pa: f64,
}

/// The plant.
#[derive(Debug, Clone)]
pub struct Plant {
    params: PlantParams,
    mass: MassModel,
    pins: [CylinderPins; 3],
    state: DynState,
    soil: Soil,
    driver: ValveDriver,
    sensors: SensorBank,
    faults: FaultSet,
    time_s: f64,
    next_status_s: f64,
}

/// Per-function cylinder kinematics at a posture: (piston position, moment arm).
fn cylinder_states(
    pins: &[CylinderPins; 3],
    cyl: &[Cylinder; 3],
    phi: &Vector3<f64>,
) -> [(f64, f64); 3] {
    let angles = [phi.x, phi.y, phi.z];
    let mut out = [(0.0, 0.0); 3];
    for (((o, p), c), a) in out.iter_mut().zip(pins).zip(cyl).zip(angles) {
        let k = p.kinematics(a);
        *o = (c.position_m(k.length_m), k.moment_arm_m);
    }
    out
}

/// Joint end stop: a stiff rotational spring-damper beyond `[lo, hi]` that only pushes back.
/// Returns the torque and its damping coefficient.
fn joint_stop(phi: f64, w: f64, lo: f64, hi: f64, k: f64, c: f64) -> (f64, f64) {
    if phi < lo {
        let t = (-k * (phi - lo) - c * w).max(0.0);
        (t, if t > 0.0 { c } else { 0.0 })
    } else if phi > hi {
        let t = (-k * (phi - hi) - c * w).min(0.0);
        (t, if t < 0.0 { c } else { 0.0 })
    } else {
        (0.0, 0.0)
    }
}

impl Plant {
    /// Builds the plant at its initial posture, at rest, with chamber pressures holding the
    /// static load.
    pub fn new(params: PlantParams) -> Result<Self, PlantError> {
        params.validate()?;
        let p = &params;
        let ini = &p.initial;
        let (phi1, phi2) = geometry::boom_arm_inverse(
            &p.geometry,
            Vector2::new(ini.boom_end_m[0], ini.boom_end_m[1]),
        )
        .ok_or(PlantError::InitialPosture("boom end out of reach"))?;
        let theta = ini.theta_deg.to_radians();
        let phi = Vector3::new(phi1, phi2, theta - phi1 - phi2);
        let mass = MassModel::new(p);
        let pins = [
            CylinderPins::from_params(&p.cylinders.boom),
            CylinderPins::from_params(&p.cylinders.arm),
            CylinderPins::from_params(&p.cylinders.tilt),
        ];
        let mut cylinders = [
            Cylinder::new(&p.cylinders.boom, ini.hold_pressure_pa),
            Cylinder::new(&p.cylinders.arm, ini.hold_pressure_pa),
            Cylinder::new(&p.cylinders.tilt, ini.hold_pressure_pa),
        ];
        let posture = Posture::new(&p.geometry, phi);
        // Static balance: cylinder force F_j with F_j·(dz/dφ_j) = −Q_gravity,j. The less loaded
        // chamber sits at the hold pressure, the other one carries the load.
        let grav = mass.gravity(&posture);
        let kin = cylinder_states(&pins, &cylinders, &phi);
        for ((c, (x, arm)), g) in cylinders.iter_mut().zip(kin).zip([grav.x, grav.y, grav.z]) {
            if !(0.0..=c.stroke_m).contains(&x) {
                return Err(PlantError::InitialPosture(
                    "a cylinder is outside its stroke",
                ));
            }
            if arm.abs() < 1e-3 {
                return Err(PlantError::InitialPosture("a cylinder has no moment arm"));
            }
            let force = -g / arm;
            let hold = ini.hold_pressure_pa;
            if force >= 0.0 {
                c.p_b_pa = hold;
                c.p_a_pa = (force + hold * c.area_b_m2) / c.area_a_m2;
            } else {
                c.p_a_pa = hold;
                c.p_b_pa = (hold * c.area_a_m2 - force) / c.area_b_m2;
            }
            if c.p_a_pa > p.hydraulics.port_relief_pa || c.p_b_pa > p.hydraulics.port_relief_pa {
                return Err(PlantError::InitialPosture(
                    "the static load needs more than the port relief pressure",
                ));
            }
        }
        let [t1, t2, t3] = &p.valve_trim;
        let valves = [
            Valve::with_trim(&p.valves, t1),
            Valve::with_trim(&p.valves, t2),
            Valve::with_trim(&p.valves, t3),
        ];
        let pts = geometry::pile_points(&p.pile, &posture);
        let soil = Soil::new(&p.soil, &p.pile, &pts, ini.vibrator_on);
        let state = DynState {
            phi,
            phi_dot: Vector3::zeros(),
            cylinders,
            valves,
            p_supply_pa: p.hydraulics.pump_compensator_pa,
        };
        let truth = Self::sensor_truth_of(&pins, &state);
        let sensors = SensorBank::new(&p.sensors, p.seed, &truth);
        let driver = ValveDriver::new(p.driver.command_timeout_s, p.driver.max_current_ma);
        Ok(Self {
            next_status_s: p.driver.status_period_s,
            params,
            mass,
            pins,
            state,
            soil,
            driver,
            sensors,
            faults: FaultSet::default(),
            time_s: 0.0,
        })
    }

    /// The parameters the plant was built with.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// Simulated time.
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// Feeds a decoded valve command at the current simulated time; returns whether the
    /// driver obeyed it.
    pub fn command_valves(&mut self, cmd: &ValveCommand) -> bool {
        self.driver.on_command(self.time_s, cmd)
    }

    /// Feeds one section's command (the Axiomatic profile: signed current, enable) at the
    /// current simulated time; returns whether the driver obeyed it.
    pub fn command_section(
        &mut self,
        channel: driver::Channel,
        current_ma: f64,
        enabled: bool,
    ) -> bool {
        self.driver
            .on_channel_command(self.time_s, channel, current_ma, enabled)
    }

    /// The valve driver (for its status between reports).
    pub fn driver(&self) -> &ValveDriver {
        &self.driver
    }

    /// Applies a fault command now; call it before the first `step` to start with a fault.
    pub fn apply_fault(&mut self, cmd: &FaultCommand) {
        self.faults.apply(cmd);
        self.driver.set_stopped(self.faults.driver_stopped);
        for (ch, c) in driver::Channel::ALL.into_iter().zip(self.faults.coils) {
            self.driver.set_coil_fault(ch, c);
        }
        self.soil.set_stiffness_factor(self.faults.soil_factor);
    }

    /// Active faults.
    pub fn faults(&self) -> &FaultSet {
        &self.faults
    }

    /// Switches the vibrator on or off.
    pub fn set_vibrator(&mut self, on: bool) {
        self.soil.set_vibrator(on);
    }

    /// Advances simulated time by exactly `dt_s` (one control period) and returns the sensor
    /// samples and driver status due. On failure the dynamic state (angles, rates, pressures,
    /// spools) is restored to what it was before the call and time does not advance.
    pub fn step(&mut self, dt_s: f64) -> Result<StepReport, PlantError> {
        if !dt_s.is_finite() || dt_s <= 0.0 || dt_s > 1.0 {
            return Err(PlantError::InvalidStep { dt_s });
        }
        self.driver.update(self.time_s);
        let currents = self.driver.output_ma();
        let [c1, c2, c3] = currents;
        let [t1, t2, t3] = &self.params.valve_trim;
        let vp = &self.params.valves;
        let targets = [
            valve::spool_target_trimmed(vp, t1, c1),
            valve::spool_target_trimmed(vp, t2, c2),
            valve::spool_target_trimmed(vp, t3, c3),
        ];
        let ratio = (dt_s / self.params.integration.substep_s).ceil();
        // ratio ≤ 1/1e-6 = 1e6 by validation, so the cast is exact.
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let n = (ratio as u32).max(1);
        let h = dt_s / f64::from(n);
        let saved = self.state.clone();
        for _ in 0..n {
            if !self.substep(h, &targets) {
                self.state = saved;
                return Err(PlantError::Diverged {
                    time_s: self.time_s,
                });
            }
        }
        self.time_s += dt_s;
        // The driver's outputs at the end of the period reflect a timeout that fell due in it.
        self.driver.update(self.time_s);
        let truth = Self::sensor_truth_of(&self.pins, &self.state);
        self.sensors.advance(dt_s, &truth);
        let samples = self.sensors.sample_due(self.time_s, &self.faults);
        let driver_status = if self.time_s + 1e-9 >= self.next_status_s {
            self.next_status_s += self.params.driver.status_period_s;
            if self.next_status_s <= self.time_s {
                self.next_status_s = self.time_s + self.params.driver.status_period_s;
            }
            self.driver.status()
        } else {
            None
        };
        Ok(StepReport {
            samples,
            driver_status,
        })
    }

    /// One sub-step of length `h`; returns `false` if the state became invalid.
    fn substep(&mut self, h: f64, spool_targets: &[f64; 3]) -> bool {
        let p = &self.params;
        let st = &mut self.state;
        let posture = Posture::new(&p.geometry, st.phi);
        let pts = geometry::pile_points(&p.pile, &posture);
        let phi_dot = st.phi_dot;
        let rates = [phi_dot.x, phi_dot.y, phi_dot.z];

        // Generalised forces and their velocity derivative.
        let mut q = self.mass.gravity_and_bias(&posture, &phi_dot);
        let mut damping = Matrix3::zeros();
        let kin = cylinder_states(&self.pins, &st.cylinders, &st.phi);
        let mut joint_force = [0.0; 3];
        let mut joint_damp = [0.0; 3];
        let bp = &p.bodies;
        let angles = [st.phi.x, st.phi.y, st.phi.z];
        for (((((jf, jd), c), (x, arm)), (w, b)), (phi, (lo, hi))) in joint_force
            .iter_mut()
            .zip(joint_damp.iter_mut())
            .zip(&st.cylinders)
            .zip(kin)
            .zip(rates.into_iter().zip(bp.joint_damping_n_m_s_per_rad))
            .zip(
                angles
                    .into_iter()
                    .zip(bp.joint_min_deg.into_iter().zip(bp.joint_max_deg)),
            )
        {
            let v = arm * w;
            let (stop_f, stop_c) = c.end_stop(&p.hydraulics, x, v);
            // Coulomb seal friction, smoothed over the cylinder's velocity scale; its slope
            // near rest is a large damping, which the semi-implicit step below takes
            // implicitly.
            let v0 = c.coulomb_velocity_m_per_s;
            let slide = (v / v0).tanh();
            let coulomb_c = c.coulomb_friction_n / v0 * (1.0 - slide * slide);
            let f = c.pressure_force_n() - c.friction_n_s_per_m * v - c.coulomb_friction_n * slide
                + stop_f;
            let (joint_t, joint_c) = joint_stop(
                phi,
                w,
                lo.to_radians(),
                hi.to_radians(),
                bp.joint_stop_stiffness_n_m_per_rad,
                bp.joint_stop_damping_n_m_s_per_rad,
            );
            *jf = f * arm - b * w + joint_t;
            *jd = (c.friction_n_s_per_m + coulomb_c + stop_c) * arm * arm + b + joint_c;
        }
        q += Vector3::from(joint_force);
        damping += Matrix3::from_diagonal(&Vector3::from(joint_damp));
        let soil = self.soil.load(&posture, &pts, &phi_dot);
        q += soil.force;
        damping += soil.damping;

        // Semi-implicit rate update: (M + h·D)·Δφ̇ = h·Q.
        let a = self.mass.mass_matrix(&posture) + damping * h;
        let Some(chol) = a.cholesky() else {
            return false;
        };
        st.phi_dot += chol.solve(&(q * h));
        st.phi += st.phi_dot * h;

        // Pressures with the new piston speeds.
        let kin = cylinder_states(&self.pins, &st.cylinders, &st.phi);
        let rates = [st.phi_dot.x, st.phi_dot.y, st.phi_dot.z];
        let hp = &p.hydraulics;
        let ps = st.p_supply_pa;
        let mut supply_draw = 0.0;
        let mut supply_g = 0.0;
        for (((c, v), (x, arm)), (w, target)) in st
            .cylinders
            .iter_mut()
            .zip(st.valves.iter_mut())
            .zip(kin)
            .zip(rates.into_iter().zip(spool_targets))
        {
            v.advance_spool(*target, h);
            let f = v.flows(ps, hp.tank_pa, c.p_a_pa, c.p_b_pa);
            supply_draw += f.q_supply_m3_per_s;
            supply_g += f.g_s;
            c.update_pressures(
                hp,
                h,
                x,
                arm * w,
                f.q_a_m3_per_s,
                f.g_a,
                f.q_b_m3_per_s,
                f.g_b,
            );
        }
        let (pump, pump_g) = hydraulics::pump_flow(hp, ps);
        let (relief, relief_g) = hydraulics::relief_flow(
            ps,
            hp.main_relief_pa,
            hp.relief_override_pa,
            hp.relief_rated_flow_m3_per_s,
            hp.relief_smoothing_pa,
        );
        st.p_supply_pa = hydraulics::implicit_step(
            ps,
            h * hp.bulk_modulus_pa / hp.supply_volume_m3,
            pump - supply_draw - relief,
            pump_g + supply_g + relief_g,
            hp.cavitation_pa,
        );

        let posture = Posture::new(&p.geometry, st.phi);
        self.soil
            .update_hole(&geometry::pile_points(&p.pile, &posture));

        st.phi
            .iter()
            .chain(st.phi_dot.iter())
            .all(|v| v.is_finite())
            && st
                .cylinders
                .iter()
                .all(|c| c.p_a_pa.is_finite() && c.p_b_pa.is_finite())
            && st.p_supply_pa.is_finite()
    }

    fn sensor_truth_of(pins: &[CylinderPins; 3], st: &DynState) -> SensorTruth {
        let kin = cylinder_states(pins, &st.cylinders, &st.phi);
        let rates = [st.phi_dot.x, st.phi_dot.y, st.phi_dot.z];
        let a1 = st.phi.x;
        let a2 = a1 + st.phi.y;
        let a3 = a2 + st.phi.z;
        SensorTruth {
            pitch_deg: [a1.to_degrees(), a2.to_degrees(), a3.to_degrees()].into(),
            stroke_m: kin.map(|(x, _)| x).into(),
            speed_m_per_s: [
                kin[0].1 * rates[0],
                kin[1].1 * rates[1],
                kin[2].1 * rates[2],
            ]
            .into(),
        }
    }

    /// Pile clamp, tip and axis now.
    pub fn pile_points(&self) -> PilePoints {
        let posture = Posture::new(&self.params.geometry, self.state.phi);
        geometry::pile_points(&self.params.pile, &posture)
    }

    /// The true state now (for the CSV trace and for tests that judge by the truth).
    pub fn truth(&self) -> TraceRecord {
        let st = &self.state;
        let posture = Posture::new(&self.params.geometry, st.phi);
        let pts = geometry::pile_points(&self.params.pile, &posture);
        let kin = cylinder_states(&self.pins, &st.cylinders, &st.phi);
        TraceRecord {
            time_s: self.time_s,
            phi_rad: [st.phi.x, st.phi.y, st.phi.z].into(),
            phi_dot_rad_per_s: [st.phi_dot.x, st.phi_dot.y, st.phi_dot.z].into(),
            theta_rad: posture.theta_rad(),
            cylinder_m: kin.map(|(x, _)| x).into(),
            p_cap_pa: PerJoint::from(st.cylinders.each_ref()).map(|c| c.p_a_pa),
            p_rod_pa: PerJoint::from(st.cylinders.each_ref()).map(|c| c.p_b_pa),
            p_supply_pa: st.p_supply_pa,
            p_m: [posture.p_m.x, posture.p_m.y],
            tip_m: [pts.tip_m.x, pts.tip_m.y],
            depth_m: self.soil.depth_m(&pts),
            valve_current_ma: self.driver.output_ma().into(),
            spool: PerJoint::from(st.valves.each_ref()).map(Valve::spool),
            grip_m: [pts.clamp_m.x, pts.clamp_m.y],
        }
    }

    /// Sensor truth now (what ideal sensors would read).
    pub fn sensor_truth(&self) -> SensorTruth {
        Self::sensor_truth_of(&self.pins, &self.state)
    }

    /// Energy stored in the plant now (supply node excluded: it is the power source).
    pub fn energy(&self) -> Energy {
        let st = &self.state;
        let posture = Posture::new(&self.params.geometry, st.phi);
        let pts = geometry::pile_points(&self.params.pile, &posture);
        let kin = cylinder_states(&self.pins, &st.cylinders, &st.phi);
        let hydraulic_j = st
            .cylinders
            .iter()
            .zip(kin)
            .map(|(c, (x, _))| c.energy_j(&self.params.hydraulics, x))
            .sum();
        Energy {
            kinetic_j: self.mass.kinetic_energy_j(&posture, &st.phi_dot),
            potential_j: self.mass.potential_energy_j(&posture),
            hydraulic_j,
            soil_j: self.soil.elastic_energy_j(&pts),
        }
    }

    /// Axial and net lateral soil force now (resisting penetration positive).
    pub fn soil_forces_n(&self) -> (f64, f64) {
        let posture = Posture::new(&self.params.geometry, self.state.phi);
        let pts = geometry::pile_points(&self.params.pile, &posture);
        let l = self.soil.load(&posture, &pts, &self.state.phi_dot);
        (l.axial_n, l.lateral_n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn initial_state_matches_the_brief() {
        let plant = Plant::new(PlantParams::default()).unwrap();
        let t = plant.truth();
        assert!((t.p_m[0] - 5.5).abs() < 1e-9 && (t.p_m[1] - 2.5).abs() < 1e-9);
        assert!((t.theta_rad.to_degrees() - 1.5).abs() < 1e-9);
        // Tip just pitched into the ground: about 0.3 m embedded.
        assert!((t.depth_m - 0.3).abs() < 0.01, "{}", t.depth_m);
        for (x, c) in t.cylinder_m.iter().zip([1.58, 1.52, 1.07]) {
            assert!(*x > 0.05 && *x < c - 0.05, "{x}");
        }
    }

    #[test]
    fn rejects_bad_periods() {
        let mut plant = Plant::new(PlantParams::default()).unwrap();
        for dt in [0.0, -0.01, f64::NAN, f64::INFINITY, 2.0] {
            assert!(matches!(
                plant.step(dt),
                Err(PlantError::InvalidStep { .. })
            ));
        }
        assert_eq!(plant.time_s().to_bits(), 0.0_f64.to_bits());
    }
}
