//! [`encode`] and [`decode`]: plain values ↔ J1939 frames.
//!
//! Bit layout comes from the dbc-codegen structs (`crate::messages`, raw accessors only),
//! scaling and ranges from the generated [`spec`] consts, conversion from
//! [`scale`](super::scale). This file only maps each message's signals to the fields of
//! its value type.

use super::addresses::Addresses;
use super::addresses::{GLOBAL_ADDRESS, NULL_ADDRESS};
use super::error::{DecodeError, EncodeError};
use super::frame::Frame;
use super::integrity::{self, IntegrityProfile};
use super::j1939;
use super::messages as dbc;
use super::scale::{check_raw, decode_physical, int_to_raw, to_raw};
use super::spec::{self, MessageSpec, SignalSpec};
use super::values::{AckControl, Acknowledgment, AddressClaim, J1939Name, Request, TpCmBam, TpDt};
use super::values::{
    Button, CanControllerState, Cylinder, CylinderPressures, DaemonDiag, DaemonErrorCounts,
    DaemonMode, DaemonSetpoints, DaemonStatus, DaemonTracking, Dm1, Dm1Lamps, DriverState,
    FaultKind, FaultTarget, FeedWithheldReason, FigureOfMerit, Inclination,
    JOYSTICK_NEUTRAL_TOLERANCE, JoystickState, LampStatus, Link, PressureStatus, ReachStatus,
    ReasonCode, SimFaultCmd, SimSync, Stroke, StrokeStatus, ValveCommand, ValveStatus,
};
use super::values::{PropBCommand, PropBFeedback};
use super::valve_profile::CoilSide;

/// Any message of the sheetpiler bus, decoded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// SSI2 from the inclinometer on a link.
    Inclination(Link, Inclination),
    /// Stroke sensor frame of a cylinder.
    Stroke(Cylinder, Stroke),
    /// The boom and arm cylinders' chamber pressures from the pressure input module.
    CylinderPressures(CylinderPressures),
    /// BJM1 from the operator joystick.
    Joystick(JoystickState),
    /// Valve current command from the daemon.
    ValveCommand(ValveCommand),
    /// Valve driver status.
    ValveStatus(ValveStatus),
    /// Daemon status (diagnostics).
    DaemonStatus(DaemonStatus),
    /// Daemon tracking errors (diagnostics).
    DaemonTracking(DaemonTracking),
    /// Daemon setpoints (diagnostics).
    DaemonSetpoints(DaemonSetpoints),
    /// Daemon bus diagnostics.
    DaemonDiag(DaemonDiag),
    /// Daemon CAN error-frame counts.
    DaemonErrorCounts(DaemonErrorCounts),
    /// Daemon DM1.
    Dm1(Dm1),
    /// Lock-step simulation clock (bench only).
    SimSync(SimSync),
    /// Simulator fault injection (bench only).
    SimFaultCmd(SimFaultCmd),
    /// Daemon DM2 (previously active DTC), on request.
    Dm2(Dm1),
    /// J1939-81 Address Claimed, from any node; from the null address 0xFE: Cannot Claim.
    AddressClaimed(AddressClaim),
    /// J1939-21 Request, from any node, to the daemon or to global.
    Request(Request),
    /// J1939-21 Acknowledgment from the daemon.
    Acknowledgment(Acknowledgment),
    /// J1939-21 TP.CM BAM from the daemon.
    TpCm(TpCmBam),
    /// J1939-21 TP.DT from the daemon.
    TpDt(TpDt),
    /// Profile `axiomatic-propb`: one section's two-coil command from the daemon.
    AxValveCommand(Cylinder, PropBCommand),
    /// Profile `axiomatic-propb`: one output's feedback from the valve driver.
    AxValveFeedback(Cylinder, CoilSide, PropBFeedback),
}

impl Message {
    /// The DBC metadata of this message (cycle time, timeout, size, PGN ...).
    pub fn spec(&self) -> &'static MessageSpec {
        match self {
            Message::Inclination(link, _) => incl_spec(*link),
            Message::Stroke(cyl, _) => stroke_spec(*cyl),
            Message::CylinderPressures(_) => &spec::cylinder_pressures::MESSAGE,
            Message::Joystick(_) => &spec::joystick::MESSAGE,
            Message::ValveCommand(_) => &spec::valve_cmd::MESSAGE,
            Message::ValveStatus(_) => &spec::valve_status::MESSAGE,
            Message::DaemonStatus(_) => &spec::daemon_status::MESSAGE,
            Message::DaemonTracking(_) => &spec::daemon_tracking::MESSAGE,
            Message::DaemonSetpoints(_) => &spec::daemon_setpoints::MESSAGE,
            Message::DaemonDiag(_) => &spec::daemon_diag::MESSAGE,
            Message::DaemonErrorCounts(_) => &spec::daemon_error_counts::MESSAGE,
            Message::Dm1(_) => &spec::dm1::MESSAGE,
            Message::SimSync(_) => &spec::sim_sync::MESSAGE,
            Message::SimFaultCmd(_) => &spec::sim_fault_cmd::MESSAGE,
            Message::Dm2(_) => &spec::dm2::MESSAGE,
            Message::AddressClaimed(c) if c.source_address == NULL_ADDRESS => {
                &spec::cannot_claim::MESSAGE
            }
            Message::AddressClaimed(_) => &spec::address_claimed::MESSAGE,
            Message::Request(_) => &spec::request::MESSAGE,
            Message::Acknowledgment(_) => &spec::acknowledgment::MESSAGE,
            Message::TpCm(_) => &spec::tp_cm::MESSAGE,
            Message::TpDt(_) => &spec::tp_dt::MESSAGE,
            Message::AxValveCommand(section, _) => ax_cmd_spec(*section),
            Message::AxValveFeedback(section, side, _) => ax_fb_spec(*section, *side),
        }
    }

    /// The source address this message is sent from under `addrs`.
    pub fn source_address(&self, addrs: &Addresses) -> u8 {
        match self {
            Message::Inclination(Link::Boom, _) => addrs.boom_incl,
            Message::Inclination(Link::Arm, _) => addrs.arm_incl,
            Message::Inclination(Link::Piler, _) => addrs.piler_incl,
            Message::Stroke(Cylinder::Boom, _) => addrs.boom_stroke,
            Message::Stroke(Cylinder::Arm, _) => addrs.arm_stroke,
            Message::Stroke(Cylinder::Tilt, _) => addrs.tilt_stroke,
            Message::CylinderPressures(_) => addrs.pressure_io,
            Message::Joystick(_) => addrs.joystick,
            Message::ValveStatus(_) | Message::AxValveFeedback(..) => addrs.valve_driver,
            Message::ValveCommand(_)
            | Message::DaemonStatus(_)
            | Message::DaemonTracking(_)
            | Message::DaemonSetpoints(_)
            | Message::DaemonDiag(_)
            | Message::DaemonErrorCounts(_)
            | Message::Dm1(_)
            | Message::Dm2(_)
            | Message::Acknowledgment(_)
            | Message::TpCm(_)
            | Message::TpDt(_)
            | Message::AxValveCommand(..) => addrs.daemon,
            Message::SimSync(_) => addrs.sim_clock,
            Message::SimFaultCmd(_) => addrs.service_tool,
            Message::AddressClaimed(c) => c.source_address,
            Message::Request(r) => r.source_address,
        }
    }

    /// The 29-bit identifier of this message under `addrs` (DBC priority and PGN; for a
    /// PDU1 message the DBC's destination, or the request's own).
    pub fn id(&self, addrs: &Addresses) -> u32 {
        let spec = self.spec();
        let destination = match self {
            Message::Request(r) => Some(r.destination),
            _ => spec.destination,
        };
        j1939::id(
            spec.priority,
            spec.pgn | destination.map_or(0, u32::from),
            self.source_address(addrs),
        )
    }
}

/// The SSI2 spec of the inclinometer on `link`.
pub fn incl_spec(link: Link) -> &'static MessageSpec {
    match link {
        Link::Boom => &spec::boom_incl::MESSAGE,
        Link::Arm => &spec::arm_incl::MESSAGE,
        Link::Piler => &spec::piler_incl::MESSAGE,
    }
}

/// The stroke message spec of `cylinder`.
pub fn stroke_spec(cylinder: Cylinder) -> &'static MessageSpec {
    match cylinder {
        Cylinder::Boom => &spec::boom_stroke::MESSAGE,
        Cylinder::Arm => &spec::arm_stroke::MESSAGE,
        Cylinder::Tilt => &spec::tilt_stroke::MESSAGE,
    }
}

const ALL_ONES: [u8; 8] = [0xFF; 8];

// ---- encode helpers -------------------------------------------------------------------

/// A generated message with every bit 1 (reserved bits are sent as 1).
fn blank<M>(spec: &MessageSpec) -> Result<M, EncodeError>
where
    M: for<'a> TryFrom<&'a [u8]>,
{
    ALL_ONES
        .get(..spec.size)
        .and_then(|ones| M::try_from(ones).ok())
        .ok_or(EncodeError::Inconsistent {
            message: spec.name,
            reason: "DBC message size is not a classic CAN payload",
        })
}

/// Physical value → raw in the generated setter's integer type.
fn phys<T: TryFrom<i64>>(sig: &SignalSpec, value: f64) -> Result<T, EncodeError> {
    narrow(sig, to_raw(sig, value)?)
}

/// Integer value → raw in the generated setter's integer type, range-checked.
fn int<T: TryFrom<i64>>(sig: &SignalSpec, value: impl Into<i64>) -> Result<T, EncodeError> {
    narrow(sig, int_to_raw(sig, value.into())?)
}

fn narrow<T: TryFrom<i64>>(sig: &SignalSpec, raw: i64) -> Result<T, EncodeError> {
    T::try_from(raw).map_err(|_| EncodeError::OutOfRange {
        message: sig.message,
        signal: sig.name,
        value: raw as f64,
        min: sig.raw_min as f64,
        max: sig.raw_max as f64,
    })
}

fn finish(spec: &MessageSpec, id: u32, raw: &[u8]) -> Result<Frame, EncodeError> {
    let payload = raw.get(..spec.size).unwrap_or(raw);
    Frame::new(id, payload).map_err(|source| EncodeError::Frame {
        message: spec.name,
        source,
    })
}

// ---- decode helpers -------------------------------------------------------------------

/// Raw value → physical, with the range and J1939 code checks.
fn dphys(sig: &SignalSpec, raw: impl Into<i64>) -> Result<f64, DecodeError> {
    decode_physical(sig, raw.into())
}

/// Raw value → physical value, or `None` when the sender says "not available" or "error":
/// for signals a receiver may not use, which must not make it throw the frame away.
fn dphys_opt(sig: &SignalSpec, raw: impl Into<i64>) -> Result<Option<f64>, DecodeError> {
    match decode_physical(sig, raw.into()) {
        Ok(value) => Ok(Some(value)),
        Err(DecodeError::NotAvailable { .. } | DecodeError::ErrorIndicated { .. }) => Ok(None),
        Err(error) => Err(error),
    }
}

/// Physical value → raw, or the J1939 "not available" code (all bits set) for `None`.
fn phys_opt<T: TryFrom<i64>>(sig: &SignalSpec, value: Option<f64>) -> Result<T, EncodeError> {
    match value {
        Some(v) => phys(sig, v),
        None => narrow(sig, (1i64 << sig.bits) - 1),
    }
}

