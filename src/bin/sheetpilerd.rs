//! sheetpilerd: the operator-assist daemon (placeholder until issue 5 lands).
fn main() {}
