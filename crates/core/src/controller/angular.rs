//! The angular-space law (Align, Feed): eqs 11, 12, the corrected eq 13, errors eqs 14, 15,
//! the feed integration with its reachability checks and the branch-point look-ahead.

use crate::geometry::{AbsAngles, wrap_angle_rad};
use crate::pid::{Pid, depth_gain_scale};
use crate::reach::{Command, Reachability, Sensor, UnreachableReason};

use super::{
    AngularState, ControlInput, ControlOutput, Controller, FeedWithheld, Line, Mode, RefusalWatch,
    SETTLE_WAIT_FACTOR, SETTLE_WAIT_TOL_FRACTION, Setpoints, State,
};

/// Time constant of the low-pass on the measured P through which a line is captured, s. At
/// a 10 ms cycle it cuts the inclinometers' white noise on P to about a fifth
/// (√(dt/2τ)); P is still while θ settles, so its lag costs nothing. Measured: the nominal
/// lateral RMS median 2.49 → 2.07 mm (seeds 1-40), 2.51 → 2.15 mm held out; over the
/// settling time (0.5 s) instead, P's slow drift made it worse (docs/robustness.md).
pub(super) const CAPTURE_FILTER_S: f64 = 0.1;

/// How far the feed setpoint may stay ahead of the measured P along the line while a stroke
/// is paused for θ (NotAligned, Settling), m. Small, so the boom and arm stop pushing a pile
/// that is off its angle; not zero, so P's filtered noise does not move the setpoint.
/// Measured with 3 mm against the soft start alone (before the supervisor's net withheld
/// time): matrix unchanged (36 of 500, the same variants), one more fed whole and the
/// slowest rate 45 → 49 %; with 10 mm a boulder variant crept at 24 % of the rate.
pub(super) const PAUSE_LEAD_M: f64 = 0.003;

/// Time constant of the low-pass on the pile's speed along the line that the refusal
/// criterion compares with the feed rate, s: P differenced over one 10 ms cycle carries the
/// inclinometers' noise at some 30 mm/s; over 0.3 s that falls to a few mm/s, against feed
/// rates of 17–100 mm/s.
pub(super) const REFUSAL_SPEED_FILTER_S: f64 = 0.3;

impl Controller {
    /// Updates the refusal watch of a stroke in Feed with this cycle's filtered P and returns
    /// whether the stroke is refused. The criterion (`config::RefusalConfig`) counts only
    /// cycles after one that fed: a pause for θ neither builds nor clears it. A released
    /// lever (or a withdrawal) clears a refusal: pushing the lever again is the operator's
    /// deliberate retry.
    fn watch_refusal(
        &self,
        w: &mut RefusalWatch,
        line: &Line,
        p_filtered_m: nalgebra::Vector2<f64>,
        d_dot_last_m_per_s: f64,
        cmd_m_per_s: f64,
        dt_s: f64,
    ) -> bool {
        let d_pile_m = line.frame.d_m(p_filtered_m);
        if let Some(last) = w.d_pile_last_m
            && dt_s > 0.0
        {
            let alpha = dt_s / (REFUSAL_SPEED_FILTER_S + dt_s);
            let next =
                w.pile_speed_m_per_s + ((d_pile_m - last) / dt_s - w.pile_speed_m_per_s) * alpha;
            w.pile_speed_m_per_s = if next.is_finite() { next } else { 0.0 };
        }
        w.d_pile_last_m = d_pile_m.is_finite().then_some(d_pile_m);
        let Some(cfg) = self.refusal else {
            return false;
        };
        if cmd_m_per_s <= 0.0 {
            w.refused = false;
            w.held_s = 0.0;
            return false;
        }
        if !w.refused && line.started && d_dot_last_m_per_s > 0.0 {
            let lead_m = line.d_m - d_pile_m;
            let stands = lead_m > cfg.lead_m
                && w.pile_speed_m_per_s < cfg.speed_fraction * d_dot_last_m_per_s;
            w.held_s = if stands { w.held_s + dt_s } else { 0.0 };
            w.refused = w.held_s >= cfg.time_s;
        }
        w.refused
    }