/// Raw value → small integer, range-checked.
fn dint(sig: &SignalSpec, raw: impl Into<i64>) -> Result<u8, DecodeError> {
    let raw = check_raw(sig, raw.into())?;
    u8::try_from(raw).map_err(|_| DecodeError::OutOfRange {
        message: sig.message,
        signal: sig.name,
        raw,
    })
}

/// Raw value → enum variant of the DBC value table.
fn denum<E>(sig: &SignalSpec, raw: u8, from_raw: fn(u8) -> Option<E>) -> Result<E, DecodeError> {
    let raw = dint(sig, raw)?;
    from_raw(raw).ok_or(DecodeError::UndefinedValue {
        message: sig.message,
        signal: sig.name,
        raw: i64::from(raw),
    })
}

/// A J1939 two-bit state (0 off, 1 on, 2 error, 3 not available) → bool.
fn dflag(sig: &SignalSpec, raw: u8) -> Result<bool, DecodeError> {
    match dint(sig, raw)? {
        0 => Ok(false),
        1 => Ok(true),
        2 => Err(DecodeError::ErrorIndicated {
            message: sig.message,
            signal: sig.name,
        }),
        _ => Err(DecodeError::NotAvailable {
            message: sig.message,
            signal: sig.name,
        }),
    }
}

/// A one-bit flag → bool.
fn dbit(sig: &SignalSpec, raw: u8) -> Result<bool, DecodeError> {
    Ok(dint(sig, raw)? == 1)
}

fn generated<M>(spec: &MessageSpec, payload: &[u8]) -> Result<M, DecodeError>
where
    M: for<'a> TryFrom<&'a [u8]>,
{
    M::try_from(payload).map_err(|_| DecodeError::WrongLength {
        message: spec.name,
        expected: spec.size,
        got: payload.len(),
    })
}

// ---- per message ----------------------------------------------------------------------

macro_rules! inclination_codec {
    ($enc:ident, $dec:ident, $ty:ty, $s:ident) => {
        fn $enc(v: &Inclination) -> Result<[u8; 8], EncodeError> {
            use spec::$s as s;
            let mut m: $ty = blank(&s::MESSAGE)?;
            m.set_pitch_angle_raw_val(phys_opt(&s::PITCH_ANGLE, v.pitch_deg)?);
            m.set_roll_angle_raw_val(phys_opt(&s::ROLL_ANGLE, v.roll_deg)?);
            m.set_pitch_compensation_raw_val(int(&s::PITCH_COMPENSATION, v.pitch_compensation)?);
            m.set_roll_compensation_raw_val(int(&s::ROLL_COMPENSATION, v.pitch_compensation)?);
            m.set_pitch_figure_of_merit_raw_val(int(&s::PITCH_FIGURE_OF_MERIT, v.pitch_fom.raw())?);
            m.set_roll_figure_of_merit_raw_val(int(&s::ROLL_FIGURE_OF_MERIT, v.roll_fom.raw())?);
            m.set_measurement_latency_raw_val(phys_opt(&s::MEASUREMENT_LATENCY, v.latency_ms)?);
            Ok(*m.raw())
        }

        fn $dec(payload: &[u8]) -> Result<Inclination, DecodeError> {
            use spec::$s as s;
            let m: $ty = generated(&s::MESSAGE, payload)?;
            Ok(Inclination {
                pitch_deg: dphys_opt(&s::PITCH_ANGLE, m.pitch_angle_raw_val())?,
                roll_deg: dphys_opt(&s::ROLL_ANGLE, m.roll_angle_raw_val())?,
                pitch_compensation: dint(&s::PITCH_COMPENSATION, m.pitch_compensation_raw_val())?,
                pitch_fom: denum(
                    &s::PITCH_FIGURE_OF_MERIT,
                    m.pitch_figure_of_merit_raw_val(),
                    FigureOfMerit::from_raw,
                )?,
                roll_fom: denum(
                    &s::ROLL_FIGURE_OF_MERIT,
                    m.roll_figure_of_merit_raw_val(),
                    FigureOfMerit::from_raw,
                )?,
                latency_ms: dphys_opt(&s::MEASUREMENT_LATENCY, m.measurement_latency_raw_val())?,
            })
        }
    };
}

inclination_codec!(encode_boom_incl, decode_boom_incl, dbc::BoomIncl, boom_incl);
inclination_codec!(encode_arm_incl, decode_arm_incl, dbc::ArmIncl, arm_incl);
inclination_codec!(
    encode_piler_incl,
    decode_piler_incl,
    dbc::PilerIncl,
    piler_incl
);

macro_rules! stroke_codec {
    ($enc:ident, $dec:ident, $ty:ty, $s:ident) => {
        fn $enc(v: &Stroke) -> Result<[u8; 8], EncodeError> {
            use spec::$s as s;
            let mut m: $ty = blank(&s::MESSAGE)?;
            m.set_position_raw_val(phys(&s::POSITION, v.position_mm)?);
            m.set_speed_raw_val(phys(&s::SPEED, v.speed_mm_per_s)?);
            m.set_status_raw_val(int(&s::STATUS, v.status.raw())?);
            m.set_message_counter_raw_val(int(&s::MESSAGE_COUNTER, v.counter)?);
            m.set_error_code_raw_val(int(&s::ERROR_CODE, v.error_code)?);
            Ok(*m.raw())
        }

        fn $dec(payload: &[u8]) -> Result<Stroke, DecodeError> {
            use spec::$s as s;
            let m: $ty = generated(&s::MESSAGE, payload)?;
            Ok(Stroke {
                position_mm: dphys(&s::POSITION, m.position_raw_val())?,
                speed_mm_per_s: dphys(&s::SPEED, m.speed_raw_val())?,
                status: denum(&s::STATUS, m.status_raw_val(), StrokeStatus::from_raw)?,
                error_code: dint(&s::ERROR_CODE, m.error_code_raw_val())?,
                counter: dint(&s::MESSAGE_COUNTER, m.message_counter_raw_val())?,
            })
        }
    };
}

stroke_codec!(
    encode_boom_stroke,
    decode_boom_stroke,
    dbc::BoomStroke,
    boom_stroke
);
stroke_codec!(
    encode_arm_stroke,
    decode_arm_stroke,
    dbc::ArmStroke,
    arm_stroke
);
stroke_codec!(
    encode_tilt_stroke,
    decode_tilt_stroke,
    dbc::TiltStroke,
    tilt_stroke
);

fn encode_cylinder_pressures(v: &CylinderPressures) -> Result<[u8; 8], EncodeError> {
    use spec::cylinder_pressures as s;
    let mut m: dbc::CylinderPressures = blank(&s::MESSAGE)?;
    m.set_boom_cap_pressure_raw_val(phys(&s::BOOM_CAP_PRESSURE, v.boom_cap_bar)?);
    m.set_boom_rod_pressure_raw_val(phys(&s::BOOM_ROD_PRESSURE, v.boom_rod_bar)?);
    m.set_arm_cap_pressure_raw_val(phys(&s::ARM_CAP_PRESSURE, v.arm_cap_bar)?);
    m.set_arm_rod_pressure_raw_val(phys(&s::ARM_ROD_PRESSURE, v.arm_rod_bar)?);
    m.set_status_raw_val(int(&s::STATUS, v.status.raw())?);
    m.set_message_counter_raw_val(int(&s::MESSAGE_COUNTER, v.counter)?);
    Ok(*m.raw())
}

fn decode_cylinder_pressures(payload: &[u8]) -> Result<CylinderPressures, DecodeError> {
    use spec::cylinder_pressures as s;
    let m: dbc::CylinderPressures = generated(&s::MESSAGE, payload)?;
    Ok(CylinderPressures {
        boom_cap_bar: dphys(&s::BOOM_CAP_PRESSURE, m.boom_cap_pressure_raw_val())?,
        boom_rod_bar: dphys(&s::BOOM_ROD_PRESSURE, m.boom_rod_pressure_raw_val())?,
        arm_cap_bar: dphys(&s::ARM_CAP_PRESSURE, m.arm_cap_pressure_raw_val())?,
        arm_rod_bar: dphys(&s::ARM_ROD_PRESSURE, m.arm_rod_pressure_raw_val())?,
        status: denum(&s::STATUS, m.status_raw_val(), PressureStatus::from_raw)?,
        counter: dint(&s::MESSAGE_COUNTER, m.message_counter_raw_val())?,
    })
}

/// BJM1 raw value for "not available" of the two-bit fields the daemon does not use.
const TWO_BIT_NOT_AVAILABLE: u8 = 3;

/// One joystick axis on the bus: (neutral, negative, positive, position) raw values.
fn encode_axis(
    position: &SignalSpec,
    axis: f64,
    neutral: bool,
) -> Result<(u8, u8, u8, u16), EncodeError> {
    if !axis.is_finite() {
        return Err(EncodeError::NotFinite {
            message: position.message,
            signal: position.name,
        });
    }
    if neutral && axis.abs() > JOYSTICK_NEUTRAL_TOLERANCE {
        return Err(EncodeError::Inconsistent {
            message: position.message,
            reason: "neutral switch set with a deflection beyond the tolerance",
        });
    }
    // Position is the magnitude in %, the direction goes into the status bits.
    let percent = axis.abs() * 100.0;
    let pos: u16 = phys(position, percent).map_err(|e| match e {
        EncodeError::OutOfRange {
            message,
            signal,
            value,
            ..
        } => EncodeError::OutOfRange {
            message,
            signal,
            value: value.copysign(axis) / 100.0,
            min: -1.0,
            max: 1.0,
        },
        other => other,
    })?;
    Ok((
        u8::from(neutral),
        u8::from(axis < 0.0),
        u8::from(axis > 0.0),
        pos,
    ))
}

/// One joystick axis from the bus → (axis −1..=1, neutral).
fn decode_axis(
    sigs: [&SignalSpec; 4],
    raws: (u8, u8, u8, u16),
) -> Result<(f64, bool), DecodeError> {
    let [s_neutral, s_neg, s_pos, s_position] = sigs;
    let neutral = dflag(s_neutral, raws.0)?;
    let negative = dflag(s_neg, raws.1)?;
    let positive = dflag(s_pos, raws.2)?;
    let magnitude = dphys(s_position, raws.3)? / 100.0;
    let message = s_position.message;
    if negative && positive {
        return Err(DecodeError::Inconsistent {
            message,
            reason: "negative and positive direction both set",
        });
    }
    if neutral && magnitude > JOYSTICK_NEUTRAL_TOLERANCE {
        return Err(DecodeError::Inconsistent {
            message,
            reason: "neutral switch set with a deflection beyond the tolerance",
        });
    }
    let axis = if negative {
        -magnitude
    } else if positive {
        magnitude
    } else if magnitude > JOYSTICK_NEUTRAL_TOLERANCE {
        return Err(DecodeError::Inconsistent {
            message,
            reason: "deflection beyond the tolerance without a direction bit",
        });
    } else {
        // Inside the neutral band without a direction: the sign is unknown, so no command.
        0.0
    };
    Ok((axis, neutral))
}

