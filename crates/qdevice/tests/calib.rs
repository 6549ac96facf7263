//! Calibration files: the shipped snapshots load, and each kind of bad input is an error
//! naming the file, the field and the qubit, gate or edge.

use qdevice::{Device, DeviceError, Snapshot, TwoQubitBasis, import_ibm, shipped};

/// The shipped manila file with `edit` applied to its TOML table.
fn edited(edit: impl FnOnce(&mut toml::Table)) -> String {
    let (_, text) = qdevice::SHIPPED[0];
    let mut t: toml::Table = toml::from_str(text).expect("shipped file parses");
    edit(&mut t);
    toml::to_string(&t).expect("serialises")
}

fn entry<'a>(t: &'a mut toml::Table, list: &str, i: usize) -> &'a mut toml::Table {
    t[list].as_array_mut().expect("array")[i]
        .as_table_mut()
        .expect("table")
}

/// Parsing `text` fails with a field error at `at` on `field`, message containing `says`.
fn check(text: &str, at: &str, field: &str, says: &str) {
    match Device::parse(text, "bad.toml") {
        Err(DeviceError::Field {
            file,
            at: a,
            field: f,
            message,
        }) => {
            assert_eq!(
                (file.as_str(), a.as_str(), f.as_str()),
                ("bad.toml", at, field)
            );
            assert!(message.contains(says), "{message:?} lacks {says:?}");
            let shown = Device::parse(text, "bad.toml")
                .expect_err("an error")
                .to_string();
            assert!(shown.starts_with("bad.toml: "), "{shown}");
        }
        other => panic!("expected a field error at {at} / {field}, got {other:?}"),
    }
}

#[test]
fn shipped_devices_load_with_their_bases() {
    let cases = [
        ("manila", "ibmq_manila", 5, TwoQubitBasis::Cx),
        ("brisbane", "ibm_brisbane", 127, TwoQubitBasis::Ecr),
        ("torino", "ibm_torino", 133, TwoQubitBasis::Cz),
    ];
    for (name, backend, n, basis) in cases {
        let d = shipped(name).expect(name);
        assert_eq!(d.provenance.backend, backend);
        assert_eq!(d.provenance.licence, "Apache-2.0");
        assert!(d.provenance.source.starts_with("qiskit-ibm-runtime "));
        assert_eq!(d.n_qubits(), n);
        assert_eq!(d.two_qubit_basis(), Ok(basis));
        // every edge of the coupling map has a calibrated two-qubit gate
        for &[a, b] in &d.edges {
            assert!(
                d.gate(basis.name(), &[a, b]).is_some(),
                "{name}: edge [{a}, {b}]"
            );
        }
    }
}

#[test]
fn a_round_trip_through_toml_is_exact() {
    let d = shipped("brisbane").expect("brisbane");
    let again = Device::parse(&d.to_toml().expect("toml"), "again.toml").expect("parses");
    assert_eq!(again, d);
}

#[test]
fn a_missing_field_is_named_with_its_qubit() {
    let text = edited(|t| {
        entry(t, "qubits", 2).remove("t1_us");
    });
    check(&text, "qubit 2", "t1_us", "missing");
    let text = edited(|t| {
        entry(t, "gates", 0).remove("length_ns");
    });
    check(&text, "gate id (entry 0)", "length_ns", "missing");
}

#[test]
fn t1_not_positive_is_an_error() {
    for bad in [0.0, -3.0] {
        let text = edited(|t| {
            entry(t, "qubits", 1).insert("t1_us".into(), toml::Value::Float(bad));
        });
        check(&text, "qubit 1", "t1_us", "is not > 0");
    }
}

#[test]
fn an_error_outside_the_unit_interval_is_named_with_its_gate() {
    let d = shipped("manila").expect("manila");
    let i = d.gates.iter().position(|g| g.name == "cx").expect("a cx");
    let qs = d.gates[i].qubits.clone();
    for bad in [1.5, -0.1] {
        let text = edited(|t| {
            entry(t, "gates", i).insert("error".into(), toml::Value::Float(bad));
        });
        check(&text, &format!("gate cx {qs:?}"), "error", "outside [0, 1]");
    }
    let text = edited(|t| {
        entry(t, "qubits", 4).insert("p0_given_1".into(), toml::Value::Float(1.2));
    });
    check(&text, "qubit 4", "p0_given_1", "outside [0, 1]");
}

#[test]
fn an_unknown_gate_is_named() {
    let text = edited(|t| {
        entry(t, "gates", 3).insert("name".into(), toml::Value::String("u9".into()));
    });
    check(&text, "gate u9 [3]", "name", "unknown gate `u9`");
    let text = edited(|t| {
        t["basis_gates"]
            .as_array_mut()
            .expect("array")
            .push("iswap".into());
    });
    check(&text, "device", "basis_gates", "unknown gate `iswap`");
}

#[test]
fn a_qubit_out_of_range_is_named_with_its_gate() {
    let text = edited(|t| {
        let q = toml::Value::Array(vec![toml::Value::Integer(7)]);
        entry(t, "gates", 0).insert("qubits".into(), q);
    });
    check(&text, "gate id [7]", "qubits", "qubit 7 does not exist");
}

