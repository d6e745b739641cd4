//! The tracking plot (`tracking.svg`) of a simulated stroke (feature `sim`: plotters).
//!
//! Four panels over time, each shaded by the daemon's phase (standby, align, feed, hold,
//! fault): the grip point's lateral deviation from the line during the feed (the line through
//! the grip point at the start of the feed, at θd, as [`crate::core::metrics`] measures it),
//! the orientation error θ − θd, the three valve currents and the pile depth; the tracking
//! bounds are drawn as bands, every axis has its unit and every series a legend.

use std::path::Path;

use plotters::prelude::*;

use super::simulate::{LATERAL_MAX_M, LATERAL_RMS_M, ORIENTATION_MAX_RAD, SimulationResult};
use crate::can::{self, DaemonMode, Message};
use crate::core::metrics::line_offsets_m;

fn phase_color(mode: DaemonMode) -> RGBColor {
    match mode {
        DaemonMode::Standby => RGBColor(235, 235, 235),
        DaemonMode::Align => RGBColor(255, 236, 179),
        DaemonMode::Feed => RGBColor(200, 230, 201),
        DaemonMode::Hold => RGBColor(187, 222, 251),
        DaemonMode::Fault => RGBColor(255, 205, 210),
        DaemonMode::SemiAuto => RGBColor(225, 190, 231),
    }
}

/// Phases as (start s, end s, mode) from the daemon's status frames.
fn phases(result: &SimulationResult, t_end_s: f64) -> Vec<(f64, f64, DaemonMode)> {
    let mut out: Vec<(f64, f64, DaemonMode)> = Vec::new();
    for (t_us, mode, _) in &result.modes {
        #[allow(clippy::cast_precision_loss)]
        let t = *t_us as f64 / 1e6;
        match out.last_mut() {
            Some(last) if last.2 == *mode => last.1 = t,
            Some(last) => {
                last.1 = t;
                out.push((t, t, *mode));
            }
            None => out.push((0.0, t, *mode)),
        }
    }
    if let Some(last) = out.last_mut() {
        last.1 = t_end_s;
    }
    out
}

/// θd from the daemon's DaemonSetpoints frames (0 when there are none).
fn theta_d_rad(result: &SimulationResult) -> f64 {
    let addresses = can::Addresses::default();
    result
        .frames
        .iter()
        .find_map(|(_, f)| match can::decode(f, &addresses) {
            Ok(Message::DaemonSetpoints(s)) => Some(s.line_angle_deg.to_radians()),
            _ => None,
        })
        .unwrap_or(0.0)
}

fn range_of(values: impl Iterator<Item = f64>, at_least: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold(at_least, |(lo, hi), v| (lo.min(v), hi.max(v)));
    let pad = ((hi - lo) * 0.08).max(1e-9);
    (lo - pad, hi + pad)
}

