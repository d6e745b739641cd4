//! The commissioning fits' reports (feature `sim`: plotters), so a technician sees what the
//! figures summarise:
//! - [`linkage_svg`] (`calibrate linkage --report DIR`): per joint, each sample's length
//!   residual against the joint angle, with the fit's limit (noise, a lag that differs
//!   between the sweep directions, pin play as a step, a stretch of the range left out);
//! - [`valves_svg`] (`calibrate valves --report DIR`): per valve direction, the moving steps'
//!   speed against the current, the line through them and the start current;
//! - [`swing_svg`] (`calibrate swing --report DIR`): the pile's angle after the pulse, its
//!   drift removed, inside the fitted envelope.

use std::path::Path;

use plotters::prelude::*;

use crate::core::linkage::{FitLimits, LinkageFit, LinkageSample};
use crate::core::swing_id::{self, SwingFit};
use crate::core::valve_id::ValveFit;

/// One joint's panel: its name, its fit and the samples it was fitted to.
pub type JointPanel<'a> = (&'a str, &'a LinkageFit, &'a [LinkageSample]);

/// Draws `linkage.svg` into `path`: one panel per fitted joint.
///
/// # Errors
/// The plotting backend's error (the file could not be written).
pub fn linkage_svg(
    path: &Path,
    joints: &[JointPanel<'_>],
    limits: &FitLimits,
) -> Result<(), Box<dyn std::error::Error>> {
    let rows = u32::try_from(joints.len().max(1)).unwrap_or(1);
    let rest = super::plot::titled_page(
        path,
        (1000, 60 + 300 * rows),
        "calibrate linkage: length residual of each sample against the joint angle",
    )?;
    let limit_mm = limits.max_rms_residual_m * 1e3;
    for ((name, fit, samples), area) in joints
        .iter()
        .zip(rest.split_evenly((joints.len().max(1), 1)))
    {
        let residuals_mm: Vec<(f64, f64)> = samples
            .iter()
            .map(|s| (s.phi_rad.to_degrees(), fit.residual_m(s) * 1e3))
            .collect();
        let (lo, hi) = residuals_mm
            .iter()
            .fold((-2.0 * limit_mm, 2.0 * limit_mm), |(lo, hi), &(_, r)| {
                (lo.min(r), hi.max(r))
            });
        let (from_deg, to_deg) = (
            fit.swept_rad.0.to_degrees() - 1.0,
            fit.swept_rad.1.to_degrees() + 1.0,
        );
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!(
                    "{name}: pins A [{:.4}, {:.4}] m ±{:.2} mm, B [{:.4}, {:.4}] m ±{:.2} mm; residual RMS {:.3} mm, max {:.3} mm; {} samples",
                    fit.pin_a_m[0],
                    fit.pin_a_m[1],
                    fit.pin_a_std_error_m * 1e3,
                    fit.pin_b_m[0],
                    fit.pin_b_m[1],
                    fit.pin_b_std_error_m * 1e3,
                    fit.rms_residual_m * 1e3,
                    fit.max_residual_m * 1e3,
                    fit.samples
                ),
                ("sans-serif", 14),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(from_deg..to_deg, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("joint angle (deg)")
            .y_desc("length residual (mm)")
            .draw()?;
        let green = RGBColor(76, 175, 80);
        chart
            .draw_series([Rectangle::new(
                [(from_deg, -limit_mm), (to_deg, limit_mm)],
                green.mix(0.15).filled(),
            )])?
            .label(format!("±{limit_mm:.1} mm: the RMS limit"))
            .legend(move |(x, y)| {
                Rectangle::new([(x, y - 5), (x + 15, y + 5)], green.mix(0.3).filled())
            });
        let blue = RGBColor(33, 150, 243);
        // Every fifth sample: the cloud's shape, in a file a browser opens quickly.
        chart
            .draw_series(
                residuals_mm
                    .iter()
                    .step_by(5)
                    .map(|&(x, y)| Circle::new((x, y), 1, blue.filled())),
            )?
            .label("sample (every fifth)")
            .legend(move |(x, y)| Circle::new((x + 7, y), 3, blue.filled()));
        super::plot::legend(&mut chart)?;
    }
    rest.present()?;
    Ok(())
}

/// One valve direction's panel: its name ("boom extend") and its fit.
pub type ValvePanel<'a> = (String, &'a ValveFit);

/// Draws `valves.svg` into `path`: per identified valve direction, the moving steps' speed
/// against the current, the least-squares line through them and the start current.
///
/// # Errors
/// The plotting backend's error (the file could not be written).
pub fn valves_svg(
    path: &Path,
    panels: &[ValvePanel<'_>],
) -> Result<(), Box<dyn std::error::Error>> {
    let rows = u32::try_from(panels.len().div_ceil(2).max(1)).unwrap_or(1);
    let rest = super::plot::titled_page(
        path,
        (1100, 60 + 280 * rows),
        "calibrate valves: cylinder speed of each moving step against the coil current",
    )?;
    let areas = rest.split_evenly((panels.len().div_ceil(2).max(1), 2));
    for ((name, fit), area) in panels.iter().zip(areas) {
        let n = fit.points.min(fit.steps.len());
        let steps: Vec<(f64, f64)> = fit
            .steps
            .iter()
            .take(n)
            .map(|&(i, v)| (i, v * 1e3))
            .collect();
        let lo_ma = fit.bracket_ma.0.min(fit.start_current_ma) - 8.0;
        let hi_ma = steps
            .iter()
            .map(|p| p.0)
            .fold(fit.start_current_ma, f64::max)
            + 8.0;
        let top = steps.iter().map(|p| p.1).fold(0.5, f64::max) * 1.15;
        let gain = fit.gain_m_per_s_per_ma.map_or_else(
            || "gain not identified".to_owned(),
            |g| format!("gain {:.4} mm/s per mA", g * 1e3),
        );
        let mut chart = ChartBuilder::on(&area)
            .caption(
                format!(
                    "{name}: start {:.1} mA (between {:.0} and {:.0}), {gain}",
                    fit.start_current_ma, fit.bracket_ma.0, fit.bracket_ma.1
                ),
                ("sans-serif", 14),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(55)
            .build_cartesian_2d(lo_ma..hi_ma, -0.1 * top..top)?;
        chart
            .configure_mesh()
            .x_desc("coil current (mA)")
            .y_desc("speed beyond the drift (mm/s)")
            .draw()?;
        let red = RGBColor(229, 57, 53);
        chart
            .draw_series(LineSeries::new(
                [
                    (fit.start_current_ma, -0.1 * top),
                    (fit.start_current_ma, top),
                ],
                red,
            ))?
            .label("start current")
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], red));
        let (slope, intercept) = fit.line;
        let grey = RGBColor(97, 97, 97);
        if let (Some(first), Some(last)) = (steps.first(), steps.last()) {
            chart
                .draw_series(LineSeries::new(
                    [first.0, last.0].map(|i| (i, (slope * i + intercept) * 1e3)),
                    grey,
                ))?
                .label(if fit.secant {
                    "secant through the gain steps"
                } else {
                    "least-squares line"
                })
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], grey));
        }
        let blue = RGBColor(33, 150, 243);
        chart
            .draw_series(steps.iter().map(|&p| Circle::new(p, 4, blue.filled())))?
            .label("moving step")
            .legend(move |(x, y)| Circle::new((x + 7, y), 4, blue.filled()));
        super::plot::legend(&mut chart)?;
    }
    rest.present()?;
    Ok(())
}