    /// Runs the angular law; returns the step of this cycle's setpoint from the measured
    /// posture per joint (θ1, θ2, θ), rad, or `None` when there is no setpoint.
    pub(super) fn step_angular(
        &mut self,
        input: &ControlInput,
        out: &mut ControlOutput,
    ) -> Option<[f64; 3]> {
        let m = &input.measurement;
        for (value, which) in [
            (m.boom_angle_rad, Sensor::BoomAngle),
            (m.arm_angle_rad, Sensor::ArmAngle),
            (m.piler_angle_rad, Sensor::PilerAngle),
        ] {
            if !value.is_finite() {
                out.reach = Reachability::InvalidMeasurement { which };
                return None;
            }
        }
        let measured = AbsAngles {
            theta1_rad: wrap_angle_rad(m.boom_angle_rad),
            theta2_rad: wrap_angle_rad(-m.arm_angle_rad),
        };
        let theta = wrap_angle_rad(m.piler_angle_rad);
        let p_meas = self.linkage.boom_end_abs_m(measured);

        let mut st = match self.state {
            State::Angular(st) => st,
            State::Idle | State::Actuator(_) | State::Held(_) => {
                self.angular.iter_mut().for_each(Pid::reset);
                self.actuator.iter_mut().for_each(Pid::reset);
                // A resumed engagement holds (re-aligns onto) the kept point of the line.
                let resume = self.kept_line(input.theta_d_rad);
                AngularState {
                    hold_p_m: resume.map_or(p_meas, |l| l.frame.point_m(l.s_i_m, l.d_m)),
                    line: None,
                    resume,
                    theta_d_rad: input.theta_d_rad,
                    aligned: false,
                    align_within_s: 0.0,
                    settle_wait_s: 0.0,
                    d_dot_last_m_per_s: 0.0,
                    p_filtered_m: p_meas,
                    refusal: RefusalWatch::default(),
                }
            }
        };
        // First order (backward Euler); a non-finite step restarts it.
        let alpha = input.dt_s / (CAPTURE_FILTER_S + input.dt_s);
        let p_filtered = st.p_filtered_m + (p_meas - st.p_filtered_m) * alpha;
        st.p_filtered_m = if alpha.is_finite() && p_filtered.iter().all(|v| v.is_finite()) {
            p_filtered
        } else {
            p_meas
        };

        // The reference: the held point (Align) or the latched line (Feed).
        if input.mode == Mode::Align
            && let Some(line) = st.line.take()
        {
            st.hold_p_m = line.frame.point_m(line.s_i_m, line.d_m);
        }
        let mut line = match (input.mode, st.line, st.resume) {
            (Mode::Feed, Some(line), _) => line,
            // Resumed: the kept line, d_i and d included.
            (_, None, Some(kept)) => kept,
            _ => Line::through(input.theta_d_rad, st.hold_p_m),
        };
        let theta_d = line.frame.theta_d_rad();
        let e3 = wrap_angle_rad(theta_d - theta);
        (st.aligned, st.align_within_s) =
            self.update_aligned(st.aligned, st.align_within_s, e3, input.dt_s);

        let mut reach = Reachability::Ok;
        let mut d_dot_applied = 0.0;
        let mut withheld = None;
        let mut taken_back_s = 0.0;
        let mut reach_cmd_ok = true;
        if input.mode == Mode::Feed {
            let cmd = if input.d_dot_m_per_s.is_finite() {
                input
                    .d_dot_m_per_s
                    .clamp(self.d_dot_min_m_per_s, self.d_dot_max_m_per_s)
            } else {
                reach = Reachability::InvalidCommand {
                    which: Command::FeedRate,
                };
                reach_cmd_ok = false;
                0.0
            };
            let cmd_asked = cmd;
            let refused = self.watch_refusal(
                &mut st.refusal,
                &line,
                st.p_filtered_m,
                st.d_dot_last_m_per_s,
                cmd_asked,
                input.dt_s,
            );
            // A stroke starts only with θ settled within the alignment tolerance (for the
            // settling time, as alignment itself: a tilt swinging through the tolerance has
            // not arrived, and the correction after the start would move the grip sideways);
            // once under way it goes on while θ stays within the wider hold tolerance
            // (hysteresis), slowed by the governor as |e3| grows beyond the alignment
            // tolerance.
            //
            // A tilt that hunts through the tolerance may never stay inside it for the
            // settling time (a slow limit cycle through the valves' dead bands); after
            // waiting [`SETTLE_WAIT_FACTOR`] × the settling time the stroke starts at the next
            // cycle θ is within [`SETTLE_WAIT_TOL_FRACTION`] of the tolerance.
            let settled = st.align_within_s >= self.align_settle_s
                || (st.settle_wait_s >= SETTLE_WAIT_FACTOR * self.align_settle_s
                    && e3.abs() <= SETTLE_WAIT_TOL_FRACTION * self.align_tol_rad);
            let may_feed = st.aligned && (line.moving || settled) && !refused;
            st.settle_wait_s = if cmd > 0.0 && st.aligned && !may_feed {
                st.settle_wait_s + input.dt_s
            } else {
                0.0
            };
            let at_end = line.d_m >= line.d_i_m + self.max_stroke_m && cmd > 0.0;
            withheld = if cmd == 0.0 {
                None
            } else if !reach_cmd_ok {
                Some(FeedWithheld::InvalidCommand)
            } else if refused {
                Some(FeedWithheld::Refusal)
            } else if !st.aligned {
                Some(FeedWithheld::NotAligned)
            } else if !may_feed {
                Some(FeedWithheld::Settling)
            } else if at_end {
                Some(FeedWithheld::StrokeComplete)
            } else {
                None
            };
            let cmd = if may_feed {
                // The ramp from the rate applied last cycle. A stroke's first start begins at
                // the ramp's start fraction of the command; a restart (the lever released and
                // pushed again, a resumed stroke, a feed withheld mid-way) ramps from rest,
                // so the loops that already hold the pile are not kicked. Only a rising |ḋ|
                // is limited: the lever back towards neutral slows the feed at once. (An
                // infinite limit with dt = 0 gives NaN: no limit.)
                let dv = self.feed_accel_m_per_s2 * input.dt_s;
                let last = st.d_dot_last_m_per_s;
                let governed = cmd * self.governor(e3);
                let floor = if line.started {
                    0.0
                } else {
                    governed * self.feed_ramp_start_fraction
                };
                if !dv.is_finite() {
                    governed
                } else if governed >= 0.0 {
                    governed.min((last.max(0.0) + dv).max(floor))
                } else {
                    governed.max((last.min(0.0) - dv).min(floor))
                }
            } else {
                0.0
            };
            if cmd > 0.0 && !line.started {
                // The line is captured where P is when the feed starts, not where it was on
                // engagement: aligning θ moves P by millimetres the position loops have not
                // taken back yet, and a line through the old point would be a lateral offset
                // held for the whole stroke. Through P low-passed over
                // [`CAPTURE_FILTER_S`]: one sample carries the inclinometers' noise.
                line = Line::through(theta_d, st.p_filtered_m);
            }
            if line.started
                && cmd == 0.0
                && matches!(
                    withheld,
                    Some(FeedWithheld::NotAligned | FeedWithheld::Settling | FeedWithheld::Refusal)
                )
            {
                // A stroke paused for θ (or refused) holds the pile where it is, not where the feed had
                // got to: a setpoint ahead of P (the pile lagging in stiff ground) keeps the
                // boom and arm pushing, and on a pile already off its angle that push bends it
                // further, past what the tilt can take back. Pulled back to within
                // [`PAUSE_LEAD_M`] of the filtered P (only ever back: P's noise must not walk
                // it).
                let lead_max = line.frame.d_m(st.p_filtered_m) + PAUSE_LEAD_M;
                if line.d_m > lead_max {
                    let back_m = line.d_m - lead_max.max(line.d_i_m);
                    line.d_m = lead_max.max(line.d_i_m);
                    // The command is finite (clamped) and non-zero (the feed is withheld).
                    taken_back_s = back_m / cmd_asked.abs();
                }
            }
            let d_new =
                (line.d_m + cmd * input.dt_s).clamp(line.d_i_m, line.d_i_m + self.max_stroke_m);
            let step_m = d_new - line.d_m;
            if step_m.abs() > 0.0 {
                let forward = step_m > 0.0;
                // A rejected step reports why, so the caller sees what stopped the feed.
                let accept = match self.target(&line.frame, line.s_i_m, d_new) {
                    Ok((_, r)) if forward && r.blocks_feed() => {
                        reach = reach.worst(r);
                        withheld = Some(FeedWithheld::Reach);
                        false
                    }
                    Ok(_) => true,
                    Err(e) => {
                        reach = reach.worst(Reachability::Unreachable {
                            reason: UnreachableReason::from_kinematics(e),
                        });
                        withheld = Some(FeedWithheld::Reach);
                        false
                    }
                };
                if accept {
                    d_dot_applied = step_m / input.dt_s;
                    line.d_m = d_new;
                    line.started = true;
                }
            }
            line.moving = d_dot_applied != 0.0;
            st.line = Some(line);
            st.resume = None;
        }
        st.theta_d_rad = theta_d;
        st.d_dot_last_m_per_s = d_dot_applied;

        let (sol, target_reach) = match self.target(&line.frame, line.s_i_m, line.d_m) {
            Ok(t) => t,
            Err(e) => {
                // The captured point is not solvable (rounding at the annulus edge): no
                // setpoint, no current.
                self.state = State::Angular(st);
                out.reach = reach.worst(Reachability::Unreachable {
                    reason: UnreachableReason::from_kinematics(e),
                });
                return None;
            }
        };
        reach = reach.worst(target_reach);
        if reach.is_ok() {
            // Look ahead along the feed (or, in Align, along the stroke about to start) for
            // the arm-perpendicular branch point.
            let dir = if input.d_dot_m_per_s < 0.0 { -1.0 } else { 1.0 };
            let d_look = (line.d_m + dir * self.branch_lookahead_m)
                .clamp(line.d_i_m, line.d_i_m + self.max_stroke_m);
            if let Ok(ahead) = self.linkage.line_target(&line.frame, line.s_i_m, d_look)
                && ahead.arm_along_line_m.signum() != sol.arm_along_line_m.signum()
            {
                reach = Reachability::BranchPointAhead {
                    arm_along_line_m: sol.arm_along_line_m,
                };
            }
        }

        let e1 = wrap_angle_rad(sol.angles.theta1_rad - measured.theta1_rad);
        let e2 = wrap_angle_rad(sol.angles.theta2_rad - measured.theta2_rad);
        let ff = if self.ff_enabled && d_dot_applied != 0.0 {
            let ff = self.feed_forward(&sol, theta_d, line.frame.e_d() * d_dot_applied);
            std::array::from_fn(|k| {
                ff.get(k).copied().unwrap_or(0.0) * self.ff_scale.get(k).copied().unwrap_or(1.0)
            })
        } else {
            [0.0; 3]
        };
        let scale = depth_gain_scale(&self.schedule, input.pile_depth_m);
        let dt = input.dt_s;
        if let Some(tilt) = self.angular.get_mut(2) {
            let stroke_runs = line.started && input.mode == Mode::Feed;
            tilt.set_integrating(!self.tilt_integrates_feeding_only || stroke_runs);
            let [outside, feeding] = self.tilt_ki_per_s;
            tilt.set_ki_per_s(if stroke_runs { feeding } else { outside });
        }
        let [pid1, pid2, pid3] = &mut self.angular;
        let [ff1, ff2, ff3] = ff;
        // Joint-sense commands: θ1 = φ1; θ2 runs against φ2; θ follows φ3.
        let mut u = [
            pid1.update(e1, dt, scale, ff1),
            -pid2.update(e2, dt, scale, -ff2),
            pid3.update(e3, dt, scale, ff3),
        ];
        let damping = self.pressure_feedback(&input.measurement.load_pressure_pa, dt);
        for ((u, d), joint) in u.iter_mut().zip(damping).zip(&self.joints) {
            // The feedback is in the cylinder's sense (+ extends); u in the joint's.
            *u -= d * joint.extend_sign();
        }
        // The dither (module docs): each valve's own amplitude, one phase for all three.
        let dither = self.dither_sign();
        for (u, valve) in u.iter_mut().zip(&self.valves) {
            *u += dither * valve.dither_fraction();
        }
        let tilt_ma = if self.adapt_tilt_start_current {
            let z_m = input.measurement.cylinder_length_m.piler;
            // It learns while the pile is not being fed: in Align, and in Feed while the feed
            // does not advance (the lever neutral, or the feed withheld: a tilt stuck in its
            // dead band is what holds it back). A feed that advances drives the toe through
            // the soil, which also holds the cylinder under commanded flow: adapting then
            // would misread the soil (docs/robustness.md, "The tilt start current learnt
            // while the feed waits").
            let learn =
                input.mode == Mode::Align || (input.mode == Mode::Feed && d_dot_applied == 0.0);
            self.tilt_current_ma(u[2], z_m, dt, learn)
        } else {
            self.valves[2].current_ma(u[2])
        };
        let [v1, v2, _] = &self.valves;
        out.valve_ma = [v1.current_ma(u[0]), v2.current_ma(u[1]), tilt_ma].into();
        out.d_m = line.d_m;
        out.d_i_m = line.d_i_m;
        out.s_i_m = line.s_i_m;
        out.d_dot_m_per_s = d_dot_applied;
        out.setpoints = Setpoints::Angular {
            theta1_rad: sol.angles.theta1_rad,
            theta2_rad: sol.angles.theta2_rad,
            theta_rad: theta_d,
        };
        out.errors = [e1, e2, e3].into();
        out.lateral_m = line.frame.s_m(p_meas) - line.s_i_m;
        out.aligned = st.aligned;
        out.reach = reach;
        out.feed_forward = ff.into();
        out.feed_withheld = withheld;
        out.feed_taken_back_s = taken_back_s;
        self.state = State::Angular(st);
        Some([e1, e2, e3])
    }
}