#[test]
fn an_edge_to_a_missing_qubit_is_named() {
    let text = edited(|t| {
        let e = toml::Value::Array(vec![toml::Value::Integer(4), toml::Value::Integer(5)]);
        t["edges"].as_array_mut().expect("array").push(e);
    });
    check(&text, "edge [4, 5]", "edges", "qubit 5 does not exist");
}

#[test]
fn a_missing_section_and_bad_toml_are_named() {
    let text = edited(|t| {
        t.remove("provenance");
    });
    check(&text, "device", "provenance", "missing");
    let err = Device::parse("qubits = [", "broken.toml").expect_err("an error");
    assert!(matches!(err, DeviceError::Parse { ref file, .. } if file == "broken.toml"));
}

/// A two-qubit IBM snapshot in the fake backends' format, `t1` the first qubit's T1 entry.
fn snapshot(t1: &str, gate: &str) -> (String, String) {
    let conf = r#"{"backend_name": "fake_two", "n_qubits": 2, "basis_gates": ["cx", "rz", "sx", "x"],
                   "coupling_map": [[0, 1], [1, 0]]}"#;
    let qubit = |t1: &str| {
        format!(
            r#"[{t1} {{"name": "T2", "unit": "us", "value": 80}},
               {{"name": "prob_meas1_prep0", "unit": "", "value": 0.01}},
               {{"name": "prob_meas0_prep1", "unit": "", "value": 0.02}},
               {{"name": "readout_error", "unit": "", "value": 0.015}},
               {{"name": "readout_length", "unit": "ns", "value": 5000}}]"#
        )
    };
    let props = format!(
        r#"{{"backend_name": "fake_two", "last_update_date": "2024-01-01", "qubits": [{}, {}],
            "gates": [{{"qubits": [0, 1], "gate": "{gate}", "parameters": [
                {{"name": "gate_error", "unit": "", "value": 0.01}},
                {{"name": "gate_length", "unit": "ns", "value": 300}}]}}]}}"#,
        qubit(t1),
        qubit(r#"{"name": "T1", "unit": "ms", "value": 0.1},"#)
    );
    (conf.to_string(), props)
}

fn import(conf: &str, props: &str) -> Result<Device, DeviceError> {
    import_ibm(&Snapshot {
        conf: ("conf_two.json", conf),
        props: ("props_two.json", props),
        source: "test",
    })
}

#[test]
fn import_converts_units_and_names_bad_entries() {
    let (conf, props) = snapshot(r#"{"name": "T1", "unit": "us", "value": 120},"#, "cx");
    let d = import(&conf, &props).expect("imports");
    // 0.1 ms = 100 µs; lengths stay in ns
    assert_eq!((d.qubits[0].t1_us, d.qubits[1].t1_us), (120.0, 100.0));
    assert_eq!(d.gate("cx", &[0, 1]).map(|g| g.length_ns), Some(300.0));

    // (first qubit's T1 entry, gate name, the error's message)
    let cases = [
        ("", "cx", "props_two.json: qubit 0: field `T1`: missing"),
        (
            r#"{"name": "T1", "unit": "days", "value": 1},"#,
            "cx",
            "props_two.json: qubit 0: field `T1`: unknown unit `days`",
        ),
        (
            r#"{"name": "T1", "unit": "us", "value": -1},"#,
            "cx",
            "props_two.json: qubit 0: field `t1_us`: -1 is not > 0",
        ),
        (
            r#"{"name": "T1", "unit": "us", "value": 1},"#,
            "swapx",
            "props_two.json: gate swapx [0, 1]: field `gate`: unknown gate `swapx`",
        ),
    ];
    for (t1, gate, says) in cases {
        let (conf, props) = snapshot(t1, gate);
        assert_eq!(
            import(&conf, &props).expect_err("an error").to_string(),
            says
        );
    }
}

/// The installed qiskit-ibm-runtime's fake-backend folder, from a Python that imports it.
fn installed_backends() -> Option<std::path::PathBuf> {
    let setup = "pip install qiskit-ibm-runtime into $QMDRL_PYTHON";
    let python = testkit::python_with("qiskit_ibm_runtime", setup)?;
    let code = "import os, qiskit_ibm_runtime as r; print(os.path.dirname(r.__file__))";
    let out = std::process::Command::new(python)
        .args(["-c", code])
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dir = String::from_utf8(out.stdout).expect("utf-8");
    Some(std::path::Path::new(dir.trim()).join("fake_provider/backends"))
}

#[test]
fn the_shipped_files_are_the_import_of_the_installed_snapshots() {
    let Some(backends) = installed_backends() else {
        return;
    };
    for (name, _) in qdevice::SHIPPED {
        let read = |f: String| {
            let path = backends.join(name).join(&f);
            (f, std::fs::read_to_string(&path).expect("snapshot file"))
        };
        let (conf, props) = (
            read(format!("conf_{name}.json")),
            read(format!("props_{name}.json")),
        );
        let shipped = shipped(name).expect(name);
        let imported = import_ibm(&Snapshot {
            conf: (&conf.0, &conf.1),
            props: (&props.0, &props.1),
            source: &shipped.provenance.source,
        })
        .expect("imports");
        assert_eq!(
            imported, shipped,
            "{name}: devices/{name}.toml is not the installed snapshot"
        );
    }
}