fn encode_joystick(v: &JoystickState) -> Result<[u8; 8], EncodeError> {
    use spec::joystick as s;
    let mut m: dbc::Joystick = blank(&s::MESSAGE)?;
    let (n, neg, pos, p) = encode_axis(&s::Y_AXIS_POSITION, v.feed_axis, v.feed_neutral)?;
    m.set_y_axis_neutral_status_raw_val(n);
    m.set_y_axis_back_negative_status_raw_val(neg);
    m.set_y_axis_forward_positive_status_raw_val(pos);
    m.set_y_axis_position_raw_val(p);
    let (n, neg, pos, p) = if v.boom_not_available {
        let position_na = narrow(&s::X_AXIS_POSITION, (1i64 << s::X_AXIS_POSITION.bits) - 1)?;
        (
            TWO_BIT_NOT_AVAILABLE,
            TWO_BIT_NOT_AVAILABLE,
            TWO_BIT_NOT_AVAILABLE,
            position_na,
        )
    } else {
        encode_axis(&s::X_AXIS_POSITION, v.boom_axis, v.boom_neutral)?
    };
    m.set_x_axis_neutral_status_raw_val(n);
    m.set_x_axis_left_negative_status_raw_val(neg);
    m.set_x_axis_right_positive_status_raw_val(pos);
    m.set_x_axis_position_raw_val(p);
    m.set_button1_raw_val(int(&s::BUTTON1, v.enable.raw())?);
    for set in [
        dbc::Joystick::set_button2_raw_val,
        dbc::Joystick::set_button3_raw_val,
        dbc::Joystick::set_button4_raw_val,
        dbc::Joystick::set_x_axis_detent_status_raw_val,
        dbc::Joystick::set_y_axis_detent_status_raw_val,
    ] {
        set(&mut m, TWO_BIT_NOT_AVAILABLE);
    }
    Ok(*m.raw())
}

fn decode_joystick(payload: &[u8]) -> Result<JoystickState, DecodeError> {
    use spec::joystick as s;
    let m: dbc::Joystick = generated(&s::MESSAGE, payload)?;
    let (feed_axis, feed_neutral) = decode_axis(
        [
            &s::Y_AXIS_NEUTRAL_STATUS,
            &s::Y_AXIS_BACK_NEGATIVE_STATUS,
            &s::Y_AXIS_FORWARD_POSITIVE_STATUS,
            &s::Y_AXIS_POSITION,
        ],
        (
            m.y_axis_neutral_status_raw_val(),
            m.y_axis_back_negative_status_raw_val(),
            m.y_axis_forward_positive_status_raw_val(),
            m.y_axis_position_raw_val(),
        ),
    )?;
    // A one-axis joystick reports the X axis entirely "not available": that does not reject
    // the frame (the assisted mode does not use it); any other error or not-available code
    // in an axis does.
    let x_raws = (
        m.x_axis_neutral_status_raw_val(),
        m.x_axis_left_negative_status_raw_val(),
        m.x_axis_right_positive_status_raw_val(),
        m.x_axis_position_raw_val(),
    );
    let boom_not_available = x_raws.0 == TWO_BIT_NOT_AVAILABLE
        && x_raws.1 == TWO_BIT_NOT_AVAILABLE
        && x_raws.2 == TWO_BIT_NOT_AVAILABLE
        && matches!(
            decode_physical(&s::X_AXIS_POSITION, i64::from(x_raws.3)),
            Err(DecodeError::NotAvailable { .. })
        );
    let (boom_axis, boom_neutral) = if boom_not_available {
        (0.0, true)
    } else {
        decode_axis(
            [
                &s::X_AXIS_NEUTRAL_STATUS,
                &s::X_AXIS_LEFT_NEGATIVE_STATUS,
                &s::X_AXIS_RIGHT_POSITIVE_STATUS,
                &s::X_AXIS_POSITION,
            ],
            x_raws,
        )?
    };
    Ok(JoystickState {
        feed_axis,
        boom_axis,
        feed_neutral,
        boom_neutral,
        enable: denum(&s::BUTTON1, m.button1_raw_val(), Button::from_raw)?,
        boom_not_available,
    })
}

/// An empty ValveCmd to fill: zeros, so that a layout's sub-message can be OR-ed in by the
/// generated `set_m0` / `set_m1`; the layout's reserved bits are set to 1 afterwards.
fn zeroed_valve_cmd() -> Result<dbc::ValveCmd, EncodeError> {
    dbc::ValveCmd::try_from(&[0u8; 8][..]).map_err(|_| EncodeError::Inconsistent {
        message: spec::valve_cmd::MESSAGE.name,
        reason: "DBC message size is not a classic CAN payload",
    })
}

/// Payload bytes 1..7, the part every ValveCmd check covers.
fn first_seven(raw: &[u8]) -> [u8; 7] {
    let mut out = [0u8; 7];
    for (o, b) in out.iter_mut().zip(raw) {
        *o = *b;
    }
    out
}

fn encode_valve_cmd(
    v: &ValveCommand,
    id: u32,
    profile: IntegrityProfile,
) -> Result<[u8; 8], EncodeError> {
    use spec::valve_cmd as s;
    let mut m = zeroed_valve_cmd()?;
    let [boom, arm, tilt] = v.current_ma;
    m.set_boom_current_raw_val(phys(&s::BOOM_CURRENT, boom)?);
    m.set_arm_current_raw_val(phys(&s::ARM_CURRENT, arm)?);
    m.set_tilt_current_raw_val(phys(&s::TILT_CURRENT, tilt)?);
    if v.counter >= profile.counter_modulus() {
        return Err(EncodeError::OutOfRange {
            message: s::MESSAGE.name,
            signal: "counter",
            value: f64::from(v.counter),
            min: 0.0,
            max: f64::from(profile.counter_modulus() - 1),
        });
    }
    let [boom, arm, tilt] = v.enabled;
    match profile {
        IntegrityProfile::Crc8 => {
            let mut sub = dbc::ValveCmdIntegrityLayoutM0::new();
            sub.set_boom_enable_flag_raw_val(u8::from(boom));
            sub.set_arm_enable_flag_raw_val(u8::from(arm));
            sub.set_tilt_enable_flag_raw_val(u8::from(tilt));
            sub.set_e2e_counter_raw_val(int(&s::E2E_COUNTER, v.counter)?);
            m.set_m0(sub).map_err(|_| layout_error())?;
            set_layout_reserved(&mut m, profile);
            let crc = integrity::valve_cmd_crc8(id, &first_seven(m.raw()));
            let mut sub = dbc::ValveCmdIntegrityLayoutM0::new();
            sub.set_e2e_crc_raw_val(crc);
            m.set_m0(sub).map_err(|_| layout_error())?;
        }
        IntegrityProfile::Xbr | IntegrityProfile::Spn4206_4207 => {
            let mut sub = dbc::ValveCmdIntegrityLayoutM1::new();
            sub.set_boom_enable_raw_val(u8::from(boom));
            sub.set_arm_enable_raw_val(u8::from(arm));
            sub.set_tilt_enable_raw_val(u8::from(tilt));
            let counter: u8 = int(&s::MESSAGE_COUNTER, v.counter)?;
            sub.set_message_counter_raw_val(counter);
            m.set_m1(sub).map_err(|_| layout_error())?;
            set_layout_reserved(&mut m, profile);
            let data7 = first_seven(m.raw());
            let sum = if profile == IntegrityProfile::Xbr {
                integrity::xbr_checksum(id, &data7, counter)
            } else {
                integrity::spn4207_checksum(id, &data7, counter)
            };
            let mut sub = dbc::ValveCmdIntegrityLayoutM1::new();
            sub.set_message_checksum_raw_val(sum);
            m.set_m1(sub).map_err(|_| layout_error())?;
        }
    }
    Ok(*m.raw())
}

fn layout_error() -> EncodeError {
    EncodeError::Inconsistent {
        message: spec::valve_cmd::MESSAGE.name,
        reason: "the generated code refused the integrity layout",
    }
}

/// Sets the bits the profile's layout leaves unused to 1 (reserved, as everywhere).
fn set_layout_reserved(m: &mut dbc::ValveCmd, profile: IntegrityProfile) {
    let mask = spec::valve_cmd::MESSAGE.reserved_mask_of(u64::from(profile.layout_bit()));
    let mut raw = *m.raw();
    for (b, r) in raw.iter_mut().zip(mask) {
        *b |= r;
    }
    if let Ok(with_reserved) = dbc::ValveCmd::try_from(&raw[..]) {
        *m = with_reserved;
    }
}

fn decode_valve_cmd(
    payload: &[u8],
    id: u32,
    profile: IntegrityProfile,
) -> Result<ValveCommand, DecodeError> {
    use spec::valve_cmd as s;
    let mut m: dbc::ValveCmd = generated(&s::MESSAGE, payload)?;
    let layout = m.integrity_layout_raw_val();
    if layout != profile.layout_bit() {
        return Err(DecodeError::WrongIntegrityLayout {
            profile: profile.name(),
            expected: profile.layout_bit(),
            got: layout,
        });
    }
    let mask = s::MESSAGE.reserved_mask_of(u64::from(layout));
    if !payload.iter().zip(mask).all(|(b, r)| b & r == r) {
        return Err(DecodeError::ReservedBits {
            message: s::MESSAGE.name,
        });
    }
    let data7 = first_seven(payload);
    let (enabled, counter) = match m.integrity_layout_multiplexed() {
        Ok(dbc::ValveCmdIntegrityLayoutIndex::M0(sub)) => {
            let expected = integrity::valve_cmd_crc8(id, &data7);
            let got = sub.e2e_crc_raw_val();
            if expected != got {
                return Err(DecodeError::BadChecksum { expected, got });
            }
            let enabled = [
                sub.boom_enable_flag_raw_val() == 1,
                sub.arm_enable_flag_raw_val() == 1,
                sub.tilt_enable_flag_raw_val() == 1,
            ];
            (enabled, dint(&s::E2E_COUNTER, sub.e2e_counter_raw_val())?)
        }
        Ok(dbc::ValveCmdIntegrityLayoutIndex::M1(sub)) => {
            let counter = dint(&s::MESSAGE_COUNTER, sub.message_counter_raw_val())?;
            let got = sub.message_checksum_raw_val();
            let expected = if profile == IntegrityProfile::Xbr {
                integrity::xbr_checksum(id, &data7, counter)
            } else {
                integrity::spn4207_checksum(id, &data7, counter)
            };
            if expected != got {
                return Err(DecodeError::BadChecksum { expected, got });
            }
            if counter >= profile.counter_modulus() {
                return Err(DecodeError::OutOfRange {
                    message: s::MESSAGE.name,
                    signal: s::MESSAGE_COUNTER.name,
                    raw: i64::from(counter),
                });
            }
            let enabled = [
                dflag(&s::BOOM_ENABLE, sub.boom_enable_raw_val())?,
                dflag(&s::ARM_ENABLE, sub.arm_enable_raw_val())?,
                dflag(&s::TILT_ENABLE, sub.tilt_enable_raw_val())?,
            ];
            (enabled, counter)
        }
        Err(_) => {
            return Err(DecodeError::WrongIntegrityLayout {
                profile: profile.name(),
                expected: profile.layout_bit(),
                got: layout,
            });
        }
    };
    Ok(ValveCommand {
        current_ma: [
            dphys(&s::BOOM_CURRENT, m.boom_current_raw_val())?,
            dphys(&s::ARM_CURRENT, m.arm_current_raw_val())?,
            dphys(&s::TILT_CURRENT, m.tilt_current_raw_val())?,
        ],
        enabled,
        counter,
    })
}

