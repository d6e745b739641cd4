//! The tracking plot (`tracking.svg`) of a stroke (feature `sim`: plotters).
//!
//! Four panels over time, each shaded by the daemon's phase (standby, align, feed, hold,
//! fault): the grip point's lateral deviation from the line during the feed (the line through
//! the grip point at the start of the feed, at θd, as [`crate::core::metrics`] measures it),
//! the orientation error, the three valve currents and the depth; the tracking bounds are
//! drawn as bands, every axis has its unit and every series a legend.
//!
//! - [`PlotData`]: what a plot shows, from a simulated run ([`PlotData::from_simulation`], the
//!   plant's true state) or from a pile record and its trace ([`PlotData::from_pile`], what
//!   the daemon measured).
//! - [`tracking_svg`] / [`draw`]: the plot; [`run`]: `sheetpilerd plot --pile ID`.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use super::mode::feeds_on_bus;
use super::pilelog::{PileRecord, TraceRow};
use super::simulate::{LATERAL_MAX_M, LATERAL_RMS_M, ORIENTATION_MAX_RAD, SimulationResult};
use crate::can::{self, DaemonMode, Message};
use crate::core::metrics::line_offsets_m;
use crate::core::supervisor::Mode;

/// The phases a plot shades, with their colours (names as `supervisor::Mode::name`).
const PHASES: [(&str, RGBColor); 6] = [
    ("standby", RGBColor(235, 235, 235)),
    ("align", RGBColor(255, 236, 179)),
    ("feed", RGBColor(200, 230, 201)),
    ("hold", RGBColor(187, 222, 251)),
    ("fault", RGBColor(255, 205, 210)),
    ("semi-auto", RGBColor(225, 190, 231)),
];

/// The phase name of a DaemonStatus mode (the DBC's mode is the supervisor's one to one).
fn phase_name(mode: DaemonMode) -> &'static str {
    match mode {
        DaemonMode::Standby => "standby",
        DaemonMode::Align => "align",
        DaemonMode::Feed => "feed",
        DaemonMode::Hold => "hold",
        DaemonMode::Fault => "fault",
        DaemonMode::SemiAuto => "semi-auto",
        DaemonMode::Commissioning => "commissioning",
    }
}

