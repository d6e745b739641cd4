//! Prints the worst-case bus load of the DBC's message set at the DBC's bitrate.
//!
//! `cargo run --example bus_load [BITRATE_BIT_PER_S]`

use sheetpiler::can::{bus_load, spec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let bitrate = match std::env::args().nth(1) {
        Some(arg) => arg.parse::<u32>()?,
        None => spec::BITRATE_BIT_PER_S,
    };
    if bitrate == 0 {
        return Err("bitrate must be positive".into());
    }
    print!("{}", bus_load::report(bitrate));
    Ok(())
}
