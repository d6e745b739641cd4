//! The tracking plot (`tracking.svg`) of a simulated stroke (feature `sim`: plotters).

use std::path::Path;

use super::simulate::SimulationResult;

/// Draws `tracking.svg` of `result` into `path`.
///
/// # Errors
/// The plotting backend's error (the file could not be written).
pub fn tracking_svg(
    path: &Path,
    result: &SimulationResult,
) -> Result<(), Box<dyn std::error::Error>> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (1000, 750)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((3, 1));
    let t: Vec<f64> = result.trace.iter().map(|r| r.time_s).collect();
    let t_max = t.last().copied().unwrap_or(1.0).max(1.0);
    let first = result.trace.first().map_or([0.0, 0.0], |r| r.grip_m);
    let series: [(&str, &str, Vec<f64>); 3] = [
        (
            "grip point x − x0 (lateral, mm)",
            "mm",
            result
                .trace
                .iter()
                .map(|r| (r.grip_m[0] - first[0]) * 1e3)
                .collect(),
        ),
        (
            "pile orientation θ (deg)",
            "deg",
            result
                .trace
                .iter()
                .map(|r| r.theta_rad.to_degrees())
                .collect(),
        ),
        (
            "pile depth (m)",
            "m",
            result.trace.iter().map(|r| r.depth_m).collect(),
        ),
    ];
    for (panel, (title, unit, values)) in panels.iter().zip(series.iter()) {
        let (lo, hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        let (lo, hi) = if lo.is_finite() && hi.is_finite() && hi > lo {
            (lo, hi)
        } else {
            (-1.0, 1.0)
        };
        let pad = (hi - lo) * 0.1;
        let mut chart = ChartBuilder::on(panel)
            .caption(*title, ("sans-serif", 18))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_max, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(*unit)
            .draw()?;
        chart.draw_series(LineSeries::new(
            t.iter().copied().zip(values.iter().copied()),
            &BLUE,
        ))?;
    }
    root.present()?;
    Ok(())
}
