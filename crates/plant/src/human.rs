//! A manual operator: a person driving the three levers (boom, arm, tilt) by eye, with no
//! assistance, as the baseline the assisted law has to beat.
//!
//! The model is the crossover model of manual control (McRuer and Jex, "A review of
//! quasi-linear pilot models", IEEE Trans. Human Factors in Electronics HFE-8(3), 1967;
//! McRuer and Krendel, "Mathematical models of human pilot behavior", AGARDograph 188,
//! 1974): around crossover the person and the controlled element together behave like
//! ω_c·e^(−τ·s)/s. Every lever here commands a cylinder speed (a valve is an integrator
//! from lever to position), so the person acts as a pure gain ω_c on each perceived error,
//! after an effective delay τ; ω_c·τ is drawn in 0.5…0.9 rad (phase margins of 38…61°, the
//! range those papers report for trained operators). On top of the feedback a skilled
//! operator coordinates: the boom and arm levers follow the line at the commanded rate (the
//! person's internal model of the machine's kinematics: the nominal inverse Jacobian), and a
//! fraction of the tilt the boom and arm motion needs is fed forward too.
//!
//! Assumptions (drawn per run from the seed, uniform): effective delay τ 0.2…0.4 s (the
//! crossover-model papers' τ_e for a compensatory task, including the neuromuscular lag);
//! perception threshold of the cab's verticality display 0.1…0.2° (the display's 0.1°
//! resolution plus the reading margin: an assumption); the pile's lateral offset from the
//! line judged by eye against a string line with a threshold of 10…20 mm (an assumption);
//! progress along the line judged against the pace the person means to keep with a threshold
//! of 50 mm (an assumption); lever noise (the crossover model's remnant) as coloured noise of 2…5 % of full lever
//! with a 0.5 s correlation time; tilt coordination 50…100 % of what the motion needs. The
//! levers map to coil current through the nominal dead band (the machine's own lever
//! curve): a variant whose valves differ is felt only through the feedback.
//!
//! The person presses nothing: there is no daemon. They first level the pile with the tilt
//! lever (until the display has shown θd for 1 s, at most 15 s), then feed from 8 s or when
//! level, whichever is later, until the pile has gone the stroke's length or time is up.

use nalgebra::{Matrix2, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::driver::ValveCommand;
use super::geometry::{CylinderPins, perp, unit};
use super::params::{CylinderParams, PlantParams};
use super::{Plant, PlantError, TraceRecord};

/// The person's characteristics (see the module docs for the ranges).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanParams {
    /// Effective reaction delay τ, s.
    pub delay_s: f64,
    /// Crossover frequency ω_c, rad/s.
    pub crossover_rad_per_s: f64,
    /// Smallest orientation error seen on the verticality display, rad.
    pub tilt_threshold_rad: f64,
    /// Smallest lateral offset seen by eye, m.
    pub lateral_threshold_m: f64,
    /// Lever noise, fraction of full lever (standard deviation).
    pub lever_noise: f64,
    /// Fraction of the needed tilt motion fed forward from the boom and arm motion.
    pub tilt_coordination: f64,
}

impl HumanParams {
    /// Draws a person from `seed`.
    #[must_use]
    pub fn generate(seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d61_6e75_616c);
        let delay_s = rng.random_range(0.2..0.4);
        let wc_tau = rng.random_range(0.5..0.9);
        Self {
            delay_s,
            crossover_rad_per_s: wc_tau / delay_s,
            tilt_threshold_rad: rng.random_range(0.1_f64..0.2).to_radians(),
            lateral_threshold_m: rng.random_range(0.010..0.020),
            lever_noise: rng.random_range(0.02..0.05),
            tilt_coordination: rng.random_range(0.5..1.0),
        }
    }
}

/// The task: stroke length, line, feed rate, time limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanTask {
    /// Length to feed along the line, m.
    pub stroke_m: f64,
    /// Line angle θd, rad.
    pub theta_d_rad: f64,
    /// Commanded feed rate, m/s.
    pub feed_rate_m_per_s: f64,
    /// The person gives up at this simulated time, s.
    pub time_limit_s: f64,
}

/// What a manual run produced.
#[derive(Debug, Clone, Default)]
pub struct HumanRun {
    /// The true state after every period.
    pub trace: Vec<TraceRecord>,
    /// When the person started feeding, s (None: never level in time).
    pub feed_start_s: Option<f64>,
    /// When the person stopped feeding, s.
    pub feed_end_s: Option<f64>,
}

/// How far the person lets the pile get ahead of or behind their pace before correcting, m.
const PACE_THRESHOLD_M: f64 = 0.05;

