//! Tracking metrics of a stroke: how far the grip point strayed from the pile line and how far
//! the pile's orientation strayed from θd, over the feed phase.
//!
//! The one implementation of these figures: `sheetpilerd simulate` judges the plant's true
//! state with it, the daemon's pile log the measured state, `sheetpilerd metrics` a trace file
//! (the vcan analysis calls that), and the tests their runs. Pure: samples in, figures out.
//!
//! - [`line_offsets_m`]: a point's lateral and along-line offset from the line through an
//!   origin point with direction E_d (θd).
//! - [`TrackingMetrics`]: the running accumulator (max and RMS of both errors, distance fed).
//! - [`TrackingFigures`]: its result (and, stored per part, the way back: [`TrackingMetrics::from_figures`]).

use crate::geometry::wrap_angle_rad;

/// Offsets of `point_m` from the line through `origin_m` at angle `theta_d_rad`:
/// `(lateral, along)`, lateral along D_d = (cos θd, sin θd), along E_d = (sin θd, −cos θd)
/// (the pile tip's direction), in metres.
#[must_use]
pub fn line_offsets_m(theta_d_rad: f64, origin_m: [f64; 2], point_m: [f64; 2]) -> (f64, f64) {
    let (e_d, d_d) = (
        (theta_d_rad.sin(), -theta_d_rad.cos()),
        (theta_d_rad.cos(), theta_d_rad.sin()),
    );
    let dx = [point_m[0] - origin_m[0], point_m[1] - origin_m[1]];
    (dx[0] * d_d.0 + dx[1] * d_d.1, dx[0] * e_d.0 + dx[1] * e_d.1)
}

/// The figures of one feed phase (serialised as they are: m, rad, samples).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackingFigures {
    /// Samples (control cycles) in the feed phase.
    pub samples: u64,
    /// Largest |lateral deviation| of the grip point from the line, m.
    pub lateral_max_m: f64,
    /// RMS lateral deviation, m.
    pub lateral_rms_m: f64,
    /// Largest |θ − θd|, rad.
    pub orientation_max_rad: f64,
    /// RMS of θ − θd, rad.
    pub orientation_rms_rad: f64,
    /// Largest distance moved along the line from the first sample, m (0 when not tracked).
    pub fed_m: f64,
}

/// Running accumulator of the tracking figures over the feed phase; push one sample per
/// control cycle. Non-finite samples count as a sample with an infinite error (so that a
/// broken measurement can never make a stroke look better).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackingMetrics {
    n: u64,
    lateral_max_m: f64,
    lateral_sq: f64,
    orientation_max_rad: f64,
    orientation_sq: f64,
    fed_m: f64,
}

impl TrackingMetrics {
    /// An empty accumulator.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds one cycle: the lateral deviation (m) and the orientation error (rad, wrapped to
    /// (−π, π] here).
    pub fn push(&mut self, lateral_m: f64, orientation_error_rad: f64) {
        let lateral = if lateral_m.is_finite() {
            lateral_m
        } else {
            f64::INFINITY
        };
        let ori = if orientation_error_rad.is_finite() {
            wrap_angle_rad(orientation_error_rad)
        } else {
            f64::INFINITY
        };
        self.lateral_max_m = self.lateral_max_m.max(lateral.abs());
        self.orientation_max_rad = self.orientation_max_rad.max(ori.abs());
        self.lateral_sq += lateral * lateral;
        self.orientation_sq += ori * ori;
        self.n += 1;
    }

    /// Adds one cycle given the grip point, the line's origin (the grip point at the start of
    /// the feed), θd and the pile's orientation θ; also tracks the distance fed.
    pub fn push_point(
        &mut self,
        theta_d_rad: f64,
        origin_m: [f64; 2],
        point_m: [f64; 2],
        theta_rad: f64,
    ) {
        let (lateral, along) = line_offsets_m(theta_d_rad, origin_m, point_m);
        self.fed_m = self.fed_m.max(along);
        self.push(lateral, theta_rad - theta_d_rad);
    }

    /// An accumulator holding stored `figures` as if their samples had been pushed: count,
    /// maxima and distance exactly, the sums of squares from the RMS (exact up to rounding).
    /// Merging these restores the figures of a whole from stored parts (a pile's trace rows).
    #[must_use]
    pub fn from_figures(figures: &TrackingFigures) -> Self {
        #[allow(clippy::cast_precision_loss)]
        let n = figures.samples as f64;
        Self {
            n: figures.samples,
            lateral_max_m: figures.lateral_max_m,
            lateral_sq: figures.lateral_rms_m * figures.lateral_rms_m * n,
            orientation_max_rad: figures.orientation_max_rad,
            orientation_sq: figures.orientation_rms_rad * figures.orientation_rms_rad * n,
            fed_m: figures.fed_m,
        }
    }