/// Draws `tracking.svg` of `result` into `path`.
///
/// # Errors
/// The plotting backend's error (the file could not be written).
pub fn tracking_svg(
    path: &Path,
    result: &SimulationResult,
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (1100, 1100)).into_drawing_area();
    root.fill(&WHITE)?;
    let (title, rest) = root.split_vertically(40);
    title.draw(&Text::new(
        "sheetpiler simulated stroke: tracking against the bounds (shading: daemon phase)",
        (10, 10),
        ("sans-serif", 20),
    ))?;
    let panels = rest.split_evenly((4, 1));
    let [p_lateral, p_orientation, p_valves, p_depth] = panels.as_slice() else {
        return Err("plot layout".into());
    };
    let t_end = result.trace.last().map_or(1.0, |r| r.time_s).max(1.0);
    let phases = phases(result, t_end);
    let theta_d = theta_d_rad(result);
    let feeding = |t: f64| {
        let us = (t * 1e6).round();
        result
            .modes
            .iter()
            .take_while(|m| {
                #[allow(clippy::cast_precision_loss)]
                let mt = m.0 as f64;
                mt <= us
            })
            .last()
            .is_some_and(|m| m.1 == DaemonMode::Feed && m.2 != 0.0)
    };
    // Lateral deviation during the feed only: the line through the grip point at its start.
    let mut origin: Option<[f64; 2]> = None;
    let lateral: Vec<(f64, f64)> = result
        .trace
        .iter()
        .filter(|r| feeding(r.time_s))
        .map(|r| {
            let o = *origin.get_or_insert(r.grip_m);
            (r.time_s, line_offsets_m(theta_d, o, r.grip_m).0 * 1e3)
        })
        .collect();
    let orientation: Vec<(f64, f64)> = result
        .trace
        .iter()
        .map(|r| {
            (
                r.time_s,
                crate::core::geometry::wrap_angle_rad(r.theta_rad - theta_d).to_degrees(),
            )
        })
        .collect();

    let shade = |chart: &mut ChartContext<
        '_,
        SVGBackend<'_>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
                 lo: f64,
                 hi: f64|
     -> Result<(), Box<dyn std::error::Error>> {
        for mode in [
            DaemonMode::Standby,
            DaemonMode::Align,
            DaemonMode::Feed,
            DaemonMode::Hold,
            DaemonMode::Fault,
            DaemonMode::SemiAuto,
        ] {
            let rects: Vec<_> = phases
                .iter()
                .filter(|p| p.2 == mode)
                .map(|p| Rectangle::new([(p.0, lo), (p.1, hi)], phase_color(mode).filled()))
                .collect();
            if rects.is_empty() {
                continue;
            }
            chart
                .draw_series(rects)?
                .label(format!("phase: {mode:?}").to_lowercase())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 15, y + 5)], phase_color(mode).filled())
                });
        }
        Ok(())
    };

    // 1. Lateral deviation.
    let lat_bound = LATERAL_MAX_M * 1e3;
    let (lo, hi) = range_of(lateral.iter().map(|p| p.1), (-lat_bound, lat_bound));
    let mut chart = ChartBuilder::on(p_lateral)
        .caption(
            "grip point: lateral deviation from the line during the feed",
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("lateral (mm)")
        .draw()?;
    shade(&mut chart, lo, hi)?;
    let rms = LATERAL_RMS_M * 1e3;
    chart
        .draw_series([Rectangle::new(
            [(0.0, -rms), (t_end, rms)],
            RGBColor(76, 175, 80).mix(0.18).filled(),
        )])?
        .label(format!("RMS bound ±{rms:.0} mm"))
        .legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 5), (x + 15, y + 5)],
                RGBColor(76, 175, 80).mix(0.3).filled(),
            )
        });
    for sign in [-1.0, 1.0] {
        chart.draw_series(LineSeries::new(
            [(0.0, sign * lat_bound), (t_end, sign * lat_bound)],
            RED.stroke_width(2),
        ))?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(
            Vec::<(f64, f64)>::new(),
            RED,
        )))?
        .label(format!("max bound ±{lat_bound:.0} mm"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], RED.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(lateral.iter().copied(), BLUE))?
        .label("lateral deviation (true, mm)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLUE));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;

    // 2. Orientation error.
    let ori_bound = ORIENTATION_MAX_RAD.to_degrees();
    let (lo, hi) = range_of(
        orientation.iter().filter(|p| feeding(p.0)).map(|p| p.1),
        (-2.0 * ori_bound, 2.0 * ori_bound),
    );
    let mut chart = ChartBuilder::on(p_orientation)
        .caption("pile orientation error θ − θd", ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("θ − θd (deg)")
        .draw()?;
    shade(&mut chart, lo, hi)?;
    chart
        .draw_series([Rectangle::new(
            [(0.0, -ori_bound), (t_end, ori_bound)],
            RGBColor(76, 175, 80).mix(0.18).filled(),
        )])?
        .label(format!("bound ±{ori_bound:.2}° (feed)"))
        .legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 5), (x + 15, y + 5)],
                RGBColor(76, 175, 80).mix(0.3).filled(),
            )
        });
    chart
        .draw_series(LineSeries::new(
            orientation.iter().copied().filter(|p| p.1 > lo && p.1 < hi),
            BLUE,
        ))?
        .label("θ − θd (true, deg)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLUE));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;

    // 3. Valve currents.
    let (lo, hi) = range_of(
        result.trace.iter().flat_map(|r| r.valve_current_ma),
        (-10.0, 10.0),
    );
    let mut chart = ChartBuilder::on(p_valves)
        .caption("valve coil currents", ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("current (mA)")
        .draw()?;
    shade(&mut chart, lo, hi)?;
    for (i, (name, color)) in [
        ("boom", BLUE),
        ("arm", RGBColor(230, 81, 0)),
        ("tilt", RGBColor(106, 27, 154)),
    ]
    .into_iter()
    .enumerate()
    {
        chart
            .draw_series(LineSeries::new(
                result.trace.iter().map(|r| {
                    (
                        r.time_s,
                        r.valve_current_ma
                            .into_array()
                            .get(i)
                            .copied()
                            .unwrap_or(0.0),
                    )
                }),
                color,
            ))?
            .label(format!("{name} valve (mA)"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;

    // 4. Depth.
    let (lo, hi) = range_of(result.trace.iter().map(|r| r.depth_m), (0.0, 0.5));
    let mut chart = ChartBuilder::on(p_depth)
        .caption("pile toe depth below ground", ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc("depth (m)")
        .draw()?;
    shade(&mut chart, lo, hi)?;
    chart
        .draw_series(LineSeries::new(
            result.trace.iter().map(|r| (r.time_s, r.depth_m)),
            BLUE,
        ))?
        .label("toe depth (m)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], BLUE));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    root.present()?;
    Ok(())
}