/// Removes the part of `e` inside ±`threshold` (what the person does not notice).
fn perceived(e: f64, threshold: f64) -> f64 {
    if e.abs() <= threshold {
        0.0
    } else {
        e - threshold.copysign(e)
    }
}

/// Spool fraction (positive extends) that gives piston speed `v` at the nominal valve.
fn spool_for_speed(c: &CylinderParams, q_nom_m3_per_s: f64, v_m_per_s: f64) -> f64 {
    let cap = std::f64::consts::FRAC_PI_4 * c.bore_m * c.bore_m;
    let rod = cap - std::f64::consts::FRAC_PI_4 * c.rod_m * c.rod_m;
    let area = if v_m_per_s >= 0.0 { cap } else { rod } * f64::from(c.count);
    (area * v_m_per_s / q_nom_m3_per_s).clamp(-1.0, 1.0)
}

/// Runs the manual operator on the plant `params` for `task`, one 10 ms period at a time.
///
/// # Errors
/// [`PlantError`] if the plant cannot be built or diverges.
pub fn run(
    params: PlantParams,
    person: &HumanParams,
    task: &HumanTask,
    seed: u64,
) -> Result<HumanRun, PlantError> {
    const DT_S: f64 = 0.01;
    let nominal = PlantParams::default();
    // Where each lever starts to move this machine, per direction.
    let start_ma = params
        .valve_trim
        .clone()
        .map(|t| t.deadband_scale.map(|k| k * params.valves.deadband_ma));
    let mut plant = Plant::new(params)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x006c_6576_6572);
    let pins = [
        CylinderPins::from_params(&nominal.cylinders.boom),
        CylinderPins::from_params(&nominal.cylinders.arm),
        CylinderPins::from_params(&nominal.cylinders.tilt),
    ];
    let cyls = [
        &nominal.cylinders.boom,
        &nominal.cylinders.arm,
        &nominal.cylinders.tilt,
    ];
    let v = &nominal.valves;
    let (l1, l2) = (
        nominal.geometry.boom_length_m,
        nominal.geometry.arm_length_m,
    );
    let theta_d = task.theta_d_rad;
    let e_d = Vector2::new(theta_d.sin(), -theta_d.cos());
    let d_d = Vector2::new(theta_d.cos(), theta_d.sin());
    // steps ≤ 40 for τ ≤ 0.4 s.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    let delay_steps = (person.delay_s / DT_S).round().clamp(0.0, 1000.0) as usize;
    let mut seen: std::collections::VecDeque<TraceRecord> = std::collections::VecDeque::new();
    let mut noise = [0.0_f64; 3];
    let noise_alpha = DT_S / 0.5;
    let mut out = HumanRun::default();
    let mut level_since: Option<f64> = None;
    let mut g0: Option<Vector2<f64>> = None;
    loop {
        let now = plant.truth();
        let t = now.time_s;
        if t >= task.time_limit_s + 2.0 {
            break;
        }
        seen.push_back(now);
        while seen.len() > delay_steps + 1 {
            seen.pop_front();
        }
        let Some(view) = seen.front().copied() else {
            break;
        };
        // What the person sees (τ ago): the display's θ, the pile against the line.
        let e_theta = perceived(
            sheetpiler_wrap(theta_d - view.theta_rad),
            person.tilt_threshold_rad,
        );
        let grip = Vector2::new(view.grip_m[0], view.grip_m[1]);
        let feeding = out.feed_start_s.is_some() && out.feed_end_s.is_none();
        if t >= 1.0 && out.feed_start_s.is_none() {
            if e_theta == 0.0 {
                level_since.get_or_insert(t);
            } else {
                level_since = None;
            }
            let level = level_since.is_some_and(|s| t - s >= 1.0);
            if t >= 8.0 && (level || t >= 16.0) {
                out.feed_start_s = Some(t);
                g0 = Some(Vector2::new(now.grip_m[0], now.grip_m[1]));
            }
        }
        if feeding && let Some(g) = g0 {
            let true_fed = (Vector2::new(now.grip_m[0], now.grip_m[1]) - g).dot(&e_d);
            if true_fed >= task.stroke_m || t >= task.time_limit_s {
                out.feed_end_s = Some(t);
            }
        }
        let feeding = out.feed_start_s.is_some() && out.feed_end_s.is_none();
        // Joint rates the person asks for.
        let phi = Vector3::from(view.phi_rad.into_array());
        let mut rates = Vector3::zeros();
        if t >= 1.0 && out.feed_end_s.is_none() {
            let wc = person.crossover_rad_per_s;
            if feeding && let Some(g) = g0 {
                let lateral = perceived((grip - g).dot(&d_d), person.lateral_threshold_m);
                let pace = task.feed_rate_m_per_s
                    * (t - person.delay_s - out.feed_start_s.unwrap_or(t)).max(0.0);
                let behind = perceived(pace - (grip - g).dot(&e_d), PACE_THRESHOLD_M);
                // A person corrects at a moderate pace: at most half the feed rate along
                // the line and 5 cm/s across it.
                let rate = task.feed_rate_m_per_s;
                let along = rate + (wc * behind).clamp(-0.5 * rate, 0.5 * rate);
                let across = (wc * lateral).clamp(-0.05, 0.05);
                let vel = e_d * along - d_d * across;
                let (u1, u12) = (unit(phi.x), unit(phi.x + phi.y));
                let j = Matrix2::from_columns(&[l1 * perp(u1) + l2 * perp(u12), l2 * perp(u12)]);
                if let Some(w) = j.try_inverse().map(|ji| ji * vel) {
                    rates.x = w.x;
                    rates.y = w.y;
                }
            }
            rates.z = -person.tilt_coordination * (rates.x + rates.y) + wc * e_theta;
        }
        let mut currents = [0.0; 3];
        if t >= 1.0 && out.feed_end_s.is_none() {
            let angles = [phi.x, phi.y, phi.z];
            for (k, cur) in currents.iter_mut().enumerate() {
                let (Some(pin), Some(c), Some(a), Some(n), Some(db)) = (
                    pins.get(k),
                    cyls.get(k),
                    angles.get(k),
                    noise.get_mut(k),
                    start_ma.get(k),
                ) else {
                    continue;
                };
                let speed = pin.kinematics(*a).moment_arm_m * rates.get(k).copied().unwrap_or(0.0);
                let white: f64 = StandardNormal.sample(&mut rng);
                // Coloured noise of standard deviation lever_noise (first-order filter).
                *n += noise_alpha * (-*n) + person.lever_noise * (2.0 * noise_alpha).sqrt() * white;
                let x = (spool_for_speed(c, v.nominal_flow_m3_per_s, speed) + *n).clamp(-1.0, 1.0);
                let db = if x >= 0.0 { db[0] } else { db[1] };
                *cur = if x.abs() < 1e-3 {
                    0.0
                } else {
                    (db + x.abs() * (v.full_flow_ma - db)).copysign(x)
                };
            }
        }
        plant.command_valves(&ValveCommand::valid(currents));
        plant.step(DT_S)?;
        out.trace.push(plant.truth());
        if out.feed_end_s.is_some_and(|e| plant.time_s() >= e + 2.0) {
            break;
        }
    }
    Ok(out)
}

