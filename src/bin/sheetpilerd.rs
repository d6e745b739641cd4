//! sheetpilerd: the operator-assist daemon for excavator-mounted sheet-pile drivers.
//!
//! Argument parsing and logging set-up only; everything else is in `sheetpiler::daemon`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
#[cfg(feature = "sim")]
use sheetpiler::daemon::matrix::{self, Law, MatrixOptions, ScenarioFlags};
#[cfg(feature = "sim")]
use sheetpiler::daemon::simulate::SimulateOptions;
use sheetpiler::daemon::{self, exit, runtime::RunOptions};
#[cfg(feature = "sim")]
use sheetpiler::plant::variants::{SoilPreset, StrokeStart};

#[derive(Parser)]
#[command(
    version,
    about = "Operator-assist controller for excavator-mounted sheet-pile drivers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the daemon on a SocketCAN interface (the systemd service).
    Run {
        /// Configuration file (TOML); the embedded default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Override `bus.interface`, e.g. `can0` or `vcan0`.
        #[arg(long)]
        interface: Option<String>,
        /// Test hook: stall the control cycle after this many seconds (watchdog tests).
        #[arg(long, hide = true)]
        stall_after_s: Option<f64>,
    },
    /// Validate a configuration file and exit (status 78 if it is invalid).
    CheckConfig {
        /// Configuration file (TOML); the embedded default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// A live terminal view of the bus (never sends): mode, why the feed is withheld,
    /// verticality, lateral deviation, valves, faults, message rates, bus load.
    #[cfg(feature = "monitor")]
    Monitor {
        /// A SocketCAN interface to watch, e.g. can0.
        #[arg(long, conflicts_with = "log", required_unless_present = "log")]
        interface: Option<String>,
        /// A candump -L log to play back instead.
        #[arg(long)]
        log: Option<PathBuf>,
        /// Playback speed of --log (1 = real time).
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// Configuration file (addresses, bounds); the embedded default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// List the pile log (one record per stroke: depth, tracking figures, faults).
    Piles {
        /// The pile log directory; else the config's `pile_log.dir`, else $STATE_DIRECTORY.
        #[arg(long)]
        dir: Option<PathBuf>,
        /// Configuration file whose `pile_log.dir` to read.
        #[arg(long)]
        config: Option<PathBuf>,
        /// CSV instead of a table.
        #[arg(long)]
        csv: bool,
        /// Only strokes started at or after this time: Unix seconds or UTC
        /// YYYY-MM-DD[THH:MM[:SS]][Z].
        #[arg(long)]
        since: Option<String>,
        /// Test hook: append synthetic records to --dir until killed (crash test).
        #[arg(long, hide = true)]
        append_forever: bool,
    },
    /// The tracking figures of a recorded stroke (sheetpiler_core::metrics): the daemon's
    /// measured ones from a candump -L log, the true ones from the plant's trace of the run.
    Metrics {
        /// The candump -L log (lock-step: SimSync frames mark the cycles).
        #[arg(long)]
        log: PathBuf,
        /// The plant's trace CSV of the same run (true state).
        #[arg(long)]
        trace: Option<PathBuf>,
        /// Configuration file (θd, cycle period, addresses); the embedded default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Run the daemon's node on a recorded candump -L log (its timestamps, or its SimSync
    /// frames, as the clock) and report where its valve commands differ from the logged ones.
    Replay {
        /// The candump -L log.
        log: PathBuf,
        /// Configuration file (TOML); the embedded default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// The tracking plot (SVG) of a recorded stroke from its pile-log trace: phases, lateral
    /// deviation during the feed, orientation error, bounds, valve currents, depth.
    #[cfg(feature = "sim")]
    Plot {
        /// The pile record's id (`sheetpilerd piles` lists them).
        #[arg(long)]
        pile: u64,
        /// The pile log directory; else the config's `pile_log.dir`, else $STATE_DIRECTORY.
        #[arg(long)]
        state_dir: Option<PathBuf>,
        /// Configuration file whose `pile_log.dir` to read.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Output SVG (default pile-ID.svg).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Run the daemon against the in-process plant model: engage, align, feed a 2 m stroke at
    /// 3 m/min, release; print a tracking summary and write the trace and an SVG plot.
    #[cfg(feature = "sim")]
    Simulate(SimulateArgs),
    /// Commissioning: identify the machine and write the calibration overlay the daemon
    /// loads on top of its configuration.
    Calibrate {
        #[command(subcommand)]
        step: CalibrateStep,
    },
    /// The robustness matrix: N seeded plant variants (or N seeds of the nominal stroke) for
    /// each law, on all cores; prints percentiles, pass rates and the worst cases with the
    /// flags that rerun each, writes matrix.csv and matrix.svg (CDFs per law).
    #[cfg(feature = "sim")]
    Matrix(MatrixArgs),
}

/// A valve channel by name.
#[derive(Clone, Copy, clap::ValueEnum)]
enum ValveName {
    Boom,
    Arm,
    Tilt,
}

impl ValveName {
    const fn channel(self) -> usize {
        match self {
            Self::Boom => 0,
            Self::Arm => 1,
            Self::Tilt => 2,
        }
    }
}

/// Where a commissioning step runs (`calibrate valves`, `calibrate linkage`): the live bus, or
/// with `--plant` the in-process plant model.
#[derive(clap::Args)]
struct Target {
    /// Run on the in-process plant model instead of the bus.
    #[cfg(feature = "sim")]
    #[arg(long)]
    plant: bool,
    /// SocketCAN interface (live); else the configuration's `bus.interface`.
    #[arg(long)]
    interface: Option<String>,
    /// `--plant`: commission this plant variant (the matrix's seeds: valves, pins and masses
    /// that differ from the configuration); the twin plant when omitted.
    #[cfg(feature = "sim")]
    #[arg(long, requires = "plant")]
    variant_seed: Option<u64>,
    /// `--plant`: sensor noise seed.
    #[cfg(feature = "sim")]
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

#[derive(Subcommand)]
enum CalibrateStep {
    /// Each valve's start current (dead band) and speed gain, per direction, from current
    /// steps and the stroke sensors' speed. On the live bus (the daemon stopped): hold-to-run,
    /// each step only while enable is held, zero current at once when it is released, abort
    /// with zero current on any fault. With `--plant`, on the in-process plant model.
    Valves {
        #[command(flatten)]
        target: Target,
        /// Valves to identify (live), in this order whatever the order given.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "boom,arm,tilt"
        )]
        valves: Vec<ValveName>,
        /// Daemon configuration: the machine's identity and data-sheet start currents; the
        /// embedded default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Overlay file to write; else `[commissioning] overlay`, else calibration.toml in
        /// $STATE_DIRECTORY, else in the current directory.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the fits' report into this directory: valves-steps.csv (each moving
        /// step, the start current, the line), valves-flow.csv (the flow gains from the
        /// chamber pressures) and valves.svg (speed against current).
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// Each sensor's offset from one still reference posture whose true angles and lengths
    /// you have measured (total station, spirit level, tape). Nothing moves: hold enable
    /// while the sensors are averaged (2 s). Give the references of the sensors to zero.
    Sensors {
        /// Boom angle in the posture (its pin line, CCW from the horizontal), degrees.
        #[arg(long, allow_hyphen_values = true)]
        boom_deg: Option<f64>,
        /// Arm angle in the posture, degrees.
        #[arg(long, allow_hyphen_values = true)]
        arm_deg: Option<f64>,
        /// Pile axis angle in the posture (-90 plumb, toe down), degrees.
        #[arg(long, allow_hyphen_values = true)]
        piler_deg: Option<f64>,
        /// Boom cylinder pin-to-pin length in the posture, m.
        #[arg(long)]
        boom_length_m: Option<f64>,
        /// Arm cylinder pin-to-pin length, m.
        #[arg(long)]
        arm_length_m: Option<f64>,
        /// Tilt cylinder pin-to-pin length, m.
        #[arg(long)]
        tilt_length_m: Option<f64>,
        /// SocketCAN interface; else the configuration's `bus.interface`.
        #[arg(long)]
        interface: Option<String>,
        /// Daemon configuration (the sensors' signs, the machine's identity); the embedded
        /// default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Overlay file to write (its valve section is kept); else `[commissioning] overlay`,
        /// else calibration.toml in $STATE_DIRECTORY, else in the current directory.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Each joint's pin geometry from a slow sweep (20 mm/s of cylinder, some 15° of joint,
    /// out and back) recorded as inclinometer angle against stroke length, fitted by least
    /// squares; a fit whose residual or uncertainty is poor is refused and says which range
    /// to add. Hold-to-run as `valves`. Zero the sensors first (`calibrate sensors`): the
    /// fit takes their readings as true.
    Linkage {
        #[command(flatten)]
        target: Target,
        /// Joints to sweep, in this order whatever the order given.
        #[arg(
            long,
            value_enum,
            value_delimiter = ',',
            default_value = "boom,arm,tilt"
        )]
        joints: Vec<ValveName>,
        /// Daemon configuration (the drawing's pins, the machine's identity); the embedded
        /// default when omitted. Its overlay is applied first (zeroed sensors, start currents).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Overlay file to write (its other sections are kept); else `[commissioning]
        /// overlay`, else calibration.toml in $STATE_DIRECTORY, else in the current directory.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the fits' report into this directory: linkage-samples.csv (every
        /// sample, its residual) and linkage.svg (residuals against the joint angle).
        #[arg(long)]
        report: Option<PathBuf>,
    },
    /// The hanging pile's swing: once the pile hangs still, one short tilt pulse, then zero
    /// current while it swings; prints the swing's period and damping ratio and the loop
    /// gain (2*zeta*omega_n) below which a hanging pile can be aligned. Hold-to-run as
    /// `valves`. Run it after `calibrate valves` (the tilt's start current sets the pulse).
    /// Nothing is written to the overlay.
    Swing {
        #[command(flatten)]
        target: Target,
        /// Daemon configuration; the embedded default when omitted. Its overlay is applied.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Also write swing.csv (the pile's angle after the pulse) and swing.txt (the fit)
        /// into this directory.
        #[arg(long)]
        report: Option<PathBuf>,
    },
}

#[cfg(feature = "sim")]
#[derive(clap::Args)]
struct MatrixArgs {
    /// Daemon configuration (TOML); the embedded default when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Number of variants (or of noise seeds with --nominal).
    #[arg(long, default_value_t = 100)]
    variants: u64,
    /// First seed (seeds run from S to S + N − 1).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Laws to run (repeat or comma-separate): ours, pid, semiauto, manual, ours-true-db (ours
    /// with each valve's true start current: a perfect valve identification), ours-true-valves
    /// (its true rated flows too), ours-identified (ours with the start currents and flow
    /// gains the valve identification finds on the variant),
    /// ours-pressure (ours with the boom's and arm's pressure feedback on).
    #[arg(long, value_delimiter = ',', default_value = "ours")]
    law: Vec<Law>,
    /// The README's stroke on the twin plant, varying only the noise seed.
    #[arg(long)]
    nominal: bool,
    /// Output folder for matrix.csv and matrix.svg.
    #[arg(long, default_value = "results/matrix")]
    out: PathBuf,
    /// Worker threads (0 = all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Worst cases printed per law.
    #[arg(long, default_value_t = 5)]
    worst: usize,
    /// Coulomb seal friction on every cylinder of every variant, N (0 = none, as the
    /// configured plant): how the results depend on the model's damping.
    #[arg(long, default_value_t = 0.0)]
    cylinder_coulomb_n: f64,
}

#[cfg(feature = "sim")]
#[derive(clap::Args)]
struct SimulateArgs {
    /// Daemon configuration (TOML); the embedded default when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Plant configuration (TOML); the embedded default when omitted. Not with the scenario
    /// flags: a scenario draws its plant from the variant seed, and its valve driver speaks
    /// the daemon config's `bus.valve_driver_profile` and `bus.valve_integrity`.
    #[arg(long, conflicts_with_all = [
        "law", "variant_seed", "feed_rate_m_per_min", "theta_d_deg", "start", "stroke_m",
        "toe_embed_m", "soil", "boulder_depth_m", "boulder_factor", "cylinder_coulomb_n",
    ])]
    plant_config: Option<PathBuf>,
    /// Output folder for trace.csv, frames.log and tracking.svg.
    #[arg(long, default_value = "results/simulate")]
    out: PathBuf,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Run in real time (10 ms cycles on the wall clock) instead of lock-step as fast as
    /// possible; used for the systemd notification tests.
    #[arg(long)]
    realtime: bool,
    /// Test hook: stall the control cycle after this many seconds (watchdog tests).
    #[arg(long, hide = true)]
    stall_after_s: Option<f64>,
    /// Use the paper's PID-only law as a baseline (feed-forward off, fixed PID gains).
    #[arg(long)]
    no_feed_forward: bool,
    /// Scenario: the law (ours, pid, semiauto, manual, ours-true-db, ours-true-valves, ours-identified, ours-pressure); with any scenario flag the run uses
    /// the matrix's stroke operator (lever held until the stroke is done).
    #[arg(long)]
    law: Option<Law>,
    /// Scenario: draw the machine and ground from this plant-variant seed (the matrix's).
    #[arg(long)]
    variant_seed: Option<u64>,
    /// Scenario: feed rate, m/min (1–6).
    #[arg(long)]
    feed_rate_m_per_min: Option<f64>,
    /// Scenario: line angle θd, degrees.
    #[arg(long, allow_hyphen_values = true)]
    theta_d_deg: Option<f64>,
    /// Scenario: stroke start (A, A1 = A′, A2 = A″, B).
    #[arg(long)]
    start: Option<StrokeStart>,
    /// Scenario: stroke length, m.
    #[arg(long)]
    stroke_m: Option<f64>,
    /// Scenario: pile toe embedment at the start, m (negative: above the ground).
    #[arg(long, allow_hyphen_values = true)]
    toe_embed_m: Option<f64>,
    /// Scenario: soil preset (nominal, soft, stiff, layered, variant).
    #[arg(long)]
    soil: Option<SoilPreset>,
    /// Scenario: boulder (stiffness × factor over 0.3 m) with its top at this depth, m.
    #[arg(long)]
    boulder_depth_m: Option<f64>,
    /// Scenario: boulder stiffness factor (default 7.5).
    #[arg(long)]
    boulder_factor: Option<f64>,
    /// Scenario: Coulomb seal friction on every cylinder, N (the matrix's
    /// --cylinder-coulomb-n).
    #[arg(long)]
    cylinder_coulomb_n: Option<f64>,
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => {
            let _ = error.print();
            return ExitCode::from(if error.use_stderr() {
                exit::USAGE
            } else {
                exit::OK
            });
        }
    };
    // The matrix runs hundreds of daemons: their logs would drown the report.
    #[cfg(feature = "sim")]
    let quiet = matches!(cli.command, Command::Matrix(_));
    #[cfg(not(feature = "sim"))]
    let quiet = false;
    if !quiet {
        daemon::service::init_logging();
    }
    let result = match cli.command {
        Command::Run {
            config,
            interface,
            stall_after_s,
        } => daemon::load_config(config.as_deref())
            .map_err(daemon::DaemonError::from)
            .and_then(|mut config| {
                if let Some(interface) = interface {
                    config.bus.interface = interface;
                    config.validate()?;
                }
                let period_s = f64::from(config.cycle.period_ms) / 1000.0;
                let options = RunOptions {
                    max_cycles: None,
                    stall_after_cycles: stall_after_s.map(|s| cycles_for(s, period_s)),
                };
                daemon::run_socketcan(config, options)
            }),
        Command::CheckConfig { config } => daemon::load_config_and_overlay(config.as_deref())
            .map(|(_, overlay)| {
                println!("configuration OK");
                if let Some(applied) = overlay {
                    println!(
                        "calibration overlay {} (measured {}): {}",
                        applied.path.display(),
                        applied.created,
                        applied.summary()
                    );
                }
            })
            .map_err(daemon::DaemonError::from),
        #[cfg(feature = "sim")]
        Command::Calibrate {
            step:
                CalibrateStep::Valves {
                    target:
                        Target {
                            plant: true,
                            variant_seed,
                            seed,
                            ..
                        },
                    config,
                    out,
                    report,
                    ..
                },
        } => daemon::commission::calibrate_on_plant(&daemon::commission::CalibrateOptions {
            config,
            variant_seed,
            noise_seed: seed,
            out,
            report,
        })
        .map(|_| ()),
        Command::Calibrate {
            step:
                CalibrateStep::Valves {
                    target: Target { interface, .. },
                    config,
                    valves,
                    out,
                    report,
                },
        } => daemon::calibrate::calibrate_live(&daemon::calibrate::LiveOptions {
            config,
            interface,
            valves: valves.into_iter().map(ValveName::channel).collect(),
            out,
            report,
        })
        .map(|_| ()),
        #[cfg(feature = "sim")]
        Command::Calibrate {
            step:
                CalibrateStep::Linkage {
                    target:
                        Target {
                            plant: true,
                            variant_seed,
                            seed,
                            ..
                        },
                    config,
                    joints,
                    out,
                    report,
                },
        } => daemon::commission::linkage_on_plant(&daemon::commission::LinkagePlantOptions {
            config,
            joints: joints.into_iter().map(ValveName::channel).collect(),
            variant_seed,
            noise_seed: seed,
            out,
            report,
        })
        .map(|_| ()),
        Command::Calibrate {
            step:
                CalibrateStep::Linkage {
                    target: Target { interface, .. },
                    config,
                    joints,
                    out,
                    report,
                },
        } => daemon::calibrate::calibrate_linkage_live(&daemon::calibrate::LinkageOptions {
            config,
            interface,
            joints: joints.into_iter().map(ValveName::channel).collect(),
            out,
            report,
        })
        .map(|_| ()),
        #[cfg(feature = "sim")]
        Command::Calibrate {
            step:
                CalibrateStep::Swing {
                    target:
                        Target {
                            plant: true,
                            variant_seed,
                            seed,
                            ..
                        },
                    config,
                    report,
                },
        } => daemon::commission::calibrate_swing_on_plant(
            config.as_deref(),
            variant_seed,
            seed,
            report.as_deref(),
        )
        .map(|_| ()),
        Command::Calibrate {
            step:
                CalibrateStep::Swing {
                    target: Target { interface, .. },
                    config,
                    report,
                },
        } => daemon::calibrate::calibrate_swing_live(
            config.as_deref(),
            interface.as_deref(),
            report.as_deref(),
        )
        .map(|_| ()),
        Command::Calibrate {
            step:
                CalibrateStep::Sensors {
                    boom_deg,
                    arm_deg,
                    piler_deg,
                    boom_length_m,
                    arm_length_m,
                    tilt_length_m,
                    interface,
                    config,
                    out,
                },
        } => daemon::calibrate::calibrate_sensors_live(&daemon::calibrate::SensorOptions {
            config,
            interface,
            reference: daemon::calibrate::Reference {
                angle_deg: [boom_deg, arm_deg, piler_deg],
                length_m: [boom_length_m, arm_length_m, tilt_length_m],
            },
            out,
        })
        .map(|_| ()),
        #[cfg(feature = "monitor")]
        Command::Monitor {
            interface,
            log,
            speed,
            config,
        } => {
            use daemon::monitor_ui::{MonitorOptions, Source};
            let source = match (interface, log) {
                (Some(i), _) => Source::Interface(i),
                (None, Some(path)) => Source::Log { path, speed },
                (None, None) => Source::Interface("can0".into()),
            };
            daemon::monitor_ui::run(&MonitorOptions { source, config })
        }
        Command::Piles {
            dir,
            config,
            csv,
            since,
            append_forever,
        } => match (append_forever, dir) {
            (true, Some(dir)) => daemon::pilelog::append_forever(&dir, 8192).map_err(|e| {
                daemon::DaemonError::Output {
                    path: dir.display().to_string(),
                    message: e.to_string(),
                }
            }),
            (_, dir) => daemon::pilelog::list(&daemon::pilelog::PilesOptions {
                dir,
                config,
                csv,
                since,
            })
            .map(|_| ()),
        },
        Command::Metrics {
            log,
            trace,
            config,
            json,
        } => daemon::metrics_cmd::run(&daemon::metrics_cmd::MetricsOptions {
            log,
            trace,
            config,
            json,
        })
        .map(|_| ()),
        Command::Replay { log, config } => {
            daemon::replay::run(&daemon::replay::ReplayOptions { log, config }).map(|_| ())
        }
        #[cfg(feature = "sim")]
        Command::Plot {
            pile,
            state_dir,
            config,
            out,
        } => daemon::plot::run(&daemon::plot::PlotOptions {
            pile,
            state_dir,
            config,
            out,
        })
        .map(|_| ()),
        #[cfg(feature = "sim")]
        Command::Matrix(args) => matrix::run(&MatrixOptions {
            config: args.config,
            variants: args.variants,
            seed: args.seed,
            laws: args.law,
            out_dir: args.out,
            nominal: args.nominal,
            threads: args.threads,
            worst: args.worst,
            cylinder_coulomb_n: args.cylinder_coulomb_n,
        })
        .map(|_| ()),
        #[cfg(feature = "sim")]
        Command::Simulate(args) if args.law.is_some() || scenario(&args).any() => {
            let law = args.law.unwrap_or(if args.no_feed_forward {
                Law::Pid
            } else {
                Law::Ours
            });
            let case = matrix::Case {
                variant: scenario(&args).variant(),
                law,
                noise_seed: args.seed,
            };
            matrix::simulate_case(&case, args.config.as_deref(), &args.out).map(|_| ())
        }
        #[cfg(feature = "sim")]
        Command::Simulate(args) => daemon::simulate::run(&SimulateOptions {
            config: args.config,
            plant_config: args.plant_config,
            out_dir: args.out,
            seed: args.seed,
            realtime: args.realtime,
            stall_after_s: args.stall_after_s,
            feed_forward: !args.no_feed_forward,
            progress: true,
        })
        .map(|_| ()),
    };
    match result {
        Ok(()) => ExitCode::from(exit::OK),
        Err(error) => {
            tracing::error!("{error}");
            eprintln!("sheetpilerd: {error}");
            ExitCode::from(error.exit_code())
        }
    }
}

#[cfg(feature = "sim")]
fn scenario(args: &SimulateArgs) -> ScenarioFlags {
    ScenarioFlags {
        variant_seed: args.variant_seed,
        feed_rate_m_per_min: args.feed_rate_m_per_min,
        theta_d_deg: args.theta_d_deg,
        start: args.start,
        stroke_m: args.stroke_m,
        toe_embed_m: args.toe_embed_m,
        soil: args.soil,
        boulder_depth_m: args.boulder_depth_m,
        boulder_factor: args.boulder_factor,
        cylinder_coulomb_n: args.cylinder_coulomb_n,
    }
}

fn cycles_for(seconds: f64, period_s: f64) -> u64 {
    let n = (seconds / period_s).round();
    // Bounded to a day of cycles before the cast, so nothing is truncated.
    #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
    if n.is_finite() && n > 0.0 {
        n.min(8.64e6) as u64
    } else {
        0
    }
}
