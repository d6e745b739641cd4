//! The bare echo of the latency measurement (vcan scenario `17-latency`): answers each
//! SimSync with a zero ValveCmd and does nothing else.
//!
//! It goes through the same path as the daemon's answer (this crate's SocketCAN adapter,
//! the tokio reactor, the generated codec with its counter and checksum), but runs no node,
//! supervisor or control law. SimSync → ValveCmd of the daemon minus that of this echo, in
//! the same boot, is what the daemon's cycle adds to the bus and the kernel.
//!
//! Usage: `vcan_echo INTERFACE` (runs until SIGINT or SIGTERM; prints how many it answered).

use std::process::ExitCode;

use sheetpiler_bus::Bus;
use sheetpiler_bus::socketcan::{IdFilter, SocketCanBus};
use sheetpiler_can::codec::{self, Message};
use sheetpiler_can::values::{SimSync, ValveCommand};
use sheetpiler_can::{Addresses, IntegrityProfile};

/// The kernel receive buffer: as the daemon's default (a burst while it is descheduled).
const RX_BUFFER_BYTES: usize = 1 << 20;

fn main() -> ExitCode {
    let Some(interface) = std::env::args().nth(1) else {
        eprintln!("usage: vcan_echo INTERFACE");
        return ExitCode::from(64);
    };
    let runtime = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(runtime) => runtime,
        Err(error) => {
            eprintln!("vcan_echo: cannot start the runtime: {error}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(echo(&interface)) {
        Ok(answered) => {
            println!("vcan_echo: answered {answered} SimSync frames");
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("vcan_echo: {error}");
            ExitCode::FAILURE
        }
    }
}

/// Answers every SimSync on `interface` until SIGINT/SIGTERM; returns how many it answered.
async fn echo(interface: &str) -> Result<u64, String> {
    let addrs = Addresses::default();
    let sync_id = Message::SimSync(SimSync {
        cycle_index: 0,
        sim_time_ms: 0,
    })
    .id(&addrs);
    let mut bus = SocketCanBus::open(interface, &[IdFilter::exact(sync_id)], RX_BUFFER_BYTES)
        .map_err(|e| e.to_string())?;
    let mut term = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())
        .map_err(|e| e.to_string())?;
    // The default integrity profile (crc8), as the suite's plant and daemon run.
    let modulus = IntegrityProfile::default().counter_modulus();
    let mut counter = 0_u8;
    let mut answered = 0_u64;
    loop {
        let frame = tokio::select! {
            received = bus.recv() => received.map_err(|e| e.to_string())?,
            _ = tokio::signal::ctrl_c() => return Ok(answered),
            _ = term.recv() => return Ok(answered),
        };
        if frame.id != sync_id {
            continue;
        }
        let command = Message::ValveCommand(ValveCommand {
            current_ma: [0.0; 3],
            enabled: [false; 3],
            counter,
        });
        let reply = codec::encode(&command, &addrs).map_err(|e| e.to_string())?;
        bus.send(&reply).await.map_err(|e| e.to_string())?;
        counter = (counter + 1) % modulus;
        answered += 1;
    }
}
