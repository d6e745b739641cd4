//! Black-box tests of the configuration: every invalid value is refused with a message
//! naming its key, and the daemon exits with status 78 (EX_CONFIG).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::process::Command;

use sheetpiler::daemon::config::{DEFAULT_CONFIG_TOML, DaemonConfig};

/// Sets `path` (dotted) in a TOML document to `value`.
fn with(path: &str, value: toml::Value) -> String {
    let mut doc: toml::Table = toml::from_str(DEFAULT_CONFIG_TOML).unwrap();
    let mut keys: Vec<&str> = path.split('.').collect();
    let last = keys.pop().unwrap();
    let mut table = &mut doc;
    for k in keys {
        table = table
            .get_mut(k)
            .and_then(toml::Value::as_table_mut)
            .unwrap_or_else(|| panic!("no table {k} in {path}"));
    }
    table.insert(last.to_owned(), value);
    toml::to_string(&doc).unwrap()
}

fn without(path: &str) -> String {
    let mut doc: toml::Table = toml::from_str(DEFAULT_CONFIG_TOML).unwrap();
    let mut keys: Vec<&str> = path.split('.').collect();
    let last = keys.pop().unwrap();
    let mut table = &mut doc;
    for k in keys {
        table = table
            .get_mut(k)
            .and_then(toml::Value::as_table_mut)
            .unwrap();
    }
    assert!(table.remove(last).is_some(), "{path} not in the default");
    toml::to_string(&doc).unwrap()
}

/// (what is changed, the document, a word the message must contain)
fn invalid_cases() -> Vec<(String, String, String)> {
    use toml::Value::{Float, Integer, String as S};
    let mut cases: Vec<(String, String, String)> = [
        ("bus.interface", S(String::new()), "bus.interface"),
        ("bus.interface", S("can0/../x".into()), "bus.interface"),
        (
            "bus.bitrate_bit_per_s",
            Integer(250_000),
            "bus.bitrate_bit_per_s",
        ),
        ("bus.rx_buffer_bytes", Integer(10), "bus.rx_buffer_bytes"),
        ("cycle.period_ms", Integer(0), "cycle.period_ms"),
        (
            "cycle.overrun_threshold_ms",
            Integer(50),
            "cycle.overrun_threshold_ms",
        ),
        ("cycle.rt_priority", Integer(120), "cycle.rt_priority"),
        (
            "commissioning.supply_bar",
            Float(20.0),
            "commissioning.supply_bar",
        ),
        (
            "commissioning.tank_bar",
            Float(f64::NAN),
            "commissioning.tank_bar",
        ),
        (
            "commissioning.hose_volume_l",
            Float(-1.0),
            "commissioning.hose_volume_l",
        ),
        (
            "controller.valves.arm.q_nom_retract_l_per_min",
            Float(0.0),
            "controller.valves.arm.q_nom_retract_l_per_min",
        ),
        (
            "controller.valves.tilt.dither_fraction",
            Float(0.06),
            "controller.valves.tilt.dither_fraction",
        ),
        (
            "controller.valves.boom.dither_fraction",
            Float(-0.01),
            "controller.valves.boom.dither_fraction",
        ),
        ("cycle.trigger", S("sometimes".into()), "trigger"),
        (
            "bus.valve_integrity",
            S("spn4207".into()),
            "valve_integrity",
        ),
        (
            "bus.valve_driver_profile",
            S("axiomatic".into()),
            "valve_driver_profile",
        ),
        (
            "operator.line_angle_deg",
            Float(45.0),
            "operator.line_angle_deg",
        ),
        (
            "operator.line_angle_deg",
            Float(f64::NAN),
            "operator.line_angle_deg",
        ),
        (
            "calibration.boom_incl.sign",
            Float(2.0),
            "calibration.boom_incl.sign",
        ),
        (
            "calibration.arm_stroke.offset",
            Float(1000.0),
            "calibration.arm_stroke.offset",
        ),
        ("addresses.arm_incl", Integer(0x90), "addresses"),
        ("controller.linkage.l1_m", Float(-1.0), "l1_m"),
        (
            "controller.joints.boom.phi_max_deg",
            Float(200.0),
            "phi_max_deg",
        ),
        ("controller.valves.arm.limit_ma", Float(5000.0), "limit_ma"),
        ("controller.pid.angular.boom.u_max", Float(2.0), "u_max"),
        (
            "controller.feed.d_dot_max_m_per_s",
            Float(f64::INFINITY),
            "d_dot_max_m_per_s",
        ),
        (
            "supervisor.sensor_timeout_periods",
            Integer(0),
            "sensor_timeout_periods",
        ),
        (
            "supervisor.plausibility_tolerance_rad",
            Float(-0.1),
            "plausibility_tolerance_rad",
        ),
        ("bus.no_such_key", Integer(1), "no_such_key"),
    ]
    .into_iter()
    .map(|(k, v, word)| (format!("{k} = {v}"), with(k, v), word.to_owned()))
    .collect();
    cases.push((
        "missing bus.valve_integrity".into(),
        without("bus.valve_integrity"),
        "valve_integrity".into(),
    ));
    cases.push((
        "missing bus.valve_driver_profile".into(),
        without("bus.valve_driver_profile"),
        "valve_driver_profile".into(),
    ));
    cases.push((
        "missing cycle.period_ms".into(),
        without("cycle.period_ms"),
        "period_ms".into(),
    ));
    cases.push((
        "not TOML".into(),
        "[bus\ninterface = ".into(),
        "TOML".into(),
    ));
    cases
}

