//! Bad input is a typed error naming the value, never a panic.

use drone_env::{DroneEnv, EnvError, Scenario, ScenarioError};

fn env() -> DroneEnv {
    DroneEnv::new(Scenario::default(), 0).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn wrong_number_of_actions() {
    let mut e = env();
    assert_eq!(
        e.step(&[0, 0, 0]).err(),
        Some(EnvError::ActionCount {
            expected: 4,
            got: 3
        })
    );
    assert_eq!(
        e.step(&[]).err(),
        Some(EnvError::ActionCount {
            expected: 4,
            got: 0
        })
    );
    // nothing happened: the step counter did not move
    assert_eq!(e.t(), 0);
}

#[test]
fn action_id_out_of_range() {
    let mut e = env();
    let err = e.step(&[0, 5, 0, 9]).err();
    assert_eq!(
        err,
        Some(EnvError::ActionOutOfRange {
            drone: 1,
            action: 5,
            count: 5
        })
    );
    let msg = err.map(|x| x.to_string()).unwrap_or_default();
    assert!(msg.contains("action 5") && msg.contains("drone 1"), "{msg}");
}

#[test]
fn stepping_past_the_time_limit() {
    let mut e = env();
    for _ in 0..40 {
        let step = e.step(&[0; 4]).unwrap_or_else(|x| panic!("{x}"));
        assert_eq!(step.truncated, vec![step.info.t == 40; 4]);
        assert_eq!(step.terminated, vec![false; 4]);
    }
    assert_eq!(e.step(&[0; 4]).err(), Some(EnvError::EpisodeOver { t: 40 }));
    e.reset(None);
    assert!(e.step(&[0; 4]).is_ok());
}

/// Parses `toml` as a scenario, validates it and returns the offending key path.
fn invalid_key(toml: &str) -> Option<String> {
    let sc: Scenario = toml::from_str(toml).unwrap_or_else(|e| panic!("{toml}: {e}"));
    match DroneEnv::new(sc, 0) {
        Err(EnvError::Scenario(ScenarioError { key, .. })) => Some(key),
        Err(other) => panic!("unexpected error {other}"),
        Ok(_) => None,
    }
}

#[test]
fn scenario_values_out_of_range_name_their_key() {
    let cases: &[(&str, Option<&str>)] = &[
        ("", None),
        ("[drones]\ncount = 0", Some("drones.count")),
        ("[drones]\nspeed = -1.0", Some("drones.speed")),
        ("[users]\nspeed = -0.5", Some("users.speed")),
        ("[users]\ncount = 0", Some("users.count")),
        ("[world]\narea_m = 0.0", Some("world.area_m")),
        ("[world]\nepisode_steps = 0", Some("world.episode_steps")),
        ("[drones]\naltitude_m = -3.0", Some("drones.altitude_m")),
        ("[link]\neta_max = 0.0", Some("link.eta_max")),
        ("[link]\nbandwidth_hz = -1.0", Some("link.bandwidth_hz")),
        (
            "[link]\noverlap_distance_m = -1.0",
            Some("link.overlap_distance_m"),
        ),
        ("[malfunction]\nprob = 1.5", Some("malfunction.prob")),
        ("[malfunction]\ncount = 5", Some("malfunction.count")),
        ("[malfunction]\nsteps = [20, 10]", Some("malfunction.steps")),
        ("[malfunction]\nsteps = [10, 41]", Some("malfunction.steps")),
        (
            "[malfunction]\nevents = [{ drone = 4, step = 12 }]",
            Some("malfunction.events[0].drone"),
        ),
        (
            "[malfunction]\nevents = [{ drone = 1, step = 3 }, { drone = 2, step = 0 }]",
            Some("malfunction.events[1].step"),
        ),
        (
            "[users]\nhotspot_shares = [0.6, 0.6]",
            Some("users.hotspot_shares"),
        ),
        (
            "[users]\nhotspot_shares = [-0.1]",
            Some("users.hotspot_shares[0]"),
        ),
        (
            "[drones]\nstart = \"explicit\"\npositions = [[1.0, 2.0]]",
            Some("drones.positions"),
        ),
        (
            "[drones]\ncount = 1\nstart = \"explicit\"\npositions = [[1.0, 200.0]]",
            Some("drones.positions[0]"),
        ),
        (
            "[drones]\npositions = [[1.0, 2.0]]",
            Some("drones.positions"),
        ),
        ("[users]\nlayout = \"explicit\"", Some("users.positions")),
        (
            "[drones]\ncount = 1\nstart = \"explicit\"\npositions = [[1.0, 2.0]]",
            None,
        ),
        (
            "[malfunction]\nprob = 1.0\nevents = [{ drone = 3, step = 40 }]",
            None,
        ),
    ];
    for (toml, expected) in cases {
        assert_eq!(invalid_key(toml).as_deref(), *expected, "case {toml:?}");
    }
}

#[test]
fn scenario_error_message_names_key_and_value() {
    let mut sc = Scenario::default();
    sc.drones.speed = -2.5;
    let err = DroneEnv::new(sc, 0)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        err.contains("drones.speed") && err.contains("-2.5"),
        "{err}"
    );
    let mut sc = Scenario::default();
    sc.malfunction
        .events
        .push(drone_env::FailureEvent { drone: 7, step: 3 });
    let err = sc.validate().err();
    assert_eq!(
        err.as_ref().map(|e| (e.key.as_str(), e.value.as_str())),
        Some(("malfunction.events[0].drone", "7"))
    );
}

#[test]
fn unknown_keys_are_rejected_by_name() {
    let cases = [
        ("[drones]\nspeeed = 3.0", "speeed"),
        ("[link]\nsnr_min = 3.0", "snr_min"),
        ("[weather]\nrain = true", "weather"),
        (
            "[malfunction]\nevents = [{ drone = 1, step = 2, when = 3 }]",
            "when",
        ),
        ("[users]\nlayout = \"clustered\"", "clustered"),
    ];
    for (toml, name) in cases {
        let err = toml::from_str::<Scenario>(toml)
            .err()
            .map(|e| e.to_string());
        let err = err.unwrap_or_else(|| panic!("{toml:?} parsed"));
        assert!(err.contains(name), "{toml:?}: {err}");
    }
}

#[test]
fn partial_tables_fill_from_defaults_and_roundtrip() {
    let sc: Scenario = toml::from_str("[drones]\ncount = 3\n[malfunction]\nprob = 1.0")
        .unwrap_or_else(|e| panic!("{e}"));
    let mut expected = Scenario::default();
    expected.drones.count = 3;
    expected.malfunction.prob = 1.0;
    assert_eq!(sc, expected);
    let text = toml::to_string(&Scenario::malfunction()).unwrap_or_else(|e| panic!("{e}"));
    let back: Scenario = toml::from_str(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(back, Scenario::malfunction());
}