#[cfg(test)]
#[allow(clippy::float_cmp)]
mod tests {
    use super::super::Measurement;
    use super::*;
    use crate::config::ControllerConfig;
    use crate::geometry::LineFrame;

    const DT_S: f64 = 0.01;
    const PHI1_RAD: f64 = 0.698_131_700_797_731_8; // 40°
    const PHI2_RAD: f64 = -1.919_862_177_193_762_2; // −110°

    fn input(mode: Mode, d_dot: f64, d_phi1_rad: f64, theta_rad: f64) -> ControlInput {
        ControlInput {
            mode,
            theta_d_rad: 0.0,
            d_dot_m_per_s: d_dot,
            dt_s: DT_S,
            measurement: Measurement {
                boom_angle_rad: PHI1_RAD + d_phi1_rad,
                arm_angle_rad: PHI1_RAD + d_phi1_rad + PHI2_RAD,
                piler_angle_rad: theta_rad,
                cylinder_length_m: [f64::NAN; 3].into(),
                load_pressure_pa: [f64::NAN; 3].into(),
            },
            ..ControlInput::default()
        }
    }

    /// Engaged and aligned at the nominal posture, in Feed with the lever neutral.
    fn aligned() -> Controller {
        let mut c = Controller::new(ControllerConfig::default()).unwrap();
        for _ in 0..60 {
            c.step(&input(Mode::Align, 0.0, 0.0, 0.0));
        }
        let out = c.step(&input(Mode::Feed, 0.0, 0.0, 0.0));
        assert!(out.aligned);
        c
    }

