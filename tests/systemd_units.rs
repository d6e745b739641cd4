//! Black-box checks of the deployment files under `systemd/`: the install script, the
//! generated units (`systemd-analyze verify`, `systemd-analyze security` exposure at most
//! 2.0, `systemctl --root enable` linking each instance to its interface's device) and the
//! systemd-networkd files (every key one that systemd-networkd knows, and the project's
//! bus settings).
//!
//! These tests need systemd's tools (Debian package `systemd`, which on Debian 13 and later
//! no longer ships systemd-networkd: add the package `systemd-networkd` there). Without them
//! the tests fail and say what to install; set `SHEETPILER_SKIP_SYSTEMD=1` to skip them on
//! a machine that cannot have systemd.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The unit templates install.sh generates.
const TEMPLATES: [&str; 2] = ["sheetpilerd@.service", "sheetpiler-plant@.service"];

/// The instances the deployment documentation tells people to enable.
const INSTANCES: [&str; 3] = [
    "sheetpilerd@can0.service",
    "sheetpilerd@vcan0.service",
    "sheetpiler-plant@vcan0.service",
];

/// The exposure ceiling the issue sets for the daemon's unit.
const MAX_EXPOSURE: f64 = 2.0;

fn repo_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh, empty scratch directory for one test, removed when the test ends. It lives in
/// the system's temporary directory rather than under target/: its path goes into generated
/// unit files, and install.sh accepts only plain characters there, which the path of a
/// checkout need not have.
struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir =
            std::env::temp_dir().join(format!("sheetpiler-units-{}-{name}", std::process::id()));
        if dir.exists() {
            fs::remove_dir_all(&dir).unwrap();
        }
        fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn find_in_path(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(program))
        .find(|candidate| candidate.is_file())
}

/// A tool the test needs: its path, or `None` when it is missing and
/// `SHEETPILER_SKIP_SYSTEMD=1` asks to skip. A missing tool without that request fails the
/// test and says what to install.
fn required_tool(
    tool: &str,
    found: Option<PathBuf>,
    packages: &str,
    test: &str,
) -> Option<PathBuf> {
    if found.is_some() {
        return found;
    }
    if std::env::var("SHEETPILER_SKIP_SYSTEMD").as_deref() == Ok("1") {
        eprintln!("SKIPPED: {test}: {tool} is not installed (SHEETPILER_SKIP_SYSTEMD=1)");
        return None;
    }
    panic!(
        "{tool} is not installed: install it with `apt-get install -y {packages}`, \
         or set SHEETPILER_SKIP_SYSTEMD=1 to skip {test}"
    );
}

fn systemd_analyze(test: &str) -> Option<PathBuf> {
    required_tool(
        "systemd-analyze",
        find_in_path("systemd-analyze"),
        "systemd",
        test,
    )
}

fn systemctl(test: &str) -> Option<PathBuf> {
    required_tool("systemctl", find_in_path("systemctl"), "systemd", test)
}

/// Debian 13 and later ship systemd-networkd in a package of its own.
fn systemd_networkd(test: &str) -> Option<PathBuf> {
    let found = [
        "/usr/lib/systemd/systemd-networkd",
        "/lib/systemd/systemd-networkd",
    ]
    .iter()
    .map(PathBuf::from)
    .find(|path| path.is_file());
    required_tool(
        "systemd-networkd",
        found,
        "systemd (and systemd-networkd on Debian 13+)",
        test,
    )
}

/// Placeholder default configurations: these tests check the deployment files, not the
/// configuration contents (the daemon's own tests do that), and install.sh needs both files.
fn stub_config_dir(scratch: &Path) -> PathBuf {
    let dir = scratch.join("config-src");
    fs::create_dir_all(&dir).unwrap();
    fs::write(dir.join("sheetpilerd.toml"), "# daemon default\n").unwrap();
    fs::write(dir.join("plant.toml"), "# plant default\n").unwrap();
    dir
}

/// The directory holding the test build of both binaries.
fn built_bin_dir() -> PathBuf {
    let daemon = PathBuf::from(env!("CARGO_BIN_EXE_sheetpilerd"));
    let plant = PathBuf::from(env!("CARGO_BIN_EXE_sheetpiler-plant"));
    let dir = daemon.parent().unwrap().to_path_buf();
    assert_eq!(
        plant.parent(),
        Some(dir.as_path()),
        "binaries built into different directories"
    );
    dir
}

