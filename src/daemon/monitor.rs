//! `sheetpilerd monitor`: what the operator and the technician see, decoded with the
//! project's codec. This module is the sans-I/O half: [`MonitorState`] takes decoded frames
//! with their times, [`MonitorState::view`] gives the [`MonitorView`] the terminal draws (in
//! [`super::monitor_ui`], which only renders and reads; it has no way to send a frame).

use std::collections::{BTreeMap, VecDeque};

use crate::can::{
    self, Addresses, DaemonDiag, DaemonErrorCounts, DaemonStatus, DaemonTracking, Dm1,
    FeedWithheldReason, Frame, Message, ValveCommand, ValveStatus,
};
use crate::core::fault::Fault;
use crate::core::per_joint::PerJoint;

/// The tracking bounds the gauges show (the nominal stroke's: 20 mm max / 5 mm RMS lateral,
/// 0.15° max orientation).
pub const LATERAL_BOUND_MM: f64 = 20.0;
/// Orientation (verticality) bound of the tracking, degrees.
pub const ORIENTATION_BOUND_DEG: f64 = 0.15;

/// Frames of one message (by name, e.g. `BoomIncl`).
#[derive(Debug, Clone, Default)]
struct MessageStats {
    count: u64,
    last_us: Option<u64>,
    recent_us: VecDeque<u64>,
    period_ms: u32,
}

/// The monitor's whole state.
#[derive(Debug, Clone)]
pub struct MonitorState {
    addresses: Addresses,
    /// The ValveCmd integrity profile the daemon sends in (`bus.valve_integrity`).
    integrity: can::IntegrityProfile,
    orientation_fault_bound_deg: f64,
    now_us: u64,
    messages: BTreeMap<&'static str, MessageStats>,
    status: Option<DaemonStatus>,
    tracking: Option<DaemonTracking>,
    valve_cmd: Option<ValveCommand>,
    valve_status: Option<ValveStatus>,
    dm1: Option<Dm1>,
    diag: Option<DaemonDiag>,
    error_counts: Option<DaemonErrorCounts>,
    /// When the daemon sent Cannot Claim (it lost its J1939 address and fell silent).
    cannot_claim_us: Option<u64>,
    undecoded: u64,
    recent_bits: VecDeque<(u64, u32)>,
    mode_changes: VecDeque<String>,
}

/// A message's line in the view.
#[derive(Debug, Clone, PartialEq)]
pub struct MessageLine {
    /// DBC name.
    pub name: &'static str,
    /// Frames seen.
    pub count: u64,
    /// Frames in the last second.
    pub rate_per_s: f64,
    /// Time since the last frame, ms (None: never seen).
    pub age_ms: Option<f64>,
    /// Older than three periods (the DBC's cycle time).
    pub stale: bool,
}

/// What the screen shows, computed from the state; no terminal types.
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorView {
    /// Daemon mode, e.g. `Feed` (`no DaemonStatus` before the first).
    pub mode: String,
    /// Why the feed is withheld (empty while feeding, or when nothing is known).
    pub withheld: Vec<&'static str>,
    /// Enable held, levers neutral, aligned, valves enabled.
    pub bits: [bool; 4],
    /// Orientation error, degrees.
    pub orientation_deg: Option<f64>,
    /// Its tracking bound and the supervisor's fault bound, degrees.
    pub orientation_bounds_deg: (f64, f64),
    /// Lateral deviation of P from the line, mm.
    pub lateral_mm: Option<f64>,
    /// Its bound, mm.
    pub lateral_bound_mm: f64,
    /// Feed coordinate d, m.
    pub feed_coordinate_m: Option<f64>,
    /// Feed rate ḋ, mm/s.
    pub feed_rate_mm_per_s: Option<f64>,
    /// Reach status as the daemon reports it.
    pub reach: String,
    /// Valve command currents (boom, arm, tilt), mA, and enables.
    pub valve_cmd: Option<(PerJoint<f64>, PerJoint<bool>)>,
    /// Valve driver's measured currents, mA, and its state.
    pub valve_measured: Option<(PerJoint<f64>, String)>,
    /// Active faults, one line each: name, code, SPN, FMI, description.
    pub faults: Vec<String>,
    /// Per message: rate and age.
    pub messages: Vec<MessageLine>,
    /// Bus load over the last second, % of 500 kbit/s (worst-case stuffing).
    pub bus_load_pct: f64,
    /// Frames that did not decode.
    pub undecoded: u64,
    /// CAN controller state, link, TX/RX error counters (DaemonDiag; empty before the first).
    pub can_state: String,
    /// The daemon's error counters: decode errors, link-down events, error frames per class.
    pub error_counters: String,
    /// Rate faults held by their leaky bucket after their cause ended, with the clear time.
    pub rate_holds: Vec<String>,
    /// The last mode changes, newest last.
    pub mode_changes: Vec<String>,
    /// The view's time, s.
    pub now_s: f64,
}