    fn p_of(c: &Controller, m: &Measurement) -> nalgebra::Vector2<f64> {
        c.linkage.boom_end_abs_m(AbsAngles {
            theta1_rad: m.boom_angle_rad,
            theta2_rad: -m.arm_angle_rad,
        })
    }

    #[test]
    fn the_pressure_feedback_opposes_a_changing_load_pressure_and_leaves_a_steady_one() {
        let mut cfg = ControllerConfig::default();
        cfg.pressure_feedback.boom_per_100bar = 0.5;
        cfg.pressure_feedback.arm_per_100bar = 0.5;
        cfg.pressure_feedback.highpass_s = 0.3;
        let mut with = Controller::new(cfg).unwrap();
        let mut without = Controller::new(ControllerConfig::default()).unwrap();
        let at = |boom_pa: f64, arm_pa: f64, tilt_pa: f64| {
            let mut i = input(Mode::Align, 0.0, 0.0, 0.0);
            i.measurement.load_pressure_pa = [boom_pa, arm_pa, tilt_pa].into();
            i
        };
        let both = |w: &mut Controller, wo: &mut Controller, i: &ControlInput| {
            (w.step(i).valve_ma, wo.step(i).valve_ma)
        };
        // A steady load from the first reading on: no feedback at all (the filter starts
        // there, so the static load is no step).
        for _ in 0..60 {
            let (a, b) = both(&mut with, &mut without, &at(100e5, 80e5, 50e5));
            assert_eq!(a, b);
        }
        // The boom's extending force rises by 20 bar and the tilt's (gain 0) too: the boom
        // meters less towards extension (the DBC: a positive current extends), by about
        // 0.5 × 0.2 of the spool at first, the tilt is untouched.
        let (a, b) = both(&mut with, &mut without, &at(120e5, 80e5, 70e5));
        assert!(a.boom < b.boom - 50.0, "{} vs {}", a.boom, b.boom);
        assert_eq!((a.arm, a.piler), (b.arm, b.piler));
        // Held there, the high-pass forgets it (e^-10 of the step after 3 s).
        let mut last = (a, b);
        for _ in 0..300 {
            last = both(&mut with, &mut without, &at(120e5, 80e5, 70e5));
        }
        assert!((last.0.boom - last.1.boom).abs() < 5.0, "{:?}", last);
        // A falling arm pressure: the arm meters more towards extension.
        let (a, b) = both(&mut with, &mut without, &at(120e5, 60e5, 70e5));
        assert!(a.arm > b.arm + 50.0, "{} vs {}", a.arm, b.arm);
        // A reading that is not finite gives no feedback (the supervisor faults it) and the
        // currents stay finite.
        for _ in 0..300 {
            both(&mut with, &mut without, &at(120e5, 60e5, 70e5));
        }
        let (a, b) = both(&mut with, &mut without, &at(f64::NAN, f64::INFINITY, 70e5));
        assert!(a.iter().all(|x| x.is_finite()));
        assert!((a.boom - b.boom).abs() < 5.0 && (a.arm - b.arm).abs() < 5.0);
    }