fn encode_valve_status(v: &ValveStatus) -> Result<[u8; 8], EncodeError> {
    use spec::valve_status as s;
    let mut m: dbc::ValveStatus = blank(&s::MESSAGE)?;
    let [boom, arm, tilt] = v.measured_ma;
    m.set_boom_current_measured_raw_val(phys(&s::BOOM_CURRENT_MEASURED, boom)?);
    m.set_arm_current_measured_raw_val(phys(&s::ARM_CURRENT_MEASURED, arm)?);
    m.set_tilt_current_measured_raw_val(phys(&s::TILT_CURRENT_MEASURED, tilt)?);
    m.set_driver_state_raw_val(int(&s::DRIVER_STATE, v.state.raw())?);
    m.set_message_counter_raw_val(int(&s::MESSAGE_COUNTER, v.counter)?);
    m.set_reason_code_raw_val(int(&s::REASON_CODE, v.reason.raw())?);
    Ok(*m.raw())
}

fn decode_valve_status(payload: &[u8]) -> Result<ValveStatus, DecodeError> {
    use spec::valve_status as s;
    let m: dbc::ValveStatus = generated(&s::MESSAGE, payload)?;
    Ok(ValveStatus {
        measured_ma: [
            dphys(&s::BOOM_CURRENT_MEASURED, m.boom_current_measured_raw_val())?,
            dphys(&s::ARM_CURRENT_MEASURED, m.arm_current_measured_raw_val())?,
            dphys(&s::TILT_CURRENT_MEASURED, m.tilt_current_measured_raw_val())?,
        ],
        state: denum(
            &s::DRIVER_STATE,
            m.driver_state_raw_val(),
            DriverState::from_raw,
        )?,
        reason: denum(
            &s::REASON_CODE,
            m.reason_code_raw_val(),
            ReasonCode::from_raw,
        )?,
        counter: dint(&s::MESSAGE_COUNTER, m.message_counter_raw_val())?,
    })
}

fn encode_daemon_status(v: &DaemonStatus) -> Result<[u8; 8], EncodeError> {
    use spec::daemon_status as s;
    let mut m: dbc::DaemonStatus = blank(&s::MESSAGE)?;
    m.set_mode_raw_val(int(&s::MODE, v.mode.raw())?);
    m.set_message_counter_raw_val(int(&s::MESSAGE_COUNTER, v.counter)?);
    m.set_active_fault_raw_val(int(&s::ACTIVE_FAULT, v.active_fault)?);
    m.set_feed_coordinate_raw_val(phys(&s::FEED_COORDINATE, v.feed_coordinate_mm)?);
    m.set_feed_rate_raw_val(phys(&s::FEED_RATE, v.feed_rate_mm_per_s)?);
    m.set_reach_status_raw_val(int(&s::REACH_STATUS, v.reach_status.raw())?);
    m.set_enable_held_raw_val(u8::from(v.enable_held));
    m.set_joystick_neutral_raw_val(u8::from(v.joystick_neutral));
    m.set_aligned_raw_val(u8::from(v.aligned));
    m.set_valves_enabled_raw_val(u8::from(v.valves_enabled));
    Ok(*m.raw())
}

fn decode_daemon_status(payload: &[u8]) -> Result<DaemonStatus, DecodeError> {
    use spec::daemon_status as s;
    let m: dbc::DaemonStatus = generated(&s::MESSAGE, payload)?;
    Ok(DaemonStatus {
        mode: denum(&s::MODE, m.mode_raw_val(), DaemonMode::from_raw)?,
        counter: dint(&s::MESSAGE_COUNTER, m.message_counter_raw_val())?,
        active_fault: dint(&s::ACTIVE_FAULT, m.active_fault_raw_val())?,
        feed_coordinate_mm: dphys(&s::FEED_COORDINATE, m.feed_coordinate_raw_val())?,
        feed_rate_mm_per_s: dphys(&s::FEED_RATE, m.feed_rate_raw_val())?,
        reach_status: denum(
            &s::REACH_STATUS,
            m.reach_status_raw_val(),
            ReachStatus::from_raw,
        )?,
        enable_held: dbit(&s::ENABLE_HELD, m.enable_held_raw_val())?,
        joystick_neutral: dbit(&s::JOYSTICK_NEUTRAL, m.joystick_neutral_raw_val())?,
        aligned: dbit(&s::ALIGNED, m.aligned_raw_val())?,
        valves_enabled: dbit(&s::VALVES_ENABLED, m.valves_enabled_raw_val())?,
    })
}

fn encode_daemon_tracking(v: &DaemonTracking) -> Result<[u8; 8], EncodeError> {
    use spec::daemon_tracking as s;
    let mut m: dbc::DaemonTracking = blank(&s::MESSAGE)?;
    m.set_lateral_deviation_raw_val(phys(&s::LATERAL_DEVIATION, v.lateral_deviation_mm)?);
    m.set_orientation_error_raw_val(phys(&s::ORIENTATION_ERROR, v.orientation_error_deg)?);
    m.set_boom_error_raw_val(phys(&s::BOOM_ERROR, v.boom_error_deg)?);
    m.set_arm_error_raw_val(phys(&s::ARM_ERROR, v.arm_error_deg)?);
    Ok(*m.raw())
}

fn decode_daemon_tracking(payload: &[u8]) -> Result<DaemonTracking, DecodeError> {
    use spec::daemon_tracking as s;
    let m: dbc::DaemonTracking = generated(&s::MESSAGE, payload)?;
    Ok(DaemonTracking {
        lateral_deviation_mm: dphys(&s::LATERAL_DEVIATION, m.lateral_deviation_raw_val())?,
        orientation_error_deg: dphys(&s::ORIENTATION_ERROR, m.orientation_error_raw_val())?,
        boom_error_deg: dphys(&s::BOOM_ERROR, m.boom_error_raw_val())?,
        arm_error_deg: dphys(&s::ARM_ERROR, m.arm_error_raw_val())?,
    })
}

fn encode_daemon_setpoints(v: &DaemonSetpoints) -> Result<[u8; 8], EncodeError> {
    use spec::daemon_setpoints as s;
    let mut m: dbc::DaemonSetpoints = blank(&s::MESSAGE)?;
    m.set_boom_angle_setpoint_raw_val(phys(&s::BOOM_ANGLE_SETPOINT, v.boom_angle_deg)?);
    m.set_arm_angle_setpoint_raw_val(phys(&s::ARM_ANGLE_SETPOINT, v.arm_angle_deg)?);
    m.set_line_angle_raw_val(phys(&s::LINE_ANGLE, v.line_angle_deg)?);
    m.set_line_normal_distance_raw_val(phys(&s::LINE_NORMAL_DISTANCE, v.line_normal_distance_mm)?);
    Ok(*m.raw())
}

fn decode_daemon_setpoints(payload: &[u8]) -> Result<DaemonSetpoints, DecodeError> {
    use spec::daemon_setpoints as s;
    let m: dbc::DaemonSetpoints = generated(&s::MESSAGE, payload)?;
    Ok(DaemonSetpoints {
        boom_angle_deg: dphys(&s::BOOM_ANGLE_SETPOINT, m.boom_angle_setpoint_raw_val())?,
        arm_angle_deg: dphys(&s::ARM_ANGLE_SETPOINT, m.arm_angle_setpoint_raw_val())?,
        line_angle_deg: dphys(&s::LINE_ANGLE, m.line_angle_raw_val())?,
        line_normal_distance_mm: dphys(&s::LINE_NORMAL_DISTANCE, m.line_normal_distance_raw_val())?,
    })
}

fn encode_daemon_diag(v: &DaemonDiag) -> Result<[u8; 8], EncodeError> {
    use spec::daemon_diag as s;
    let mut m: dbc::DaemonDiag = blank(&s::MESSAGE)?;
    m.set_can_state_raw_val(int(&s::CAN_STATE, v.can_state.raw())?);
    m.set_link_up_raw_val(u8::from(v.link_up));
    let (tx, rx) = v.error_counters.unwrap_or((0, 0));
    m.set_error_counters_valid_raw_val(u8::from(v.error_counters.is_some()));
    m.set_tx_error_counter_raw_val(tx);
    m.set_rx_error_counter_raw_val(rx);
    m.set_decode_rate_held_past_cause_raw_val(u8::from(v.decode_rate_held_past_cause));
    m.set_bus_error_rate_held_past_cause_raw_val(u8::from(v.bus_error_rate_held_past_cause));
    m.set_overrun_rate_held_past_cause_raw_val(u8::from(v.overrun_rate_held_past_cause));
    m.set_link_watched_raw_val(u8::from(v.link_watched));
    m.set_feed_withheld_reason_raw_val(int(&s::FEED_WITHHELD_REASON, v.feed_withheld.raw())?);
    m.set_message_counter_raw_val(int(&s::MESSAGE_COUNTER, v.counter)?);
    m.set_decode_bucket_level_raw_val(phys(&s::DECODE_BUCKET_LEVEL, v.decode_bucket_level)?);
    m.set_rate_fault_clear_time_raw_val(phys(&s::RATE_FAULT_CLEAR_TIME, v.rate_fault_clear_s)?);
    m.set_decode_errors_raw_val(v.decode_errors);
    m.set_bus_down_events_raw_val(v.bus_down_events);
    Ok(*m.raw())
}

fn decode_daemon_diag(payload: &[u8]) -> Result<DaemonDiag, DecodeError> {
    use spec::daemon_diag as s;
    let m: dbc::DaemonDiag = generated(&s::MESSAGE, payload)?;
    let counters_valid = dbit(&s::ERROR_COUNTERS_VALID, m.error_counters_valid_raw_val())?;
    Ok(DaemonDiag {
        can_state: denum(
            &s::CAN_STATE,
            m.can_state_raw_val(),
            CanControllerState::from_raw,
        )?,
        link_up: dbit(&s::LINK_UP, m.link_up_raw_val())?,
        error_counters: counters_valid
            .then(|| (m.tx_error_counter_raw_val(), m.rx_error_counter_raw_val())),
        decode_rate_held_past_cause: dbit(
            &s::DECODE_RATE_HELD_PAST_CAUSE,
            m.decode_rate_held_past_cause_raw_val(),
        )?,
        bus_error_rate_held_past_cause: dbit(
            &s::BUS_ERROR_RATE_HELD_PAST_CAUSE,
            m.bus_error_rate_held_past_cause_raw_val(),
        )?,
        overrun_rate_held_past_cause: dbit(
            &s::OVERRUN_RATE_HELD_PAST_CAUSE,
            m.overrun_rate_held_past_cause_raw_val(),
        )?,
        link_watched: dbit(&s::LINK_WATCHED, m.link_watched_raw_val())?,
        feed_withheld: denum(
            &s::FEED_WITHHELD_REASON,
            m.feed_withheld_reason_raw_val(),
            FeedWithheldReason::from_raw,
        )?,
        counter: dint(&s::MESSAGE_COUNTER, m.message_counter_raw_val())?,
        decode_bucket_level: dphys(&s::DECODE_BUCKET_LEVEL, m.decode_bucket_level_raw_val())?,
        rate_fault_clear_s: dphys(&s::RATE_FAULT_CLEAR_TIME, m.rate_fault_clear_time_raw_val())?,
        decode_errors: m.decode_errors_raw_val(),
        bus_down_events: m.bus_down_events_raw_val(),
    })
}

fn encode_daemon_error_counts(v: &DaemonErrorCounts) -> Result<[u8; 8], EncodeError> {
    use spec::daemon_error_counts as s;
    let mut m: dbc::DaemonErrorCounts = blank(&s::MESSAGE)?;
    m.set_bus_off_count_raw_val(v.bus_off);
    m.set_error_passive_count_raw_val(v.error_passive);
    m.set_warning_count_raw_val(v.warning);
    m.set_protocol_count_raw_val(v.protocol);
    m.set_ack_count_raw_val(v.ack);
    m.set_lost_arbitration_count_raw_val(v.lost_arbitration);
    m.set_overflow_count_raw_val(v.overflow);
    m.set_restarted_count_raw_val(v.restarted);
    Ok(*m.raw())
}