/// Runs install.sh with exactly the given settings (any of the caller's own DESTDIR,
/// PREFIX, ... are removed first) and prebuilt binaries.
fn run_install(settings: &[(&str, &Path)], config_dir: &Path, extra_args: &[&str]) -> Output {
    let mut command = Command::new("sh");
    command
        .arg(repo_dir().join("systemd/install.sh"))
        .arg("--bin-dir")
        .arg(built_bin_dir())
        .arg("--config-dir")
        .arg(config_dir)
        .args(extra_args);
    for var in [
        "DESTDIR",
        "PREFIX",
        "BINDIR",
        "SYSCONFDIR",
        "UNITDIR",
        "NETWORKDIR",
        "BIN_DIR",
    ] {
        command.env_remove(var);
    }
    for (var, value) in settings {
        command.env(var, value);
    }
    command.output().unwrap()
}

fn assert_success(output: &Output, what: &str) {
    assert!(
        output.status.success(),
        "{what} failed with {}:\nstdout:\n{}\nstderr:\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Installs for real (no DESTDIR) into a scratch prefix, so the generated ExecStart= paths
/// exist, which `systemd-analyze verify` checks. Returns the unit directory.
fn install_into_scratch_prefix(scratch: &Path) -> PathBuf {
    let config = stub_config_dir(scratch);
    let prefix = scratch.join("usr");
    let sysconf = scratch.join("etc");
    let output = run_install(
        &[("PREFIX", &prefix), ("SYSCONFDIR", &sysconf)],
        &config,
        &["--bench"],
    );
    assert_success(&output, "install.sh");
    prefix.join("lib/systemd/system")
}

#[test]
fn every_unit_passes_systemd_analyze_verify_without_warnings() {
    let Some(analyze) = systemd_analyze("the systemd-analyze verify test") else {
        return;
    };
    let scratch = Scratch::new("systemd-verify");
    let unit_dir = install_into_scratch_prefix(&scratch);

    // The templates themselves and the instances that get enabled (an instance is loaded
    // from its template in the same directory, with %i filled in).
    for unit in TEMPLATES.iter().chain(INSTANCES.iter()) {
        let output = Command::new(&analyze)
            .arg("verify")
            .arg(unit_dir.join(unit))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            output.status.success(),
            "systemd-analyze verify {unit} failed with {}:\n{stderr}",
            output.status
        );
        // Unknown keys and bad values are only warnings (exit status 0): none is allowed.
        assert!(
            stderr.trim().is_empty(),
            "systemd-analyze verify {unit} warned:\n{stderr}"
        );
    }
}

/// The figure of the line `→ Overall exposure level for UNIT: 1.0 OK 🙂`.
fn overall_exposure(report: &str) -> Option<f64> {
    let line = report
        .lines()
        .find(|line| line.contains("Overall exposure level for"))?;
    let (_, figures) = line.rsplit_once(": ")?;
    figures.split_whitespace().next()?.parse().ok()
}

#[test]
fn exposure_line_is_parsed() {
    let report =
        "✓ UMask=   Files created ...\n\n→ Overall exposure level for a@b.service: 1.7 OK 🙂\n";
    assert_eq!(overall_exposure(report), Some(1.7));
    assert_eq!(overall_exposure("no summary here"), None);
}

#[test]
fn units_expose_at_most_2_0_to_systemd_analyze_security() {
    let Some(analyze) = systemd_analyze("the systemd-analyze security test") else {
        return;
    };
    let scratch = Scratch::new("systemd-security");
    let unit_dir = install_into_scratch_prefix(&scratch);

    for unit in ["sheetpilerd@can0.service", "sheetpiler-plant@vcan0.service"] {
        let output = Command::new(&analyze)
            .args(["security", "--offline=true", "--no-pager"])
            .arg(unit_dir.join(unit))
            .output()
            .unwrap();
        assert_success(&output, &format!("systemd-analyze security {unit}"));
        let report = String::from_utf8_lossy(&output.stdout);
        let exposure = overall_exposure(&report)
            .unwrap_or_else(|| panic!("no overall exposure level in the report:\n{report}"));
        eprintln!("{unit}: overall exposure {exposure}");
        assert!(
            exposure <= MAX_EXPOSURE,
            "{unit} has exposure {exposure}, above {MAX_EXPOSURE}:\n{report}"
        );
    }
}

/// `(section, key, value)` of every assignment in an INI-style systemd file.
fn assignments(text: &str) -> Vec<(String, String, String)> {
    let mut section = String::new();
    let mut out = Vec::new();
    for line in text.lines().map(str::trim) {
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = name.to_string();
            continue;
        }
        let (key, value) = line
            .split_once('=')
            .unwrap_or_else(|| panic!("not an assignment: {line:?}"));
        assert!(
            !section.is_empty(),
            "assignment before any section: {line:?}"
        );
        out.push((
            section.clone(),
            key.trim().to_string(),
            value.trim().to_string(),
        ));
    }
    out
}

