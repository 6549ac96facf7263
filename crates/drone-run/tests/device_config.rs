//! `[policy.quantum.device]` in a scenario file: every bad name, path, layout or combination
//! is an error naming the file, the line, the key and what was expected; a configuration
//! without the table keeps its text and identity hash; the resolved table is written into the
//! run's configuration.

use drone_run::{Override, PolicyKind, RunConfig};

const FILE: &str = "devices-test.toml";

fn load(text: &str) -> Result<RunConfig, trainer::ConfigError> {
    RunConfig::from_str_with(text, FILE, "devices-test", &[])
}

/// `text` is refused with `key` at `line`, the message containing each of `says`.
fn check_error(text: &str, key: &str, line: usize, says: &[&str]) {
    let e = match load(text) {
        Err(e) => e,
        Ok(_) => panic!("accepted:\n{text}"),
    };
    let shown = e.to_string();
    assert_eq!(e.origin, FILE, "{shown}");
    assert_eq!(e.key.as_deref(), Some(key), "{shown}");
    assert_eq!(e.line, Some(line), "{shown}");
    for s in says {
        assert!(shown.contains(s), "`{s}` not in: {shown}");
    }
}

#[test]
fn bad_device_settings_name_file_line_key_and_what_was_expected() {
    let cases: &[(&str, &str, usize, &[&str])] = &[
        (
            "[policy.quantum.device]\nname = \"nowhere\"\n",
            "policy.quantum.device.name",
            2,
            &["nowhere", "manila", "brisbane", "torino", "path"],
        ),
        (
            "[policy.quantum.device]\nname = \"no/such/calibration.toml\"\n",
            "policy.quantum.device.name",
            2,
            &["no/such/calibration.toml"],
        ),
        (
            "[policy.quantum.device]\nname = \"manila\"\nlayout = [0, 1, 2, 3, 7]\n",
            "policy.quantum.device.layout",
            3,
            &["layout", "expected \"auto\""],
        ),
        (
            "[policy.quantum.device]\nname = \"manila\"\nlayout = [0, 1, 1, 2, 3]\n",
            "policy.quantum.device.layout",
            3,
            &["distinct"],
        ),
        (
            "[policy.quantum.device]\nname = \"manila\"\nlayout = \"best\"\n",
            "policy.quantum.device.layout",
            3,
            &["\"auto\" or a list of physical qubit indices"],
        ),
        (
            "[policy.quantum.device]\nname = \"manila\"\nidle = \"warm\"\n",
            "policy.quantum.device.idle",
            3,
            &["warm", "none", "thermal"],
        ),
        (
            "[policy.quantum.device]\nname = \"manila\"\nreadout = \"lopsided\"\n",
            "policy.quantum.device.readout",
            3,
            &["lopsided", "aer", "asymmetric"],
        ),
        (
            "[policy.quantum]\nnoise = { depolarizing = 0.01 }\n\n[policy.quantum.device]\nname = \"torino\"\n",
            "policy.quantum.noise.depolarizing",
            2,
            &["noise.depolarizing", "device.name = \"torino\""],
        ),
        (
            "[policy.quantum.device]\nname = \"manila\"\ncolour = \"blue\"\n",
            "policy.quantum.device.colour",
            3,
            &["colour"],
        ),
    ];
    for &(text, key, line, says) in cases {
        check_error(text, key, line, says);
    }
}

#[test]
fn shots_combine_with_a_device_and_the_table_reaches_the_run_config() {
    let text = "[policy.quantum]\nshots = 64\n\n[policy.quantum.device]\nname = \"manila\"\nlayout = [4, 3, 2, 1, 0]\n";
    let cfg = load(text).expect("valid");
    let q = &cfg.policy.quantum;
    assert_eq!(q.shots, 64);
    let d = q.active_device().expect("device");
    assert_eq!(d.layout, qpolicy::DeviceLayout::Fixed(vec![4, 3, 2, 1, 0]));
    let toml = cfg.to_toml_string().expect("toml");
    assert!(
        toml.contains("[policy.quantum.device]") && toml.contains("layout = [4, 3, 2, 1, 0]"),
        "{toml}"
    );
    // and reads back as the same configuration
    assert_eq!(load(&toml).expect("round trip").policy.quantum, *q);
}

#[test]
fn idle_thermal_is_accepted_and_reaches_the_run_config() {
    let text = "[policy.quantum.device]\nname = \"manila\"\nidle = \"thermal\"\n";
    let cfg = load(text).expect("valid");
    let d = cfg.policy.quantum.active_device().expect("device");
    assert_eq!(d.idle, qpolicy::Idle::Thermal);
    let toml = cfg.to_toml_string().expect("toml");
    assert!(toml.contains("idle = \"thermal\""), "{toml}");
    assert_eq!(
        load(&toml).expect("round trip").policy.quantum,
        cfg.policy.quantum
    );
}

#[test]
fn asymmetric_readout_is_accepted_and_aer_is_not_written() {
    let text = "[policy.quantum.device]\nname = \"manila\"\nreadout = \"asymmetric\"\n";
    let cfg = load(text).expect("valid");
    let d = cfg.policy.quantum.active_device().expect("device");
    assert_eq!(d.readout, Some(qpolicy::DeviceReadout::Asymmetric));
    let toml = cfg.to_toml_string().expect("toml");
    assert!(toml.contains("readout = \"asymmetric\""), "{toml}");
    assert_eq!(
        load(&toml).expect("round trip").policy.quantum,
        cfg.policy.quantum
    );
    // absent: Aer's model, and the written configuration has no `readout` key (the text
    // and hash of device runs made before the key existed are unchanged)
    let plain = load("[policy.quantum.device]\nname = \"manila\"\n").expect("valid");
    let d = plain.policy.quantum.active_device().expect("device");
    assert_eq!(d.readout.unwrap_or_default(), qpolicy::DeviceReadout::Aer);
    let toml = plain.to_toml_string().expect("toml");
    assert!(!toml.contains("readout = \""), "{toml}");
}

#[test]
fn without_the_table_the_text_and_the_identity_hash_are_unchanged() {
    let plain = load("").expect("defaults");
    let toml = plain.to_toml_string().expect("toml");
    assert!(
        !toml.contains("[policy.quantum.device]") && !toml.contains("idle"),
        "{toml}"
    );
    let spec = plain
        .resolve("quantum".parse::<PolicyKind>().expect("quantum"))
        .expect("spec");
    // "none" is a table of its own (another hash) but the same policy
    let none = RunConfig::from_str_with(
        "",
        FILE,
        "devices-test",
        &[Override::parse_cli("policy.quantum.device.name=\"none\"").expect("override")],
    )
    .expect("none");
    assert!(none.policy.quantum.active_device().is_none());
    assert_ne!(
        none.identity_hash(&spec).expect("hash"),
        plain.identity_hash(&spec).expect("hash")
    );
}