const BITRATE_BIT_PER_S: f64 = 500_000.0;

impl MonitorState {
    /// The same monitor reading ValveCmd in the integrity profile `integrity` (default
    /// `crc8`; the daemon's `bus.valve_integrity`).
    #[must_use]
    pub fn with_integrity(mut self, integrity: can::IntegrityProfile) -> Self {
        self.integrity = integrity;
        self
    }

    /// A monitor for a bus with these addresses; `orientation_fault_bound_deg` is the
    /// supervisor's orientation fault bound.
    #[must_use]
    pub fn new(addresses: Addresses, orientation_fault_bound_deg: f64) -> Self {
        Self {
            addresses,
            integrity: can::IntegrityProfile::default(),
            orientation_fault_bound_deg,
            now_us: 0,
            messages: BTreeMap::new(),
            status: None,
            tracking: None,
            valve_cmd: None,
            valve_status: None,
            dm1: None,
            diag: None,
            error_counts: None,
            cannot_claim_us: None,
            undecoded: 0,
            recent_bits: VecDeque::new(),
            mode_changes: VecDeque::new(),
        }
    }

    /// Advances the clock without a frame (ages grow).
    pub fn tick(&mut self, now_us: u64) {
        self.now_us = self.now_us.max(now_us);
        self.prune();
    }

    fn prune(&mut self) {
        // The last second: (now − 1 s, now].
        let Some(horizon) = self.now_us.checked_sub(1_000_000) else {
            return;
        };
        while self.recent_bits.front().is_some_and(|(t, _)| *t <= horizon) {
            self.recent_bits.pop_front();
        }
        for m in self.messages.values_mut() {
            while m.recent_us.front().is_some_and(|t| *t <= horizon) {
                m.recent_us.pop_front();
            }
        }
    }

    /// Takes one frame seen at `t_us`.
    pub fn on_frame(&mut self, t_us: u64, frame: &Frame) {
        self.now_us = self.now_us.max(t_us);
        self.recent_bits.push_back((
            t_us,
            can::bus_load::frame_bits_worst_case(frame.payload().len())
                + can::bus_load::INTERFRAME_BITS,
        ));
        let message = match can::decode_with(frame, &self.addresses, self.integrity) {
            Ok(m) => m,
            Err(_) => {
                self.undecoded += 1;
                self.prune();
                return;
            }
        };
        let spec = message.spec();
        let stats = self.messages.entry(spec.name).or_default();
        stats.count += 1;
        stats.last_us = Some(t_us);
        stats.recent_us.push_back(t_us);
        stats.period_ms = spec.cycle_time_ms;
        match message {
            Message::DaemonStatus(s) => {
                if let Some(old) = self.status
                    && old.mode != s.mode
                {
                    self.mode_changes.push_back(format!(
                        "{:>9.2} s  {:?} → {:?}",
                        us_to_s(t_us),
                        old.mode,
                        s.mode
                    ));
                    if self.mode_changes.len() > 6 {
                        self.mode_changes.pop_front();
                    }
                }
                self.status = Some(s);
            }
            Message::DaemonTracking(t) => self.tracking = Some(t),
            Message::ValveCommand(c) => self.valve_cmd = Some(c),
            // The Axiomatic profile's per-section frames, shown as one signed command.
            Message::AxValveCommand(section, c) => {
                let mut cmd = self.valve_cmd.unwrap_or(ValveCommand {
                    current_ma: [0.0; 3],
                    enabled: [false; 3],
                    counter: 0,
                });
                let i = section.index();
                if let (Some(current), Some(enabled)) =
                    (cmd.current_ma.get_mut(i), cmd.enabled.get_mut(i))
                {
                    *current = c.signed_ma();
                    *enabled = c.enabled;
                }
                self.valve_cmd = Some(cmd);
            }
            Message::ValveStatus(s) => self.valve_status = Some(s),
            Message::Dm1(d) => self.dm1 = Some(d),
            Message::DaemonDiag(d) => self.diag = Some(d),
            Message::DaemonErrorCounts(c) => self.error_counts = Some(c),
            Message::AddressClaimed(a) if a.source_address == can::addresses::NULL_ADDRESS => {
                self.cannot_claim_us = Some(t_us);
            }
            _ => {}
        }
        self.prune();
    }

