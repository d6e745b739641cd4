//! One validation style for every configuration: the core's [`crate::ControllerConfig`], the
//! [`crate::supervisor::SupervisorConfig`], and the daemon's own sections and CAN addresses all
//! report a refused value as a [`ConfigError`] that names the key path, the value found and
//! what is allowed; so does the plant model's `PlantParams`. Sections check their keys relative to themselves; the embedding config
//! prefixes its section name with [`ConfigError::within`].

/// A refused configuration value; the message names the key path, the value found and the
/// allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A number lies outside its allowed range (or is not finite).
    #[error("{key} = {value} is out of range; allowed {allowed}")]
    OutOfRange {
        /// Key path, e.g. `joints.boom.phi_max_deg`.
        key: String,
        /// The value found.
        value: f64,
        /// The allowed range, in words.
        allowed: String,
    },
    /// A value that is not a number (a name, an address) is not allowed.
    #[error("{key} = {value} is not allowed; allowed {allowed}")]
    NotAllowed {
        /// Key path, e.g. `bus.interface`.
        key: String,
        /// The value found, as written.
        value: String,
        /// What is allowed, in words.
        allowed: String,
    },
    /// Values that are each valid but do not fit together (geometry, ordering).
    #[error("{key}: {reason}")]
    Inconsistent {
        /// Key path of the section or value at fault.
        key: String,
        /// What does not fit.
        reason: String,
    },
}

impl ConfigError {
    /// The key path the error names.
    #[must_use]
    pub fn key(&self) -> &str {
        match self {
            Self::OutOfRange { key, .. }
            | Self::NotAllowed { key, .. }
            | Self::Inconsistent { key, .. } => key,
        }
    }

    /// The same error with `section.` put in front of its key path (a section's error as
    /// the embedding config names it).
    #[must_use]
    pub fn within(mut self, section: &str) -> Self {
        let key = match &mut self {
            Self::OutOfRange { key, .. }
            | Self::NotAllowed { key, .. }
            | Self::Inconsistent { key, .. } => key,
        };
        *key = format!("{section}.{key}");
        self
    }
}

/// Checks that `value` is finite and inside [lo, hi] (or (lo, hi] with `lo_open`); an
/// infinite `hi` means no upper bound.
///
/// # Errors
/// [`ConfigError::OutOfRange`] naming `key`.
pub fn check_f64(
    key: &str,
    value: f64,
    lo: f64,
    hi: f64,
    lo_open: bool,
) -> Result<(), ConfigError> {
    let above = if lo_open { value > lo } else { value >= lo };
    if value.is_finite() && above && value <= hi {
        Ok(())
    } else {
        let open = if lo_open { "(" } else { "[" };
        let close = if hi.is_infinite() && hi > 0.0 {
            "∞)".to_owned()
        } else {
            format!("{hi}]")
        };
        Err(ConfigError::OutOfRange {
            key: key.to_owned(),
            value,
            allowed: format!("{open}{lo}, {close}"),
        })
    }
}

/// Checks that `value` is finite and strictly positive.
///
/// # Errors
/// [`ConfigError::OutOfRange`] naming `key`.
pub fn check_positive(key: &str, value: f64) -> Result<(), ConfigError> {
    check_f64(key, value, 0.0, f64::INFINITY, true)
}

/// Checks that every component of `values` is finite; a refused component is named
/// `key[i]`.
///
/// # Errors
/// [`ConfigError::OutOfRange`] naming `key[i]`.
pub fn check_finite(key: &str, values: &[f64]) -> Result<(), ConfigError> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(ConfigError::OutOfRange {
            key: format!("{key}[{i}]"),
            value: values.get(i).copied().unwrap_or(f64::NAN),
            allowed: "a finite number".to_owned(),
        }),
    }
}

/// Checks that `value` lies in `lo..=hi`.
///
/// # Errors
/// [`ConfigError::OutOfRange`] naming `key`.
pub fn check_u32(key: &str, value: u32, lo: u32, hi: u32) -> Result<(), ConfigError> {
    if (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            key: key.to_owned(),
            value: f64::from(value),
            allowed: format!("{lo}..={hi}"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_name_key_value_and_range_and_take_a_section_prefix() {
        let e = check_f64("cycle_s", 0.0, 0.0, 1.0, true).unwrap_err();
        assert_eq!(e.key(), "cycle_s");
        assert_eq!(e.to_string(), "cycle_s = 0 is out of range; allowed (0, 1]");
        let e = check_u32("n", 7, 1, 5).unwrap_err().within("supervisor");
        assert_eq!(e.key(), "supervisor.n");
        assert_eq!(
            e.to_string(),
            "supervisor.n = 7 is out of range; allowed 1..=5"
        );
        assert!(check_f64("x", f64::NAN, -1.0, 1.0, false).is_err());
        assert!(check_u32("n", 5, 1, 5).is_ok());
        let e = check_positive("bulk_modulus_pa", -1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bulk_modulus_pa = -1 is out of range; allowed (0, ∞)"
        );
        assert!(check_positive("x", f64::INFINITY).is_err());
        let e = check_finite("com_m", &[1.0, f64::NAN]).unwrap_err();
        assert_eq!(e.key(), "com_m[1]");
        assert!(check_finite("com_m", &[1.0, 2.0]).is_ok());
    }
}