fn decode_daemon_error_counts(payload: &[u8]) -> Result<DaemonErrorCounts, DecodeError> {
    use spec::daemon_error_counts as s;
    let m: dbc::DaemonErrorCounts = generated(&s::MESSAGE, payload)?;
    Ok(DaemonErrorCounts {
        bus_off: m.bus_off_count_raw_val(),
        error_passive: m.error_passive_count_raw_val(),
        warning: m.warning_count_raw_val(),
        protocol: m.protocol_count_raw_val(),
        ack: m.ack_count_raw_val(),
        lost_arbitration: m.lost_arbitration_count_raw_val(),
        overflow: m.overflow_count_raw_val(),
        restarted: m.restarted_count_raw_val(),
    })
}

/// Bits of the SPN carried in `Dtc1SpnLow`; the rest go into `Dtc1SpnHigh`.
const SPN_LOW_BITS: u32 = spec::dm1::DTC1_SPN_LOW.bits;
/// Largest SPN the two fields can carry (19 bits).
const SPN_MAX: u32 = (1 << (SPN_LOW_BITS + spec::dm1::DTC1_SPN_HIGH.bits)) - 1;

fn encode_dm1(v: &Dm1) -> Result<[u8; 8], EncodeError> {
    use spec::dm1 as s;
    let mut m: dbc::Dm1 = blank(&s::MESSAGE)?;
    m.set_protect_lamp_status_raw_val(v.lamps.protect.raw());
    m.set_amber_warning_lamp_status_raw_val(v.lamps.amber_warning.raw());
    m.set_red_stop_lamp_status_raw_val(v.lamps.red_stop.raw());
    m.set_malfunction_indicator_lamp_status_raw_val(v.lamps.malfunction.raw());
    for set in [
        dbc::Dm1::set_flash_protect_lamp_raw_val,
        dbc::Dm1::set_flash_amber_warning_lamp_raw_val,
        dbc::Dm1::set_flash_red_stop_lamp_raw_val,
        dbc::Dm1::set_flash_malfunction_indicator_lamp_raw_val,
    ] {
        set(&mut m, TWO_BIT_NOT_AVAILABLE);
    }
    if v.spn > SPN_MAX {
        return Err(EncodeError::OutOfRange {
            message: s::MESSAGE.name,
            signal: "SPN",
            value: f64::from(v.spn),
            min: 0.0,
            max: f64::from(SPN_MAX),
        });
    }
    let low_mask = (1u32 << SPN_LOW_BITS) - 1;
    m.set_dtc1_spn_low_raw_val(int(&s::DTC1_SPN_LOW, v.spn & low_mask)?);
    m.set_dtc1_spn_high_raw_val(int(&s::DTC1_SPN_HIGH, v.spn >> SPN_LOW_BITS)?);
    m.set_dtc1_fmi_raw_val(int(&s::DTC1_FMI, v.fmi)?);
    m.set_dtc1_occurrence_count_raw_val(int(&s::DTC1_OCCURRENCE_COUNT, v.occurrence_count)?);
    m.set_dtc1_spn_conversion_method_raw_val(0);
    Ok(*m.raw())
}

fn decode_dm1(payload: &[u8]) -> Result<Dm1, DecodeError> {
    use spec::dm1 as s;
    let m: dbc::Dm1 = generated(&s::MESSAGE, payload)?;
    if m.dtc1_spn_conversion_method_raw_val() != 0 {
        return Err(DecodeError::Inconsistent {
            message: s::MESSAGE.name,
            reason: "SPN conversion method 1 (J1939-73 before version 4) is not supported",
        });
    }
    let low = u32::from(m.dtc1_spn_low_raw_val());
    let high = u32::from(dint(&s::DTC1_SPN_HIGH, m.dtc1_spn_high_raw_val())?);
    Ok(Dm1 {
        lamps: Dm1Lamps {
            protect: denum(
                &s::PROTECT_LAMP_STATUS,
                m.protect_lamp_status_raw_val(),
                LampStatus::from_raw,
            )?,
            amber_warning: denum(
                &s::AMBER_WARNING_LAMP_STATUS,
                m.amber_warning_lamp_status_raw_val(),
                LampStatus::from_raw,
            )?,
            red_stop: denum(
                &s::RED_STOP_LAMP_STATUS,
                m.red_stop_lamp_status_raw_val(),
                LampStatus::from_raw,
            )?,
            malfunction: denum(
                &s::MALFUNCTION_INDICATOR_LAMP_STATUS,
                m.malfunction_indicator_lamp_status_raw_val(),
                LampStatus::from_raw,
            )?,
        },
        spn: (high << SPN_LOW_BITS) | low,
        fmi: dint(&s::DTC1_FMI, m.dtc1_fmi_raw_val())?,
        occurrence_count: dint(&s::DTC1_OCCURRENCE_COUNT, m.dtc1_occurrence_count_raw_val())?,
    })
}

fn encode_address_claimed(v: &AddressClaim) -> Result<[u8; 8], EncodeError> {
    // Cannot Claim has Address Claimed's layout (a test checks the DBC says so).
    use spec::address_claimed as s;
    let n = &v.name;
    let mut m: dbc::AddressClaimed = blank(&s::MESSAGE)?;
    m.set_identity_number_raw_val(int(&s::IDENTITY_NUMBER, n.identity_number)?);
    m.set_manufacturer_code_raw_val(int(&s::MANUFACTURER_CODE, n.manufacturer_code)?);
    m.set_ecu_instance_raw_val(int(&s::ECU_INSTANCE, n.ecu_instance)?);
    m.set_function_instance_raw_val(int(&s::FUNCTION_INSTANCE, n.function_instance)?);
    m.set_function_raw_val(int(&s::FUNCTION, n.function)?);
    // J1939-81: the reserved bit of the NAME is sent as 0.
    m.set_name_reserved_raw_val(0);
    m.set_vehicle_system_raw_val(int(&s::VEHICLE_SYSTEM, n.vehicle_system)?);
    m.set_vehicle_system_instance_raw_val(int(
        &s::VEHICLE_SYSTEM_INSTANCE,
        n.vehicle_system_instance,
    )?);
    m.set_industry_group_raw_val(int(&s::INDUSTRY_GROUP, n.industry_group)?);
    m.set_arbitrary_address_capable_raw_val(u8::from(n.arbitrary_address_capable));
    Ok(*m.raw())
}

fn decode_address_claimed(payload: &[u8], sa: u8) -> Result<AddressClaim, DecodeError> {
    use spec::address_claimed as s;
    let m: dbc::AddressClaimed = generated(&s::MESSAGE, payload)?;
    // Every NAME value is legal; the reserved bit is not judged (other nodes may set it).
    Ok(AddressClaim {
        source_address: sa,
        name: J1939Name {
            identity_number: m.identity_number_raw_val(),
            manufacturer_code: m.manufacturer_code_raw_val(),
            ecu_instance: m.ecu_instance_raw_val(),
            function_instance: m.function_instance_raw_val(),
            function: m.function_raw_val(),
            vehicle_system: m.vehicle_system_raw_val(),
            vehicle_system_instance: m.vehicle_system_instance_raw_val(),
            industry_group: m.industry_group_raw_val(),
            arbitrary_address_capable: m.arbitrary_address_capable_raw_val() != 0,
        },
    })
}

impl J1939Name {
    /// The NAME as the 64-bit number J1939-81 compares (lower wins a contention): the
    /// DBC's Address Claimed payload read little-endian.
    ///
    /// # Errors
    /// A field beyond its width.
    pub fn value(&self) -> Result<u64, EncodeError> {
        let raw = encode_address_claimed(&AddressClaim {
            source_address: 0,
            name: *self,
        })?;
        Ok(u64::from_le_bytes(raw))
    }
}

fn encode_request(v: &Request) -> Result<[u8; 8], EncodeError> {
    use spec::request as s;
    let mut m: dbc::Request = blank(&s::MESSAGE)?;
    m.set_requested_pgn_raw_val(int(&s::REQUESTED_PGN, v.pgn)?);
    let mut out = ALL_ONES;
    for (o, b) in out.iter_mut().zip(m.raw()) {
        *o = *b;
    }
    Ok(out)
}

fn decode_request(payload: &[u8], id: u32) -> Result<Request, DecodeError> {
    use spec::request as s;
    let m: dbc::Request = generated(&s::MESSAGE, payload)?;
    Ok(Request {
        source_address: j1939::source_address(id),
        destination: ((id >> 8) & 0xFF) as u8,
        pgn: u32::try_from(check_raw(
            &s::REQUESTED_PGN,
            m.requested_pgn_raw_val().into(),
        )?)
        .unwrap_or(u32::MAX),
    })
}

fn encode_acknowledgment(v: &Acknowledgment) -> Result<[u8; 8], EncodeError> {
    use spec::acknowledgment as s;
    let mut m: dbc::Acknowledgment = blank(&s::MESSAGE)?;
    m.set_control_byte_raw_val(int(&s::CONTROL_BYTE, v.control.raw())?);
    m.set_group_function_raw_val(int(&s::GROUP_FUNCTION, v.group_function)?);
    m.set_ack_address_raw_val(int(&s::ACK_ADDRESS, v.address)?);
    m.set_ack_pgn_raw_val(int(&s::ACK_PGN, v.pgn)?);
    Ok(*m.raw())
}

fn decode_acknowledgment(payload: &[u8]) -> Result<Acknowledgment, DecodeError> {
    use spec::acknowledgment as s;
    let m: dbc::Acknowledgment = generated(&s::MESSAGE, payload)?;
    Ok(Acknowledgment {
        control: denum(
            &s::CONTROL_BYTE,
            m.control_byte_raw_val(),
            AckControl::from_raw,
        )?,
        group_function: m.group_function_raw_val(),
        address: dint(&s::ACK_ADDRESS, m.ack_address_raw_val())?,
        pgn: u32::try_from(check_raw(&s::ACK_PGN, m.ack_pgn_raw_val().into())?).unwrap_or(u32::MAX),
    })
}

/// TP.CM control byte of a broadcast announcement (J1939-21).
const TP_CM_BAM: u8 = 32;

fn encode_tp_cm(v: &TpCmBam) -> Result<[u8; 8], EncodeError> {
    use spec::tp_cm as s;
    let mut m: dbc::TpCm = blank(&s::MESSAGE)?;
    m.set_control_byte_raw_val(int(&s::CONTROL_BYTE, TP_CM_BAM)?);
    m.set_total_size_raw_val(int(&s::TOTAL_SIZE, v.total_size)?);
    m.set_packet_count_raw_val(int(&s::PACKET_COUNT, v.packets)?);
    m.set_transfer_pgn_raw_val(int(&s::TRANSFER_PGN, v.pgn)?);
    Ok(*m.raw())
}

fn decode_tp_cm(payload: &[u8]) -> Result<TpCmBam, DecodeError> {
    use spec::tp_cm as s;
    let m: dbc::TpCm = generated(&s::MESSAGE, payload)?;
    check_raw(&s::CONTROL_BYTE, m.control_byte_raw_val().into())?;
    let total_size = check_raw(&s::TOTAL_SIZE, m.total_size_raw_val().into())?;
    Ok(TpCmBam {
        total_size: u16::try_from(total_size).unwrap_or(u16::MAX),
        packets: dint(&s::PACKET_COUNT, m.packet_count_raw_val())?,
        pgn: u32::try_from(check_raw(
            &s::TRANSFER_PGN,
            m.transfer_pgn_raw_val().into(),
        )?)
        .unwrap_or(u32::MAX),
    })
}

