//! Generates the CAN codec from the DBC (filled in by issue 3).
fn main() {
    println!("cargo::rerun-if-changed=dbc/sheetpiler.dbc");
}
