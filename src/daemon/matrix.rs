//! The robustness matrix: the daemon (or a baseline) on many seeded plant variants that its
//! configuration never sees, judged on the plant's true state.
//!
//! - [`Case`]: one variant ([`crate::plant::variants::Variant`]), one law, one noise seed;
//!   [`prepare`] turns it into the daemon configuration (the nominal one plus what the
//!   operator sets: θd, feed rate, stroke length), the plant parameters and a
//!   [`StrokeOperator`] who holds the lever until the stroke is done, with a time limit.
//! - [`run_case`]: one lock-step run ([`super::simulate::run_lockstep_with`], the daemon's
//!   real loop on the in-memory bus), or the manual-operator model
//!   ([`crate::plant::human`]) for [`Law::Manual`]; [`Metrics`] from the true trace.
//! - [`run_cases`]: many cases on all cores; [`Stats`]: percentiles and pass rates;
//!   [`run`]: `sheetpilerd matrix` (prints, writes `matrix.csv` and `matrix.svg`).
//!
//! The stroke window is the daemon's feeding time: from the first cycle it drives with the
//! lever held (Feed with ḋ ≠ 0, or SemiAuto) to the last one; the line is the one through
//! the grip point at the start of that window along E_d (as `simulate` judges it). A case
//! passes when it fed the whole stroke and met the README's bounds (20 mm / RMS 5 mm,
//! 0.15° / RMS 0.05°). A stall is a case that did not feed the whole stroke; its reason
//! is what the daemon said on the bus (fault, reachability, mode); a stall with nothing on
//! the bus is *silent*.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use super::DaemonError;
use super::config::DaemonConfig;
use super::simulate::{
    self, LATERAL_MAX_M, LATERAL_RMS_M, ORIENTATION_MAX_RAD, ORIENTATION_RMS_RAD,
};
use crate::can::{self, DaemonMode, Message, ReachStatus};
use crate::core::config::PressureFeedbackConfig;
use crate::core::supervisor::EngageMode;
use crate::plant::human::{self, HumanParams, HumanTask};
use crate::plant::variants::{Variant, boom_rates_per_feed};
use crate::plant::{Operator, PlantParams, StrokeOperator, TraceRecord};

/// A control law (or operator) under test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Law {
    /// The daemon as configured (assisted mode, feed-forward on): ours.
    Ours,
    /// The paper's PID-only angular-space law (assisted mode): fixed PID gains, none of
    /// ours beyond them (feed-forward off, the tilt's integral gain while feeding as in
    /// Align). It shares the loops' gains, the line capture and the settled start.
    Pid,
    /// The paper's actuator-space semi-automatic law with a scripted boom lever.
    SemiAuto,
    /// A person on the three levers, no daemon ([`crate::plant::human`]).
    Manual,
    /// Ours with each valve's start currents configured as the variant's true ones, per
    /// direction: what a perfect start-current identification would give (issue 11).
    OursTrueDeadband,
    /// [`Law::OursTrueDeadband`] with each valve's true rated flow per direction too (the
    /// variant's flow scale on the data sheet's): a perfect identification of the whole
    /// valve law, the upper bound of applying the flow gains.
    OursTrueValves,
    /// Ours with each valve's start currents and flow gains per direction as commissioning's
    /// valve identification finds them on the variant before the stroke
    /// ([`super::commission`]), through the calibration overlay; the data sheet's where it
    /// fails, which the log says.
    OursIdentified,
    /// Ours with the pressure feedback on at its measured gains
    /// ([`PressureFeedbackConfig::measured`]; a configuration that has its own gains keeps
    /// them): a machine with the boom's and arm's chamber pressure transmitters.
    OursPressure,
}

impl Law {
    /// All laws, in report order.
    pub const ALL: [Law; 8] = [
        Law::Ours,
        Law::Pid,
        Law::SemiAuto,
        Law::Manual,
        Law::OursTrueDeadband,
        Law::OursTrueValves,
        Law::OursIdentified,
        Law::OursPressure,
    ];

    /// Name on the command line and in the CSV.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Ours => "ours",
            Self::Pid => "pid",
            Self::SemiAuto => "semiauto",
            Self::Manual => "manual",
            Self::OursTrueDeadband => "ours-true-db",
            Self::OursTrueValves => "ours-true-valves",
            Self::OursIdentified => "ours-identified",
            Self::OursPressure => "ours-pressure",
        }
    }
}

impl std::str::FromStr for Law {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|l| l.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!(
                    "unknown law `{s}` (ours, pid, semiauto, manual, ours-true-db, ours-true-valves, ours-identified, ours-pressure)"
                )
            })
    }
}

/// One case: a variant, a law and the seed of the sensor noise (and of the person).
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// The plant variant and operating point.
    pub variant: Variant,
    /// The law.
    pub law: Law,
    /// Noise seed.
    pub noise_seed: u64,
}

impl Case {
    /// The `sheetpilerd simulate` flags that rerun this case.
    #[must_use]
    pub fn flags(&self) -> String {
        format!(
            "{} --law {} --seed {}",
            self.variant.flags(),
            self.law.name(),
            self.noise_seed
        )
    }
}

/// Engagement at 1 s, lever at 8 s (the default script's times).
const PUSH_AT_S: f64 = 8.0;
/// Time the operator allows for alignment before the lever push counts.
const ALIGN_ALLOWANCE_S: f64 = 15.0;
/// The operator gives up after this multiple of the stroke's nominal duration.
const TIME_FACTOR: f64 = 2.5;

/// Everything a daemon run of a case needs.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// Daemon configuration: nominal, plus θd, the stroke limit and the law's switches.
    pub config: DaemonConfig,
    /// The variant's plant.
    pub params: PlantParams,
    /// The operator.
    pub operator: StrokeOperator,
    /// Longest simulated time.
    pub duration_s: f64,
}

/// Sets each valve of `config` to the plant's true start currents per direction (and, with
/// `flows`, its true rated flows): a perfect valve identification, the upper bound that
/// `ours-true-db` and `ours-true-valves` measure.
pub fn configure_true_valves(config: &mut DaemonConfig, params: &PlantParams, flows: bool) {
    let v = &mut config.controller.valves;
    for (k, valve) in [&mut v.boom, &mut v.arm, &mut v.tilt]
        .into_iter()
        .enumerate()
    {
        if let Some([extend, retract]) = params.deadbands_ma(k) {
            valve.deadband_ma = extend;
            valve.deadband_retract_ma = Some(retract);
        }
        if flows && let Some([extend, retract]) = params.rated_flows_l_per_min(k) {
            valve.q_nom_l_per_min = extend;
            valve.q_nom_retract_l_per_min = Some(retract);
        }
    }
}

/// Our dither off: the paper's laws are measured without our additions.
fn without_dither(config: &mut DaemonConfig) {
    let v = &mut config.controller.valves;
    for valve in [&mut v.boom, &mut v.arm, &mut v.tilt] {
        valve.dither_fraction = 0.0;
    }
}

