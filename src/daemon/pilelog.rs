//! The pile log: the as-built record, one JSON line per stroke.
//!
//! - [`StrokeRecorder`] (sans-I/O, beside the node): fed each cycle's [`CycleReport`], it
//!   returns a [`PileRecord`] when a stroke ends (the daemon leaves Align/Feed). The tracking
//!   figures are the daemon's measured ones over the feed phase, the cycles from the first to
//!   the last that feed (Feed mode, ḋ ≠ 0 as DaemonStatus reports it), computed by
//!   [`crate::core::metrics`], the same window and formula `simulate` uses.
//!   Beside the figures it keeps the stroke's trace ([`TraceRow`]): what the daemon saw,
//!   downsampled to 10 Hz into a buffer reserved at the stroke's start (bounded: halved when
//!   full), so that a cycle never allocates for it.
//! - [`PileLogWriter`]: writes a stroke's trace file (`pile-ID.csv`: temporary file, fsync,
//!   rename), then appends its record naming it as one `write` of one line, fsynced; rotates
//!   by size and prunes the traces of the records rotated out; repairs a torn last line
//!   (power loss) before appending, so every line parses and every named trace is whole.
//! - [`PileLog`]: the runtime's handle: the recorder plus a writer thread (the control cycle
//!   never waits for the disk).
//! - [`list`]: `sheetpilerd piles [--csv] [--since T]`; [`find`], [`read_trace`] and
//!   [`trace_figures`] for `sheetpilerd plot --pile ID`.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::config::{DaemonConfig, PileLogConfig};
use super::mode::{bus_mode, feeds_on_bus};
use super::node::CycleReport;
use crate::core::metrics::TrackingMetrics;
use crate::core::supervisor::Mode;

/// File name of the current pile log in its directory.
pub const FILE_NAME: &str = "piles.jsonl";

/// One fault seen during a stroke.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct FaultEntry {
    /// Catalogue name, e.g. `arm_stroke_timeout`.
    pub name: String,
    /// J1939 SPN as in DM1.
    pub spn: u32,
    /// J1939 FMI as in DM1.
    pub fmi: u8,
}

/// One stroke (pile) as built.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PileRecord {
    /// The record's number in its log (assigned by the writer, 1, 2, ...; absent in records
    /// of older versions).
    #[serde(default)]
    pub id: Option<u64>,
    /// File name of the stroke's trace beside the log (`pile-ID.csv`), if one was written.
    #[serde(default)]
    pub trace: Option<String>,
    /// Wall-clock start (engagement), Unix seconds (set by the runtime).
    pub start_unix_s: f64,
    /// Wall-clock end, Unix seconds.
    pub end_unix_s: f64,
    /// The daemon's clock at the start (cycle time), µs.
    pub start_cycle_us: u64,
    /// The daemon's clock at the end, µs.
    pub end_cycle_us: u64,
    /// Line angle θd, degrees.
    pub theta_d_deg: f64,
    /// Start point on the line: its normal distance s_i, m.
    pub start_s_m: f64,
    /// Start point on the line: feed coordinate d_i, m.
    pub start_d_m: f64,
    /// Feed coordinate moved from the start point to the end of the feed, m.
    pub depth_driven_m: f64,
    /// Cycles in the feed phase.
    pub feed_cycles: u64,
    /// Largest |lateral deviation| of P from the line during the feed (measured), mm.
    pub lateral_max_mm: f64,
    /// RMS lateral deviation during the feed, mm.
    pub lateral_rms_mm: f64,
    /// Largest |θ − θd| during the feed (measured), degrees.
    pub orientation_max_deg: f64,
    /// RMS of θ − θd during the feed, degrees.
    pub orientation_rms_deg: f64,
    /// θ − θd at the last cycle of the stroke, degrees.
    pub verticality_end_deg: f64,
    /// Why the stroke ended (the mode change's cause, or `shutdown`).
    pub ended_by: String,
    /// Feed coordinate moved from the start point when the stroke was first refused (the pile
    /// stopped following the feed: a boulder, a layer the machine could not push through), m;
    /// absent when it was not. A piling record notes where a pile met refusal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refused_at_m: Option<f64>,
    /// Every fault raised during the stroke, in catalogue order.
    pub faults: Vec<FaultEntry>,
    /// FNV-1a 64 of the configuration (its canonical TOML), hex.
    pub config_hash: String,
}

/// FNV-1a 64 of the configuration's canonical TOML serialisation, as hex.
#[must_use]
pub fn config_hash(config: &DaemonConfig) -> String {
    let text = toml::to_string(config).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[derive(Debug, Clone)]
struct Stroke {
    start_us: u64,
    start_s_m: f64,
    start_d_m: f64,
    fed: TrackingMetrics,
    pending: TrackingMetrics,
    feed_end_d_m: Option<f64>,
    /// Feed coordinate of the first cycle the controller called the stroke refused.
    refused_d_m: Option<f64>,
    last_us: u64,
    last_orientation_rad: f64,
    faults: crate::core::fault::FaultSet,
    trace: TraceBuffer,
}

/// Trace rows kept per stroke before they are halved (pairs merged, the interval doubled):
/// 204.8 s at 10 Hz, then 409.6 s at 5 Hz, and so on; a trace never holds more.
pub const TRACE_MAX_ROWS: usize = 2048;
/// Interval of the trace rows, ms (10 Hz), before any halving.
pub const TRACE_INTERVAL_MS: u32 = 100;

/// One row of a stroke's trace: what the daemon saw in one cycle (its measurements and
/// decisions, not the machine's truth), and the feed-window cycles accounted since the row
/// before (so that the rows' [`TraceRow::feed`] merged give the record's figures exactly).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Time since the stroke's start (engagement), s.
    pub t_s: f64,
    /// The supervisor's mode in that cycle.
    pub mode: Mode,
    /// Whether the cycle feeds (Feed, ḋ ≠ 0 at DaemonStatus resolution).
    pub feeding: bool,
    /// Lateral deviation of the measured grip point P from the line, m.
    pub lateral_m: f64,
    /// Orientation error (the loop error e3, as the record's figures), rad.
    pub orientation_rad: f64,
    /// Valve currents commanded (boom, arm, tilt), mA.
    pub valve_ma: [f64; 3],
    /// Feed coordinate d, m.
    pub d_m: f64,
    /// Feed rate ḋ, m/s.
    pub d_dot_m_per_s: f64,
    /// The feed-window cycles accounted in this row (a pause in the feed is accounted when
    /// the feed resumes, as in the record).
    pub feed: TrackingMetrics,
}

