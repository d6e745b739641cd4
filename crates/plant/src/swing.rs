//! The hanging pile's open-loop response to one valve pulse: the pile orientation θ over time
//! with every other current zero. One procedure for the `free_swing` example (period and
//! damping ratio on the matrix's variants) and the tests that check the model's damping.

use crate::driver::ValveCommand;
use crate::{Plant, PlantError, PlantParams};

/// The control period the pulse is stepped with, s (the daemon's).
pub const DT_S: f64 = 0.01;

/// One valve pulse: channel (0 boom, 1 arm, 2 tilt), current, and when it is on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    /// Valve channel.
    pub channel: usize,
    /// Coil current while on, mA.
    pub current_ma: f64,
    /// Start of the pulse, s.
    pub from_s: f64,
    /// End of the pulse, s.
    pub until_s: f64,
}

impl Pulse {
    /// 600 mA on the tilt valve for 0.15 s from 1 s: enough to set a hanging pile swinging
    /// by about a degree.
    pub const TILT: Self = Self {
        channel: 2,
        current_ma: 600.0,
        from_s: 1.0,
        until_s: 1.15,
    };
}

/// Runs `params` for `duration_s` with `pulse` and returns (time s, θ in degrees) after every
/// period, from the truth (not the sensors).
///
/// # Errors
/// The plant cannot be built from `params`, or a step fails.
pub fn theta_after_pulse_deg(
    params: PlantParams,
    pulse: Pulse,
    duration_s: f64,
) -> Result<Vec<(f64, f64)>, PlantError> {
    let mut plant = Plant::new(params)?;
    let mut out = Vec::new();
    let mut k = 0_u32;
    loop {
        let t = f64::from(k) * DT_S;
        if t >= duration_s {
            return Ok(out);
        }
        let mut current_ma = [0.0; 3];
        if (pulse.from_s..pulse.until_s).contains(&t)
            && let Some(c) = current_ma.get_mut(pulse.channel)
        {
            *c = pulse.current_ma;
        }
        plant.command_valves(&ValveCommand::valid(current_ma));
        plant.step(DT_S)?;
        out.push((t, plant.truth().theta_rad.to_degrees()));
        k += 1;
    }
}