/// Turns a case into configuration, plant and operator. The daemon's configuration is
/// `base` with only what an operator sets changed: θd, the stroke limit (stroke + 0.5 m),
/// the engage mode and feed-forward switch of the law.
///
/// # Errors
/// An unusable variant (unreachable start, invalid parameters) as [`DaemonError::Check`].
pub fn prepare(case: &Case, base: &DaemonConfig) -> Result<Prepared, DaemonError> {
    let v = &case.variant;
    let pt = v.point;
    let mut params = v
        .plant_params(case.noise_seed)
        .map_err(|e| DaemonError::Check(format!("variant {}: {e}", v.seed)))?;
    // The variant varies the machine, not its valve driver's protocol: the driver speaks
    // what the daemon's config says it has (else every command would be refused).
    params.driver.profile = base.bus.valve_driver_profile;
    params.driver.integrity = base.bus.valve_integrity;
    let mut config = base.clone();
    config.operator.line_angle_deg = pt.theta_d_deg;
    config.controller.feed.max_stroke_m =
        config.controller.feed.max_stroke_m.max(pt.stroke_m + 0.5);
    apply_law(&mut config, case.law);
    if matches!(case.law, Law::OursTrueDeadband | Law::OursTrueValves) {
        configure_true_valves(&mut config, &params, case.law == Law::OursTrueValves);
    }
    if case.law == Law::OursIdentified {
        let fits = super::commission::identify_machine(base, v, case.noise_seed)?;
        for (name, pair) in [
            ("boom", &fits.boom),
            ("arm", &fits.arm),
            ("tilt", &fits.piler),
        ] {
            for e in pair.iter().filter_map(|r| r.as_ref().err()) {
                tracing::warn!(variant = v.seed, valve = name, error = %e, "valve identification failed: that direction keeps the data sheet's dead band");
            }
        }
        // The daemon's own path: the overlay commissioning writes, applied as it loads one.
        let overlay = super::overlay::CalibrationOverlay::from_fits(
            super::overlay::MachineIdentity::of(&config),
            format!("matrix variant {}", v.seed),
            String::new(),
            &fits,
        );
        overlay
            .apply(Path::new("(identified on the variant)"), &mut config)
            .map_err(|e| DaemonError::Check(format!("variant {}: {e}", v.seed)))?;
    }
    let rate_m_per_s = pt.feed_rate_m_per_min / 60.0;
    let sup = &config.supervisor;
    let dz = sup.lever_dead_zone;
    let lever_pct = |u: f64| ((dz + (1.0 - dz) * u.abs().min(1.0)) * 100.0).copysign(u);
    let (feed_pct, boom_pct) = match case.law {
        Law::SemiAuto => (0.0, lever_pct(semi_auto_lever(&config, v, rate_m_per_s))),
        _ => (
            lever_pct(rate_m_per_s / sup.feed_rate_max_m_per_s.max(1e-6)),
            0.0,
        ),
    };
    let limit_s = time_limit_s(pt.stroke_m, rate_m_per_s);
    let operator = StrokeOperator::new(
        pt.stroke_m,
        pt.theta_d_deg.to_radians(),
        feed_pct,
        boom_pct,
        limit_s,
    );
    Ok(Prepared {
        config,
        params,
        duration_s: limit_s + 3.0,
        operator,
    })
}

/// When the operator gives up on a stroke of `stroke_m` at `rate_m_per_s`.
fn time_limit_s(stroke_m: f64, rate_m_per_s: f64) -> f64 {
    PUSH_AT_S + ALIGN_ALLOWANCE_S + TIME_FACTOR * stroke_m / rate_m_per_s.max(1e-3)
}

/// The law's switches on a configuration (one place, so the baselines stay what they are).
/// The semi-automatic law has no pressure feedback either way (it acts in the angular law).
pub fn apply_law(config: &mut DaemonConfig, law: Law) {
    match law {
        Law::Ours
        | Law::Manual
        | Law::OursTrueDeadband
        | Law::OursTrueValves
        | Law::OursIdentified => {}
        Law::Pid => {
            // The paper's PID-only law: no feed-forward, none of our additions.
            config.controller.feed_forward.enabled = false;
            config.controller.pid.angular.tilt_ki_feeding_per_s = None;
            config.controller.pressure_feedback = PressureFeedbackConfig::default();
            without_dither(config);
        }
        Law::OursPressure => {
            if !config.controller.pressure_feedback.is_on() {
                config.controller.pressure_feedback = PressureFeedbackConfig::measured();
            }
        }
        Law::SemiAuto => {
            // The paper's semi-automatic law, without our dither.
            config.supervisor.default_mode = EngageMode::SemiAuto;
            without_dither(config);
        }
    }
}

/// The scripted boom lever of the semi-automatic law: the constant deflection (−1…1, +1
/// raises the boom) that moves P along the line at `rate_m_per_s` at the start of the
/// stroke on the nominal machine (the operator knows the machine, not the variant).
fn semi_auto_lever(config: &DaemonConfig, v: &Variant, rate_m_per_s: f64) -> f64 {
    let nominal = PlantParams::default();
    let Some((dphi1_dd, dz_dd)) = boom_rates_per_feed(&nominal, &v.point) else {
        return 0.0;
    };
    let c = &nominal.cylinders.boom;
    // Piston speed at the feed rate, and the flow it needs on the inflow side.
    let speed = dz_dd * rate_m_per_s;
    let cap = std::f64::consts::FRAC_PI_4 * c.bore_m * c.bore_m;
    let area = if speed >= 0.0 {
        cap
    } else {
        cap - std::f64::consts::FRAC_PI_4 * c.rod_m * c.rod_m
    } * f64::from(c.count);
    let spool = area * speed.abs() / nominal.valves.nominal_flow_m3_per_s;
    let gain = config.controller.semi_auto.boom_lever_gain.max(1e-6);
    // +lever raises the boom (φ1).
    (spool / gain).min(1.0).copysign(dphi1_dd)
}

/// What a case measured, on the plant's true state.
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    /// Largest lateral deviation of the grip point from the line in the stroke, m (NaN when
    /// nothing was fed, as for the other tracking figures).
    pub lateral_max_m: f64,
    /// RMS lateral deviation, m.
    pub lateral_rms_m: f64,
    /// Largest |θ − θd|, rad.
    pub orientation_max_rad: f64,
    /// RMS of θ − θd, rad.
    pub orientation_rms_rad: f64,
    /// Length fed along the line, m.
    pub fed_m: f64,
    /// Length commanded, m.
    pub stroke_m: f64,
    /// Achieved mean feed rate over the stroke / commanded rate.
    pub rate_ratio: f64,
    /// Lever push to the first feeding cycle, s (NaN if it never fed).
    pub start_delay_s: f64,
    /// The stroke was fed in full (within 2 cm).
    pub completed: bool,
    /// Why it stopped short ("" when completed).
    pub stall_reason: String,
    /// Stopped short with nothing on the bus saying why.
    pub silent: bool,
    /// A case with a boulder whose toe reached it: whether the boom's rod side (pushing down)
    /// stood at the pump's limit there (the compensator's regulation band): the boom pushed as
    /// hard as it can (the plant's truth, which the daemon does not see; what the arm and tilt
    /// could still add along the pile is not judged). None without a boulder, or short of it.
    pub boulder_thrust_limited: Option<bool>,
}

impl Metrics {
    /// Fed the whole stroke and met every bound.
    #[must_use]
    pub fn pass(&self) -> bool {
        self.completed && self.within_bounds()
    }