/// The trace under way: a buffer reserved once per stroke, one row every `every` cycles.
#[derive(Debug, Clone, Default)]
struct TraceBuffer {
    rows: Vec<TraceRow>,
    every: u64,
    seen: u64,
    bucket: TrackingMetrics,
    last: Option<TraceRow>,
}

impl TraceBuffer {
    fn new(every: u64) -> Self {
        Self {
            rows: Vec::with_capacity(TRACE_MAX_ROWS),
            every: every.max(1),
            seen: 0,
            bucket: TrackingMetrics::new(),
            last: None,
        }
    }

    /// One cycle's row; kept when due (or `force`d), with the bucket's feed cycles.
    fn sample(&mut self, row: TraceRow, force: bool) {
        let due = force || self.seen.is_multiple_of(self.every.max(1));
        self.seen += 1;
        self.last = Some(row);
        if due {
            self.keep(row);
        }
    }

    fn keep(&mut self, mut row: TraceRow) {
        if self.rows.len() >= TRACE_MAX_ROWS {
            self.halve();
        }
        row.feed = std::mem::take(&mut self.bucket);
        // Within the capacity reserved at the start: no allocation.
        self.rows.push(row);
    }

    /// Merges the rows pairwise (the later row's values, both rows' feed cycles) and doubles
    /// the interval: the trace stays bounded, in place.
    fn halve(&mut self) {
        let n = self.rows.len();
        let mut write = 0;
        let mut read = 0;
        while read < n {
            let merged = match (self.rows.get(read), self.rows.get(read + 1)) {
                (Some(a), Some(b)) => {
                    let mut feed = a.feed;
                    feed.merge(&b.feed);
                    TraceRow { feed, ..*b }
                }
                (Some(a), None) => *a,
                _ => break,
            };
            if let Some(slot) = self.rows.get_mut(write) {
                *slot = merged;
            }
            write += 1;
            read += 2;
        }
        self.rows.truncate(write);
        self.every = self.every.saturating_mul(2);
    }

    /// The rows, with the last cycle kept when feed cycles are still unaccounted.
    fn finish(mut self) -> Vec<TraceRow> {
        if self.bucket.samples() > 0
            && let Some(last) = self.last
        {
            self.keep(last);
        }
        self.rows
    }
}

/// A stroke that ended: its record and its trace.
#[derive(Debug, Clone, PartialEq)]
pub struct CompletedStroke {
    /// The record (id and trace name are set by the writer).
    pub record: PileRecord,
    /// The trace rows, oldest first.
    pub trace: Vec<TraceRow>,
}

/// Sans-I/O stroke recorder: cycle reports in, a record out when a stroke ends.
#[derive(Debug, Clone)]
pub struct StrokeRecorder {
    theta_d_deg: f64,
    hash: String,
    trace_every: u64,
    stroke: Option<Stroke>,
}

fn engaged(mode: Mode) -> bool {
    matches!(mode, Mode::Align | Mode::Feed)
}

/// Whether a cycle feeds, as DaemonStatus says it (Feed mode, ḋ not zero at its 0.01 mm/s
/// resolution).
#[must_use]
pub fn is_feeding(mode: Mode, d_dot_m_per_s: f64) -> bool {
    // ḋ in mm/s rounded to DaemonStatus's 0.01 mm/s, as a reader of the bus sees it.
    feeds_on_bus(bus_mode(mode), (d_dot_m_per_s * 1e5).round() / 100.0)
}

impl StrokeRecorder {
    /// A recorder for a daemon running `config`.
    #[must_use]
    pub fn new(config: &DaemonConfig) -> Self {
        Self {
            theta_d_deg: config.operator.line_angle_deg,
            hash: config_hash(config),
            trace_every: u64::from(TRACE_INTERVAL_MS / config.cycle.period_ms.max(1)).max(1),
            stroke: None,
        }
    }