    #[test]
    fn the_line_is_captured_where_p_is_when_the_feed_starts() {
        let mut c = aligned();
        // P has moved since the engagement (the boom 1 mrad lower: about 6 mm at P) while the
        // lever was neutral and θ settled; then the operator feeds.
        let moved = input(Mode::Feed, 0.0, -0.001, 0.0);
        for _ in 0..50 {
            c.step(&moved);
        }
        let feed = input(Mode::Feed, 0.05, -0.001, 0.0);
        let out = c.step(&feed);
        assert!(out.d_dot_m_per_s > 0.0, "{:?}", out.feed_withheld);
        let p = p_of(&c, &feed.measurement);
        let frame = LineFrame::new(0.0);
        // Within 0.1 mm of where P is (the capture filter has converged in 0.5 s).
        assert!(
            (out.s_i_m - frame.s_m(p)).abs() < 1e-4,
            "{} vs {}",
            out.s_i_m,
            frame.s_m(p)
        );
        assert!((out.d_i_m - frame.d_m(p)).abs() < 1e-4);
        // No lateral step: the loops start from (almost) zero position error across the line.
        assert!(out.lateral_m.abs() < 1e-4, "{}", out.lateral_m);
        // Once started, the line stays where it was captured.
        let later = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
        assert_eq!(later.s_i_m, out.s_i_m);
    }

    /// Aligned as [`aligned`], with the refusal criterion: 30 mm of lead, a quarter of the
    /// rate, 0.3 s.
    fn aligned_refusing() -> Controller {
        let mut cfg = ControllerConfig::default();
        cfg.feed.refusal = Some(crate::config::RefusalConfig {
            lead_m: 0.03,
            speed_fraction: 0.25,
            time_s: 0.3,
        });
        let mut c = Controller::new(cfg).unwrap();
        for _ in 0..60 {
            c.step(&input(Mode::Align, 0.0, 0.0, 0.0));
        }
        assert!(c.step(&input(Mode::Feed, 0.0, 0.0, 0.0)).aligned);
        c
    }

    /// The Feed input with P measured `along_m` down the line (θd = 0) from the nominal
    /// posture's P.
    fn input_along(c: &Controller, d_dot: f64, along_m: f64) -> ControlInput {
        let mut i = input(Mode::Feed, d_dot, 0.0, 0.0);
        let frame = LineFrame::new(0.0);
        let p0 = p_of(c, &i.measurement);
        let p = frame.point_m(frame.s_m(p0), frame.d_m(p0) + along_m);
        let a = c.linkage.inverse_m(p).unwrap();
        i.measurement.boom_angle_rad = a.theta1_rad;
        i.measurement.arm_angle_rad = -a.theta2_rad;
        i
    }

    #[test]
    fn a_pile_that_stops_following_the_feed_is_refused_until_the_lever_is_released() {
        let mut c = aligned_refusing();
        let m = input(Mode::Feed, 0.05, 0.0, 0.0).measurement;
        let d_p = LineFrame::new(0.0).d_m(p_of(&c, &m));
        // The feed runs at 0.05 m/s while P stands (a boulder): the lead passes 30 mm after
        // 0.6 s, and 0.3 s later the stroke is refused.
        let mut refused_at = None;
        let mut last_fed = None;
        for k in 1..=150 {
            let out = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
            if out.feed_withheld == Some(FeedWithheld::Refusal) {
                refused_at = Some((k, out));
                break;
            }
            assert_eq!(out.feed_withheld, None, "cycle {k}");
            last_fed = Some(out);
        }
        let (k, refused) = refused_at.expect("a standing pile is refused");
        let t_s = f64::from(k) * DT_S;
        assert!((0.85..=1.0).contains(&t_s), "refused after {t_s} s");
        let lead_m = last_fed.unwrap().d_m - d_p;
        assert!(lead_m > 0.03, "lead {lead_m}");
        // The boom and arm stop pushing: the setpoint comes back to PAUSE_LEAD_M ahead of P.
        assert_eq!(refused.d_dot_m_per_s, 0.0);
        assert!(
            (refused.d_m - (d_p + PAUSE_LEAD_M)).abs() < 1e-6,
            "{}",
            refused.d_m
        );
        // It stays refused while the lever is held, even once the pile has come to rest on
        // its setpoint (no lead left): pushing on is the operator's decision.
        for _ in 0..200 {
            let out = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
            assert_eq!(out.feed_withheld, Some(FeedWithheld::Refusal));
            assert_eq!(out.d_m, refused.d_m);
        }
        // Released, then pushed again: the retry feeds.
        assert_eq!(
            c.step(&input(Mode::Feed, 0.0, 0.0, 0.0)).feed_withheld,
            None
        );
        let retry = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
        assert_eq!(retry.feed_withheld, None);
        assert!(retry.d_dot_m_per_s > 0.0);
    }