    /// Met the four tracking bounds (whatever was fed).
    #[must_use]
    pub fn within_bounds(&self) -> bool {
        self.lateral_max_m <= LATERAL_MAX_M
            && self.lateral_rms_m <= LATERAL_RMS_M
            && self.orientation_max_rad <= ORIENTATION_MAX_RAD
            && self.orientation_rms_rad <= ORIENTATION_RMS_RAD
    }

    /// How bad a case is: a stall counts above any tracking figure; otherwise the worst
    /// ratio of a figure to its bound.
    #[must_use]
    pub fn badness(&self) -> f64 {
        let r = (self.lateral_max_m / LATERAL_MAX_M)
            .max(self.lateral_rms_m / LATERAL_RMS_M)
            .max(self.orientation_max_rad / ORIENTATION_MAX_RAD)
            .max(self.orientation_rms_rad / ORIENTATION_RMS_RAD);
        let r = if r.is_finite() { r } else { 0.0 };
        if self.completed { r } else { 1e3 + r }
    }

    /// One line for the console.
    #[must_use]
    pub fn line(&self) -> String {
        let mut s = format!(
            "lateral {:.1} mm / RMS {:.2} mm, orientation {:.3}° / RMS {:.3}°, fed {:.2}/{:.1} m at {:.0} % of the rate",
            self.lateral_max_m * 1e3,
            self.lateral_rms_m * 1e3,
            self.orientation_max_rad.to_degrees(),
            self.orientation_rms_rad.to_degrees(),
            self.fed_m,
            self.stroke_m,
            self.rate_ratio * 100.0
        );
        if !self.completed {
            let _ = write!(
                s,
                "; stalled: {}{}",
                self.stall_reason,
                if self.silent { " (silent)" } else { "" }
            );
        }
        s
    }
}

/// The result of one case.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Its metrics (an error message if the run failed).
    pub metrics: Result<Metrics, String>,
}

/// The daemon's status at one instant, from its DaemonStatus frames.
#[derive(Debug, Clone, Copy)]
struct Status {
    mode: DaemonMode,
    rate_mm_per_s: f64,
    fault: u8,
    reach: ReachStatus,
    lever_held: bool,
    /// The feed-withheld reason DaemonDiag last carried.
    withheld: can::FeedWithheldReason,
}

/// Runs one case; the trace comes back for plotting.
///
/// # Errors
/// A failed run (plant diverged, bad variant).
pub fn run_case(
    case: &Case,
    base: &DaemonConfig,
) -> Result<
    (
        Metrics,
        Vec<TraceRecord>,
        Option<simulate::SimulationResult>,
    ),
    DaemonError,
> {
    let pt = case.variant.point;
    let theta_d = pt.theta_d_deg.to_radians();
    let rate = pt.feed_rate_m_per_min / 60.0;
    if case.law == Law::Manual {
        let params = case
            .variant
            .plant_params(case.noise_seed)
            .map_err(|e| DaemonError::Check(format!("variant {}: {e}", case.variant.seed)))?;
        let task = HumanTask {
            stroke_m: pt.stroke_m,
            theta_d_rad: theta_d,
            feed_rate_m_per_s: rate,
            time_limit_s: time_limit_s(pt.stroke_m, rate),
        };
        let person = HumanParams::generate(case.noise_seed);
        let pump_limit_pa = pump_limit_pa(&params);
        let run = human::run(params, &person, &task, case.noise_seed)
            .map_err(|e| DaemonError::Check(format!("manual run: {e}")))?;
        let window = run
            .feed_start_s
            .map(|s| (s, run.feed_end_s.unwrap_or(f64::MAX)));
        let mut m = measure(&run.trace, window, None, theta_d, pt.stroke_m, rate);
        if !m.completed {
            m.stall_reason = if run.feed_start_s.is_none() {
                "never level".into()
            } else {
                "time limit".into()
            };
        }
        m.start_delay_s = run.feed_start_s.map_or(f64::NAN, |s| s - PUSH_AT_S);
        m.boulder_thrust_limited = boulder_thrust_limited(&case.variant, &run.trace, pump_limit_pa);
        return Ok((m, run.trace, None));
    }
    let prepared = prepare(case, base)?;
    let pump_limit_pa = pump_limit_pa(&prepared.params);
    let result = simulate::run_lockstep_with(
        prepared.config.clone(),
        prepared.params,
        Operator::Stroke(prepared.operator),
        prepared.duration_s,
    )?;
    let addresses = prepared.config.addresses;
    // Status timeline (time µs → status) with the lever as the joystick frames carried it.
    let mut statuses: Vec<(f64, Status)> = Vec::new();
    let mut lever_held = false;
    let mut withheld = can::FeedWithheldReason::None;
    for (t_us, frame) in &result.frames {
        match can::decode(frame, &addresses) {
            Ok(Message::Joystick(j)) => lever_held = !(j.feed_neutral && j.boom_neutral),
            Ok(Message::DaemonDiag(d)) => withheld = d.feed_withheld,
            Ok(Message::DaemonStatus(s)) => {
                #[allow(clippy::cast_precision_loss)]
                let t = *t_us as f64 * 1e-6;
                statuses.push((
                    t,
                    Status {
                        mode: s.mode,
                        rate_mm_per_s: s.feed_rate_mm_per_s,
                        fault: s.active_fault,
                        reach: s.reach_status,
                        lever_held,
                        withheld,
                    },
                ));
            }
            _ => {}
        }
    }
    let driving = |s: &Status| {
        s.lever_held
            && (super::mode::feeds_on_bus(s.mode, s.rate_mm_per_s)
                || s.mode == DaemonMode::SemiAuto)
    };
    let first = statuses.iter().find(|(_, s)| driving(s)).map(|(t, _)| *t);
    let last = statuses
        .iter()
        .rev()
        .find(|(_, s)| driving(s))
        .map(|(t, _)| *t);
    let window = first.zip(last);
    // The stroke operator counts the stroke from where the grip point was when the lever was
    // pushed (it watches the pile, not the daemon): so does the judge, or a pile that sank
    // while the daemon aligned would be a stroke the operator ended and the judge called a
    // silent stall (variant 126 at 413074c).
    let mut m = measure(
        &result.trace,
        window,
        Some(PUSH_AT_S),
        theta_d,
        pt.stroke_m,
        rate,
    );
    m.start_delay_s = first.map_or(f64::NAN, |t| t - PUSH_AT_S);
    m.boulder_thrust_limited = boulder_thrust_limited(&case.variant, &result.trace, pump_limit_pa);
    if !m.completed {
        let mut held: Vec<&Status> = statuses
            .iter()
            .filter(|(t, s)| s.lever_held && *t >= PUSH_AT_S)
            .map(|(_, s)| s)
            .collect();
        if held.is_empty() {
            // The operator never pushed (a fault before the push): the whole run says why.
            held = statuses.iter().map(|(_, s)| s).collect();
        }
        let (reason, said) = stall_verdict(&held);
        m.stall_reason = if first.is_none() {
            format!("never fed: {reason}")
        } else {
            reason
        };
        m.silent = !said;
    }
    let trace = result.trace.clone();
    Ok((m, trace, Some(result)))
}