/// What a tracking plot shows; times in s from the start of the run or stroke.
#[derive(Debug, Clone, Default)]
pub struct PlotData {
    /// Title line.
    pub title: String,
    /// Whose figures: "true" (the plant's state) or "measured" (the daemon's).
    pub source: &'static str,
    /// End of the time axis, s.
    pub t_end_s: f64,
    /// Phases as (start s, end s, phase name).
    pub phases: Vec<(f64, f64, &'static str)>,
    /// The feed window (first and last feeding time), s.
    pub feed_window: Option<(f64, f64)>,
    /// Lateral deviation from the line during the feed, mm.
    pub lateral_mm: Vec<(f64, f64)>,
    /// Orientation error, degrees.
    pub orientation_deg: Vec<(f64, f64)>,
    /// Its series label, e.g. "θ − θd (true, deg)".
    pub orientation_label: &'static str,
    /// Valve currents (boom, arm, tilt), mA.
    pub valve_ma: [Vec<(f64, f64)>; 3],
    /// Depth, m.
    pub depth_m: Vec<(f64, f64)>,
    /// The depth panel's caption and series label.
    pub depth_label: (&'static str, &'static str),
}

/// Phases as (start, end, name) from (time, phase) samples in time order.
fn phase_spans(
    samples: impl Iterator<Item = (f64, &'static str)>,
    t_end_s: f64,
) -> Vec<(f64, f64, &'static str)> {
    let mut out: Vec<(f64, f64, &'static str)> = Vec::new();
    for (t, name) in samples {
        match out.last_mut() {
            Some(last) if last.2 == name => last.1 = t,
            Some(last) => {
                last.1 = t;
                out.push((t, t, name));
            }
            None => out.push((0.0, t, name)),
        }
    }
    if let Some(last) = out.last_mut() {
        last.1 = t_end_s;
    }
    out
}

impl PlotData {
    /// A simulated run: the plant's true state, the phases from the daemon's status frames.
    #[must_use]
    pub fn from_simulation(result: &SimulationResult) -> Self {
        let t_end_s = result.trace.last().map_or(1.0, |r| r.time_s).max(1.0);
        #[allow(clippy::cast_precision_loss)]
        let phases = phase_spans(
            result
                .modes
                .iter()
                .map(|(t_us, mode, _)| (*t_us as f64 / 1e6, phase_name(*mode))),
            t_end_s,
        );
        let addresses = can::Addresses::default();
        // θd from the daemon's DaemonSetpoints frames (0 when there are none).
        let theta_d = result
            .frames
            .iter()
            .find_map(|(_, f)| match can::decode(f, &addresses) {
                Ok(Message::DaemonSetpoints(s)) => Some(s.line_angle_deg.to_radians()),
                _ => None,
            })
            .unwrap_or(0.0);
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
                .is_some_and(|m| feeds_on_bus(m.1, m.2))
        };
        // Lateral deviation during the feed only: the line through the grip point at its start.
        let mut origin: Option<[f64; 2]> = None;
        let lateral_mm: Vec<(f64, f64)> = result
            .trace
            .iter()
            .filter(|r| feeding(r.time_s))
            .map(|r| {
                let o = *origin.get_or_insert(r.grip_m);
                (r.time_s, line_offsets_m(theta_d, o, r.grip_m).0 * 1e3)
            })
            .collect();
        let feed_window = lateral_mm
            .first()
            .zip(lateral_mm.last())
            .map(|(a, b)| (a.0, b.0));
        let series = |f: &dyn Fn(&crate::plant::TraceRecord) -> f64| -> Vec<(f64, f64)> {
            result.trace.iter().map(|r| (r.time_s, f(r))).collect()
        };
        Self {
            title:
                "sheetpiler simulated stroke: tracking against the bounds (shading: daemon phase)"
                    .into(),
            source: "true",
            t_end_s,
            phases,
            feed_window,
            lateral_mm,
            orientation_deg: series(&|r| {
                crate::core::geometry::wrap_angle_rad(r.theta_rad - theta_d).to_degrees()
            }),
            orientation_label: "θ − θd (true, deg)",
            valve_ma: [0, 1, 2].map(|i| {
                series(&|r: &crate::plant::TraceRecord| {
                    r.valve_current_ma
                        .into_array()
                        .get(i)
                        .copied()
                        .unwrap_or(0.0)
                })
            }),
            depth_m: series(&|r| r.depth_m),
            depth_label: ("pile toe depth below ground", "toe depth (m)"),
        }
    }

    /// A pile record and its trace: what the daemon measured, at the trace's rate.
    #[must_use]
    pub fn from_pile(record: &PileRecord, trace: &[TraceRow]) -> Self {
        let t_end_s = trace.last().map_or(1.0, |r| r.t_s).max(1.0);
        let phases = phase_spans(trace.iter().map(|r| (r.t_s, r.mode.name())), t_end_s);
        let first = trace.iter().find(|r| r.feeding).map(|r| r.t_s);
        let last = trace.iter().rev().find(|r| r.feeding).map(|r| r.t_s);
        let feed_window = first.zip(last);
        let in_feed = |t: f64| feed_window.is_some_and(|(a, b)| (a..=b).contains(&t));
        let series = |f: &dyn Fn(&TraceRow) -> f64| -> Vec<(f64, f64)> {
            trace.iter().map(|r| (r.t_s, f(r))).collect()
        };
        Self {
            title: format!(
                "pile {} ({}): tracking as the daemon measured it (shading: daemon phase)",
                record
                    .id
                    .map_or_else(|| "-".to_owned(), |id| id.to_string()),
                super::pilelog::iso_utc(record.start_unix_s)
            ),
            source: "measured",
            t_end_s,
            phases,
            feed_window,
            lateral_mm: trace
                .iter()
                .filter(|r| in_feed(r.t_s))
                .map(|r| (r.t_s, r.lateral_m * 1e3))
                .collect(),
            orientation_deg: series(&|r| r.orientation_rad.to_degrees()),
            orientation_label: "θd − θ (measured, deg)",
            valve_ma: [0, 1, 2]
                .map(|i| series(&|r: &TraceRow| r.valve_ma.get(i).copied().unwrap_or(0.0))),
            // The feed coordinate means the stroke's while the daemon drives (Align, Feed).
            depth_m: trace
                .iter()
                .filter(|r| matches!(r.mode, Mode::Align | Mode::Feed))
                .map(|r| (r.t_s, r.d_m - record.start_d_m))
                .collect(),
            depth_label: (
                "depth driven: feed coordinate from the start point",
                "d − d_i (m)",
            ),
        }
    }
}

fn range_of(values: impl Iterator<Item = f64>, at_least: (f64, f64)) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold(at_least, |(lo, hi), v| (lo.min(v), hi.max(v)));
    let pad = ((hi - lo) * 0.08).max(1e-9);
    (lo - pad, hi + pad)
}

pub(super) type Chart<'a, 'b> =
    ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

/// A white SVG page of `size` pixels at `path` with `title` in a 40 px band along its top;
/// returns the area below the band (every report page of the daemon starts so).
///
/// # Errors
/// The plotting backend's error.
pub(super) fn titled_page<'a>(
    path: &'a Path,
    size: (u32, u32),
    title: &str,
) -> PlotResult<DrawingArea<SVGBackend<'a>, Shift>> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let (band, rest) = root.split_vertically(40);
    band.titled(title, ("sans-serif", 20))?;
    Ok(rest)
}