/// Draws `swing.svg` into `path`: θ after the pulse (drift removed) against time, with the
/// fitted envelope ± A·e^(−ζω_n t) over the span the fit used.
///
/// # Errors
/// The plotting backend's error (the file could not be written).
pub fn swing_svg(
    path: &Path,
    samples: &[(f64, f64)],
    fit: &SwingFit,
) -> Result<(), Box<dyn std::error::Error>> {
    let rest = super::plot::titled_page(
        path,
        (1000, 420),
        "calibrate swing: the hanging pile's angle after the pulse (drift removed)",
    )?;
    let deg: Vec<(f64, f64)> = swing_id::detrended(samples)
        .into_iter()
        .map(|(t, v)| (t, v.to_degrees()))
        .collect();
    let peak = deg.iter().fold(0.05_f64, |m, (_, v)| m.max(v.abs())) * 1.1;
    let end_s = deg.last().map_or(1.0, |p| p.0);
    let mut chart = ChartBuilder::on(&rest)
        .caption(
            format!(
                "period {:.3} s, damping ratio {:.4} over {} periods; loop-gain limit 2*zeta*omega_n {:.2} rad/s",
                fit.period_s,
                fit.damping_ratio,
                fit.cycles,
                fit.loop_gain_limit_per_s()
            ),
            ("sans-serif", 14),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..end_s, -peak..peak)?;
    chart
        .configure_mesh()
        .x_desc("time after the pulse (s)")
        .y_desc("pile angle, drift removed (deg)")
        .draw()?;
    let blue = RGBColor(33, 150, 243);
    chart
        .draw_series(LineSeries::new(deg.iter().copied(), blue.stroke_width(1)))?
        .label("theta")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], blue));
    let red = RGBColor(229, 57, 53);
    let (from_s, to_s) = fit.fit_span_s;
    let envelope: Vec<(f64, f64)> = deg
        .iter()
        .filter(|(t, _)| (from_s..=to_s).contains(t))
        .map(|(t, _)| (*t, fit.envelope_rad(*t).to_degrees()))
        .collect();
    chart
        .draw_series(LineSeries::new(
            envelope.iter().copied(),
            red.stroke_width(2),
        ))?
        .label("fitted envelope")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 15, y)], red));
    chart.draw_series(LineSeries::new(
        envelope.iter().map(|(t, a)| (*t, -a)),
        red.stroke_width(2),
    ))?;
    super::plot::legend(&mut chart)?;
    rest.present()?;
    Ok(())
}
