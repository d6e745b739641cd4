//! sheetpilerd: the operator-assist daemon for excavator-mounted sheet-pile drivers.
//!
//! Argument parsing and logging set-up only; everything else is in `sheetpiler::daemon`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
#[cfg(feature = "sim")]
use sheetpiler::daemon::simulate::SimulateOptions;
use sheetpiler::daemon::{self, exit, runtime::RunOptions};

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
    /// Run the daemon's node on a recorded candump -L log (its timestamps, or its SimSync
    /// frames, as the clock) and report where its valve commands differ from the logged ones.
    Replay {
        /// The candump -L log.
        log: PathBuf,
        /// Configuration file (TOML); the embedded default when omitted.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Run the daemon against the in-process plant model: engage, align, feed a 2 m stroke at
    /// 3 m/min, release; print a tracking summary and write the trace and an SVG plot.
    #[cfg(feature = "sim")]
    Simulate(SimulateArgs),
}

#[cfg(feature = "sim")]
#[derive(clap::Args)]
struct SimulateArgs {
    /// Daemon configuration (TOML); the embedded default when omitted.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Plant configuration (TOML); the embedded default when omitted.
    #[arg(long)]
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
    /// Use the paper's PID-only law (feed-forward off) as a baseline.
    #[arg(long)]
    no_feed_forward: bool,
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
    daemon::service::init_logging();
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
        Command::CheckConfig { config } => daemon::load_config(config.as_deref())
            .map(|_| {
                println!("configuration OK");
            })
            .map_err(daemon::DaemonError::from),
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
        Command::Replay { log, config } => {
            daemon::replay::run(&daemon::replay::ReplayOptions { log, config }).map(|_| ())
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
