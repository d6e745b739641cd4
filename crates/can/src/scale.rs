//! Physical `f64` ↔ raw integer conversion for one signal, driven by its [`SignalSpec`].
//!
//! What dbc-codegen lacks: it scales in `f32` and truncates. Here the raw value is
//! `round((x − offset) / factor)` in `f64` (to nearest, ties away from zero), a value outside
//! the DBC's `[min, max]` or a non-finite one is an error, and on receipt the J1939
//! "error indicator" / "not available" codes are told apart from plain out-of-range values.

use super::error::{DecodeError, EncodeError};
use super::spec::SignalSpec;

/// The raw value nearest to physical `value`; errors if `value` is NaN/inf or outside
/// `[min, max]` of the DBC.
pub fn to_raw(sig: &SignalSpec, value: f64) -> Result<i64, EncodeError> {
    if !value.is_finite() {
        return Err(EncodeError::NotFinite {
            message: sig.message,
            signal: sig.name,
        });
    }
    let out_of_range = EncodeError::OutOfRange {
        message: sig.message,
        signal: sig.name,
        value,
        min: sig.min,
        max: sig.max,
    };
    if value < sig.min || value > sig.max {
        return Err(out_of_range);
    }
    let raw = ((value - sig.offset) / sig.factor).round();
    // Finite and bounded by the checks above and the build-time range check, so the cast
    // is exact; the comparison guards the half-step at the ends of the range.
    #[allow(
        clippy::cast_possible_truncation,
        reason = "raw is an integral f64 within the signal's raw range (at most 32 bits)"
    )]
    let raw = raw as i64;
    if raw < sig.raw_min || raw > sig.raw_max {
        return Err(out_of_range);
    }
    Ok(raw)
}

/// Checks an integer (enum, counter, code) against the signal's raw range.
pub fn int_to_raw(sig: &SignalSpec, value: i64) -> Result<i64, EncodeError> {
    if value < sig.raw_min || value > sig.raw_max {
        return Err(EncodeError::OutOfRange {
            message: sig.message,
            signal: sig.name,
            value: value as f64,
            min: sig.raw_min as f64,
            max: sig.raw_max as f64,
        });
    }
    Ok(value)
}

/// The physical value of raw value `raw` (no range check; see [`check_raw`]).
pub fn to_physical(sig: &SignalSpec, raw: i64) -> f64 {
    raw as f64 * sig.factor + sig.offset
}

/// Accepts a received raw value if it lies in the DBC's range.
///
/// Outside it, an unsigned signal of at least 8 bits carries the J1939 codes: for whole
/// bytes the top byte 0xFF means "not available" and 0xFE "error"; for other widths
/// (e.g. the 10-bit joystick positions) all ones means "not available" and all ones − 1
/// "error". Anything else outside the range is [`DecodeError::OutOfRange`].
pub fn check_raw(sig: &SignalSpec, raw: i64) -> Result<i64, DecodeError> {
    if (sig.raw_min..=sig.raw_max).contains(&raw) {
        return Ok(raw);
    }
    if !sig.signed && sig.bits >= 8 {
        let (na, err) = if sig.bits.is_multiple_of(8) {
            let top = raw >> (sig.bits - 8);
            (top == 0xFF, top == 0xFE)
        } else {
            let all_ones = (1i64 << sig.bits) - 1;
            (raw == all_ones, raw == all_ones - 1)
        };
        if na {
            return Err(DecodeError::NotAvailable {
                message: sig.message,
                signal: sig.name,
            });
        }
        if err {
            return Err(DecodeError::ErrorIndicated {
                message: sig.message,
                signal: sig.name,
            });
        }
    }
    Err(DecodeError::OutOfRange {
        message: sig.message,
        signal: sig.name,
        raw,
    })
}

/// [`check_raw`] then [`to_physical`].
pub fn decode_physical(sig: &SignalSpec, raw: i64) -> Result<f64, DecodeError> {
    check_raw(sig, raw).map(|r| to_physical(sig, r))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec;

    #[test]
    fn rounds_to_nearest_not_truncating() {
        let s = spec::boom_stroke::POSITION; // 0.01 mm
        assert_eq!(to_raw(&s, 12.344).unwrap(), 1234);
        assert_eq!(to_raw(&s, 12.346).unwrap(), 1235);
        let speed = spec::boom_stroke::SPEED; // signed, 0.1 mm/s
        assert_eq!(to_raw(&speed, -12.34).unwrap(), -123);
        assert_eq!(to_raw(&speed, -12.36).unwrap(), -124);
    }

    #[test]
    fn rejects_nan_and_out_of_range() {
        let s = spec::valve_cmd::BOOM_CURRENT;
        assert!(matches!(
            to_raw(&s, f64::NAN),
            Err(EncodeError::NotFinite { .. })
        ));
        assert!(matches!(
            to_raw(&s, f64::INFINITY),
            Err(EncodeError::NotFinite { .. })
        ));
        assert!(matches!(
            to_raw(&s, 1500.01),
            Err(EncodeError::OutOfRange { .. })
        ));
        assert_eq!(to_raw(&s, 1500.0).unwrap(), 1500);
        assert_eq!(to_raw(&s, -1500.0).unwrap(), -1500);
    }

    #[test]
    fn j1939_codes_are_told_apart() {
        let s = spec::boom_incl::PITCH_ANGLE; // 24 bit
        assert!(matches!(
            check_raw(&s, 0xFF_FFFF),
            Err(DecodeError::NotAvailable { .. })
        ));
        assert!(matches!(
            check_raw(&s, 0xFE_1234),
            Err(DecodeError::ErrorIndicated { .. })
        ));
        assert!(matches!(
            check_raw(&s, 0xFC_0000),
            Err(DecodeError::OutOfRange { .. })
        ));
        let x = spec::joystick::X_AXIS_POSITION; // 10 bit, 0..=1000
        assert!(matches!(
            check_raw(&x, 1023),
            Err(DecodeError::NotAvailable { .. })
        ));
        assert!(matches!(
            check_raw(&x, 1022),
            Err(DecodeError::ErrorIndicated { .. })
        ));
        assert!(matches!(
            check_raw(&x, 1001),
            Err(DecodeError::OutOfRange { .. })
        ));
        assert_eq!(check_raw(&x, 1000), Ok(1000));
    }
}