/// One panel: its chart with caption, axes and units, shaded by phase (with their legend).
fn panel<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    data: &PlotData,
    caption: &str,
    y_desc: &str,
    (lo, hi): (f64, f64),
) -> PlotResult<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..data.t_end_s, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time (s)")
        .y_desc(y_desc)
        .draw()?;
    for (name, color) in PHASES {
        let rects: Vec<_> = data
            .phases
            .iter()
            .filter(|p| p.2 == name)
            .map(|p| Rectangle::new([(p.0, lo), (p.1, hi)], color.filled()))
            .collect();
        if rects.is_empty() {
            continue;
        }
        chart
            .draw_series(rects)?
            .label(format!("phase: {name}"))
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], color.filled()));
    }
    Ok(chart)
}

/// A bound drawn as a band ±`half` over the whole time axis.
fn band(chart: &mut Chart<'_, '_>, t_end_s: f64, half: f64, label: String) -> PlotResult<()> {
    let green = RGBColor(76, 175, 80);
    chart
        .draw_series([Rectangle::new(
            [(0.0, -half), (t_end_s, half)],
            green.mix(0.18).filled(),
        )])?
        .label(label)
        .legend(move |(x, y)| {
            Rectangle::new([(x, y - 5), (x + 15, y + 5)], green.mix(0.3).filled())
        });
    Ok(())
}

/// A line series with its legend entry.
fn line(
    chart: &mut Chart<'_, '_>,
    points: impl IntoIterator<Item = (f64, f64)>,
    color: RGBColor,
    label: String,
) -> PlotResult<()> {
    chart
        .draw_series(LineSeries::new(points, color))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 15, y)], color));
    Ok(())
}

/// The legend box of a panel.
pub(super) fn legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>) -> PlotResult<()> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}

/// Draws `tracking.svg` of a simulated run into `path`.
///
/// # Errors
/// The plotting backend's error (the file could not be written).
pub fn tracking_svg(path: &Path, result: &SimulationResult) -> PlotResult<()> {
    draw(path, &PlotData::from_simulation(result))
}