    /// Feeds one cycle at `now_us`; returns the record and trace of a stroke that ended in
    /// it. Allocates only at a stroke's start (the trace buffer) and end (the record).
    pub fn on_cycle(&mut self, now_us: u64, report: &CycleReport) -> Option<CompletedStroke> {
        let sup = &report.supervisor;
        let c = &report.control;
        #[allow(clippy::cast_precision_loss)]
        let since_s = |start_us: u64| now_us.saturating_sub(start_us) as f64 / 1e6;
        let row = |start_us: u64| TraceRow {
            t_s: since_s(start_us),
            mode: sup.mode,
            feeding: is_feeding(sup.mode, c.d_dot_m_per_s),
            lateral_m: c.lateral_m,
            orientation_rad: c.errors.piler,
            valve_ma: report.commanded_ma.into_array(),
            d_m: c.d_m,
            d_dot_m_per_s: c.d_dot_m_per_s,
            feed: TrackingMetrics::new(),
        };
        if engaged(sup.mode) {
            let trace_every = self.trace_every;
            let stroke = self.stroke.get_or_insert_with(|| Stroke {
                start_us: now_us,
                start_s_m: c.s_i_m,
                start_d_m: c.d_i_m,
                fed: TrackingMetrics::new(),
                pending: TrackingMetrics::new(),
                feed_end_d_m: None,
                refused_d_m: None,
                last_us: now_us,
                last_orientation_rad: 0.0,
                faults: crate::core::fault::FaultSet::EMPTY,
                trace: TraceBuffer::new(trace_every),
            });
            stroke.faults = stroke.faults.union(sup.faults_raised);
            if c.feed_withheld == Some(crate::core::FeedWithheld::Refusal)
                && stroke.refused_d_m.is_none()
            {
                stroke.refused_d_m = Some(c.d_m);
            }
            stroke.last_us = now_us;
            stroke.last_orientation_rad = c.errors.piler;
            if sup.mode == Mode::Feed {
                if stroke.feed_end_d_m.is_none() {
                    // The line is fixed when the feed starts.
                    stroke.start_s_m = c.s_i_m;
                    stroke.start_d_m = c.d_i_m;
                }
                if is_feeding(sup.mode, c.d_dot_m_per_s) {
                    stroke.pending.push(c.lateral_m, c.errors.piler);
                    let pending = std::mem::take(&mut stroke.pending);
                    stroke.fed.merge(&pending);
                    stroke.trace.bucket.merge(&pending);
                    stroke.feed_end_d_m = Some(c.d_m);
                } else if stroke.feed_end_d_m.is_some() {
                    stroke.pending.push(c.lateral_m, c.errors.piler);
                }
            }
            stroke.trace.sample(row(stroke.start_us), false);
            return None;
        }
        let mut stroke = self.stroke.take()?;
        stroke.trace.sample(row(stroke.start_us), true);
        let faults = stroke.faults.union(sup.faults_raised);
        let ended_by = sup
            .mode_change
            .map_or("unknown", |m| m.cause.name())
            .to_owned();
        Some(self.complete(stroke, faults, ended_by))
    }

    /// Ends a stroke under way (shutdown): its record and trace, if one was under way.
    pub fn finish(&mut self) -> Option<CompletedStroke> {
        let stroke = self.stroke.take()?;
        let faults = stroke.faults;
        Some(self.complete(stroke, faults, "shutdown".into()))
    }

    fn complete(
        &self,
        mut stroke: Stroke,
        faults: crate::core::fault::FaultSet,
        ended_by: String,
    ) -> CompletedStroke {
        let trace = std::mem::take(&mut stroke.trace).finish();
        CompletedStroke {
            record: self.record(&stroke, faults, ended_by),
            trace,
        }
    }

    fn record(
        &self,
        stroke: &Stroke,
        faults: crate::core::fault::FaultSet,
        ended_by: String,
    ) -> PileRecord {
        let f = stroke.fed.figures();
        PileRecord {
            id: None,
            trace: None,
            start_unix_s: 0.0,
            end_unix_s: 0.0,
            start_cycle_us: stroke.start_us,
            end_cycle_us: stroke.last_us,
            theta_d_deg: self.theta_d_deg,
            start_s_m: stroke.start_s_m,
            start_d_m: stroke.start_d_m,
            depth_driven_m: stroke
                .feed_end_d_m
                .map_or(0.0, |d| finite_or_zero(d - stroke.start_d_m)),
            feed_cycles: f.samples,
            lateral_max_mm: finite_or_zero(f.lateral_max_m * 1e3),
            lateral_rms_mm: finite_or_zero(f.lateral_rms_m * 1e3),
            orientation_max_deg: finite_or_zero(f.orientation_max_rad.to_degrees()),
            orientation_rms_deg: finite_or_zero(f.orientation_rms_rad.to_degrees()),
            verticality_end_deg: finite_or_zero(stroke.last_orientation_rad.to_degrees()),
            ended_by,
            refused_at_m: stroke
                .refused_d_m
                .map(|d| finite_or_zero(d - stroke.start_d_m)),
            faults: faults
                .iter()
                .map(|f| FaultEntry {
                    name: f.name().to_owned(),
                    spn: f.spn(),
                    fmi: f.fmi().code(),
                })
                .collect(),
            config_hash: self.hash.clone(),
        }
    }
}

/// JSON has no NaN or infinity; a broken figure is written as 0 (the faults say why).
fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

/// Appends records to `piles.jsonl` in a directory: one `write` per line, fsynced, rotated
/// by size; each stroke's trace beside it.
#[derive(Debug)]
pub struct PileLogWriter {
    dir: PathBuf,
    max_bytes: u64,
    keep: u32,
    repaired: bool,
    next_id: Option<u64>,
}

/// The trace file name of record `id`.
#[must_use]
pub fn trace_file_name(id: u64) -> String {
    format!("pile-{id}.csv")
}

/// Whether `name` is a trace file name this log writes (and so may delete).
fn is_trace_name(name: &str) -> bool {
    name.strip_prefix("pile-")
        .and_then(|r| {
            r.strip_suffix(".csv")
                .or_else(|| r.strip_suffix(".csv.tmp"))
        })
        .is_some_and(|id| !id.is_empty() && id.bytes().all(|b| b.is_ascii_digit()))
}

/// Column names of a trace file.
pub const TRACE_HEADER: &str = "t_s,mode,feeding,lateral_mm,orientation_deg,boom_ma,arm_ma,tilt_ma,d_m,d_dot_mm_per_s,feed_cycles,feed_lateral_max_mm,feed_lateral_rms_mm,feed_orientation_max_deg,feed_orientation_rms_deg";