fn value_of<'a>(
    assignments: &'a [(String, String, String)],
    section: &str,
    key: &str,
) -> Option<&'a str> {
    assignments
        .iter()
        .find(|(s, k, _)| s == section && k == key)
        .map(|(_, _, v)| v.as_str())
}

#[test]
fn networkd_files_use_only_keys_systemd_networkd_knows() {
    let Some(networkd) = systemd_networkd("the systemd-networkd key test") else {
        return;
    };
    // networkd's parser tables are gperf keyword lists of "Section.Key" strings, each
    // NUL-terminated in the binary: a key missing there is one networkd ignores.
    let binary = fs::read(networkd).unwrap();
    let knows = |section: &str, key: &str| {
        let needle = format!("\0{section}.{key}\0").into_bytes();
        binary
            .windows(needle.len())
            .any(|window| window == needle.as_slice())
    };
    assert!(
        knows("CAN", "BitRate"),
        "the key table was not found in systemd-networkd"
    );
    assert!(!knows("CAN", "NoSuchKey"), "the key check accepts anything");

    for file in ["80-can0.network", "80-vcan0.netdev", "80-vcan0.network"] {
        let text = fs::read_to_string(repo_dir().join("systemd").join(file)).unwrap();
        let found = assignments(&text);
        assert!(!found.is_empty(), "{file} sets nothing");
        for (section, key, _) in &found {
            assert!(
                knows(section, key),
                "{file}: systemd-networkd has no key {key} in [{section}]"
            );
        }
    }
}

#[test]
fn can0_runs_at_the_project_bitrate_with_bus_off_restart() {
    let text = fs::read_to_string(repo_dir().join("systemd/80-can0.network")).unwrap();
    let found = assignments(&text);
    assert_eq!(value_of(&found, "Match", "Name"), Some("can0"));
    // The project's bus runs at 500 kbit/s (J1939 framing, 29-bit identifiers).
    assert_eq!(value_of(&found, "CAN", "BitRate"), Some("500K"));
    // Bus-off restart is off when RestartSec is missing or 0.
    let restart =
        value_of(&found, "CAN", "RestartSec").expect("no bus-off restart (CAN.RestartSec)");
    assert!(
        restart
            .trim_end_matches(|c: char| c.is_ascii_alphabetic())
            .parse::<f64>()
            .unwrap()
            > 0.0,
        "bus-off restart disabled: RestartSec={restart}"
    );
}

#[test]
fn vcan0_netdev_creates_a_virtual_bus() {
    let text = fs::read_to_string(repo_dir().join("systemd/80-vcan0.netdev")).unwrap();
    let found = assignments(&text);
    assert_eq!(value_of(&found, "NetDev", "Name"), Some("vcan0"));
    assert_eq!(value_of(&found, "NetDev", "Kind"), Some("vcan"));
}