/// Draws the tracking plot of `data` into `path`.
///
/// # Errors
/// The plotting backend's error (the file could not be written).
pub fn draw(path: &Path, data: &PlotData) -> PlotResult<()> {
    let rest = titled_page(path, (1100, 1100), &data.title)?;
    let panels = rest.split_evenly((4, 1));
    let [p_lateral, p_orientation, p_valves, p_depth] = panels.as_slice() else {
        return Err("plot layout".into());
    };
    let t_end = data.t_end_s;

    // 1. Lateral deviation during the feed.
    let lat_bound = LATERAL_MAX_M * 1e3;
    let range = range_of(data.lateral_mm.iter().map(|p| p.1), (-lat_bound, lat_bound));
    let mut chart = panel(
        p_lateral,
        data,
        "grip point: lateral deviation from the line during the feed",
        "lateral (mm)",
        range,
    )?;
    let rms = LATERAL_RMS_M * 1e3;
    band(&mut chart, t_end, rms, format!("RMS bound ±{rms:.0} mm"))?;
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
    line(
        &mut chart,
        data.lateral_mm.iter().copied(),
        BLUE,
        format!("lateral deviation ({}, mm)", data.source),
    )?;
    legend(&mut chart)?;

    // 2. Orientation error (the range from the feed window).
    let ori_bound = ORIENTATION_MAX_RAD.to_degrees();
    let in_feed = |t: f64| data.feed_window.is_some_and(|(a, b)| (a..=b).contains(&t));
    let (lo, hi) = range_of(
        data.orientation_deg
            .iter()
            .filter(|p| in_feed(p.0))
            .map(|p| p.1),
        (-2.0 * ori_bound, 2.0 * ori_bound),
    );
    let mut chart = panel(
        p_orientation,
        data,
        "pile orientation error",
        "orientation error (deg)",
        (lo, hi),
    )?;
    band(
        &mut chart,
        t_end,
        ori_bound,
        format!("bound ±{ori_bound:.2}° (feed)"),
    )?;
    line(
        &mut chart,
        data.orientation_deg
            .iter()
            .copied()
            .filter(|p| p.1 > lo && p.1 < hi),
        BLUE,
        data.orientation_label.into(),
    )?;
    legend(&mut chart)?;

    // 3. Valve currents.
    let range = range_of(data.valve_ma.iter().flatten().map(|p| p.1), (-10.0, 10.0));
    let mut chart = panel(p_valves, data, "valve coil currents", "current (mA)", range)?;
    for ((name, color), points) in [
        ("boom", BLUE),
        ("arm", RGBColor(230, 81, 0)),
        ("tilt", RGBColor(106, 27, 154)),
    ]
    .into_iter()
    .zip(&data.valve_ma)
    {
        line(
            &mut chart,
            points.iter().copied(),
            color,
            format!("{name} valve (mA)"),
        )?;
    }
    legend(&mut chart)?;

    // 4. Depth.
    let range = range_of(data.depth_m.iter().map(|p| p.1), (0.0, 0.5));
    let mut chart = panel(p_depth, data, data.depth_label.0, "depth (m)", range)?;
    line(
        &mut chart,
        data.depth_m.iter().copied(),
        BLUE,
        data.depth_label.1.into(),
    )?;
    legend(&mut chart)?;
    rest.present()?;
    Ok(())
}

/// Options of `sheetpilerd plot`.
#[derive(Debug, Clone)]
pub struct PlotOptions {
    /// The pile record's id.
    pub pile: u64,
    /// The pile log directory (else the config's `pile_log.dir`, else `$STATE_DIRECTORY`).
    pub state_dir: Option<PathBuf>,
    /// Configuration whose `pile_log.dir` to use.
    pub config: Option<PathBuf>,
    /// Output file (default `pile-ID.svg`).
    pub out: Option<PathBuf>,
}

/// `sheetpilerd plot --pile ID`: the tracking plot of a recorded stroke from its trace.
///
/// # Errors
/// No such record or trace (66), a bad config (78), the SVG not writable (73).
pub fn run(options: &PlotOptions) -> Result<PathBuf, super::DaemonError> {
    let dir = super::pilelog::state_dir(options.state_dir.as_deref(), options.config.as_deref())?;
    let (record, trace) = super::pilelog::find(&dir, options.pile)?;
    let out = options
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("pile-{}.svg", options.pile)));
    draw(&out, &PlotData::from_pile(&record, &trace)).map_err(|e| super::DaemonError::Output {
        path: out.display().to_string(),
        message: e.to_string(),
    })?;
    println!(
        "pile {}: {} trace rows, wrote {}",
        options.pile,
        trace.len(),
        out.display()
    );
    Ok(out)
}