fn encode_tp_dt(v: &TpDt) -> Result<[u8; 8], EncodeError> {
    use spec::tp_dt as s;
    let mut m: dbc::TpDt = blank(&s::MESSAGE)?;
    m.set_sequence_number_raw_val(int(&s::SEQUENCE_NUMBER, v.sequence)?);
    let [b1, b2, b3, b4, b5, b6, b7] = v.data;
    m.set_packet_byte1_raw_val(b1);
    m.set_packet_byte2_raw_val(b2);
    m.set_packet_byte3_raw_val(b3);
    m.set_packet_byte4_raw_val(b4);
    m.set_packet_byte5_raw_val(b5);
    m.set_packet_byte6_raw_val(b6);
    m.set_packet_byte7_raw_val(b7);
    Ok(*m.raw())
}

fn decode_tp_dt(payload: &[u8]) -> Result<TpDt, DecodeError> {
    use spec::tp_dt as s;
    let m: dbc::TpDt = generated(&s::MESSAGE, payload)?;
    Ok(TpDt {
        sequence: dint(&s::SEQUENCE_NUMBER, m.sequence_number_raw_val())?,
        data: [
            m.packet_byte1_raw_val(),
            m.packet_byte2_raw_val(),
            m.packet_byte3_raw_val(),
            m.packet_byte4_raw_val(),
            m.packet_byte5_raw_val(),
            m.packet_byte6_raw_val(),
            m.packet_byte7_raw_val(),
        ],
    })
}

fn encode_sim_sync(v: &SimSync) -> Result<[u8; 8], EncodeError> {
    use spec::sim_sync as s;
    let mut m: dbc::SimSync = blank(&s::MESSAGE)?;
    m.set_cycle_index_raw_val(int(&s::CYCLE_INDEX, v.cycle_index)?);
    m.set_sim_time_raw_val(int(&s::SIM_TIME, v.sim_time_ms)?);
    Ok(*m.raw())
}

fn decode_sim_sync(payload: &[u8]) -> Result<SimSync, DecodeError> {
    use spec::sim_sync as s;
    let m: dbc::SimSync = generated(&s::MESSAGE, payload)?;
    Ok(SimSync {
        cycle_index: m.cycle_index_raw_val(),
        sim_time_ms: m.sim_time_raw_val(),
    })
}

fn encode_sim_fault_cmd(v: &SimFaultCmd) -> Result<[u8; 8], EncodeError> {
    use spec::sim_fault_cmd as s;
    let mut m: dbc::SimFaultCmd = blank(&s::MESSAGE)?;
    m.set_fault_kind_raw_val(int(&s::FAULT_KIND, v.kind.raw())?);
    m.set_target_raw_val(int(&s::TARGET, v.target.raw())?);
    m.set_value_raw_val(phys(&s::VALUE, v.value)?);
    Ok(*m.raw())
}

fn decode_sim_fault_cmd(payload: &[u8]) -> Result<SimFaultCmd, DecodeError> {
    use spec::sim_fault_cmd as s;
    let m: dbc::SimFaultCmd = generated(&s::MESSAGE, payload)?;
    Ok(SimFaultCmd {
        kind: denum(&s::FAULT_KIND, m.fault_kind_raw_val(), FaultKind::from_raw)?,
        target: denum(&s::TARGET, m.target_raw_val(), FaultTarget::from_raw)?,
        value: dphys(&s::VALUE, m.value_raw_val())?,
    })
}

// ---- valve driver profile axiomatic-propb ---------------------------------------------

/// The DBC message of a section's Axiomatic Proprietary B command.
pub fn ax_cmd_spec(section: Cylinder) -> &'static MessageSpec {
    match section {
        Cylinder::Boom => &spec::ax_valve_cmd_boom::MESSAGE,
        Cylinder::Arm => &spec::ax_valve_cmd_arm::MESSAGE,
        Cylinder::Tilt => &spec::ax_valve_cmd_tilt::MESSAGE,
    }
}

/// The DBC message of one Axiomatic output's feedback.
pub fn ax_fb_spec(section: Cylinder, side: CoilSide) -> &'static MessageSpec {
    match (section, side) {
        (Cylinder::Boom, CoilSide::Extend) => &spec::ax_valve_fb_boom_extend::MESSAGE,
        (Cylinder::Boom, CoilSide::Retract) => &spec::ax_valve_fb_boom_retract::MESSAGE,
        (Cylinder::Arm, CoilSide::Extend) => &spec::ax_valve_fb_arm_extend::MESSAGE,
        (Cylinder::Arm, CoilSide::Retract) => &spec::ax_valve_fb_arm_retract::MESSAGE,
        (Cylinder::Tilt, CoilSide::Extend) => &spec::ax_valve_fb_tilt_extend::MESSAGE,
        (Cylinder::Tilt, CoilSide::Retract) => &spec::ax_valve_fb_tilt_retract::MESSAGE,
    }
}

/// AXIO_MSG_IDENTIFIER_BYTE of a command (PROPRIETARY_COMMAND_MSG).
const AXIO_COMMAND: u8 = 0x0C;
/// AXIO_MSG_IDENTIFIER_BYTE of an output feedback (PROPRIETARY_FEEDBACK_MSG).
const AXIO_FEEDBACK: u8 = 0x0F;

macro_rules! ax_cmd_codec {
    ($v:expr, $ty:ty, $s:ident) => {{
        use spec::$s as s;
        let v: &PropBCommand = $v;
        if v.extend_ma != 0.0 && v.retract_ma != 0.0 {
            return Err(EncodeError::Inconsistent {
                message: s::MESSAGE.name,
                reason: "both coils of a section commanded at once",
            });
        }
        let mut m: $ty = blank(&s::MESSAGE)?;
        m.set_msg_identifier_raw_val(int(&s::MSG_IDENTIFIER, AXIO_COMMAND)?);
        m.set_output_status_raw_val(int(&s::OUTPUT_STATUS, u8::from(v.enabled))?);
        m.set_extend_current_raw_val(phys(&s::EXTEND_CURRENT, v.extend_ma)?);
        m.set_retract_current_raw_val(phys(&s::RETRACT_CURRENT, v.retract_ma)?);
        Ok(*m.raw())
    }};
}

fn encode_ax_valve_cmd(section: Cylinder, v: &PropBCommand) -> Result<[u8; 8], EncodeError> {
    match section {
        Cylinder::Boom => ax_cmd_codec!(v, dbc::AxValveCmdBoom, ax_valve_cmd_boom),
        Cylinder::Arm => ax_cmd_codec!(v, dbc::AxValveCmdArm, ax_valve_cmd_arm),
        Cylinder::Tilt => ax_cmd_codec!(v, dbc::AxValveCmdTilt, ax_valve_cmd_tilt),
    }
}

macro_rules! ax_cmd_decode {
    ($payload:expr, $ty:ty, $s:ident) => {{
        use spec::$s as s;
        let m: $ty = generated(&s::MESSAGE, $payload)?;
        // The identifier's DBC range is [12, 12]: anything else is not a command.
        dint(&s::MSG_IDENTIFIER, m.msg_identifier_raw_val())?;
        Ok(PropBCommand {
            enabled: dint(&s::OUTPUT_STATUS, m.output_status_raw_val())? == 1,
            extend_ma: dphys(&s::EXTEND_CURRENT, m.extend_current_raw_val())?,
            retract_ma: dphys(&s::RETRACT_CURRENT, m.retract_current_raw_val())?,
        })
    }};
}

fn decode_ax_valve_cmd(section: Cylinder, payload: &[u8]) -> Result<PropBCommand, DecodeError> {
    match section {
        Cylinder::Boom => ax_cmd_decode!(payload, dbc::AxValveCmdBoom, ax_valve_cmd_boom),
        Cylinder::Arm => ax_cmd_decode!(payload, dbc::AxValveCmdArm, ax_valve_cmd_arm),
        Cylinder::Tilt => ax_cmd_decode!(payload, dbc::AxValveCmdTilt, ax_valve_cmd_tilt),
    }
}

macro_rules! ax_fb_each {
    ($section:expr, $side:expr, $mac:ident, $($arg:expr),*) => {
        match ($section, $side) {
            (Cylinder::Boom, CoilSide::Extend) => {
                $mac!($($arg),*, dbc::AxValveFbBoomExtend, ax_valve_fb_boom_extend)
            }
            (Cylinder::Boom, CoilSide::Retract) => {
                $mac!($($arg),*, dbc::AxValveFbBoomRetract, ax_valve_fb_boom_retract)
            }
            (Cylinder::Arm, CoilSide::Extend) => {
                $mac!($($arg),*, dbc::AxValveFbArmExtend, ax_valve_fb_arm_extend)
            }
            (Cylinder::Arm, CoilSide::Retract) => {
                $mac!($($arg),*, dbc::AxValveFbArmRetract, ax_valve_fb_arm_retract)
            }
            (Cylinder::Tilt, CoilSide::Extend) => {
                $mac!($($arg),*, dbc::AxValveFbTiltExtend, ax_valve_fb_tilt_extend)
            }
            (Cylinder::Tilt, CoilSide::Retract) => {
                $mac!($($arg),*, dbc::AxValveFbTiltRetract, ax_valve_fb_tilt_retract)
            }
        }
    };
}

macro_rules! ax_fb_encode {
    ($v:expr, $ty:ty, $s:ident) => {{
        use spec::$s as s;
        let v: &PropBFeedback = $v;
        let mut m: $ty = blank(&s::MESSAGE)?;
        m.set_msg_identifier_raw_val(int(&s::MSG_IDENTIFIER, AXIO_FEEDBACK)?);
        m.set_output_status_raw_val(int(&s::OUTPUT_STATUS, u8::from(v.enabled))?);
        m.set_output_setpoint_raw_val(phys(&s::OUTPUT_SETPOINT, v.setpoint_ma)?);
        Ok(*m.raw())
    }};
}

macro_rules! ax_fb_decode {
    ($payload:expr, $ty:ty, $s:ident) => {{
        use spec::$s as s;
        let m: $ty = generated(&s::MESSAGE, $payload)?;
        // The identifier's DBC range is [15, 15]: anything else is not a feedback.
        dint(&s::MSG_IDENTIFIER, m.msg_identifier_raw_val())?;
        Ok(PropBFeedback {
            enabled: dint(&s::OUTPUT_STATUS, m.output_status_raw_val())? == 1,
            setpoint_ma: dphys(&s::OUTPUT_SETPOINT, m.output_setpoint_raw_val())?,
        })
    }};
}

fn encode_ax_valve_fb(
    section: Cylinder,
    side: CoilSide,
    v: &PropBFeedback,
) -> Result<[u8; 8], EncodeError> {
    ax_fb_each!(section, side, ax_fb_encode, v)
}

fn decode_ax_valve_fb(
    section: Cylinder,
    side: CoilSide,
    payload: &[u8],
) -> Result<PropBFeedback, DecodeError> {
    ax_fb_each!(section, side, ax_fb_decode, payload)
}

// ---- public entry points --------------------------------------------------------------