    /// Adds every sample of `other` (as if they had been pushed here).
    pub fn merge(&mut self, other: &Self) {
        self.n += other.n;
        self.lateral_max_m = self.lateral_max_m.max(other.lateral_max_m);
        self.orientation_max_rad = self.orientation_max_rad.max(other.orientation_max_rad);
        self.lateral_sq += other.lateral_sq;
        self.orientation_sq += other.orientation_sq;
        self.fed_m = self.fed_m.max(other.fed_m);
    }

    /// Samples so far.
    #[must_use]
    pub fn samples(&self) -> u64 {
        self.n
    }

    /// The figures so far (all zero before the first sample).
    #[must_use]
    pub fn figures(&self) -> TrackingFigures {
        #[allow(clippy::cast_precision_loss)]
        let n = self.n as f64;
        let rms = |sq: f64| if self.n > 0 { (sq / n).sqrt() } else { 0.0 };
        TrackingFigures {
            samples: self.n,
            lateral_max_m: self.lateral_max_m,
            lateral_rms_m: rms(self.lateral_sq),
            orientation_max_rad: self.orientation_max_rad,
            orientation_rms_rad: rms(self.orientation_sq),
            fed_m: self.fed_m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn offsets_on_a_vertical_line() {
        // θd = 0: the tip points down (−y), lateral is +x.
        let (lat, along) = line_offsets_m(0.0, [1.0, 2.0], [1.01, 1.5]);
        assert!(close(lat, 0.01) && close(along, 0.5), "{lat} {along}");
    }

    #[test]
    fn offsets_on_a_tilted_line_ignore_the_motion_along_it() {
        let theta = 0.3_f64;
        let p = [theta.sin() * 2.0, -theta.cos() * 2.0];
        let (lat, along) = line_offsets_m(theta, [0.0, 0.0], p);
        assert!(close(lat, 0.0) && close(along, 2.0), "{lat} {along}");
    }

    #[test]
    fn max_and_rms() {
        let mut m = TrackingMetrics::new();
        m.push(0.003, 0.0);
        m.push(-0.004, 0.002);
        let f = m.figures();
        assert_eq!(f.samples, 2);
        assert!(close(f.lateral_max_m, 0.004));
        assert!(close(f.lateral_rms_m, (12.5e-6_f64).sqrt()));
        assert!(close(f.orientation_max_rad, 0.002));
        assert!(close(f.orientation_rms_rad, (2e-6_f64).sqrt()));
    }

    #[test]
    fn orientation_is_wrapped_and_nan_counts_as_infinite() {
        let mut m = TrackingMetrics::new();
        m.push(0.0, 2.0 * std::f64::consts::PI + 0.001);
        assert!((m.figures().orientation_max_rad - 0.001).abs() < 1e-9);
        m.push(f64::NAN, 0.0);
        assert!(m.figures().lateral_max_m.is_infinite());
    }

    #[test]
    fn merge_equals_pushing_everything_into_one() {
        let (mut a, mut b, mut all) = (
            TrackingMetrics::new(),
            TrackingMetrics::new(),
            TrackingMetrics::new(),
        );
        for (i, (l, o)) in [(0.001, 0.0001), (-0.003, 0.0), (0.002, -0.0004)]
            .iter()
            .enumerate()
        {
            if i == 0 {
                a.push(*l, *o)
            } else {
                b.push(*l, *o)
            }
            all.push(*l, *o);
        }
        a.merge(&b);
        assert_eq!(a.figures(), all.figures());
    }

    #[test]
    fn parts_stored_as_figures_merge_to_the_figures_of_the_whole() {
        let samples = [
            (0.001, 0.0001),
            (-0.003, 0.0),
            (0.002, -0.0004),
            (0.0005, 0.0002),
        ];
        let mut all = TrackingMetrics::new();
        let mut restored = TrackingMetrics::new();
        for part in samples.chunks(3) {
            let mut m = TrackingMetrics::new();
            for (l, o) in part {
                m.push(*l, *o);
                all.push(*l, *o);
            }
            restored.merge(&TrackingMetrics::from_figures(&m.figures()));
        }
        let (a, b) = (all.figures(), restored.figures());
        assert_eq!(a.samples, b.samples);
        assert!(close(a.lateral_max_m, b.lateral_max_m));
        assert!(close(a.lateral_rms_m, b.lateral_rms_m));
        assert!(close(a.orientation_rms_rad, b.orientation_rms_rad));
    }

    #[test]
    fn empty_is_zero() {
        assert_eq!(TrackingMetrics::new().figures(), TrackingFigures::default());
    }
}