    /// The view at the current time.
    #[must_use]
    pub fn view(&self) -> MonitorView {
        let status = self.status;
        let mut withheld = Vec::new();
        if let Some(s) = status {
            use can::DaemonMode as M;
            let feeding = super::mode::feeds_on_bus(s.mode, s.feed_rate_mm_per_s);
            if !feeding {
                if s.active_fault != 0 {
                    withheld.push("fault active");
                }
                if !s.enable_held {
                    withheld.push("enable not held");
                }
                if matches!(s.mode, M::Align) && !s.aligned {
                    withheld.push("aligning (not yet within tolerance)");
                }
                if matches!(s.mode, M::Hold) {
                    withheld.push("hold");
                }
                if s.mode == M::Feed && s.joystick_neutral {
                    withheld.push("feed lever neutral");
                }
                if !s.valves_enabled {
                    withheld.push("valves disabled");
                }
                if !matches!(s.reach_status, can::ReachStatus::Ok) {
                    withheld.push("reach limit");
                }
                if let Some(d) = self.diag {
                    withheld.extend(withheld_reason_text(d.feed_withheld));
                }
            }
        }
        let mut faults = Vec::new();
        if let Some(s) = status
            && s.active_fault != 0
        {
            match Fault::from_code(s.active_fault) {
                Some(f) => faults.push(format!(
                    "{} (code {}, SPN {}, FMI {}): {}",
                    f.name(),
                    f.code(),
                    f.spn(),
                    f.fmi().code(),
                    f.description()
                )),
                None => faults.push(format!("unknown fault code {}", s.active_fault)),
            }
        }
        if let Some(t) = self.cannot_claim_us {
            let f = Fault::AddressClaimLost;
            faults.push(format!(
                "{} (code {}, SPN {}) at {:.2} s: Cannot Claim on the bus; the daemon sends nothing until restarted",
                f.name(),
                f.code(),
                f.spn(),
                us_to_s(t)
            ));
        }
        if let Some(d) = self.dm1
            && d.spn != 0
        {
            let name = (1..=u8::MAX)
                .filter_map(Fault::from_code)
                .find(|f| f.spn() == d.spn)
                .map_or("unknown SPN", Fault::name);
            faults.push(format!(
                "DM1: SPN {} FMI {} occurrences {} ({name})",
                d.spn, d.fmi, d.occurrence_count
            ));
        }
        let messages = self
            .messages
            .iter()
            .map(|(name, m)| {
                let age_ms = m
                    .last_us
                    .map(|t| us_to_s(self.now_us.saturating_sub(t)) * 1e3);
                #[allow(clippy::cast_precision_loss)]
                let rate_per_s = m.recent_us.len() as f64;
                MessageLine {
                    name,
                    count: m.count,
                    rate_per_s,
                    age_ms,
                    stale: m.period_ms > 0
                        && age_ms.is_some_and(|a| a > 3.0 * f64::from(m.period_ms)),
                }
            })
            .collect();
        let bits: u64 = self.recent_bits.iter().map(|(_, b)| u64::from(*b)).sum();
        #[allow(clippy::cast_precision_loss)]
        let bus_load_pct = bits as f64 / BITRATE_BIT_PER_S * 100.0;
        let (can_state, rate_holds) = self.diag.map_or_else(
            || (String::new(), Vec::new()),
            |d| {
                let counters = d.error_counters.map_or_else(
                    || "TEC/REC n/a".to_owned(),
                    |(tx, rx)| format!("TEC {tx} REC {rx}"),
                );
                let state = format!(
                    "CAN {}   link {}{}   {counters}",
                    can_state_text(d.can_state),
                    if d.link_up { "up" } else { "DOWN" },
                    if d.link_watched { "" } else { " (not watched)" }
                );
                let mut holds = Vec::new();
                for (held, fault) in [
                    (d.decode_rate_held_past_cause, Fault::DecodeErrorRate),
                    (d.bus_error_rate_held_past_cause, Fault::BusErrorRate),
                    (d.overrun_rate_held_past_cause, Fault::CycleOverrun),
                ] {
                    if held {
                        holds.push(format!(
                            "{}: cause ended, held by its rate limit (clears in ≤ {:.1} s)",
                            fault.name(),
                            d.rate_fault_clear_s
                        ));
                    }
                }
                (state, holds)
            },
        );
        let mut error_counters = self.diag.map_or_else(String::new, |d| {
            format!(
                "decode errors {}   link-down {}   decode bucket {:.1}",
                d.decode_errors, d.bus_down_events, d.decode_bucket_level
            )
        });
        if let Some(c) = self.error_counts {
            error_counters.push_str(&format!(
                "   error frames: bus-off {} passive {} warning {} protocol {} ack {} lost-arb {} overflow {} restarted {}",
                c.bus_off, c.error_passive, c.warning, c.protocol, c.ack, c.lost_arbitration,
                c.overflow, c.restarted
            ));
        }
        MonitorView {
            can_state,
            error_counters,
            rate_holds,
            mode: status.map_or_else(|| "no DaemonStatus".into(), |s| format!("{:?}", s.mode)),
            withheld,
            bits: status.map_or([false; 4], |s| {
                [
                    s.enable_held,
                    s.joystick_neutral,
                    s.aligned,
                    s.valves_enabled,
                ]
            }),
            orientation_deg: self.tracking.map(|t| t.orientation_error_deg),
            orientation_bounds_deg: (ORIENTATION_BOUND_DEG, self.orientation_fault_bound_deg),
            lateral_mm: self.tracking.map(|t| t.lateral_deviation_mm),
            lateral_bound_mm: LATERAL_BOUND_MM,
            feed_coordinate_m: status.map(|s| s.feed_coordinate_mm / 1e3),
            feed_rate_mm_per_s: status.map(|s| s.feed_rate_mm_per_s),
            reach: status.map_or_else(String::new, |s| format!("{:?}", s.reach_status)),
            valve_cmd: self
                .valve_cmd
                .map(|c| (c.current_ma.into(), c.enabled.into())),
            valve_measured: self.valve_status.map(|s| {
                (
                    s.measured_ma.into(),
                    format!("{:?}/{:?}", s.state, s.reason),
                )
            }),
            faults,
            messages,
            bus_load_pct,
            undecoded: self.undecoded,
            mode_changes: self.mode_changes.iter().cloned().collect(),
            now_s: us_to_s(self.now_us),
        }
    }
}