/// A trace as CSV text (values in their shortest exact form, so that reading it back gives
/// the same numbers).
#[must_use]
pub fn trace_csv(rows: &[TraceRow]) -> String {
    use std::fmt::Write as _;
    let mut out = String::with_capacity(64 + rows.len() * 160);
    out.push_str(TRACE_HEADER);
    out.push('\n');
    for r in rows {
        let f = r.feed.figures();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.t_s,
            r.mode.name(),
            u8::from(r.feeding),
            r.lateral_m * 1e3,
            r.orientation_rad.to_degrees(),
            r.valve_ma[0],
            r.valve_ma[1],
            r.valve_ma[2],
            r.d_m,
            r.d_dot_m_per_s * 1e3,
            f.samples,
            f.lateral_max_m * 1e3,
            f.lateral_rms_m * 1e3,
            f.orientation_max_rad.to_degrees(),
            f.orientation_rms_rad.to_degrees(),
        );
    }
    out
}

/// Parses a trace file's text.
///
/// # Errors
/// The first line that does not parse, by number.
pub fn parse_trace(text: &str) -> Result<Vec<TraceRow>, String> {
    let mut lines = text.lines();
    if lines.next().map(str::trim) != Some(TRACE_HEADER) {
        return Err("line 1: not a pile trace header".into());
    }
    let mut rows = Vec::new();
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let bad = || format!("line {}: not a trace row", i + 2);
        let v: Vec<&str> = line.trim().split(',').collect();
        let num = |k: usize| -> Result<f64, String> {
            v.get(k).and_then(|s| s.parse::<f64>().ok()).ok_or_else(bad)
        };
        let mode = v
            .get(1)
            .and_then(|name| Mode::ALL.into_iter().find(|m| m.name() == *name))
            .ok_or_else(bad)?;
        let samples = v
            .get(10)
            .and_then(|s| s.parse::<u64>().ok())
            .ok_or_else(bad)?;
        if v.len() != 15 {
            return Err(bad());
        }
        let feed = TrackingMetrics::from_figures(&crate::core::metrics::TrackingFigures {
            samples,
            lateral_max_m: num(11)? / 1e3,
            lateral_rms_m: num(12)? / 1e3,
            orientation_max_rad: num(13)?.to_radians(),
            orientation_rms_rad: num(14)?.to_radians(),
            fed_m: 0.0,
        });
        rows.push(TraceRow {
            t_s: num(0)?,
            mode,
            feeding: num(2)? != 0.0,
            lateral_m: num(3)? / 1e3,
            orientation_rad: num(4)?.to_radians(),
            valve_ma: [num(5)?, num(6)?, num(7)?],
            d_m: num(8)?,
            d_dot_m_per_s: num(9)? / 1e3,
            feed,
        });
    }
    Ok(rows)
}

/// The tracking figures of a trace: its rows' feed cycles merged by
/// [`crate::core::metrics`], equal to its record's figures (up to rounding).
#[must_use]
pub fn trace_figures(rows: &[TraceRow]) -> crate::core::metrics::TrackingFigures {
    let mut m = TrackingMetrics::new();
    for r in rows {
        m.merge(&r.feed);
    }
    m.figures()
}

fn rotated(dir: &Path, k: u32) -> PathBuf {
    dir.join(format!("piles.{k}.jsonl"))
}

impl PileLogWriter {
    /// A writer into `dir` (created if missing on the first append).
    #[must_use]
    pub fn new(dir: PathBuf, max_bytes: u64, keep: u32) -> Self {
        Self {
            dir,
            max_bytes,
            keep: keep.max(1),
            repaired: false,
            next_id: None,
        }
    }

    /// Writes a stroke durably: its trace file first (temporary name, fsync, rename), then
    /// its record naming it; returns the record as written (with its id).
    ///
    /// # Errors
    /// The file system's error.
    pub fn append_stroke(&mut self, stroke: &CompletedStroke) -> std::io::Result<PileRecord> {
        std::fs::create_dir_all(&self.dir)?;
        let id = match self.next_id {
            Some(id) => id,
            None => self.start_ids()?,
        };
        let mut record = stroke.record.clone();
        record.id = Some(id);
        let name = trace_file_name(id);
        let path = self.dir.join(&name);
        let tmp = self.dir.join(format!("{name}.tmp"));
        {
            let mut file = std::fs::File::create(&tmp)?;
            file.write_all(trace_csv(&stroke.trace).as_bytes())?;
            file.sync_all()?;
        }
        std::fs::rename(&tmp, &path)?;
        sync_dir(&self.dir);
        record.trace = Some(name);
        self.append(&record)?;
        self.next_id = Some(id + 1);
        Ok(record)
    }