    #[test]
    fn a_pile_that_lags_the_feed_but_follows_it_is_not_refused() {
        let mut c = aligned_refusing();
        // Stiff ground: P stands until the setpoint is 20 mm ahead, follows at 40 % of the
        // rate until 60 mm behind it, then at the rate (3 s in all): the lead exceeds the
        // criterion's 30 mm for seconds, but the pile moves.
        let (rate, mut along_m, mut d_m) = (0.05, 0.0, None::<f64>);
        let mut lead_max_m: f64 = 0.0;
        for k in 0..300 {
            let out = c.step(&input_along(&c, rate, along_m));
            assert_eq!(out.feed_withheld, None, "cycle {k}");
            let start = *d_m.get_or_insert(out.d_m - out.d_dot_m_per_s * DT_S);
            let lead = out.d_m - start - along_m;
            lead_max_m = lead_max_m.max(lead);
            along_m += if lead < 0.02 && along_m == 0.0 {
                0.0
            } else if lead < 0.06 {
                0.4 * rate * DT_S
            } else {
                rate * DT_S
            };
        }
        assert!(lead_max_m > 0.05, "lead {lead_max_m}");
    }

    #[test]
    fn a_stroke_paused_for_theta_pulls_the_setpoint_back_to_where_p_is() {
        let mut c = aligned();
        // The feed runs 1 s while P stands (the pile refuses): d gets about 50 mm ahead.
        for _ in 0..100 {
            c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
        }
        let m = input(Mode::Feed, 0.05, 0.0, 0.0).measurement;
        let d_p = LineFrame::new(0.0).d_m(p_of(&c, &m));
        let ahead = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
        assert!(ahead.d_m - d_p > 0.04, "{} vs {d_p}", ahead.d_m);
        // The lever released with θ off: the operator's stop holds the setpoint.
        let off = 2.0_f64.to_radians();
        let held = c.step(&input(Mode::Feed, 0.0, 0.0, off));
        assert_eq!(held.feed_withheld, None);
        assert_eq!(held.d_m, ahead.d_m);
        // The lever pushed with θ off: the feed is withheld and the setpoint comes back to
        // PAUSE_LEAD_M ahead of P, once; it stays there while the pause lasts.
        let paused = c.step(&input(Mode::Feed, 0.05, 0.0, off));
        assert_eq!(paused.feed_withheld, Some(FeedWithheld::NotAligned));
        assert!(
            (paused.d_m - (d_p + PAUSE_LEAD_M)).abs() < 1e-6,
            "{} vs {d_p}",
            paused.d_m
        );
        // The distance taken back, at the commanded 0.05 m/s, is reported as feed time lost.
        let back_m = ahead.d_m - paused.d_m;
        assert!(
            (paused.feed_taken_back_s - back_m / 0.05).abs() < 1e-9,
            "{} s for {back_m} m",
            paused.feed_taken_back_s
        );
        let still = c.step(&input(Mode::Feed, 0.05, 0.0, off));
        assert_eq!(still.d_m, paused.d_m);
        assert_eq!(still.feed_taken_back_s, 0.0);
        assert_eq!(held.feed_taken_back_s, 0.0);
        // The line itself has not moved.
        assert_eq!((still.s_i_m, still.d_i_m), (ahead.s_i_m, ahead.d_i_m));
    }

    #[test]
    fn the_line_is_captured_through_p_filtered_not_through_one_noisy_sample() {
        let mut c = aligned();
        // The boom inclinometer's noise: ±2 mrad alternating (about ±12 mm at P) around the
        // posture where P is; the feed starts on a sample at +2 mrad.
        let noise = 0.002;
        for k in 0..50 {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            c.step(&input(Mode::Feed, 0.0, sign * noise, 0.0));
        }
        let out = c.step(&input(Mode::Feed, 0.05, noise, 0.0));
        assert!(out.d_dot_m_per_s > 0.0, "{:?}", out.feed_withheld);
        let frame = LineFrame::new(0.0);
        let at = |p: nalgebra::Vector2<f64>| nalgebra::Vector2::new(frame.s_m(p), frame.d_m(p));
        let mean = at(p_of(&c, &input(Mode::Feed, 0.0, 0.0, 0.0).measurement));
        let sample = at(p_of(&c, &input(Mode::Feed, 0.0, noise, 0.0).measurement));
        let captured = nalgebra::Vector2::new(out.s_i_m, out.d_i_m);
        assert!(
            (sample - mean).norm() > 0.01,
            "the noise moves P by {}",
            (sample - mean).norm()
        );
        assert!(
            (captured - mean).norm() < 0.15 * (sample - mean).norm(),
            "captured {} mm from the mean P, the sample is {} mm",
            (captured - mean).norm() * 1e3,
            (sample - mean).norm() * 1e3
        );
    }

