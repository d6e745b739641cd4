//! The `candump -L` log format: `(seconds.micros) interface ID#HEX`, one frame a line.
//!
//! Written by `sheetpilerd simulate` (`frames.log`) and by candump on the machine, read by
//! `replay` and `monitor`. Remote, error and CAN FD frames (`##`, `R`) are not part of the
//! contract and are refused per line.

use crate::can::Frame;

/// Why a log line was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CandumpError {
    /// The line is not `(seconds.micros) interface ID#HEX`.
    #[error("line {line}: not a candump -L frame line")]
    Syntax {
        /// 1-based line number.
        line: usize,
    },
}

/// One frame with its log time in microseconds.
pub type Stamped = (u64, Frame);

/// Parses one line (`line_no` for the error); `Ok(None)` for a blank line.
///
/// # Errors
/// [`CandumpError::Syntax`] for anything that is not a classic data frame line.
pub fn parse_line(text: &str, line_no: usize) -> Result<Option<Stamped>, CandumpError> {
    let text = text.trim();
    if text.is_empty() {
        return Ok(None);
    }
    let bad = CandumpError::Syntax { line: line_no };
    let mut parts = text.split_whitespace();
    let (Some(stamp), Some(_iface), Some(frame)) = (parts.next(), parts.next(), parts.next())
    else {
        return Err(bad);
    };
    let stamp = stamp
        .strip_prefix('(')
        .and_then(|s| s.strip_suffix(')'))
        .ok_or(bad.clone())?;
    let (secs, micros) = stamp.split_once('.').ok_or(bad.clone())?;
    let secs: u64 = secs.parse().map_err(|_| bad.clone())?;
    // candump writes six digits; accept fewer or more by scaling to microseconds.
    let frac = format!("{micros:0<6}");
    let micros: u64 = frac
        .get(..6)
        .and_then(|s| s.parse().ok())
        .ok_or(bad.clone())?;
    let (id, hex) = frame.split_once('#').ok_or(bad.clone())?;
    if hex.starts_with('#') || hex.starts_with('R') || id.len() != 8 || hex.len() % 2 != 0 {
        return Err(bad);
    }
    let id = u32::from_str_radix(id, 16).map_err(|_| bad.clone())?;
    let bytes: Option<Vec<u8>> = (0..hex.len() / 2)
        .map(|i| {
            hex.get(2 * i..2 * i + 2)
                .and_then(|b| u8::from_str_radix(b, 16).ok())
        })
        .collect();
    let bytes = bytes.ok_or(bad.clone())?;
    let frame = Frame::new(id, &bytes).map_err(|_| bad)?;
    Ok(Some((
        secs.saturating_mul(1_000_000).saturating_add(micros),
        frame,
    )))
}

/// Parses a whole log.
///
/// # Errors
/// The first line that is not a frame line.
pub fn parse(text: &str) -> Result<Vec<Stamped>, CandumpError> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if let Some(f) = parse_line(line, i + 1)? {
            out.push(f);
        }
    }
    Ok(out)
}

/// Formats one frame as a `candump -L` line (no newline).
#[must_use]
pub fn format_line(t_us: u64, interface: &str, frame: &Frame) -> String {
    use std::fmt::Write as _;
    let mut hex = String::with_capacity(16);
    for b in frame.payload() {
        let _ = write!(hex, "{b:02X}");
    }
    format!(
        "({}.{:06}) {interface} {:08X}#{hex}",
        t_us / 1_000_000,
        t_us % 1_000_000,
        frame.id
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let frame = Frame::new(0x0CFF_20A0, &[1, 2, 0xAB, 0xFF]).unwrap();
        let line = format_line(12_000_345, "vcan0", &frame);
        assert_eq!(line, "(12.000345) vcan0 0CFF20A0#0102ABFF");
        assert_eq!(parse_line(&line, 1).unwrap(), Some((12_000_345, frame)));
    }

    #[test]
    fn refuses_garbage_and_fd_and_remote() {
        for line in [
            "garbage",
            "(1.0) can0 0CFF20A0#0",
            "(1.0) can0 0CFF20A0##1AA",
            "(1.0) can0 0CFF20A0#R",
            "(x.0) can0 0CFF20A0#00",
            "(1.0) can0 0CFF20A0#001122334455667788",
        ] {
            assert!(parse_line(line, 3).is_err(), "{line}");
        }
        assert_eq!(parse_line("  ", 1).unwrap(), None);
    }
}