    /// The first id to assign (one past the largest in the log), after removing trace files
    /// no record names (a stroke torn before its record, traces of a pruning torn midway).
    fn start_ids(&mut self) -> std::io::Result<u64> {
        let (records, _) = read_dir(&self.dir)?;
        let next = records
            .iter()
            .filter_map(|r| r.id)
            .max()
            .map_or(1, |m| m + 1);
        let named: std::collections::HashSet<&str> =
            records.iter().filter_map(|r| r.trace.as_deref()).collect();
        for entry in std::fs::read_dir(&self.dir)? {
            let path = entry?.path();
            let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
                continue;
            };
            if is_trace_name(name) && !named.contains(name) {
                let _ = std::fs::remove_file(&path);
            }
        }
        self.next_id = Some(next);
        Ok(next)
    }

    /// The current file.
    #[must_use]
    pub fn path(&self) -> PathBuf {
        self.dir.join(FILE_NAME)
    }

    /// Appends one record durably.
    ///
    /// # Errors
    /// The file system's error.
    pub fn append(&mut self, record: &PileRecord) -> std::io::Result<()> {
        let mut line = serde_json::to_string(record).map_err(std::io::Error::other)?;
        line.push('\n');
        std::fs::create_dir_all(&self.dir)?;
        let path = self.path();
        if !self.repaired {
            repair_torn_tail(&path)?;
            self.repaired = true;
        }
        let len = std::fs::metadata(&path).map_or(0, |m| m.len());
        if len > 0 && len + line.len() as u64 > self.max_bytes {
            self.rotate()?;
        }
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)?;
        file.write_all(line.as_bytes())?;
        file.sync_data()?;
        if len == 0 {
            sync_dir(&self.dir);
        }
        Ok(())
    }

    fn rotate(&self) -> std::io::Result<()> {
        // The oldest file goes, then the traces its records name (a kill in between leaves
        // unnamed traces, removed on the next start).
        let oldest = rotated(&self.dir, self.keep);
        let pruned: Vec<String> = std::fs::read_to_string(&oldest)
            .map(|text| {
                text.lines()
                    .filter_map(|l| serde_json::from_str::<PileRecord>(l).ok())
                    .filter_map(|r| r.trace)
                    .filter(|name| is_trace_name(name))
                    .collect()
            })
            .unwrap_or_default();
        let _ = std::fs::remove_file(&oldest);
        for name in pruned {
            let _ = std::fs::remove_file(self.dir.join(name));
        }
        for k in (1..self.keep).rev() {
            let from = rotated(&self.dir, k);
            if from.exists() {
                std::fs::rename(&from, rotated(&self.dir, k + 1))?;
            }
        }
        std::fs::rename(self.path(), rotated(&self.dir, 1))?;
        sync_dir(&self.dir);
        Ok(())
    }
}

fn sync_dir(dir: &Path) {
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
}

/// Cuts a last line without its newline (a write torn by power loss), so appending goes on
/// after the last whole record.
fn repair_torn_tail(path: &Path) -> std::io::Result<()> {
    let Ok(bytes) = std::fs::read(path) else {
        return Ok(());
    };
    if bytes.is_empty() || bytes.last() == Some(&b'\n') {
        return Ok(());
    }
    let keep = bytes.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    tracing::warn!(path = %path.display(), cut = bytes.len() - keep, "pile log: torn last line removed");
    let file = std::fs::OpenOptions::new().write(true).open(path)?;
    file.set_len(keep as u64)?;
    file.sync_all()
}

/// The directory a pile log goes to: the config's `pile_log.dir`, else `$STATE_DIRECTORY`
/// (its first entry; systemd may list several, colon-separated).
#[must_use]
pub fn resolve_dir(config: &PileLogConfig) -> Option<PathBuf> {
    config.dir.clone().or_else(state_directory)
}

/// The service's state directory: the first entry of `$STATE_DIRECTORY` (systemd's
/// `StateDirectory=`; it may list several, colon-separated), if set.
#[must_use]
pub fn state_directory() -> Option<PathBuf> {
    std::env::var_os("STATE_DIRECTORY")
        .and_then(|v| {
            v.to_str()
                .and_then(|s| s.split(':').next())
                .map(PathBuf::from)
        })
        .filter(|p| !p.as_os_str().is_empty())
}

/// The runtime's pile log: the recorder, and a writer thread when a directory is configured.
pub struct PileLog {
    recorder: StrokeRecorder,
    cycle_origin: Option<(u64, std::time::SystemTime)>,
    tx: Option<std::sync::mpsc::Sender<CompletedStroke>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl PileLog {
    /// Starts the pile log of a daemon running `config` (disabled, with a log line, when no
    /// directory is configured).
    #[must_use]
    pub fn start(config: &DaemonConfig) -> Self {
        let recorder = StrokeRecorder::new(config);
        let Some(dir) = resolve_dir(&config.pile_log) else {
            tracing::info!("no pile log: neither pile_log.dir nor $STATE_DIRECTORY is set");
            return Self {
                recorder,
                cycle_origin: None,
                tx: None,
                thread: None,
            };
        };
        let mut writer = PileLogWriter::new(dir, config.pile_log.max_bytes, config.pile_log.keep);
        tracing::info!(path = %writer.path().display(), "pile log");
        let (tx, rx) = std::sync::mpsc::channel::<CompletedStroke>();
        let thread = std::thread::Builder::new()
            .name("sheetpiler-pilelog".into())
            .spawn(move || {
                // Spawned from the control thread, this thread would inherit its SCHED_FIFO:
                // its fsyncs must never compete with the cycle, so it runs normal scheduling.
                super::leave_realtime("sheetpiler-pilelog");
                for stroke in rx {
                    match writer.append_stroke(&stroke) {
                        Ok(record) => tracing::info!(
                            id = record.id,
                            trace = record.trace.as_deref(),
                            trace_rows = stroke.trace.len(),
                            depth_driven_m = record.depth_driven_m,
                            lateral_max_mm = record.lateral_max_mm,
                            orientation_max_deg = record.orientation_max_deg,
                            "pile recorded"
                        ),
                        Err(error) => tracing::error!(
                            path = %writer.path().display(),
                            %error,
                            "pile log: record not written"
                        ),
                    }
                }
            });
        match thread {
            Ok(thread) => Self {
                recorder,
                cycle_origin: None,
                tx: Some(tx),
                thread: Some(thread),
            },
            Err(error) => {
                tracing::error!(%error, "pile log: writer thread not started; no pile log");
                Self {
                    recorder,
                    cycle_origin: None,
                    tx: None,
                    thread: None,
                }
            }
        }
    }

    /// Feeds one cycle (never blocks on the disk).
    pub fn on_cycle(&mut self, now_us: u64, report: &CycleReport) {
        if self.cycle_origin.is_none() {
            self.cycle_origin = Some((now_us, std::time::SystemTime::now()));
        }
        if let Some(stroke) = self.recorder.on_cycle(now_us, report) {
            self.submit(stroke);
        }
    }

    fn submit(&mut self, mut stroke: CompletedStroke) {
        let record = &mut stroke.record;
        if let Some((origin_us, origin_wall)) = self.cycle_origin {
            let wall = origin_wall
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64());
            #[allow(clippy::cast_precision_loss)]
            let at = |us: u64| wall + us.saturating_sub(origin_us) as f64 / 1e6;
            record.start_unix_s = at(record.start_cycle_us);
            record.end_unix_s = at(record.end_cycle_us);
        }
        if let Some(tx) = &self.tx {
            let _ = tx.send(stroke);
        }
    }

