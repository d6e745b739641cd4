//! sheetpiler-plant: the hydraulic plant model on a CAN interface (placeholder until issue 4 lands).
fn main() {}