fn sheetpiler_wrap(a: f64) -> f64 {
    super::geometry::wrap(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn people_differ_within_the_ranges() {
        for seed in 0..200 {
            let h = HumanParams::generate(seed);
            assert!((0.2..=0.4).contains(&h.delay_s));
            let wt = h.crossover_rad_per_s * h.delay_s;
            assert!((0.5..=0.9).contains(&wt));
            assert!((0.1..=0.2).contains(&h.tilt_threshold_rad.to_degrees()));
            assert!((0.01..=0.02).contains(&h.lateral_threshold_m));
        }
        assert_ne!(HumanParams::generate(1), HumanParams::generate(2));
        assert!((perceived(0.5, 0.2) - 0.3).abs() < 1e-12);
        assert!(perceived(-0.1, 0.2).abs() < 1e-12);
    }

    /// On the nominal machine a person feeds the stroke, roughly on the line and roughly
    /// vertical: the bounds of the assisted law are not the person's, but the pile goes in.
    #[test]
    fn a_person_feeds_the_nominal_stroke() {
        let task = HumanTask {
            stroke_m: 1.0,
            theta_d_rad: 0.0,
            feed_rate_m_per_s: 0.05,
            time_limit_s: 60.0,
        };
        let run = run(PlantParams::default(), &HumanParams::generate(3), &task, 3).unwrap();
        let (s, e) = (run.feed_start_s.unwrap(), run.feed_end_s.unwrap());
        assert!(e - s < 40.0, "{s} {e}");
        let at = |t: f64| run.trace.iter().find(|r| r.time_s >= t).unwrap();
        let (a, b) = (at(s), at(e));
        let fed = a.grip_m[1] - b.grip_m[1];
        assert!(fed >= 0.99, "{fed}");
        let lateral = run
            .trace
            .iter()
            .filter(|r| (s..=e).contains(&r.time_s))
            .map(|r| (r.grip_m[0] - a.grip_m[0]).abs())
            .fold(0.0, f64::max);
        assert!(lateral < 0.2, "{lateral}");
        let tilt = run
            .trace
            .iter()
            .filter(|r| (s..=e).contains(&r.time_s))
            .map(|r| r.theta_rad.abs())
            .fold(0.0, f64::max);
        assert!(tilt.to_degrees() < 3.0, "{}", tilt.to_degrees());
    }
}