    /// Records a stroke under way and waits for the writer to finish (shutdown).
    pub fn finish(mut self) {
        if let Some(stroke) = self.recorder.finish() {
            self.submit(stroke);
        }
        drop(self.tx.take());
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Reads every record in `dir`, oldest first (rotated files, then the current one); lines
/// that do not parse are counted, not returned.
///
/// # Errors
/// The directory cannot be read.
pub fn read_dir(dir: &Path) -> std::io::Result<(Vec<PileRecord>, usize)> {
    let mut files: Vec<(u32, PathBuf)> = Vec::new();
    for entry in std::fs::read_dir(dir)? {
        let path = entry?.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        if name == FILE_NAME {
            files.push((0, path));
        } else if let Some(k) = name
            .strip_prefix("piles.")
            .and_then(|r| r.strip_suffix(".jsonl"))
            .and_then(|k| k.parse::<u32>().ok())
        {
            files.push((k, path));
        }
    }
    files.sort_by_key(|f| std::cmp::Reverse(f.0));
    let (mut records, mut bad) = (Vec::new(), 0);
    for (_, path) in files {
        let text = std::fs::read_to_string(&path)?;
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            match serde_json::from_str::<PileRecord>(line) {
                Ok(r) => records.push(r),
                Err(_) => bad += 1,
            }
        }
    }
    Ok((records, bad))
}

/// The directory of a pile log for `piles`/`plot`: `dir` if given, else the config's
/// `pile_log.dir`, else `$STATE_DIRECTORY`.
///
/// # Errors
/// A bad config (78); no directory at all (66).
pub fn state_dir(dir: Option<&Path>, config: Option<&Path>) -> Result<PathBuf, super::DaemonError> {
    if let Some(dir) = dir {
        return Ok(dir.to_path_buf());
    }
    let config = super::load_config(config)?;
    resolve_dir(&config.pile_log).ok_or_else(|| super::DaemonError::Input {
        path: "pile log".into(),
        message: "no --dir, no pile_log.dir in the config and no $STATE_DIRECTORY".into(),
    })
}

/// The record `id` in the log in `dir` and its trace rows.
///
/// # Errors
/// [`super::DaemonError::Input`]: no such record, a record without a trace, or a trace that
/// cannot be read or parsed.
pub fn find(dir: &Path, id: u64) -> Result<(PileRecord, Vec<TraceRow>), super::DaemonError> {
    let input = |path: &Path, message: String| super::DaemonError::Input {
        path: path.display().to_string(),
        message,
    };
    let (records, _) = read_dir(dir).map_err(|e| input(dir, e.to_string()))?;
    let record = records
        .into_iter()
        .find(|r| r.id == Some(id))
        .ok_or_else(|| input(dir, format!("no pile record with id {id}")))?;
    let name = record
        .trace
        .clone()
        .filter(|n| is_trace_name(n))
        .ok_or_else(|| input(dir, format!("pile record {id} names no trace file")))?;
    let path = dir.join(name);
    let trace = read_trace(&path)?;
    Ok((record, trace))
}

/// Reads a trace file.
///
/// # Errors
/// [`super::DaemonError::Input`] naming the file and the line.
pub fn read_trace(path: &Path) -> Result<Vec<TraceRow>, super::DaemonError> {
    let input = |message: String| super::DaemonError::Input {
        path: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| input(e.to_string()))?;
    parse_trace(&text).map_err(input)
}

/// Unix seconds as `YYYY-MM-DDTHH:MM:SSZ`.
#[must_use]
pub fn iso_utc(unix_s: f64) -> String {
    #[allow(clippy::cast_possible_truncation)]
    let secs = unix_s.floor().clamp(0.0, 253_402_300_799.0) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Parses `--since`: Unix seconds, or UTC `YYYY-MM-DD[THH:MM[:SS]][Z]`.
#[must_use]
pub fn parse_since(text: &str) -> Option<f64> {
    if let Ok(v) = text.parse::<f64>() {
        return v.is_finite().then_some(v);
    }
    let t = text.trim_end_matches('Z');
    let (date, time) = t.split_once(['T', ' ']).unwrap_or((t, "00:00:00"));
    let mut dp = date.split('-').map(|p| p.parse::<i64>().ok());
    let (Some(Some(y)), Some(Some(m)), Some(Some(d)), None) =
        (dp.next(), dp.next(), dp.next(), dp.next())
    else {
        return None;
    };
    let mut tp = time.split(':').map(|p| p.parse::<i64>().ok());
    let h = tp.next().flatten()?;
    let mi = tp.next().flatten().unwrap_or(0);
    let s = tp.next().flatten().unwrap_or(0);
    if !(1..=12).contains(&m) || !(1..=31).contains(&d) || h > 23 || mi > 59 || s > 60 {
        return None;
    }
    // days_from_civil.
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = if m > 2 { m - 3 } else { m + 9 };
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    let days = era * 146_097 + doe - 719_468;
    #[allow(clippy::cast_precision_loss)]
    Some((days * 86_400 + h * 3600 + mi * 60 + s) as f64)
}

/// Column names of the CSV view.
pub const CSV_HEADER: &str = "start_utc,end_utc,theta_d_deg,start_s_m,start_d_m,depth_driven_m,feed_cycles,lateral_max_mm,lateral_rms_mm,orientation_max_deg,orientation_rms_deg,verticality_end_deg,ended_by,faults,config_hash,id,trace,refused_at_m";

/// One record as a CSV row (faults as `name(SPN/FMI)` joined by `;`).
#[must_use]
pub fn csv_row(r: &PileRecord) -> String {
    let faults: Vec<String> = r
        .faults
        .iter()
        .map(|f| format!("{}({}/{})", f.name, f.spn, f.fmi))
        .collect();
    format!(
        "{},{},{:.3},{:.4},{:.4},{:.4},{},{:.3},{:.3},{:.4},{:.4},{:.4},{},{},{},{},{},{}",
        iso_utc(r.start_unix_s),
        iso_utc(r.end_unix_s),
        r.theta_d_deg,
        r.start_s_m,
        r.start_d_m,
        r.depth_driven_m,
        r.feed_cycles,
        r.lateral_max_mm,
        r.lateral_rms_mm,
        r.orientation_max_deg,
        r.orientation_rms_deg,
        r.verticality_end_deg,
        r.ended_by,
        faults.join(";"),
        r.config_hash,
        r.id.map(|id| id.to_string()).unwrap_or_default(),
        r.trace.as_deref().unwrap_or_default(),
        r.refused_at_m.map_or(String::new(), |d| format!("{d:.3}"))
    )
}

/// Options of `sheetpilerd piles`.
#[derive(Debug, Clone)]
pub struct PilesOptions {
    /// The pile log directory (else the config's, else `$STATE_DIRECTORY`).
    pub dir: Option<PathBuf>,
    /// Configuration whose `pile_log.dir` to use.
    pub config: Option<PathBuf>,
    /// CSV instead of the table.
    pub csv: bool,
    /// Only records that started at or after this time (see [`parse_since`]).
    pub since: Option<String>,
}

/// `sheetpilerd piles`: lists the records as a table or CSV on stdout.
///
/// # Errors
/// A bad `--since` or an unreadable directory ([`super::DaemonError::Input`], 66), a bad
/// config (78).
pub fn list(options: &PilesOptions) -> Result<Vec<PileRecord>, super::DaemonError> {
    let dir = state_dir(options.dir.as_deref(), options.config.as_deref())?;
    let since = match &options.since {
        Some(text) => Some(parse_since(text).ok_or_else(|| super::DaemonError::Input {
            path: "--since".into(),
            message: format!("`{text}` is neither Unix seconds nor YYYY-MM-DD[THH:MM[:SS]]Z"),
        })?),
        None => None,
    };
    let (records, bad) = read_dir(&dir).map_err(|e| super::DaemonError::Input {
        path: dir.display().to_string(),
        message: e.to_string(),
    })?;
    let records: Vec<PileRecord> = records
        .into_iter()
        .filter(|r| since.is_none_or(|t| r.start_unix_s >= t))
        .collect();
    if options.csv {
        println!("{CSV_HEADER}");
        for r in &records {
            println!("{}", csv_row(r));
        }
    } else {
        println!(
            "{:>5}  {:<20}  {:>7}  {:>8}  {:>13}  {:>14}  {:>8}  refusal, faults",
            "id", "start (UTC)", "θd °", "depth m", "lateral mm", "orientation °", "end °"
        );
        for r in &records {
            let faults: Vec<String> = r
                .refused_at_m
                .map(|d| format!("refusal at {d:.3} m"))
                .into_iter()
                .chain(
                    r.faults
                        .iter()
                        .map(|f| format!("{} (SPN {} FMI {})", f.name, f.spn, f.fmi)),
                )
                .collect();
            println!(
                "{:>5}  {:<20}  {:>7.2}  {:>8.3}  {:>6.2}/{:>6.2}  {:>6.3}/{:>6.3}  {:>8.3}  {}",
                r.id.map_or_else(|| "-".to_owned(), |id| id.to_string()),
                iso_utc(r.start_unix_s),
                r.theta_d_deg,
                r.depth_driven_m,
                r.lateral_max_mm,
                r.lateral_rms_mm,
                r.orientation_max_deg,
                r.orientation_rms_deg,
                r.verticality_end_deg,
                if faults.is_empty() {
                    "-".to_owned()
                } else {
                    faults.join(", ")
                }
            );
        }
        println!("{} records (max/RMS)", records.len());
    }
    if bad > 0 {
        eprintln!("sheetpilerd: {bad} lines of the pile log did not parse");
    }
    Ok(records)
}

/// Test hook for the crash test: appends synthetic records to `dir` until killed.
///
/// # Errors
/// The first write error.
pub fn append_forever(dir: &Path, max_bytes: u64) -> std::io::Result<()> {
    let mut writer = PileLogWriter::new(dir.to_path_buf(), max_bytes, 3);
    for i in 0u64.. {
        writer.append_stroke(&demo_stroke(i))?;
    }
    Ok(())
}

/// The `i`-th stroke [`append_forever`] writes: a record and a 20-row trace of made-up figures.
#[must_use]
pub fn demo_stroke(i: u64) -> CompletedStroke {
    #[allow(clippy::cast_precision_loss)]
    let x = i as f64;
    let trace: Vec<TraceRow> = (0..20u32)
        .map(|k| {
            let mut feed = TrackingMetrics::new();
            feed.push(f64::from(k) * 1e-4, 1e-4);
            TraceRow {
                t_s: f64::from(k) * 0.1,
                mode: Mode::Feed,
                feeding: true,
                lateral_m: f64::from(k) * 1e-4,
                orientation_rad: 1e-4,
                valve_ma: [1.0, -2.0, 3.0],
                d_m: f64::from(k) * 5e-3,
                d_dot_m_per_s: 0.05,
                feed,
            }
        })
        .collect();
    let record = PileRecord {
        id: None,
        trace: None,
        start_unix_s: x,
        end_unix_s: x + 1.0,
        start_cycle_us: i,
        end_cycle_us: i + 1,
        theta_d_deg: 0.0,
        start_s_m: 1.0,
        start_d_m: 2.0,
        depth_driven_m: x * 1e-3,
        feed_cycles: i,
        lateral_max_mm: 1.0,
        lateral_rms_mm: 0.5,
        orientation_max_deg: 0.1,
        orientation_rms_deg: 0.05,
        verticality_end_deg: 0.01,
        ended_by: "enable released".into(),
        refused_at_m: None,
        faults: vec![FaultEntry {
            name: "arm_stroke_timeout".into(),
            spn: 520_204,
            fmi: 9,
        }],
        config_hash: "0123456789abcdef".into(),
    };
    CompletedStroke { record, trace }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iso_round_trip() {
        assert_eq!(iso_utc(0.0), "1970-01-01T00:00:00Z");
        assert_eq!(iso_utc(1_798_000_000.5), "2026-12-23T04:26:40Z");
        assert_eq!(parse_since("2026-12-23T04:26:40Z"), Some(1_798_000_000.0));
        assert_eq!(parse_since("2026-12-23"), Some(1_797_984_000.0));
        assert_eq!(parse_since("12.5"), Some(12.5));
        assert_eq!(parse_since("2026-13-01"), None);
        assert_eq!(parse_since("yesterday"), None);
    }

    fn row(k: u64) -> TraceRow {
        #[allow(clippy::cast_precision_loss)]
        let x = k as f64;
        TraceRow {
            t_s: x * 0.01,
            mode: Mode::Feed,
            feeding: true,
            lateral_m: (x * 0.37).sin() * 1e-3,
            orientation_rad: (x * 0.11).cos() * 1e-4,
            valve_ma: [x, -x, 0.5],
            d_m: x * 1e-4,
            d_dot_m_per_s: 0.05,
            feed: TrackingMetrics::new(),
        }
    }

    #[test]
    fn a_long_stroke_is_halved_in_place_and_keeps_every_feed_cycle() {
        let mut all = TrackingMetrics::new();
        let mut trace = TraceBuffer::new(10);
        let capacity = trace.rows.capacity();
        let cycles = 10 * TRACE_MAX_ROWS as u64 * 3 + 7;
        for k in 0..cycles {
            let r = row(k);
            all.push(r.lateral_m, r.orientation_rad);
            trace.bucket.push(r.lateral_m, r.orientation_rad);
            trace.sample(r, false);
        }
        assert_eq!(trace.rows.capacity(), capacity, "no reallocation");
        assert_eq!(trace.every, 40, "halved twice");
        let rows = trace.finish();
        assert!(rows.len() <= TRACE_MAX_ROWS && rows.len() > TRACE_MAX_ROWS / 2);
        assert!(rows.windows(2).all(|w| w[1].t_s > w[0].t_s));
        let (a, b) = (all.figures(), trace_figures(&rows));
        assert_eq!(a.samples, b.samples);
        assert!((a.lateral_max_m - b.lateral_max_m).abs() < 1e-15);
        assert!((a.lateral_rms_m - b.lateral_rms_m).abs() < 1e-12);
        // Through the file and back: the same figures.
        let back = parse_trace(&trace_csv(&rows)).unwrap();
        assert_eq!(back.len(), rows.len());
        let c = trace_figures(&back);
        assert_eq!(c.samples, a.samples);
        assert!((c.orientation_rms_rad - a.orientation_rms_rad).abs() < 1e-12);
        assert_eq!(back[3].mode, Mode::Feed);
        assert!((back[3].valve_ma[0] - rows[3].valve_ma[0]).abs() < 1e-12);
        assert!(parse_trace("t_s\n1\n").is_err());
        assert!(is_trace_name("pile-12.csv") && !is_trace_name("../x.csv"));
        assert!(!is_trace_name("pile-.csv") && !is_trace_name("pile-1/2.csv"));
    }

    #[test]
    fn a_torn_tail_is_cut_before_appending_and_rotation_keeps_whole_lines() {
        let dir = std::env::temp_dir().join(format!("pilelog-unit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(FILE_NAME), "{\"torn").unwrap();
        let config = DaemonConfig::embedded_default().unwrap();
        let mut rec = StrokeRecorder::new(&config);
        let record = rec.record(
            &Stroke {
                start_us: 1,
                start_s_m: 2.0,
                start_d_m: 3.0,
                fed: TrackingMetrics::new(),
                pending: TrackingMetrics::new(),
                feed_end_d_m: Some(4.0),
                refused_d_m: None,
                last_us: 5,
                last_orientation_rad: f64::NAN,
                faults: crate::core::fault::FaultSet::EMPTY,
                trace: TraceBuffer::default(),
            },
            crate::core::fault::FaultSet::EMPTY,
            "test".into(),
        );
        assert!(rec.finish().is_none());
        let mut w = PileLogWriter::new(dir.clone(), 4096, 2);
        for _ in 0..40 {
            w.append(&record).unwrap();
        }
        let (records, bad) = read_dir(&dir).unwrap();
        assert_eq!(bad, 0);
        assert!(records.len() < 40 && records.len() > 5, "{}", records.len());
        assert!(records.iter().all(|r| *r == record));
        assert!(!rotated(&dir, 3).exists());
        assert!(std::fs::metadata(dir.join(FILE_NAME)).unwrap().len() <= 4096);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
