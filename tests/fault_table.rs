//! The DBC's ActiveFault value table (what a technician's cantools shows) is the supervisor's
//! fault catalogue, code for code and name for name.

use sheetpiler::can::spec::daemon_status::ACTIVE_FAULT;
use sheetpiler::core::fault::Fault;

#[test]
fn the_dbc_value_table_of_active_fault_is_the_fault_catalogue() {
    let mut expected: Vec<(i64, &str)> = vec![(0, "none")];
    expected.extend(
        Fault::ALL
            .iter()
            .map(|info| (i64::from(info.code), info.name)),
    );
    let mut in_dbc: Vec<(i64, &str)> = ACTIVE_FAULT.values.to_vec();
    in_dbc.sort_unstable();
    expected.sort_unstable();
    assert_eq!(in_dbc, expected);
}