#[allow(clippy::cast_precision_loss)]
/// The controller's feed-withheld reason in words (None when not withheld).
fn withheld_reason_text(reason: FeedWithheldReason) -> Option<&'static str> {
    match reason {
        FeedWithheldReason::None => None,
        FeedWithheldReason::NotAligned => Some("controller: not aligned"),
        FeedWithheldReason::Settling => Some("controller: settling before restart"),
        FeedWithheldReason::Reach => Some("controller: reach limit ahead"),
        FeedWithheldReason::InvalidCommand => Some("controller: invalid feed command"),
        FeedWithheldReason::StrokeComplete => Some("controller: stroke complete"),
        FeedWithheldReason::Refusal => Some("controller: refusal (the pile does not follow)"),
    }
}

fn can_state_text(state: can::CanControllerState) -> &'static str {
    match state {
        can::CanControllerState::ErrorActive => "error-active",
        can::CanControllerState::Warning => "WARNING",
        can::CanControllerState::ErrorPassive => "ERROR-PASSIVE",
        can::CanControllerState::BusOff => "BUS-OFF",
    }
}

fn us_to_s(t_us: u64) -> f64 {
    t_us as f64 / 1e6
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::can::{DaemonMode, ReachStatus};

    fn frame(m: &Message) -> Frame {
        can::encode(m, &Addresses::default()).unwrap()
    }

    fn status(mode: DaemonMode, fault: u8, rate: f64) -> Message {
        Message::DaemonStatus(DaemonStatus {
            mode,
            counter: 0,
            active_fault: fault,
            feed_coordinate_mm: 1234.5,
            feed_rate_mm_per_s: rate,
            reach_status: ReachStatus::Ok,
            enable_held: fault == 0,
            joystick_neutral: false,
            aligned: true,
            valves_enabled: fault == 0,
        })
    }

    #[test]
    fn a_cannot_claim_on_the_bus_is_shown_as_the_lost_address() {
        let mut m = MonitorState::new(Addresses::default(), 1.146);
        let ours = can::AddressClaim {
            source_address: 0xA0,
            name: can::J1939Name::default(),
        };
        m.on_frame(1_000, &frame(&Message::AddressClaimed(ours)));
        assert!(m.view().faults.is_empty(), "a claim is not a fault");
        let lost = can::AddressClaim {
            source_address: can::addresses::NULL_ADDRESS,
            ..ours
        };
        m.on_frame(2_500_000, &frame(&Message::AddressClaimed(lost)));
        let v = m.view();
        assert!(
            v.faults
                .iter()
                .any(|f| f.starts_with("address_claim_lost (code 46") && f.contains("2.50 s")),
            "{:?}",
            v.faults
        );
    }

    #[test]
    fn decoded_frames_become_the_view() {
        let mut m = MonitorState::new(Addresses::default(), 1.146);
        assert_eq!(m.view().mode, "no DaemonStatus");
        for i in 0..100u64 {
            m.on_frame(i * 10_000, &frame(&status(DaemonMode::Feed, 0, 50.0)));
            m.on_frame(
                i * 10_000,
                &frame(&Message::DaemonTracking(DaemonTracking {
                    lateral_deviation_mm: -3.21,
                    orientation_error_deg: 0.042,
                    boom_error_deg: 0.0,
                    arm_error_deg: 0.0,
                })),
            );
        }
        let v = m.view();
        assert_eq!(v.mode, "Feed");
        assert!(v.withheld.is_empty(), "{:?}", v.withheld);
        assert_eq!(v.lateral_mm, Some(-3.21));
        assert_eq!(v.orientation_deg, Some(0.042));
        assert_eq!(v.feed_coordinate_m, Some(1.2345));
        let status_line = v
            .messages
            .iter()
            .find(|l| l.name == "DaemonStatus")
            .unwrap();
        assert_eq!(status_line.count, 100);
        assert!(
            (status_line.rate_per_s - 100.0).abs() <= 1.0,
            "{status_line:?}"
        );
        assert!(!status_line.stale);
        // 100 status and 100 tracking frames in the last second, worst-case bits each.
        let bits = |m: &Message| {
            f64::from(
                can::bus_load::frame_bits_worst_case(frame(m).payload().len())
                    + can::bus_load::INTERFRAME_BITS,
            )
        };
        let tracking = Message::DaemonTracking(DaemonTracking {
            lateral_deviation_mm: 0.0,
            orientation_error_deg: 0.0,
            boom_error_deg: 0.0,
            arm_error_deg: 0.0,
        });
        let expected = 100.0 * (bits(&status(DaemonMode::Feed, 0, 0.0)) + bits(&tracking)) / 5000.0;
        assert!(
            (v.bus_load_pct - expected).abs() < 1e-9,
            "{} vs {expected}",
            v.bus_load_pct
        );

        // A fault: named with its SPN/FMI, the feed withheld, ages grow once frames stop.
        m.on_frame(1_000_000, &frame(&status(DaemonMode::Fault, 12, 0.0)));
        m.on_frame(
            1_000_000,
            &frame(&Message::Dm1(Dm1 {
                lamps: can::Dm1Lamps::OFF,
                spn: 520_204,
                fmi: 9,
                occurrence_count: 1,
            })),
        );
        m.tick(1_100_000);
        let v = m.view();
        assert_eq!(v.mode, "Fault");
        assert!(v.faults[0].starts_with("arm_stroke_timeout (code 12, SPN 520204, FMI 9)"));
        assert!(
            v.faults[1].contains("SPN 520204 FMI 9") && v.faults[1].contains("arm_stroke_timeout")
        );
        assert!(v.withheld.contains(&"fault active"));
        assert_eq!(v.mode_changes.len(), 1);
        let tracking = v
            .messages
            .iter()
            .find(|l| l.name == "DaemonTracking")
            .unwrap();
        assert!(tracking.stale && tracking.age_ms.unwrap() > 100.0);
    }

    #[test]
    fn daemon_diag_shows_can_state_counters_holds_and_the_withheld_reason() {
        let mut m = MonitorState::new(Addresses::default(), 1.0);
        // Feed with the lever pushed but ḋ = 0: the controller says why.
        m.on_frame(0, &frame(&status(DaemonMode::Feed, 0, 0.0)));
        let diag = DaemonDiag {
            can_state: can::CanControllerState::ErrorPassive,
            link_up: true,
            error_counters: Some((130, 4)),
            decode_rate_held_past_cause: true,
            bus_error_rate_held_past_cause: false,
            overrun_rate_held_past_cause: false,
            link_watched: true,
            feed_withheld: FeedWithheldReason::NotAligned,
            counter: 0,
            decode_bucket_level: 42.5,
            rate_fault_clear_s: 6.5,
            decode_errors: 255,
            bus_down_events: 1,
        };
        m.on_frame(0, &frame(&Message::DaemonDiag(diag)));
        m.on_frame(
            0,
            &frame(&Message::DaemonErrorCounts(DaemonErrorCounts {
                error_passive: 2,
                protocol: 17,
                ..DaemonErrorCounts::default()
            })),
        );
        let v = m.view();
        assert!(
            v.withheld.contains(&"controller: not aligned"),
            "{:?}",
            v.withheld
        );
        assert_eq!(v.can_state, "CAN ERROR-PASSIVE   link up   TEC 130 REC 4");
        assert_eq!(v.rate_holds.len(), 1);
        assert!(
            v.rate_holds[0].starts_with("decode_error_rate: cause ended")
                && v.rate_holds[0].contains("6.5 s"),
            "{:?}",
            v.rate_holds
        );
        assert!(
            v.error_counters.contains("decode errors 255"),
            "{}",
            v.error_counters
        );
        assert!(
            v.error_counters.contains("passive 2 "),
            "{}",
            v.error_counters
        );
        assert!(
            v.error_counters.contains("protocol 17 "),
            "{}",
            v.error_counters
        );
    }

    #[test]
    fn undecodable_frames_are_counted() {
        let mut m = MonitorState::new(Addresses::default(), 1.0);
        m.on_frame(0, &Frame::new(0x0CFF_20A0, &[1, 2]).unwrap());
        assert_eq!(m.view().undecoded, 1);
    }
}
