//! Generates the CAN codec from `dbc/sheetpiler.dbc`, the single source of the bus contract.
//!
//! dbc-codegen writes one struct per message with typed signal accessors; the hand-written
//! layer in `src/can/` adds only what the generator lacks (J1939 source-address matching,
//! rounding to the nearest raw step, rolling counters and checksums).

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dbc_path = "dbc/sheetpiler.dbc";
    println!("cargo::rerun-if-changed={dbc_path}");
    let dbc = std::fs::read_to_string(dbc_path)?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?).join("messages.rs");
    dbc_codegen::Config::builder()
        .dbc_name("sheetpiler.dbc")
        .dbc_content(&dbc)
        .impl_debug(dbc_codegen::FeatureConfig::Always)
        .impl_error(dbc_codegen::FeatureConfig::Always)
        .padding_bit_value(true)
        .build()
        .write_to_file(out)?;
    Ok(())
}
