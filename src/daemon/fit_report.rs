//! The linkage fit's report (`calibrate linkage --report DIR`, feature `sim`: plotters): per
//! joint, each sample's length residual against the joint angle, with the fit's limit, so a
//! technician sees what the figures summarise (noise, a lag that differs between the sweep
//! directions, pin play as a step, a stretch of the range left out).

use std::path::Path;

use plotters::prelude::*;

use crate::core::linkage::{FitLimits, LinkageFit, LinkageSample};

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
    let root = SVGBackend::new(path, (1000, 60 + 300 * rows)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, rest) = root.split_vertically(40);
    title.titled(
        "calibrate linkage: length residual of each sample against the joint angle",
        ("sans-serif", 20),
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
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