/// The pressure from which the plant's pump gives no more flow (the bottom of the
/// compensator's regulation band), Pa.
fn pump_limit_pa(params: &PlantParams) -> f64 {
    let h = &params.hydraulics;
    h.pump_compensator_pa - h.pump_regulation_band_pa
}

/// For a `variant` with a boulder: whether the boom pushed down at the pump's limit
/// `pump_limit_pa` (its rod side, which lowers the boom) while the
/// toe was in the boulder; None without a boulder or if the toe never reached it.
fn boulder_thrust_limited(
    variant: &Variant,
    trace: &[TraceRecord],
    pump_limit_pa: f64,
) -> Option<bool> {
    let depth_m = variant.boulder?.depth_m;
    let mut inside = trace.iter().filter(|r| r.depth_m >= depth_m).peekable();
    inside.peek()?;
    Some(inside.any(|r| r.p_rod_pa.boom >= pump_limit_pa))
}

/// Why an unfinished stroke stopped, from the status timeline the operator held the lever
/// through, and whether the bus said so (a fault, a reach finding, or a feed-withheld reason in
/// DaemonDiag): `(reason, said)`. A stop the bus did not explain is a silent stall.
fn stall_verdict(held: &[&Status]) -> (String, bool) {
    let fault = held
        .iter()
        .find(|s| s.fault != 0)
        .and_then(|s| crate::core::fault::Fault::from_code(s.fault));
    let reach = held
        .iter()
        .rev()
        .find(|s| s.reach != ReachStatus::Ok)
        .map(|s| s.reach);
    let end = held.last().copied();
    match (fault, reach, end) {
        // A withheld feed's fault carries the reason it was withheld for (refusal, not
        // aligned, ...): the last one DaemonDiag gave before the fault.
        (Some(f @ crate::core::fault::Fault::FeedWithheld), _, _) => {
            let why = held
                .iter()
                .take_while(|s| s.fault == 0)
                .filter(|s| s.withheld != can::FeedWithheldReason::None)
                .last()
                .map(|s| s.withheld);
            match why {
                Some(w) => (format!("fault {} ({w:?})", f.name()), true),
                None => (format!("fault {}", f.name()), true),
            }
        }
        (Some(f), _, _) => (format!("fault {}", f.name()), true),
        (None, Some(r), _) => (format!("reach {r:?}"), true),
        // "Stroke complete" on a stroke the pile was not fed through: the setpoint reached
        // the end and the pile stayed short of it. The bus gave a reason, but not the true
        // one (the operator reads "done"): counted with the silent stalls.
        (None, None, Some(s))
            if s.mode == DaemonMode::Feed
                && s.rate_mm_per_s == 0.0
                && s.withheld == can::FeedWithheldReason::StrokeComplete =>
        {
            (
                "stroke complete by the setpoint, the pile short of it".to_string(),
                false,
            )
        }
        // A feed withheld with its reason in DaemonDiag was said on the bus (the operator's
        // display shows it): the stroke ran out of time, it did not stall silently.
        (None, None, Some(s))
            if s.mode == DaemonMode::Feed
                && s.rate_mm_per_s == 0.0
                && s.withheld != can::FeedWithheldReason::None =>
        {
            (
                format!("feed withheld: {:?} (time limit)", s.withheld),
                true,
            )
        }
        (None, None, Some(s)) => (
            match s.mode {
                DaemonMode::Align => "not aligned (Align)".to_string(),
                DaemonMode::Feed if s.rate_mm_per_s == 0.0 => {
                    "feed withheld (Feed, ḋ = 0)".to_string()
                }
                DaemonMode::Feed | DaemonMode::SemiAuto => "too slow (time limit)".to_string(),
                other => format!("mode {other:?}"),
            },
            false,
        ),
        (None, None, None) => ("lever never held".to_string(), false),
    }
}

/// The figures of a trace over the stroke window `(start, end)` (s): the tracking from the
/// grip point at the window's start, the distance fed from the grip point at `along_from_s`
/// (the operator's reference: the lever's push) or else at the window's start.
fn measure(
    trace: &[TraceRecord],
    window: Option<(f64, f64)>,
    along_from_s: Option<f64>,
    theta_d: f64,
    stroke_m: f64,
    rate_m_per_s: f64,
) -> Metrics {
    let e_d = (theta_d.sin(), -theta_d.cos());
    let d_d = (theta_d.cos(), theta_d.sin());
    let mut m = Metrics {
        lateral_max_m: 0.0,
        lateral_rms_m: 0.0,
        orientation_max_rad: 0.0,
        orientation_rms_rad: 0.0,
        fed_m: 0.0,
        stroke_m,
        rate_ratio: 0.0,
        start_delay_s: f64::NAN,
        completed: false,
        stall_reason: String::new(),
        silent: false,
        boulder_thrust_limited: None,
    };
    let Some((a, b)) = window else {
        // Nothing was fed: no tracking figures (they count as missed bounds).
        m.lateral_max_m = f64::NAN;
        m.lateral_rms_m = f64::NAN;
        m.orientation_max_rad = f64::NAN;
        m.orientation_rms_rad = f64::NAN;
        m.stall_reason = "never fed".into();
        return m;
    };
    let (mut n, mut lat2, mut ori2) = (0.0_f64, 0.0_f64, 0.0_f64);
    let mut g0: Option<[f64; 2]> = None;
    let origin = along_from_s.and_then(|t0| {
        trace
            .iter()
            .find(|r| r.time_s >= t0 - 1e-9)
            .map(|r| r.grip_m)
    });
    let mut t_reached: Option<f64> = None;
    let mut t_last = a;
    for r in trace
        .iter()
        .filter(|r| r.time_s >= a - 1e-9 && r.time_s <= b + 1e-9)
    {
        let g = *g0.get_or_insert(r.grip_m);
        let dx = [r.grip_m[0] - g[0], r.grip_m[1] - g[1]];
        let lateral = dx[0] * d_d.0 + dx[1] * d_d.1;
        let o = origin.unwrap_or(g);
        let along = (r.grip_m[0] - o[0]) * e_d.0 + (r.grip_m[1] - o[1]) * e_d.1;
        let ori = crate::core::geometry::wrap_angle_rad(r.theta_rad - theta_d);
        m.lateral_max_m = m.lateral_max_m.max(lateral.abs());
        m.orientation_max_rad = m.orientation_max_rad.max(ori.abs());
        m.fed_m = m.fed_m.max(along);
        if t_reached.is_none() && along >= stroke_m - 0.02 {
            t_reached = Some(r.time_s);
        }
        lat2 += lateral * lateral;
        ori2 += ori * ori;
        n += 1.0;
        t_last = r.time_s;
    }
    if n > 0.0 {
        m.lateral_rms_m = (lat2 / n).sqrt();
        m.orientation_rms_rad = (ori2 / n).sqrt();
    }
    m.completed = m.fed_m >= stroke_m - 0.02;
    let duration = t_reached.unwrap_or(t_last) - a;
    if duration > 0.0 && rate_m_per_s > 0.0 {
        m.rate_ratio = (m.fed_m / duration) / rate_m_per_s;
    }
    m
}