/// Encodes `msg` into its J1939 frame, sent from the source address `addrs` gives its sender.
///
/// Physical values are rounded to the nearest raw step; NaN, infinite or out-of-range values
/// and contradicting fields are errors, never clamped. Reserved bits are sent as 1; the
/// ValveCmd check is computed here, in the default profile (`crc8`; see [`encode_with`]; the
/// counter is the caller's, see [`TxCounter`](crate::j1939::TxCounter)).
pub fn encode(msg: &Message, addrs: &Addresses) -> Result<Frame, EncodeError> {
    encode_with(msg, addrs, IntegrityProfile::default())
}

/// As [`encode`], with the ValveCmd in the integrity profile `profile` (its layout, check and
/// counter range; a counter outside the profile's range is an error).
pub fn encode_with(
    msg: &Message,
    addrs: &Addresses,
    profile: IntegrityProfile,
) -> Result<Frame, EncodeError> {
    let spec = msg.spec();
    let id = msg.id(addrs);
    let raw = match msg {
        Message::Inclination(Link::Boom, v) => encode_boom_incl(v)?,
        Message::Inclination(Link::Arm, v) => encode_arm_incl(v)?,
        Message::Inclination(Link::Piler, v) => encode_piler_incl(v)?,
        Message::Stroke(Cylinder::Boom, v) => encode_boom_stroke(v)?,
        Message::Stroke(Cylinder::Arm, v) => encode_arm_stroke(v)?,
        Message::Stroke(Cylinder::Tilt, v) => encode_tilt_stroke(v)?,
        Message::CylinderPressures(v) => encode_cylinder_pressures(v)?,
        Message::Joystick(v) => encode_joystick(v)?,
        Message::ValveCommand(v) => encode_valve_cmd(v, id, profile)?,
        Message::ValveStatus(v) => encode_valve_status(v)?,
        Message::DaemonStatus(v) => encode_daemon_status(v)?,
        Message::DaemonTracking(v) => encode_daemon_tracking(v)?,
        Message::DaemonSetpoints(v) => encode_daemon_setpoints(v)?,
        Message::DaemonDiag(v) => encode_daemon_diag(v)?,
        Message::DaemonErrorCounts(v) => encode_daemon_error_counts(v)?,
        Message::Dm1(v) => encode_dm1(v)?,
        Message::SimSync(v) => encode_sim_sync(v)?,
        Message::SimFaultCmd(v) => encode_sim_fault_cmd(v)?,
        // DM2 has DM1's layout (J1939-73; a test checks the DBC says so).
        Message::Dm2(v) => encode_dm1(v)?,
        Message::AddressClaimed(v) => encode_address_claimed(v)?,
        Message::Request(v) => encode_request(v)?,
        Message::Acknowledgment(v) => encode_acknowledgment(v)?,
        Message::TpCm(v) => encode_tp_cm(v)?,
        Message::TpDt(v) => encode_tp_dt(v)?,
        Message::AxValveCommand(section, v) => encode_ax_valve_cmd(*section, v)?,
        Message::AxValveFeedback(section, side, v) => encode_ax_valve_fb(*section, *side, v)?,
    };
    finish(spec, id, &raw)
}

/// Which message a frame is; the shared PGNs are told apart by the link or cylinder.
#[derive(Clone, Copy)]
enum Kind {
    Incl(Link),
    Stroke(Cylinder),
    CylinderPressures,
    Joystick,
    ValveCmd,
    ValveStatus,
    DaemonStatus,
    DaemonTracking,
    DaemonSetpoints,
    DaemonDiag,
    DaemonErrorCounts,
    Dm1,
    SimSync,
    SimFaultCmd,
    Dm2,
    AddressClaimed,
    CannotClaim,
    Request,
    Acknowledgment,
    TpCm,
    TpDt,
    AxValveCmd(Cylinder),
    AxValveFb(Cylinder, CoilSide),
}

impl Kind {
    fn spec(self) -> &'static MessageSpec {
        match self {
            Kind::Incl(link) => incl_spec(link),
            Kind::Stroke(cyl) => stroke_spec(cyl),
            Kind::CylinderPressures => &spec::cylinder_pressures::MESSAGE,
            Kind::Joystick => &spec::joystick::MESSAGE,
            Kind::ValveCmd => &spec::valve_cmd::MESSAGE,
            Kind::ValveStatus => &spec::valve_status::MESSAGE,
            Kind::DaemonStatus => &spec::daemon_status::MESSAGE,
            Kind::DaemonTracking => &spec::daemon_tracking::MESSAGE,
            Kind::DaemonSetpoints => &spec::daemon_setpoints::MESSAGE,
            Kind::DaemonDiag => &spec::daemon_diag::MESSAGE,
            Kind::DaemonErrorCounts => &spec::daemon_error_counts::MESSAGE,
            Kind::Dm1 => &spec::dm1::MESSAGE,
            Kind::SimSync => &spec::sim_sync::MESSAGE,
            Kind::SimFaultCmd => &spec::sim_fault_cmd::MESSAGE,
            Kind::Dm2 => &spec::dm2::MESSAGE,
            Kind::AddressClaimed => &spec::address_claimed::MESSAGE,
            Kind::CannotClaim => &spec::cannot_claim::MESSAGE,
            Kind::Request => &spec::request::MESSAGE,
            Kind::Acknowledgment => &spec::acknowledgment::MESSAGE,
            Kind::TpCm => &spec::tp_cm::MESSAGE,
            Kind::TpDt => &spec::tp_dt::MESSAGE,
            Kind::AxValveCmd(section) => ax_cmd_spec(section),
            Kind::AxValveFb(section, side) => ax_fb_spec(section, side),
        }
    }
}

/// Matches a frame's PGN and source address against the DBC and `addrs`.
fn classify(id: u32, addrs: &Addresses) -> Result<Kind, DecodeError> {
    let pgn = j1939::pgn(id);
    let sa = j1939::source_address(id);
    let destination = ((id >> 8) & 0xFF) as u8;
    // Network management comes from any node (J1939-81, -21): every node claims its
    // address, and any node may ask the daemon, or everyone, for a PGN.
    if pgn == spec::address_claimed::MESSAGE.pgn && destination == GLOBAL_ADDRESS {
        return Ok(if sa == NULL_ADDRESS {
            Kind::CannotClaim
        } else {
            Kind::AddressClaimed
        });
    }
    if pgn == spec::request::MESSAGE.pgn {
        return if destination == addrs.daemon || destination == GLOBAL_ADDRESS {
            Ok(Kind::Request)
        } else {
            // A request to another node is not the daemon's business.
            Err(DecodeError::UnknownId { id, pgn })
        };
    }
    // Every (message, configured sender); the SSI2 and stroke PGNs appear three times.
    let senders: [(Kind, u8); 31] = [
        (Kind::Incl(Link::Boom), addrs.boom_incl),
        (Kind::Incl(Link::Arm), addrs.arm_incl),
        (Kind::Incl(Link::Piler), addrs.piler_incl),
        (Kind::Stroke(Cylinder::Boom), addrs.boom_stroke),
        (Kind::Stroke(Cylinder::Arm), addrs.arm_stroke),
        (Kind::Stroke(Cylinder::Tilt), addrs.tilt_stroke),
        (Kind::CylinderPressures, addrs.pressure_io),
        (Kind::Joystick, addrs.joystick),
        (Kind::ValveCmd, addrs.daemon),
        (Kind::ValveStatus, addrs.valve_driver),
        (Kind::DaemonStatus, addrs.daemon),
        (Kind::DaemonTracking, addrs.daemon),
        (Kind::DaemonSetpoints, addrs.daemon),
        (Kind::DaemonDiag, addrs.daemon),
        (Kind::DaemonErrorCounts, addrs.daemon),
        (Kind::Dm1, addrs.daemon),
        (Kind::SimSync, addrs.sim_clock),
        (Kind::SimFaultCmd, addrs.service_tool),
        (Kind::Dm2, addrs.daemon),
        (Kind::Acknowledgment, addrs.daemon),
        (Kind::TpCm, addrs.daemon),
        (Kind::TpDt, addrs.daemon),
        (Kind::AxValveCmd(Cylinder::Boom), addrs.daemon),
        (Kind::AxValveCmd(Cylinder::Arm), addrs.daemon),
        (Kind::AxValveCmd(Cylinder::Tilt), addrs.daemon),
        (
            Kind::AxValveFb(Cylinder::Boom, CoilSide::Extend),
            addrs.valve_driver,
        ),
        (
            Kind::AxValveFb(Cylinder::Boom, CoilSide::Retract),
            addrs.valve_driver,
        ),
        (
            Kind::AxValveFb(Cylinder::Arm, CoilSide::Extend),
            addrs.valve_driver,
        ),
        (
            Kind::AxValveFb(Cylinder::Arm, CoilSide::Retract),
            addrs.valve_driver,
        ),
        (
            Kind::AxValveFb(Cylinder::Tilt, CoilSide::Extend),
            addrs.valve_driver,
        ),
        (
            Kind::AxValveFb(Cylinder::Tilt, CoilSide::Retract),
            addrs.valve_driver,
        ),
    ];
    // A PDU1 message counts only at the DBC's destination (the daemon's go to global).
    let mut same_pgn = senders
        .iter()
        .filter(|(k, _)| {
            k.spec().pgn == pgn && k.spec().destination.is_none_or(|d| d == destination)
        })
        .peekable();
    let Some(&(first, _)) = same_pgn.peek() else {
        return Err(DecodeError::UnknownId { id, pgn });
    };
    same_pgn
        .find(|(_, expected)| *expected == sa)
        .map(|&(kind, _)| kind)
        .ok_or(DecodeError::WrongSourceAddress {
            message: first.spec().name,
            sa,
        })
}

/// Decodes one frame. Stateless: checks, in this order, PGN and source address against
/// `addrs`, payload length, reserved bits (must be 1), the ValveCmd check, then every
/// signal's raw value (range, J1939 error / not-available codes, value tables, joystick
/// consistency). The priority bits are ignored, as J1939 receivers do. Counter sequencing
/// is left to the receiver's [`RxCounter`](crate::j1939::RxCounter) per stream. A ValveCmd
/// is judged in the default profile (`crc8`; see [`decode_with`]).
pub fn decode(frame: &Frame, addrs: &Addresses) -> Result<Message, DecodeError> {
    decode_with(frame, addrs, IntegrityProfile::default())
}

