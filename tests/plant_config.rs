//! The shipped `config/plant.toml` is the documented default and every key carries a comment.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use sheetpiler::plant::params::PlantParams;

const TEXT: &str = include_str!("../config/plant.toml");

#[test]
fn config_file_parses_to_the_default() {
    let p: PlantParams = toml::from_str(TEXT).unwrap();
    assert_eq!(p, PlantParams::default());
    p.validate().unwrap();
}

#[test]
fn every_key_has_a_comment() {
    let mut prev_comment = false;
    let mut prev_key = false;
    for line in TEXT.lines().map(str::trim) {
        if line.starts_with('#') {
            prev_comment = true;
            prev_key = false;
        } else if line.contains('=') {
            // A key is commented directly above, or belongs to a group of keys under one comment.
            assert!(prev_comment || prev_key, "no comment above `{line}`");
            prev_key = true;
            prev_comment = false;
        } else {
            prev_comment = false;
            prev_key = false;
        }
    }
}