/// Runs `cases` on `threads` threads (all cores when 0); results in case order.
#[must_use]
pub fn run_cases(
    cases: &[Case],
    base: &DaemonConfig,
    threads: usize,
    progress: bool,
) -> Vec<CaseResult> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
    } else {
        threads
    };
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<CaseResult>>> = Mutex::new(vec![None; cases.len()]);
    std::thread::scope(|scope| {
        for _ in 0..threads.min(cases.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(case) = cases.get(i) else { break };
                    let metrics = run_case(case, base)
                        .map(|(m, _, _)| m)
                        .map_err(|e| e.to_string());
                    if let Ok(mut r) = results.lock()
                        && let Some(slot) = r.get_mut(i)
                    {
                        *slot = Some(CaseResult {
                            case: case.clone(),
                            metrics,
                        });
                    }
                    let k = done.fetch_add(1, Ordering::Relaxed) + 1;
                    if progress && (k.is_multiple_of(25) || k == cases.len()) {
                        eprintln!("  {k}/{} cases", cases.len());
                    }
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

/// Median, p90 and worst of one figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// 90th percentile (10th for figures where less is worse).
    pub p90: f64,
    /// Worst.
    pub worst: f64,
}

/// Nearest-rank percentile of sorted values.
fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    #[allow(
        clippy::cast_precision_loss,
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss
    )]
    let i = ((q * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len()) - 1;
    sorted.get(i).copied().unwrap_or(f64::NAN)
}

fn spread(mut v: Vec<f64>, more_is_worse: bool) -> Spread {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    if more_is_worse {
        Spread {
            median: percentile(&v, 0.5),
            p90: percentile(&v, 0.9),
            worst: v.last().copied().unwrap_or(f64::NAN),
        }
    } else {
        Spread {
            median: percentile(&v, 0.5),
            p90: percentile(&v, 0.1),
            worst: v.first().copied().unwrap_or(f64::NAN),
        }
    }
}

/// The distribution of one law's results.
#[derive(Debug, Clone)]
pub struct Stats {
    /// The law.
    pub law: Law,
    /// Cases run (failed runs included).
    pub cases: usize,
    /// Runs that failed (plant diverged).
    pub errors: usize,
    /// Cases that fed at all (the tracking figures are over these).
    pub measured: usize,
    /// Lateral max, m.
    pub lateral_max: Spread,
    /// Lateral RMS, m.
    pub lateral_rms: Spread,
    /// Orientation max, rad.
    pub orientation_max: Spread,
    /// Orientation RMS, rad.
    pub orientation_rms: Spread,
    /// Achieved / commanded rate.
    pub rate_ratio: Spread,
    /// Fed the whole stroke.
    pub completed: usize,
    /// Fed the whole stroke within every bound.
    pub passed: usize,
    /// Within each bound: lateral max, lateral RMS, orientation max, orientation RMS.
    pub within: [usize; 4],
    /// Stalls with nothing on the bus.
    pub silent: usize,
    /// Stall reasons and their counts, most frequent first.
    pub reasons: Vec<(String, usize)>,
    /// Cases with a boulder, those whose toe reached it, and of those the ones where the boom
    /// pushed at the pump's limit in it (`Metrics::boulder_thrust_limited`).
    pub boulders: [usize; 3],
}

impl Stats {
    /// The statistics of `results` for `law`.
    #[must_use]
    pub fn of(results: &[CaseResult], law: Law) -> Self {
        let rs: Vec<&CaseResult> = results.iter().filter(|r| r.case.law == law).collect();
        let ok: Vec<&Metrics> = rs.iter().filter_map(|r| r.metrics.as_ref().ok()).collect();
        let get = |f: fn(&Metrics) -> f64| ok.iter().map(|m| f(m)).collect::<Vec<_>>();
        let count = |f: fn(&Metrics) -> bool| ok.iter().filter(|m| f(m)).count();
        let mut reasons: Vec<(String, usize)> = Vec::new();
        for m in ok.iter().filter(|m| !m.completed) {
            match reasons.iter_mut().find(|(r, _)| *r == m.stall_reason) {
                Some((_, n)) => *n += 1,
                None => reasons.push((m.stall_reason.clone(), 1)),
            }
        }
        reasons.sort_by_key(|r| std::cmp::Reverse(r.1));
        Self {
            law,
            cases: rs.len(),
            errors: rs.len() - ok.len(),
            measured: ok.iter().filter(|m| m.lateral_max_m.is_finite()).count(),
            lateral_max: spread(get(|m| m.lateral_max_m), true),
            lateral_rms: spread(get(|m| m.lateral_rms_m), true),
            orientation_max: spread(get(|m| m.orientation_max_rad), true),
            orientation_rms: spread(get(|m| m.orientation_rms_rad), true),
            rate_ratio: spread(get(|m| m.rate_ratio), false),
            completed: count(|m| m.completed),
            passed: count(Metrics::pass),
            within: [
                count(|m| m.lateral_max_m <= LATERAL_MAX_M),
                count(|m| m.lateral_rms_m <= LATERAL_RMS_M),
                count(|m| m.orientation_max_rad <= ORIENTATION_MAX_RAD),
                count(|m| m.orientation_rms_rad <= ORIENTATION_RMS_RAD),
            ],
            silent: count(|m| m.silent),
            reasons,
            boulders: [
                rs.iter()
                    .filter(|r| r.case.variant.boulder.is_some())
                    .count(),
                count(|m| m.boulder_thrust_limited.is_some()),
                count(|m| m.boulder_thrust_limited == Some(true)),
            ],
        }
    }

    /// The summary as text (a Markdown table row set and lines).
    #[must_use]
    pub fn report(&self) -> String {
        #[allow(clippy::cast_precision_loss)]
        let pct = |k: usize| 100.0 * k as f64 / self.cases.max(1) as f64;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "law {}: {} cases, pass {} ({:.1} %), fed the whole stroke {} ({:.1} %), silent stalls {}, failed runs {}",
            self.law.name(),
            self.cases,
            self.passed,
            pct(self.passed),
            self.completed,
            pct(self.completed),
            self.silent,
            self.errors
        );
        let _ = writeln!(
            s,
            "  within bound: lateral max {:.1} %, lateral RMS {:.1} %, orientation max {:.1} %, orientation RMS {:.1} %",
            pct(self.within[0]),
            pct(self.within[1]),
            pct(self.within[2]),
            pct(self.within[3])
        );
        let _ = writeln!(
            s,
            "  tracking figures over the {} cases that fed at all:",
            self.measured
        );
        let row = |name: &str, sp: &Spread, scale: f64, unit: &str| {
            format!(
                "  {name:<18} median {:>8.3} {unit}, p90 {:>8.3} {unit}, worst {:>8.3} {unit}\n",
                sp.median * scale,
                sp.p90 * scale,
                sp.worst * scale
            )
        };
        s += &row("lateral max", &self.lateral_max, 1e3, "mm");
        s += &row("lateral RMS", &self.lateral_rms, 1e3, "mm");
        s += &row(
            "orientation max",
            &self.orientation_max,
            180.0 / std::f64::consts::PI,
            "° ",
        );
        s += &row(
            "orientation RMS",
            &self.orientation_rms,
            180.0 / std::f64::consts::PI,
            "° ",
        );
        let _ = writeln!(
            s,
            "  rate achieved      median {:>8.1} %,  p10 {:>8.1} %,  worst {:>8.1} %",
            self.rate_ratio.median * 100.0,
            self.rate_ratio.p90 * 100.0,
            self.rate_ratio.worst * 100.0
        );
        for (reason, n) in self.reasons.iter().take(6) {
            let _ = writeln!(s, "  stalled {n:>4}×: {reason}");
        }
        let [boulders, reached, limited] = self.boulders;
        if boulders > 0 {
            let _ = writeln!(
                s,
                "  boulders: {boulders} cases, the toe reached {reached}; the boom pushed at the pump's limit in {limited} of those"
            );
        }
        s
    }
}