    #[test]
    fn the_tilt_start_current_adapts_while_the_feed_waits_only_when_configured() {
        let standing = |mode: Mode, d_dot: f64, theta_deg: f64| {
            let mut i = input(mode, d_dot, 0.0, theta_deg.to_radians());
            // The tilt cylinder stands although the error asks for flow.
            i.measurement.cylinder_length_m = [2.0, 2.0, 2.0].into();
            i
        };
        let mut cfg = ControllerConfig::default();
        cfg.alignment.adapt_tilt_start_current = true;
        let mut on = Controller::new(cfg.clone()).unwrap();
        let mut off = Controller::new(ControllerConfig::default()).unwrap();
        let configured = off.deadband_estimate_ma().piler;
        for _ in 0..100 {
            on.step(&standing(Mode::Align, 0.0, 1.0));
            off.step(&standing(Mode::Align, 0.0, 1.0));
        }
        let learnt = on.deadband_estimate_ma().piler;
        assert!(learnt > configured + 20.0, "{learnt} vs {configured}");
        assert_eq!(off.deadband_estimate_ma().piler, configured);
        // In Feed with the lever pushed but the feed withheld (1° is beyond the hold
        // tolerance), it goes on learning.
        for _ in 0..50 {
            let out = on.step(&standing(Mode::Feed, 0.05, 1.0));
            assert_eq!(out.d_dot_m_per_s, 0.0);
            assert_eq!(out.feed_withheld, Some(FeedWithheld::NotAligned));
        }
        let waited = on.deadband_estimate_ma().piler;
        assert!(waited > learnt + 10.0, "{waited} vs {learnt}");
        // It drives the tilt: the same command asks for more current than the data sheet.
        let a = on
            .step(&standing(Mode::Feed, 0.0, 1.0))
            .valve_ma
            .piler
            .abs();
        let b = off
            .step(&standing(Mode::Feed, 0.0, 1.0))
            .valve_ma
            .piler
            .abs();
        assert!(a > b + 20.0, "{a} vs {b}");

        // While the feed advances it is frozen, although the tilt still stands under
        // commanded flow (the soil, not the valve, would be holding it).
        let mut feeding = Controller::new(cfg).unwrap();
        let theta_deg = -0.18; // within the alignment tolerance (0.2°): aligned, the feed advances
        for _ in 0..60 {
            feeding.step(&standing(Mode::Align, 0.0, theta_deg));
        }
        let before = feeding.deadband_estimate_ma().piler;
        let mut asked_ma = 0.0_f64;
        for _ in 0..100 {
            let out = feeding.step(&standing(Mode::Feed, 0.05, theta_deg));
            assert!(out.d_dot_m_per_s > 0.0, "{out:?}");
            asked_ma = asked_ma.max(out.valve_ma.piler.abs());
        }
        assert!(
            asked_ma > before + 10.0,
            "{asked_ma} vs {before}: no flow asked, no check"
        );
        assert_eq!(feeding.deadband_estimate_ma().piler, before);
    }