#[test]
fn install_stages_into_destdir_with_prefix_paths_in_the_units() {
    let scratch = Scratch::new("install-destdir");
    let config = stub_config_dir(&scratch);
    let stage = scratch.join("stage");
    let settings: [(&str, &Path); 2] = [("DESTDIR", &stage), ("PREFIX", Path::new("/usr"))];

    let output = run_install(&settings, &config, &[]);
    assert_success(&output, "install.sh into DESTDIR");
    for file in [
        "usr/bin/sheetpilerd",
        "usr/bin/sheetpiler-plant",
        "etc/sheetpiler/sheetpilerd.toml",
        "etc/sheetpiler/plant.toml",
        "usr/lib/systemd/system/sheetpilerd@.service",
        "usr/lib/systemd/system/sheetpiler-plant@.service",
        "usr/lib/systemd/network/80-can0.network",
    ] {
        assert!(stage.join(file).is_file(), "{file} not installed");
    }
    // The virtual bus is for benches only: not installed without --bench.
    assert!(
        !stage
            .join("usr/lib/systemd/network/80-vcan0.netdev")
            .exists()
    );

    // The units name the installed paths, never the staging directory.
    let unit =
        fs::read_to_string(stage.join("usr/lib/systemd/system/sheetpilerd@.service")).unwrap();
    assert!(
        unit.lines().any(|line| line
            == "ExecStart=/usr/bin/sheetpilerd run --config /etc/sheetpiler/sheetpilerd.toml --interface %i"),
        "unexpected ExecStart= in:\n{unit}"
    );
    assert!(
        !unit.contains(stage.to_str().unwrap()),
        "DESTDIR leaked into the unit"
    );
    assert!(
        !unit.contains("@BINDIR@") && !unit.contains("@SYSCONFDIR@"),
        "placeholder left in the unit"
    );
    let plant =
        fs::read_to_string(stage.join("usr/lib/systemd/system/sheetpiler-plant@.service")).unwrap();
    assert!(plant.contains(
        "ExecStart=/usr/bin/sheetpiler-plant --interface %i --config /etc/sheetpiler/plant.toml"
    ));

    // A configuration a person edited survives a reinstall; the new default lands beside it.
    let edited = stage.join("etc/sheetpiler/sheetpilerd.toml");
    fs::write(&edited, "# tuned on the machine\n").unwrap();
    let output = run_install(&settings, &config, &["--bench"]);
    assert_success(&output, "install.sh reinstall");
    assert_eq!(
        fs::read_to_string(&edited).unwrap(),
        "# tuned on the machine\n"
    );
    assert_eq!(
        fs::read_to_string(stage.join("etc/sheetpiler/sheetpilerd.toml.new")).unwrap(),
        "# daemon default\n"
    );
    // An unchanged one is simply rewritten, without a .new.
    assert!(!stage.join("etc/sheetpiler/plant.toml.new").exists());
    assert!(
        stage
            .join("usr/lib/systemd/network/80-vcan0.netdev")
            .is_file()
    );
    assert!(
        stage
            .join("usr/lib/systemd/network/80-vcan0.network")
            .is_file()
    );
}

#[test]
fn enabling_an_instance_starts_it_with_its_interface() {
    let Some(systemctl) = systemctl("the systemctl enable test") else {
        return;
    };
    let scratch = Scratch::new("systemctl-enable");
    let config = stub_config_dir(&scratch);
    let root = scratch.join("root");
    let output = run_install(&[("DESTDIR", &root)], &config, &["--bench"]);
    assert_success(&output, "install.sh");

    // `systemctl --root` enables offline, as on a machine: the template without an instance
    // means its DefaultInstance, the daemon on can0.
    let output = Command::new(systemctl)
        .arg("--root")
        .arg(&root)
        .args([
            "enable",
            "sheetpilerd@.service",
            "sheetpiler-plant@vcan0.service",
        ])
        .output()
        .unwrap();
    assert_success(&output, "systemctl --root enable");

    let wants = root.join("etc/systemd/system");
    for (device, instance, template) in [
        ("can0", "sheetpilerd@can0.service", "sheetpilerd@.service"),
        (
            "vcan0",
            "sheetpiler-plant@vcan0.service",
            "sheetpiler-plant@.service",
        ),
    ] {
        let link = wants
            .join(format!("sys-subsystem-net-devices-{device}.device.wants"))
            .join(instance);
        let target =
            fs::read_link(&link).unwrap_or_else(|e| panic!("{} not linked: {e}", link.display()));
        assert_eq!(
            target,
            Path::new("/usr/local/lib/systemd/system").join(template)
        );
    }
}

#[test]
fn install_refuses_a_relative_prefix_and_missing_binaries() {
    let scratch = Scratch::new("install-refusals");
    let config = stub_config_dir(&scratch);
    let stage = scratch.join("stage");

    let output = run_install(
        &[("DESTDIR", &stage), ("PREFIX", Path::new("usr/local"))],
        &config,
        &[],
    );
    assert!(!output.status.success(), "a relative PREFIX was accepted");
    assert!(String::from_utf8_lossy(&output.stderr).contains("PREFIX must be an absolute path"));

    let output = Command::new("sh")
        .arg(repo_dir().join("systemd/install.sh"))
        .arg("--bin-dir")
        .arg(&*scratch)
        .arg("--config-dir")
        .arg(&config)
        .env("DESTDIR", &stage)
        .output()
        .unwrap();
    assert!(!output.status.success(), "an empty --bin-dir was accepted");
    assert!(String::from_utf8_lossy(&output.stderr).contains("no executable sheetpilerd"));
    assert!(!stage.exists(), "a refused install left files behind");
}
