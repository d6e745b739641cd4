//! The hanging pile's free swing: the plant's open-loop response to a short valve pulse with
//! the pile toe above the ground, reported as the period and damping ratio of the swing of
//! the pile orientation θ (log decrement of its successive peaks, by the fit `calibrate
//! swing` makes on the machine, here on the true θ).
//!
//! Why: alignment with the pile hanging free is where the closed loop fails most on the
//! robustness matrix (issue 10); this measures the mode it has to settle, on the nominal
//! machine or on the matrix's plant variants.
//!
//! ```sh
//! cargo run --release -p sheetpiler-plant --example free_swing              # nominal machine
//! cargo run --release -p sheetpiler-plant --example free_swing -- 40        # variants 1..=40
//! cargo run --release -p sheetpiler-plant --example free_swing -- 40 0.5 2 1000  # 1 kN dry friction
//! ```
//! Arguments: the number of variants (0 = the nominal machine), the toe height above the
//! ground in metres (default 0.5), the pulsed channel (0 boom, 1 arm, 2 tilt; default 2), the
//! Coulomb seal friction set on every cylinder in N (default 0, the configured plant's). With
//! dry friction the swing's decay is linear rather than exponential; the damping ratio is
//! then the log decrement's equivalent over the observed peaks.

// An offline measurement tool, not the daemon: indices come from its own loops and casts
// from small, positive, finite arguments.
#![allow(
    clippy::indexing_slicing,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss,
    clippy::cast_precision_loss
)]

use sheetpiler_core::swing_id;
use sheetpiler_plant::PlantParams;
use sheetpiler_plant::swing::{Pulse, theta_after_pulse_deg};
use sheetpiler_plant::variants::Variant;

/// Observation after the pulse, s.
const OBSERVE_S: f64 = 8.0;

/// Period (s) and damping ratio of θ's swing after the pulse, and its last peak (°): the
/// fit `calibrate swing` makes on the machine ([`sheetpiler_core::swing_id::fit`]), here on
/// the plant's true θ.
fn swing(p: PlantParams, channel: usize) -> Result<(f64, f64, f64), String> {
    let pulse = Pulse {
        channel,
        ..Pulse::TILT
    };
    let theta: Vec<(f64, f64)> = theta_after_pulse_deg(p, pulse, pulse.until_s + OBSERVE_S)
        .map_err(|e| e.to_string())?
        .into_iter()
        .filter(|(t, _)| *t >= pulse.until_s)
        .map(|(t, deg)| (t - pulse.until_s, deg.to_radians()))
        .collect();
    let fit = swing_id::fit(&theta, BAND_DEG.to_radians()).map_err(|e| e.to_string())?;
    Ok((
        fit.period_s,
        fit.damping_ratio,
        fit.last_peak_rad.to_degrees(),
    ))
}

/// The fit's hysteresis band, degrees: the truth has no noise, so a tenth of
/// `calibrate swing`'s.
const BAND_DEG: f64 = 0.002;

fn percentile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted.get(i).copied().unwrap_or(f64::NAN)
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, default: f64| -> Result<f64, String> {
        args.get(i).map_or(Ok(default), |s| {
            s.parse().map_err(|e| format!("argument {}: {e}", i + 1))
        })
    };
    let variants = arg(0, 0.0)? as u64;
    let toe_above_m = arg(1, 0.5)?;
    let channel = arg(2, 2.0)? as usize;
    let coulomb_n = arg(3, 0.0)?;
    if channel > 2 {
        return Err("channel: 0 boom, 1 arm, 2 tilt".to_owned());
    }
    let machines: Vec<(String, Variant)> = if variants == 0 {
        vec![("nominal".to_owned(), Variant::nominal())]
    } else {
        (1..=variants)
            .map(|s| (format!("variant {s}"), Variant::generate(s)))
            .collect()
    };
    let (mut periods, mut zetas) = (Vec::new(), Vec::new());
    for (name, mut v) in machines {
        v.point.toe_embed_m = -toe_above_m;
        v.cylinder_coulomb_n = coulomb_n;
        // The variant's own initial tilt is irrelevant here: the pulse sets the swing.
        let p = v.plant_params(1).map_err(|e| format!("{name}: {e}"))?;
        match swing(p, channel) {
            Ok((period_s, zeta, amp_deg)) => {
                println!(
                    "{name}: period {period_s:.3} s ({:.2} Hz), damping ratio {zeta:.4}, last fitted peak {amp_deg:.3}°",
                    1.0 / period_s
                );
                periods.push(period_s);
                zetas.push(zeta);
            }
            Err(e) => println!("{name}: {e}"),
        }
    }
    if periods.len() > 1 {
        periods.sort_by(f64::total_cmp);
        zetas.sort_by(f64::total_cmp);
        println!(
            "{} machines: period median {:.3} s (min {:.3}, max {:.3}); damping ratio median {:.4}, p10 {:.4}, p90 {:.4}, max {:.4}",
            periods.len(),
            percentile(&periods, 0.5),
            periods[0],
            periods[periods.len() - 1],
            percentile(&zetas, 0.5),
            percentile(&zetas, 0.1),
            percentile(&zetas, 0.9),
            zetas[zetas.len() - 1]
        );
    }
    Ok(())
}