    #[test]
    fn the_feed_ramp_limits_the_rate_change_per_cycle_and_restarts_from_rest_or_its_start() {
        // Without the key the first feeding cycle applies the whole command.
        let mut step = aligned();
        let out = step.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
        assert!(
            (out.d_dot_m_per_s - 0.05).abs() < 1e-9,
            "{}",
            out.d_dot_m_per_s
        );
        // With 0.02 m/s² the rate rises by 0.2 mm/s per 10 ms cycle to the command.
        let mut cfg = ControllerConfig::default();
        cfg.feed.accel_m_per_s2 = Some(0.02);
        let mut c = Controller::new(cfg).unwrap();
        for _ in 0..60 {
            c.step(&input(Mode::Align, 0.0, 0.0, 0.0));
        }
        let mut last = 0.0;
        for k in 1..=300 {
            let out = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
            assert!(out.d_dot_m_per_s - last <= 0.02 * DT_S + 1e-9, "cycle {k}");
            if k == 1 {
                assert!((out.d_dot_m_per_s - 0.02 * DT_S).abs() < 1e-9);
            }
            last = out.d_dot_m_per_s;
        }
        assert!((last - 0.05).abs() < 1e-9, "{last}");
        // Half the lever: the rate falls at once, not along the ramp.
        let half = c.step(&input(Mode::Feed, 0.025, 0.0, 0.0));
        assert!(
            (half.d_dot_m_per_s - 0.025).abs() < 1e-9,
            "{}",
            half.d_dot_m_per_s
        );
        // Lever back to neutral: the feed stops at once, and the next push starts from rest
        // again.
        assert_eq!(c.step(&input(Mode::Feed, 0.0, 0.0, 0.0)).d_dot_m_per_s, 0.0);
        let again = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
        assert!(again.d_dot_m_per_s <= 0.02 * DT_S + 1e-9);

        // With a start fraction of 0.3 the stroke starts at 0.3 × the command and ramps on
        // from there; a restart within the stroke ramps from rest.
        let mut cfg = ControllerConfig::default();
        cfg.feed.accel_m_per_s2 = Some(0.02);
        cfg.feed.ramp_start_fraction = Some(0.3);
        let mut c = Controller::new(cfg).unwrap();
        for _ in 0..60 {
            c.step(&input(Mode::Align, 0.0, 0.0, 0.0));
        }
        let first = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0)).d_dot_m_per_s;
        assert!((first - 0.015).abs() < 1e-9, "{first}");
        let second = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0)).d_dot_m_per_s;
        assert!((second - (0.015 + 0.02 * DT_S)).abs() < 1e-9, "{second}");
        assert_eq!(c.step(&input(Mode::Feed, 0.0, 0.0, 0.0)).d_dot_m_per_s, 0.0);
        let restart = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0)).d_dot_m_per_s;
        assert!((restart - 0.02 * DT_S).abs() < 1e-9, "{restart}");
    }

    #[test]
    fn a_tilt_integrating_while_feeding_only_holds_its_integral_in_align() {
        let mut cfg = ControllerConfig::default();
        cfg.pid.angular.tilt_integrate = crate::config::IntegrateWhen::Feeding;
        let mut feeding_only = Controller::new(cfg).unwrap();
        let mut always = Controller::new(ControllerConfig::default()).unwrap();
        // 1 s in Align with θ 0.1° off (within the tolerance): only "always" integrates.
        let off = 0.1f64.to_radians();
        for _ in 0..100 {
            feeding_only.step(&input(Mode::Align, 0.0, 0.0, off));
            always.step(&input(Mode::Align, 0.0, 0.0, off));
        }
        assert_eq!(feeding_only.angular[2].integral(), 0.0);
        assert!(always.angular[2].integral().abs() > 1e-4);
        // Feeding, it integrates: the stroke starts once θ has settled (0.5 s), then 0.5 s on.
        for _ in 0..100 {
            feeding_only.step(&input(Mode::Feed, 0.05, 0.0, off));
        }
        assert!(feeding_only.angular[2].integral().abs() > 1e-4);
    }

    #[test]
    fn the_tilt_integral_builds_at_the_feeding_gain_only_while_the_stroke_runs() {
        let mut cfg = ControllerConfig::default();
        let ki = cfg.pid.angular.tilt.ki_per_s;
        cfg.pid.angular.tilt_ki_feeding_per_s = Some(4.0 * ki);
        let mut fast = Controller::new(cfg).unwrap();
        let mut plain = Controller::new(ControllerConfig::default()).unwrap();
        // In Align both integrate at tilt.ki_per_s: θ 0.1° off, within the tolerance.
        let off = 0.1f64.to_radians();
        for _ in 0..100 {
            fast.step(&input(Mode::Align, 0.0, 0.0, off));
            plain.step(&input(Mode::Align, 0.0, 0.0, off));
        }
        assert_eq!(fast.angular[2].integral(), plain.angular[2].integral());
        // The stroke starts once θ has settled (0.5 s at θ = θd); then 1 s feeding 0.1° off.
        for c in [&mut fast, &mut plain] {
            for _ in 0..60 {
                c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
            }
        }
        let (fast_start, plain_start) = (fast.angular[2].integral(), plain.angular[2].integral());
        for _ in 0..100 {
            let out = fast.step(&input(Mode::Feed, 0.05, 0.0, off));
            assert!(out.d_dot_m_per_s > 0.0, "{:?}", out.feed_withheld);
            plain.step(&input(Mode::Feed, 0.05, 0.0, off));
        }
        let grew_fast = fast.angular[2].integral() - fast_start;
        let grew_plain = plain.angular[2].integral() - plain_start;
        assert!(grew_plain.abs() > 1e-5, "{grew_plain}");
        assert!(
            (grew_fast / grew_plain - 4.0).abs() < 0.05,
            "{grew_fast} vs {grew_plain}"
        );
    }

    #[test]
    fn a_stroke_waits_until_theta_has_settled_within_the_tolerance() {
        let mut c = aligned();
        // θ swings out of the tolerance (0.3° > 0.2°, still within the 0.5° hold band, so
        // still aligned): the feed is withheld while it settles.
        let swing = 0.3f64.to_radians();
        let out = c.step(&input(Mode::Feed, 0.05, 0.0, swing));
        assert!(out.aligned);
        assert_eq!(out.d_dot_m_per_s, 0.0);
        assert_eq!(out.feed_withheld, Some(FeedWithheld::Settling));
        // Back within the tolerance: still withheld until the settling time (0.5 s) passed.
        let mut started_after = None;
        for k in 1..=100 {
            let out = c.step(&input(Mode::Feed, 0.05, 0.0, 0.0));
            if out.d_dot_m_per_s > 0.0 {
                started_after = Some(k);
                break;
            }
            assert_eq!(out.feed_withheld, Some(FeedWithheld::Settling));
        }
        let k = started_after.expect("the stroke never started");
        assert!((49..=51).contains(&k), "started after {k} cycles");
    }

    #[test]
    fn after_the_wait_the_stroke_starts_near_the_middle_of_the_tolerance_not_at_its_edge() {
        let mut c = aligned();
        // θ hunts 1.5, 0.9, 1.5 and 0 × the alignment tolerance (0.2° here), 0.3 s each:
        // never the 0.5 s within it that the settling asks, and within the hold band. At the
        // end of the 1.5 s wait θ is at 0.9 × the tolerance: within it, but beyond 3/4 of it,
        // so the stroke waits for the phase at 0.
        let tol = c.align_tol_rad;
        let phases = [1.5 * tol, 0.9 * tol, 1.5 * tol, 0.0];
        let mut first_feed = None;
        for k in 0..400_u32 {
            let theta = phases[(k / 30) as usize % phases.len()];
            let out = c.step(&input(Mode::Feed, 0.05, 0.0, theta));
            if out.d_dot_m_per_s > 0.0 {
                first_feed = Some((f64::from(k) * DT_S, theta));
                break;
            }
        }
        let (t, theta) = first_feed.expect("the stroke never started");
        assert_eq!(theta, 0.0, "started at θ = {}°", theta.to_degrees());
        assert!((2.1..=2.15).contains(&t), "started at {t} s");
    }

    #[test]
    fn a_hunting_tilt_starts_the_stroke_after_waiting_three_settling_times() {
        let mut c = aligned();
        // θ hunts: 0.3 s out of the tolerance, 0.3 s in, never the 0.5 s the settling asks.
        let swing = 0.3f64.to_radians();
        let mut first_feed_s = None;
        for k in 0..400_u32 {
            let theta = if (k / 30) % 2 == 0 { swing } else { 0.0 };
            let out = c.step(&input(Mode::Feed, 0.05, 0.0, theta));
            if out.d_dot_m_per_s > 0.0 {
                assert_eq!(theta, 0.0, "started outside the tolerance");
                first_feed_s = Some(f64::from(k) * DT_S);
                break;
            }
        }
        let t = first_feed_s.expect("a hunting tilt withheld the stroke for ever");
        // 3 × 0.5 s of waiting, then the next cycle within the tolerance (1.5 s: a window in).
        assert!((1.5..=1.85).contains(&t), "started at {t} s");
    }
}