#[test]
fn the_shipped_default_is_valid_and_is_the_embedded_default() {
    let from_file = DaemonConfig::load(std::path::Path::new("config/sheetpilerd.toml")).unwrap();
    let embedded = DaemonConfig::embedded_default().unwrap();
    assert_eq!(
        toml::to_string(&from_file).unwrap(),
        toml::to_string(&embedded).unwrap()
    );
}

#[test]
fn every_invalid_value_is_refused_naming_its_key() {
    for (what, doc, word) in invalid_cases() {
        let err = DaemonConfig::from_toml(&doc).expect_err(&what).to_string();
        assert!(
            err.contains(&word) || (word == "TOML" && err.contains("config")),
            "{what}: message `{err}` does not name `{word}`"
        );
    }
}

#[test]
fn the_binary_exits_78_on_every_invalid_config_and_says_why() {
    let dir = std::env::temp_dir().join(format!("sheetpiler-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (what, doc, word)) in invalid_cases().into_iter().enumerate() {
        let path = dir.join(format!("bad-{i}.toml"));
        std::fs::write(&path, doc).unwrap();
        for sub in ["check-config", "run"] {
            let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
                .args([sub, "--config"])
                .arg(&path)
                .env("RUST_LOG", "off")
                .output()
                .unwrap();
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert_eq!(
                out.status.code(),
                Some(78),
                "{sub} with {what}: status {:?}, stderr {stderr}",
                out.status
            );
            assert!(
                stderr.contains(&word) || word == "TOML",
                "{sub} with {what}: stderr `{stderr}` does not name `{word}`"
            );
        }
    }
    let missing = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["check-config", "--config", "/nonexistent/sheetpilerd.toml"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(78));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn check_config_accepts_the_default() {
    let out = Command::new(env!("CARGO_BIN_EXE_sheetpilerd"))
        .args(["check-config", "--config", "config/sheetpilerd.toml"])
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn rust_defaults_the_shipped_toml_and_the_dbc_agree_on_timing() {
    use sheetpiler::core::supervisor::SupervisorConfig;
    let shipped = DaemonConfig::embedded_default().unwrap();
    assert_eq!(
        shipped.supervisor,
        SupervisorConfig::default(),
        "config/sheetpilerd.toml [supervisor] and SupervisorConfig::default() disagree"
    );
    // The default passed the DBC check in embedded_default(); a period other than the DBC's
    // cycle time, or a timeout looser than its SpRxTimeoutMs, is refused naming the key.
    for (path, value) in [
        ("supervisor.valve_status_period_ms", 100),
        ("supervisor.inclinometer_period_ms", 20),
        ("supervisor.sensor_timeout_periods", 4),
        ("supervisor.joystick_timeout_periods", 4),
    ] {
        let e = DaemonConfig::from_toml(&with(path, toml::Value::Integer(value))).unwrap_err();
        let key = if path.ends_with("timeout_periods") {
            "supervisor."
        } else {
            path
        };
        assert!(e.to_string().contains(key), "{path} = {value}: {e}");
    }
    // Tightening is allowed.
    DaemonConfig::from_toml(&with(
        "supervisor.sensor_timeout_periods",
        toml::Value::Integer(2),
    ))
    .unwrap();
}

#[test]
fn the_shipped_j1939_section_is_the_default_and_may_be_left_out() {
    use sheetpiler::daemon::config::J1939Config;
    let shipped = DaemonConfig::embedded_default().unwrap();
    assert_eq!(
        shipped.j1939,
        J1939Config::default(),
        "config/sheetpilerd.toml [j1939] and J1939Config::default() disagree"
    );
    let without: String = sheetpiler::daemon::config::DEFAULT_CONFIG_TOML
        .split("\n[j1939]")
        .next()
        .unwrap()
        .to_owned();
    let c = DaemonConfig::from_toml(&without).unwrap();
    assert_eq!(c.j1939, J1939Config::default());
    // A field beyond its NAME width is refused naming the key.
    let wide = format!(
        "{without}\n[j1939]\nname = {{ identity_number = 2097152, manufacturer_code = 0, ecu_instance = 0, function_instance = 0, function = 130, vehicle_system = 0, vehicle_system_instance = 0, industry_group = 3, arbitrary_address_capable = false }}\n"
    );
    let e = DaemonConfig::from_toml(&wide).unwrap_err().to_string();
    assert!(e.contains("j1939.name"), "{e}");
}

#[test]
fn a_joystick_product_may_declare_its_slower_period_within_the_dbcs_bound() {
    // BJM1 every 50 ms (a common product): accepted with 3 timeout periods (150 ms, the
    // DBC's SpRxTimeoutMaxMs), refused beyond either bound, naming the key and the bound.
    let mut doc: toml::Table = toml::from_str(DEFAULT_CONFIG_TOML).unwrap();
    let sup = doc.get_mut("supervisor").unwrap().as_table_mut().unwrap();
    sup.insert("joystick_period_ms".into(), toml::Value::Integer(50));
    let ok = toml::to_string(&doc).unwrap();
    let c = DaemonConfig::from_toml(&ok).unwrap();
    assert_eq!(c.supervisor.joystick_period_ms, 50);
    let spec = &sheetpiler::can::spec::joystick::MESSAGE;
    assert_eq!((spec.cycle_time_max_ms, spec.timeout_max_ms), (50, 150));
    for (key, value, says) in [
        ("joystick_period_ms", 60, "supervisor.joystick_period_ms"),
        ("joystick_timeout_periods", 4, "SpRxTimeoutMaxMs of 150 ms"),
    ] {
        let mut d = doc.clone();
        let sup = d.get_mut("supervisor").unwrap().as_table_mut().unwrap();
        sup.insert(key.into(), toml::Value::Integer(value));
        let e = DaemonConfig::from_toml(&toml::to_string(&d).unwrap())
            .unwrap_err()
            .to_string();
        assert!(e.contains(says), "{key} = {value}: {e}");
    }
    // The sensors have no slower products in the contract: their periods stay the DBC's.
    let e = DaemonConfig::from_toml(&with(
        "supervisor.inclinometer_period_ms",
        toml::Value::Integer(20),
    ))
    .unwrap_err();
    assert!(e.to_string().contains("inclinometer_period_ms"), "{e}");
}

#[test]
fn the_shipped_peer_example_parses_and_a_bad_peer_name_is_refused() {
    // The commented [j1939.peers] example of config/sheetpilerd.toml, uncommented.
    let text: String = DEFAULT_CONFIG_TOML
        .lines()
        .map(|l| {
            if l == "# [j1939.peers]" || l.starts_with("# boom_incl = {") {
                l.trim_start_matches("# ").to_owned()
            } else {
                l.to_owned()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let config = DaemonConfig::from_toml(&text).unwrap();
    let name = config
        .j1939
        .peers
        .boom_incl
        .expect("the example lists boom_incl");
    assert_eq!(
        (name.identity_number, name.arbitrary_address_capable),
        (4242, true)
    );
    assert_eq!(config.j1939.peers.joystick, None);
    // An identity number beyond its 21 bits names the key.
    let bad = text.replace("identity_number = 4242", "identity_number = 4194304");
    let e = DaemonConfig::from_toml(&bad).unwrap_err().to_string();
    assert!(e.contains("j1939.peers.boom_incl"), "{e}");
}