/// As [`decode`], with a ValveCmd judged in the integrity profile `profile`: a frame of the
/// other layout is [`DecodeError::WrongIntegrityLayout`], a failed check
/// [`DecodeError::BadChecksum`], a counter outside the profile's range
/// [`DecodeError::OutOfRange`].
pub fn decode_with(
    frame: &Frame,
    addrs: &Addresses,
    profile: IntegrityProfile,
) -> Result<Message, DecodeError> {
    let kind = classify(frame.id, addrs)?;
    let spec = kind.spec();
    // `len` itself, not the payload slice: a hand-made frame with `len` > 8 is malformed.
    if usize::from(frame.len) != spec.size {
        return Err(DecodeError::WrongLength {
            message: spec.name,
            expected: spec.size,
            got: usize::from(frame.len),
        });
    }
    let payload = frame.payload();
    let reserved_ok = payload
        .iter()
        .zip(spec.reserved_mask.iter())
        .all(|(b, mask)| b & mask == *mask);
    if !reserved_ok {
        return Err(DecodeError::ReservedBits { message: spec.name });
    }
    Ok(match kind {
        Kind::Incl(link) => {
            let v = match link {
                Link::Boom => decode_boom_incl(payload)?,
                Link::Arm => decode_arm_incl(payload)?,
                Link::Piler => decode_piler_incl(payload)?,
            };
            Message::Inclination(link, v)
        }
        Kind::Stroke(cyl) => {
            let v = match cyl {
                Cylinder::Boom => decode_boom_stroke(payload)?,
                Cylinder::Arm => decode_arm_stroke(payload)?,
                Cylinder::Tilt => decode_tilt_stroke(payload)?,
            };
            Message::Stroke(cyl, v)
        }
        Kind::CylinderPressures => Message::CylinderPressures(decode_cylinder_pressures(payload)?),
        Kind::Joystick => Message::Joystick(decode_joystick(payload)?),
        Kind::ValveCmd => Message::ValveCommand(decode_valve_cmd(payload, frame.id, profile)?),
        Kind::ValveStatus => Message::ValveStatus(decode_valve_status(payload)?),
        Kind::DaemonStatus => Message::DaemonStatus(decode_daemon_status(payload)?),
        Kind::DaemonTracking => Message::DaemonTracking(decode_daemon_tracking(payload)?),
        Kind::DaemonSetpoints => Message::DaemonSetpoints(decode_daemon_setpoints(payload)?),
        Kind::DaemonDiag => Message::DaemonDiag(decode_daemon_diag(payload)?),
        Kind::DaemonErrorCounts => Message::DaemonErrorCounts(decode_daemon_error_counts(payload)?),
        Kind::Dm1 => Message::Dm1(decode_dm1(payload)?),
        Kind::SimSync => Message::SimSync(decode_sim_sync(payload)?),
        Kind::SimFaultCmd => Message::SimFaultCmd(decode_sim_fault_cmd(payload)?),
        Kind::Dm2 => Message::Dm2(decode_dm1(payload)?),
        Kind::AddressClaimed | Kind::CannotClaim => Message::AddressClaimed(
            decode_address_claimed(payload, j1939::source_address(frame.id))?,
        ),
        Kind::Request => Message::Request(decode_request(payload, frame.id)?),
        Kind::Acknowledgment => Message::Acknowledgment(decode_acknowledgment(payload)?),
        Kind::TpCm => Message::TpCm(decode_tp_cm(payload)?),
        Kind::TpDt => Message::TpDt(decode_tp_dt(payload)?),
        Kind::AxValveCmd(section) => {
            Message::AxValveCommand(section, decode_ax_valve_cmd(section, payload)?)
        }
        Kind::AxValveFb(section, side) => {
            Message::AxValveFeedback(section, side, decode_ax_valve_fb(section, side, payload)?)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addrs() -> Addresses {
        Addresses::default()
    }

    #[test]
    fn layout_twins_are_twins_in_the_dbc() {
        // The encoder writes DM2 with DM1's layout and Cannot Claim with Address Claimed's.
        for (a, b) in [
            (&spec::dm1::MESSAGE, &spec::dm2::MESSAGE),
            (
                &spec::address_claimed::MESSAGE,
                &spec::cannot_claim::MESSAGE,
            ),
        ] {
            let sig = |m: &MessageSpec| -> Vec<(&str, u32, u32, i64, i64)> {
                m.signals
                    .iter()
                    .map(|s| (s.name, s.start_bit, s.bits, s.raw_min, s.raw_max))
                    .collect()
            };
            assert_eq!(sig(a), sig(b), "{} / {}", a.name, b.name);
            assert_eq!(a.size, b.size);
        }
    }

    #[test]
    fn network_management_comes_from_any_node() {
        let a = addrs();
        let name = J1939Name {
            identity_number: 7,
            ..J1939Name::default()
        };
        // A sensor's address claim (real sensors claim too) decodes, with its address.
        let claim = Frame::new(0x18EE_FF90, &name.value().unwrap().to_le_bytes()).unwrap();
        assert_eq!(
            decode(&claim, &a).unwrap(),
            Message::AddressClaimed(AddressClaim {
                source_address: 0x90,
                name
            })
        );
        // Requests from any node, to the daemon or to all; one to another node is foreign.
        for (id, destination) in [(0x18EA_A017_u32, 0xA0), (0x18EA_FF17, 0xFF)] {
            let f = Frame::new(id, &[0xDA, 0xFE, 0x00]).unwrap();
            assert_eq!(
                decode(&f, &a).unwrap(),
                Message::Request(Request {
                    source_address: 0x17,
                    destination,
                    pgn: 65242
                })
            );
        }
        let other = Frame::new(0x18EA_8017, &[0xDA, 0xFE, 0x00]).unwrap();
        assert!(matches!(
            decode(&other, &a),
            Err(DecodeError::UnknownId { .. })
        ));
        // A request padded to 8 bytes is not the DBC's 3-byte request.
        let long = Frame::new(
            0x18EA_A017,
            &[0xDA, 0xFE, 0x00, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF],
        )
        .unwrap();
        assert!(matches!(
            decode(&long, &a),
            Err(DecodeError::WrongLength { .. })
        ));
        // The daemon's transport frames go to global only.
        let dt = encode(
            &Message::TpDt(TpDt {
                sequence: 1,
                data: [0; 7],
            }),
            &a,
        )
        .unwrap();
        assert_eq!(dt.id, 0x1CEB_FFA0);
        let to_one = Frame::new(0x1CEB_F9A0, &dt.data).unwrap();
        assert!(decode(&to_one, &a).is_err());
    }

    #[test]
    fn ids_are_the_dbc_ids_with_default_addresses() {
        let s = Stroke {
            position_mm: 1.0,
            speed_mm_per_s: 0.0,
            status: StrokeStatus::Ok,
            error_code: 0,
            counter: 0,
        };
        for (cyl, spec) in [
            (Cylinder::Boom, &spec::boom_stroke::MESSAGE),
            (Cylinder::Arm, &spec::arm_stroke::MESSAGE),
            (Cylinder::Tilt, &spec::tilt_stroke::MESSAGE),
        ] {
            let f = encode(&Message::Stroke(cyl, s), &addrs()).unwrap();
            assert_eq!(f.id, spec.id);
        }
        for spec in spec::ALL {
            let pgn = spec.pgn | spec.destination.map_or(0, u32::from);
            assert_eq!(j1939::id(spec.priority, pgn, spec.default_sa), spec.id);
        }
    }

    #[test]
    #[allow(clippy::float_cmp, reason = "whole mA are exact in f64")]
    fn valve_command_round_trip_in_every_profile() {
        let cmd = ValveCommand {
            current_ma: [412.4, -1200.6, 0.0],
            enabled: [true, true, false],
            counter: 6,
        };
        for profile in IntegrityProfile::ALL {
            let f = encode_with(&Message::ValveCommand(cmd), &addrs(), profile).unwrap();
            let data7: [u8; 7] = f.data[..7].try_into().unwrap();
            match profile {
                IntegrityProfile::Crc8 => {
                    // Enables in bits 48..50, counter in 51..54, layout bit 55 = 0, CRC byte 8.
                    // bit 55 = 0, counter 6 = 0b0110 in bits 51..54, enables 0b011.
                    assert_eq!(f.data[6], (6 << 3) | 0b011);
                    assert_eq!(f.data[7], integrity::valve_cmd_crc8(f.id, &data7));
                }
                IntegrityProfile::Xbr | IntegrityProfile::Spn4206_4207 => {
                    // The nibble layout: bit 54 reserved (1), layout bit 55 = 1.
                    assert_eq!(f.data[6] & 0xC0, 0xC0);
                    assert_eq!(f.data[7] & 0x0F, 6);
                    let sum = if profile == IntegrityProfile::Xbr {
                        integrity::xbr_checksum(f.id, &data7, 6)
                    } else {
                        integrity::spn4207_checksum(f.id, &data7, 6)
                    };
                    assert_eq!(f.data[7] >> 4, sum);
                }
            }
            let Message::ValveCommand(back) = decode_with(&f, &addrs(), profile).unwrap() else {
                panic!("not a valve command");
            };
            assert_eq!(back.current_ma, [412.0, -1201.0, 0.0]);
            assert_eq!(back.enabled, cmd.enabled);
            assert_eq!(back.counter, 6);
            // Any other profile refuses the frame.
            for other in IntegrityProfile::ALL.into_iter().filter(|p| *p != profile) {
                assert!(
                    decode_with(&f, &addrs(), other).is_err(),
                    "{profile} as {other}"
                );
            }
        }
    }

    #[test]
    fn spn4206_counter_is_0_to_7() {
        let cmd = ValveCommand {
            current_ma: [0.0; 3],
            enabled: [false; 3],
            counter: 8,
        };
        let p = IntegrityProfile::Spn4206_4207;
        assert!(encode_with(&Message::ValveCommand(cmd), &addrs(), p).is_err());
        // The same frame is a valid xbr frame, but its counter 8 is reserved for SPN 4206.
        let f = encode_with(&Message::ValveCommand(cmd), &addrs(), IntegrityProfile::Xbr).unwrap();
        let mut g = f;
        let data7: [u8; 7] = g.data[..7].try_into().unwrap();
        g.data[7] = (integrity::spn4207_checksum(g.id, &data7, 8) << 4) | 8;
        assert!(matches!(
            decode_with(&g, &addrs(), p),
            Err(DecodeError::OutOfRange { .. })
        ));
    }

    #[test]
    fn swapped_currents_crc8_refuses_and_xbr_accepts() {
        // The boom and arm currents exchanged on the way (bytes 1-2 with 3-4): the byte sum
        // is the same, so both nibble checksums still match.
        let cmd = ValveCommand {
            current_ma: [412.0, -1200.0, 0.0],
            enabled: [true; 3],
            counter: 1,
        };
        for (profile, caught) in [
            (IntegrityProfile::Crc8, true),
            (IntegrityProfile::Xbr, false),
            (IntegrityProfile::Spn4206_4207, false),
        ] {
            let mut f = encode_with(&Message::ValveCommand(cmd), &addrs(), profile).unwrap();
            f.data.swap(0, 2);
            f.data.swap(1, 3);
            let r = decode_with(&f, &addrs(), profile);
            assert_eq!(
                matches!(r, Err(DecodeError::BadChecksum { .. })),
                caught,
                "{profile}: {r:?}"
            );
        }
    }

    #[test]
    fn negative_24_bit_signal_is_sign_extended() {
        let st = DaemonStatus {
            mode: DaemonMode::Feed,
            counter: 3,
            active_fault: 0,
            feed_coordinate_mm: -1234.5,
            feed_rate_mm_per_s: -12.34,
            reach_status: ReachStatus::Ok,
            enable_held: true,
            joystick_neutral: false,
            aligned: true,
            valves_enabled: true,
        };
        let f = encode(&Message::DaemonStatus(st), &addrs()).unwrap();
        assert_eq!(decode(&f, &addrs()).unwrap(), Message::DaemonStatus(st));
    }

    #[test]
    fn joystick_direction_from_status_bits() {
        let js = JoystickState {
            feed_axis: -0.5,
            boom_axis: 0.25,
            feed_neutral: false,
            boom_neutral: false,
            enable: Button::Pressed,
            boom_not_available: false,
        };
        let f = encode(&Message::Joystick(js), &addrs()).unwrap();
        // Y back/negative status (bits 18..20) = 1, forward (20..22) = 0.
        assert_eq!((f.data[2] >> 2) & 0x3, 1);
        assert_eq!((f.data[2] >> 4) & 0x3, 0);
        assert_eq!(decode(&f, &addrs()).unwrap(), Message::Joystick(js));
    }
}