/// Options of `sheetpilerd matrix`.
#[derive(Debug, Clone)]
pub struct MatrixOptions {
    /// Daemon configuration file (the embedded default when `None`).
    pub config: Option<PathBuf>,
    /// Number of variants (or of noise seeds with `nominal`).
    pub variants: u64,
    /// First seed.
    pub seed: u64,
    /// Laws to run.
    pub laws: Vec<Law>,
    /// Output folder for `matrix.csv` and `matrix.svg`.
    pub out_dir: PathBuf,
    /// The nominal stroke on the twin plant, seeds of the noise only (the README's run).
    pub nominal: bool,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// Worst cases printed per law.
    pub worst: usize,
    /// Coulomb seal friction set on every cylinder of every variant, N (0: none, the
    /// configuration's plant): the sensitivity to the model's damping.
    pub cylinder_coulomb_n: f64,
}

/// The cases of a matrix: variants `seed..seed + n` (or the nominal stroke with noise
/// seeds `seed..seed + n`) for every law.
#[must_use]
pub fn cases(seed: u64, n: u64, nominal: bool, laws: &[Law]) -> Vec<Case> {
    let mut out = Vec::new();
    for &law in laws {
        for s in seed..seed.saturating_add(n) {
            let variant = if nominal {
                Variant::nominal()
            } else {
                Variant::generate(s)
            };
            out.push(Case {
                variant,
                law,
                noise_seed: s,
            });
        }
    }
    out
}

/// `sheetpilerd matrix`: runs the cases, prints the distributions and the worst cases, writes
/// `matrix.csv` and `matrix.svg`.
///
/// # Errors
/// Configuration (78) and output (73) errors.
pub fn run(options: &MatrixOptions) -> Result<Vec<CaseResult>, DaemonError> {
    let base = super::load_config(options.config.as_deref())?;
    let mut cases = cases(
        options.seed,
        options.variants,
        options.nominal,
        &options.laws,
    );
    if !(options.cylinder_coulomb_n.is_finite()
        && (0.0..=1e6).contains(&options.cylinder_coulomb_n))
    {
        return Err(DaemonError::Check(format!(
            "--cylinder-coulomb-n {}: must be 0 ..= 1e6 N",
            options.cylinder_coulomb_n
        )));
    }
    if options.cylinder_coulomb_n > 0.0 {
        println!(
            "  every cylinder with {:.0} N of Coulomb seal friction (a sensitivity of the model)",
            options.cylinder_coulomb_n
        );
        for c in &mut cases {
            c.variant.cylinder_coulomb_n = options.cylinder_coulomb_n;
        }
    }
    println!(
        "sheetpiler robustness matrix: {} {} × laws [{}] = {} cases, seeds {}..{}",
        options.variants,
        if options.nominal {
            "nominal strokes (twin plant, noise seeds)"
        } else {
            "plant variants"
        },
        options
            .laws
            .iter()
            .map(|l| l.name())
            .collect::<Vec<_>>()
            .join(", "),
        cases.len(),
        options.seed,
        options
            .seed
            .saturating_add(options.variants)
            .saturating_sub(1)
    );
    let results = run_cases(&cases, &base, options.threads, true);
    for &law in &options.laws {
        print!("{}", Stats::of(&results, law).report());
        let mut worst: Vec<(&CaseResult, f64)> = results
            .iter()
            .filter(|r| r.case.law == law)
            .map(|r| {
                (
                    r,
                    r.metrics.as_ref().map_or(f64::INFINITY, Metrics::badness),
                )
            })
            .collect();
        worst.sort_by(|a, b| b.1.total_cmp(&a.1));
        for (r, _) in worst.iter().take(options.worst) {
            let what = match &r.metrics {
                Ok(m) => m.line(),
                Err(e) => format!("run failed: {e}"),
            };
            println!("  worst: seed {}: {what}", r.case.noise_seed);
            println!("    rerun: sheetpilerd simulate {}", r.case.flags());
        }
    }
    let dir = &options.out_dir;
    std::fs::create_dir_all(dir).map_err(|e| output_err(dir, e))?;
    let csv = dir.join("matrix.csv");
    std::fs::write(&csv, to_csv(&results)).map_err(|e| output_err(&csv, e))?;
    let svg = dir.join("matrix.svg");
    plot_cdf(&svg, &results, &options.laws).map_err(|e| output_err(&svg, e))?;
    println!("  wrote {} and {}", csv.display(), svg.display());
    Ok(results)
}

fn output_err(path: &Path, e: impl std::fmt::Display) -> DaemonError {
    DaemonError::Output {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// The results as CSV, one row per case.
#[must_use]
pub fn to_csv(results: &[CaseResult]) -> String {
    let mut s = String::from(
        "law,variant_seed,noise_seed,feed_rate_m_per_min,theta_d_deg,start,stroke_m,toe_embed_m,soil,boulder_depth_m,boulder_factor,lateral_max_mm,lateral_rms_mm,orientation_max_deg,orientation_rms_deg,fed_m,rate_ratio,start_delay_s,completed,pass,silent,boulder_thrust_limited,stall_reason,flags\n",
    );
    for r in results {
        let v = &r.case.variant;
        let pt = v.point;
        let (bd, bf) = v.boulder.map_or((String::new(), String::new()), |b| {
            (format!("{:.3}", b.depth_m), format!("{:.2}", b.factor))
        });
        let _ = write!(
            s,
            "{},{},{},{:.3},{:.3},{},{},{:.3},{},{bd},{bf},",
            r.case.law.name(),
            v.seed,
            r.case.noise_seed,
            pt.feed_rate_m_per_min,
            pt.theta_d_deg,
            pt.start.name(),
            pt.stroke_m,
            pt.toe_embed_m,
            v.soil.name()
        );
        match &r.metrics {
            Ok(m) => {
                let _ = write!(
                    s,
                    "{:.3},{:.3},{:.4},{:.4},{:.3},{:.3},{:.2},{},{},{},{},\"{}\",",
                    m.lateral_max_m * 1e3,
                    m.lateral_rms_m * 1e3,
                    m.orientation_max_rad.to_degrees(),
                    m.orientation_rms_rad.to_degrees(),
                    m.fed_m,
                    m.rate_ratio,
                    m.start_delay_s,
                    m.completed,
                    m.pass(),
                    m.silent,
                    m.boulder_thrust_limited
                        .map_or(String::new(), |b| b.to_string()),
                    m.stall_reason.replace('"', "'")
                );
            }
            Err(e) => {
                let _ = write!(
                    s,
                    ",,,,,,,false,false,false,,\"run failed: {}\",",
                    e.replace('"', "'")
                );
            }
        }
        let _ = writeln!(s, "\"{}\"", r.case.flags());
    }
    s
}

/// CDFs of each figure per law, with the bound as a vertical line.
///
/// # Errors
/// Drawing errors.
pub fn plot_cdf(
    path: &Path,
    results: &[CaseResult],
    laws: &[Law],
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (1200, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 2));
    let deg = 180.0 / std::f64::consts::PI;
    type Getter = fn(&Metrics) -> f64;
    let figures: [(&str, Getter, f64, f64); 6] = [
        (
            "lateral max (mm), bound 20",
            |m| m.lateral_max_m * 1e3,
            LATERAL_MAX_M * 1e3,
            100.0,
        ),
        (
            "lateral RMS (mm), bound 5",
            |m| m.lateral_rms_m * 1e3,
            LATERAL_RMS_M * 1e3,
            40.0,
        ),
        (
            "orientation max (°), bound 0.15",
            |m| m.orientation_max_rad * 180.0 / std::f64::consts::PI,
            ORIENTATION_MAX_RAD * deg,
            1.5,
        ),
        (
            "orientation RMS (°), bound 0.05",
            |m| m.orientation_rms_rad * 180.0 / std::f64::consts::PI,
            ORIENTATION_RMS_RAD * deg,
            0.5,
        ),
        (
            "fed / commanded length",
            |m| m.fed_m / m.stroke_m.max(1e-6),
            0.99,
            1.2,
        ),
        ("achieved / commanded rate", |m| m.rate_ratio, 0.8, 1.5),
    ];
    let colors = [BLUE, RED, GREEN, MAGENTA];
    for (panel, (title, get, bound, cap)) in panels.iter().zip(figures.iter()) {
        let series: Vec<(Law, Vec<f64>)> = laws
            .iter()
            .map(|&law| {
                let mut v: Vec<f64> = results
                    .iter()
                    .filter(|r| r.case.law == law)
                    .filter_map(|r| r.metrics.as_ref().ok())
                    .map(|m| get(m).min(*cap))
                    .filter(|x| x.is_finite())
                    .collect();
                v.sort_by(f64::total_cmp);
                (law, v)
            })
            .collect();
        let hi = series
            .iter()
            .filter_map(|(_, v)| v.last().copied())
            .fold(*bound * 1.2, f64::max);
        let mut chart = ChartBuilder::on(panel)
            .caption(*title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0.0..hi * 1.05, 0.0..1.0)?;
        chart.configure_mesh().y_desc("fraction of cases").draw()?;
        for ((law, v), color) in series.iter().zip(colors.iter().cycle()) {
            #[allow(clippy::cast_precision_loss)]
            let n = v.len().max(1) as f64;
            #[allow(clippy::cast_precision_loss)]
            let points: Vec<(f64, f64)> = v
                .iter()
                .enumerate()
                .map(|(i, x)| (*x, (i + 1) as f64 / n))
                .collect();
            let c = *color;
            chart
                .draw_series(LineSeries::new(points, c.stroke_width(2)))?
                .label(law.name())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], c));
        }
        chart.draw_series(LineSeries::new(
            vec![(*bound, 0.0), (*bound, 1.0)],
            BLACK.stroke_width(1),
        ))?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

/// Overrides of one scenario on `sheetpilerd simulate` (each `None` keeps the base case's).
#[derive(Debug, Clone, Default)]
pub struct ScenarioFlags {
    /// Draw the machine and ground from this variant seed (else the twin plant, nominal soil).
    pub variant_seed: Option<u64>,
    /// Feed rate, m/min.
    pub feed_rate_m_per_min: Option<f64>,
    /// θd, degrees.
    pub theta_d_deg: Option<f64>,
    /// Stroke start.
    pub start: Option<crate::plant::variants::StrokeStart>,
    /// Stroke length, m.
    pub stroke_m: Option<f64>,
    /// Toe embedment at the start, m (negative above the ground).
    pub toe_embed_m: Option<f64>,
    /// Soil preset.
    pub soil: Option<crate::plant::variants::SoilPreset>,
    /// Boulder top depth, m (a factor of 7.5 unless given).
    pub boulder_depth_m: Option<f64>,
    /// Boulder stiffness factor.
    pub boulder_factor: Option<f64>,
    /// Coulomb seal friction on every cylinder, N.
    pub cylinder_coulomb_n: Option<f64>,
}

impl ScenarioFlags {
    /// Whether any scenario flag was given.
    #[must_use]
    pub fn any(&self) -> bool {
        self.variant_seed.is_some()
            || self.feed_rate_m_per_min.is_some()
            || self.theta_d_deg.is_some()
            || self.start.is_some()
            || self.stroke_m.is_some()
            || self.toe_embed_m.is_some()
            || self.soil.is_some()
            || self.boulder_depth_m.is_some()
            || self.boulder_factor.is_some()
            || self.cylinder_coulomb_n.is_some()
    }

    /// The variant these flags describe.
    #[must_use]
    pub fn variant(&self) -> Variant {
        let mut v = self
            .variant_seed
            .map_or_else(Variant::nominal, Variant::generate);
        /// A given flag replaces the base case's value.
        fn set<T>(slot: &mut T, flag: Option<T>) {
            if let Some(x) = flag {
                *slot = x;
            }
        }
        let pt = &mut v.point;
        set(&mut pt.feed_rate_m_per_min, self.feed_rate_m_per_min);
        set(&mut pt.theta_d_deg, self.theta_d_deg);
        set(&mut pt.start, self.start);
        set(&mut pt.stroke_m, self.stroke_m);
        set(&mut pt.toe_embed_m, self.toe_embed_m);
        set(&mut v.soil, self.soil);
        set(&mut v.cylinder_coulomb_n, self.cylinder_coulomb_n);
        match (self.boulder_depth_m, self.boulder_factor, v.boulder) {
            (Some(d), f, b) => {
                v.boulder = Some(crate::plant::variants::Boulder {
                    depth_m: d,
                    factor: f.or(b.map(|b| b.factor)).unwrap_or(7.5),
                });
            }
            (None, Some(f), Some(b)) => {
                v.boulder = Some(crate::plant::variants::Boulder { factor: f, ..b });
            }
            _ => {}
        }
        v
    }
}

/// `sheetpilerd simulate` with scenario flags: runs one case, writes `trace.csv`,
/// `frames.log` and `tracking.svg`, prints its figures and the flags that rerun it.
///
/// # Errors
/// Configuration (78), output (73), a missed bound or a stall (1).
pub fn simulate_case(
    case: &Case,
    config: Option<&Path>,
    out_dir: &Path,
) -> Result<Metrics, DaemonError> {
    let base = super::load_config(config)?;
    let pt = case.variant.point;
    println!(
        "sheetpiler simulation ({}): stroke {} of {} m at {:.2} m/min, θd {:.2}°, toe {:+.2} m, soil {}{}{}{}",
        case.law.name(),
        pt.start.name(),
        pt.stroke_m,
        pt.feed_rate_m_per_min,
        pt.theta_d_deg,
        pt.toe_embed_m,
        case.variant.soil.name(),
        case.variant
            .boulder
            .map(|b| format!(", boulder × {:.1} at {:.2} m", b.factor, b.depth_m))
            .unwrap_or_default(),
        if case.variant.machine.is_some() {
            format!(", plant variant {}", case.variant.seed)
        } else {
            ", twin plant".to_string()
        },
        if case.variant.cylinder_coulomb_n > 0.0 {
            format!(
                ", {} N of dry seal friction per cylinder",
                case.variant.cylinder_coulomb_n
            )
        } else {
            String::new()
        }
    );
    let (m, trace, result) = run_case(case, &base)?;
    let result = result.unwrap_or(simulate::SimulationResult {
        trace,
        ..simulate::SimulationResult::default()
    });
    simulate::write_outputs(out_dir, &result)?;
    println!("  {}", m.line());
    println!("  rerun: sheetpilerd simulate {}", case.flags());
    println!(
        "  wrote {}/trace.csv, frames.log, tracking.svg",
        out_dir.display()
    );
    if m.pass() {
        Ok(m)
    } else {
        Err(DaemonError::Check(m.line()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::per_joint::PerJoint;

    /// The scenario flags that `flags` printed, read back as `sheetpilerd simulate` reads them.
    fn parse_flags(flags: &str) -> ScenarioFlags {
        let mut s = ScenarioFlags::default();
        let words: Vec<String> = flags
            .split_whitespace()
            .flat_map(|w| {
                w.split_once('=').map_or(vec![w.to_owned()], |(k, v)| {
                    vec![k.to_owned(), v.to_owned()]
                })
            })
            .collect();
        for pair in words.chunks(2) {
            let [key, value] = pair else {
                panic!("odd flags {flags}")
            };
            let x = || value.parse::<f64>().unwrap();
            match key.as_str() {
                "--variant-seed" => s.variant_seed = Some(value.parse().unwrap()),
                "--feed-rate-m-per-min" => s.feed_rate_m_per_min = Some(x()),
                "--theta-d-deg" => s.theta_d_deg = Some(x()),
                "--start" => s.start = Some(value.parse().unwrap()),
                "--stroke-m" => s.stroke_m = Some(x()),
                "--toe-embed-m" => s.toe_embed_m = Some(x()),
                "--soil" => s.soil = Some(value.parse().unwrap()),
                "--boulder-depth-m" => s.boulder_depth_m = Some(x()),
                "--boulder-factor" => s.boulder_factor = Some(x()),
                "--cylinder-coulomb-n" => s.cylinder_coulomb_n = Some(x()),
                other => panic!("unknown flag {other} in {flags}"),
            }
        }
        s
    }

    #[test]
    fn a_stall_is_silent_only_when_the_bus_gave_no_reason() {
        let feed = |rate: f64, withheld| Status {
            mode: DaemonMode::Feed,
            rate_mm_per_s: rate,
            fault: 0,
            reach: ReachStatus::Ok,
            lever_held: true,
            withheld,
        };
        use can::FeedWithheldReason as W;
        // Withheld at the end with the reason in DaemonDiag: said (variant 184, half gains,
        // 3 kN of dry friction, ran out of time while "not aligned" again and again).
        let (reason, said) = stall_verdict(&[&feed(75.5, W::None), &feed(0.0, W::NotAligned)]);
        assert!(said, "{reason}");
        assert!(reason.contains("NotAligned"), "{reason}");
        // Withheld without a reason: silent.
        let (reason, said) = stall_verdict(&[&feed(75.5, W::None), &feed(0.0, W::None)]);
        assert!(!said, "{reason}");
        // Still feeding when the time ran out: too slow, not said.
        assert!(!stall_verdict(&[&feed(20.0, W::None)]).1);
        // "Stroke complete" while the pile is short of the stroke (the verdict is asked only
        // for strokes not fed whole): a reason, but not the true one.
        let (reason, said) = stall_verdict(&[&feed(75.5, W::None), &feed(0.0, W::StrokeComplete)]);
        assert!(!said && reason.contains("short"), "{reason}");
        // A fault anywhere on the way says it, whatever the end.
        let faulted = Status {
            fault: 45,
            ..feed(0.0, W::None)
        };
        let (reason, said) = stall_verdict(&[&faulted, &feed(0.0, W::None)]);
        assert!(said && reason.starts_with("fault "), "{reason}");
        // A feed-withheld fault names what it was withheld for: the last reason before it.
        let (reason, said) = stall_verdict(&[
            &feed(75.5, W::None),
            &feed(0.0, W::NotAligned),
            &feed(0.0, W::Refusal),
            &faulted,
        ]);
        assert!(
            said && reason == "fault feed_withheld (Refusal)",
            "{reason}"
        );
    }

    #[test]
    fn the_printed_rerun_flags_give_back_the_very_case() {
        for seed in 1..=200 {
            let mut v = Variant::generate(seed);
            if seed % 7 == 0 {
                v.cylinder_coulomb_n = 1234.5;
            }
            let again = parse_flags(&v.flags()).variant();
            assert_eq!(again, v, "seed {seed}: {}", v.flags());
        }
    }

    /// A trace whose grip point is at depth `y(t)` below its start (θd = 0: the line points
    /// down), every 10 ms for `cycles` cycles.
    fn trace(cycles: u32, y: impl Fn(f64) -> f64) -> Vec<TraceRecord> {
        (0..=cycles)
            .map(|k| {
                let t = f64::from(k) * 0.01;
                TraceRecord {
                    time_s: t,
                    phi_rad: PerJoint::splat(0.0),
                    phi_dot_rad_per_s: PerJoint::splat(0.0),
                    theta_rad: 0.0,
                    cylinder_m: PerJoint::splat(0.0),
                    p_cap_pa: PerJoint::splat(0.0),
                    p_rod_pa: PerJoint::splat(0.0),
                    p_supply_pa: 0.0,
                    p_m: [0.0; 2],
                    tip_m: [0.0; 2],
                    depth_m: 0.0,
                    valve_current_ma: PerJoint::splat(0.0),
                    spool: PerJoint::splat(0.0),
                    grip_m: [0.0, -y(t)],
                }
            })
            .collect()
    }

    #[test]
    fn the_stroke_is_counted_from_the_push_as_the_operator_counts_it() {
        // The pile sinks 0.1 m between the push (8 s) and the feed's start (10 s), then the
        // daemon feeds 1.92 m: the operator, counting from the push, is done at 2.02 m.
        let y = |t: f64| {
            if t < 8.0 {
                0.0
            } else if t < 10.0 {
                0.05 * (t - 8.0)
            } else {
                0.1 + 0.05 * (t - 10.0).min(38.4)
            }
        };
        let tr = trace(5000, y);
        let window = Some((10.0, 48.4));
        let from_push = measure(&tr, window, Some(PUSH_AT_S), 0.0, 2.0, 0.05);
        assert!(from_push.completed, "{:.3} m", from_push.fed_m);
        assert!((from_push.fed_m - 2.02).abs() < 1e-6);
        let from_feed = measure(&tr, window, None, 0.0, 2.0, 0.05);
        assert!(!from_feed.completed, "{:.3} m", from_feed.fed_m);
        // The tracking is judged from the feed's start either way.
        assert!(from_push.lateral_max_m.abs() < 1e-12);
    }
}
