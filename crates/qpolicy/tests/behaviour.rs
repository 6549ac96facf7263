//! Shapes, counts, configuration errors, batching, serialisation and target copies.

mod common;

use common::{Loss, rel_err, rng, uniform, values};
use qpolicy::{
    AngleInit, AnyPolicy, EncoderGate, GradientMethod, Head, LayerKind, MlpConfig,
    MlpMatchedConfig, ParamCount, Policy, PolicyConfig, PolicyError, QuantumConfig, QuantumPolicy,
    greedy_action, softmax,
};
use qsim::GateKind;

fn count(config: &PolicyConfig, d: usize, a: usize) -> ParamCount {
    config
        .build(d, a, &mut rng(1))
        .expect("build")
        .param_count()
}

fn q(c: QuantumConfig) -> PolicyConfig {
    PolicyConfig::Quantum(c)
}

#[test]
fn parameter_counts() {
    let base = QuantumConfig::default();
    // Spec: 4 reps × (5 U3 × 3 + 5 CU3 × 3) = 120 angles + 2 × 5 head = 130.
    let c = count(&q(base.clone()), 16, 5);
    assert_eq!(
        c,
        ParamCount {
            quantum: 120,
            classical: 10
        }
    );
    assert_eq!(c.total(), 130);
    // 4 qubits: 4 reps × (4·3 + 4·3) = 96, head 8.
    assert_eq!(
        count(&q(base.clone()), 16, 4),
        ParamCount {
            quantum: 96,
            classical: 8
        }
    );
    // cu3: 4 reps × 5 CU3 × 3 = 60.
    let cu3 = QuantumConfig {
        layer: LayerKind::Cu3,
        ..base.clone()
    };
    assert_eq!(
        count(&q(cu3), 16, 5),
        ParamCount {
            quantum: 60,
            classical: 10
        }
    );
    // Fixed head: no classical parameters.
    let fixed = QuantumConfig {
        head: Head::Fixed { scale: 2.0 },
        ..base.clone()
    };
    assert_eq!(
        count(&q(fixed), 16, 5),
        ParamCount {
            quantum: 120,
            classical: 0
        }
    );
    // 2 blocks × 3 layers: 6 layers per re-upload; D = 13 → 3 reps: 3 × 6 × 30 = 540.
    let deep = QuantumConfig {
        n_blocks: 2,
        n_layers_per_block: 3,
        ..base.clone()
    };
    assert_eq!(
        count(&q(deep), 13, 5),
        ParamCount {
            quantum: 540,
            classical: 10
        }
    );
    // 1 qubit, no ring: D = 3 → 3 reps × 1 U3 × 3.
    assert_eq!(
        count(&q(base), 3, 1),
        ParamCount {
            quantum: 9,
            classical: 2
        }
    );
    // MLP 16 → 64 → 64 → 5: (16·64 + 64) + (64·64 + 64) + (64·5 + 5) = 5573.
    let mlp = count(&PolicyConfig::Mlp(MlpConfig::default()), 16, 5);
    assert_eq!(
        mlp,
        ParamCount {
            quantum: 0,
            classical: 5573
        }
    );
}

#[test]
fn param_matched_mlp_is_within_ten_percent() {
    for &(d, a, target) in &[
        (16, 5, 130),
        (16, 4, 104),
        (7, 3, 60),
        (16, 5, 1000),
        (2, 2, 9),
    ] {
        let c = MlpConfig::param_matched(d, a, target).expect("match");
        let n = c.param_count(d, a).total();
        assert!(
            n.abs_diff(target) as f64 <= 0.1 * target as f64,
            "{d},{a},{target}: {n}"
        );
        assert_eq!(c.learning_rate, 1e-3);
    }
    // 16 → 6 → 5 has 6·16 + 6 + 5·6 + 5 = 137 parameters, the closest to 130.
    assert_eq!(
        MlpConfig::param_matched(16, 5, 130).expect("match").hidden,
        vec![6]
    );
    // The smallest MLP 16 → 1 → 5 has 27 parameters; 10 cannot be matched.
    assert!(matches!(
        MlpConfig::param_matched(16, 5, 10),
        Err(PolicyError::NoParamMatch { target: 10 })
    ));
    // Through the config enum: matched against the default quantum policy.
    let m = PolicyConfig::MlpMatched(MlpMatchedConfig::default());
    assert_eq!(count(&m, 16, 5).total(), 137);
}

#[test]
fn learning_rates_come_from_the_config() {
    let qp = q(QuantumConfig::default())
        .build(16, 5, &mut rng(2))
        .expect("build");
    let mp = PolicyConfig::Mlp(MlpConfig::default())
        .build(16, 5, &mut rng(2))
        .expect("build");
    assert_eq!((qp.learning_rate(), qp.kind()), (1e-2, "quantum"));
    assert_eq!((mp.learning_rate(), mp.kind()), (1e-3, "mlp"));
}

/// The gate listing of a small circuit: cu3 layers and an encoder list cycling per re-upload.
#[test]
fn circuit_structure_follows_the_documented_order() {
    let c = QuantumConfig {
        layer: LayerKind::Cu3,
        encoder: vec![EncoderGate::Rx, EncoderGate::Rz],
        ..QuantumConfig::default()
    };
    let p = QuantumPolicy::with_params_zero(c, 7, 3).expect("build");
    let listing: Vec<(GateKind, Vec<usize>)> = p
        .circuit()
        .ops()
        .iter()
        .map(|o| (o.kind(), o.wires().to_vec()))
        .collect();
    use GateKind::*;
    let ring = [(CU3, vec![0, 1]), (CU3, vec![1, 2]), (CU3, vec![2, 0])];
    let mut expected = vec![(RX, vec![0]), (RX, vec![1]), (RX, vec![2])];
    expected.extend(ring.clone());
    expected.extend([(RZ, vec![0]), (RZ, vec![1]), (RZ, vec![2])]);
    expected.extend(ring.clone());
    expected.extend([(RX, vec![0])]); // short last chunk: x[6] only
    expected.extend(ring);
    assert_eq!(listing, expected);
    // Parameter slots run 0, 1, 2, … in gate order; inputs are π·x[i] in order.
    let mut next_param = 0;
    let mut next_input = 0;
    for op in p.circuit().ops() {
        for a in op.angles() {
            match *a {
                qsim::Angle::Param(i) => {
                    assert_eq!(i, next_param);
                    next_param += 1;
                }
                qsim::Angle::Input { index, scale } => {
                    assert_eq!((index, scale), (next_input, std::f64::consts::PI));
                    next_input += 1;
                }
                qsim::Angle::Const(_) => panic!("no constant angles expected"),
            }
        }
    }
    assert_eq!((next_param, next_input), (27, 7));
    assert_eq!(p.reps(), 3);
}

fn check_config_err(config: PolicyConfig, d: usize, a: usize, expected: &str) {
    let err = config
        .build(d, a, &mut rng(0))
        .expect_err("config must be rejected");
    assert_eq!(format!("{err:?}"), expected);
}

#[test]
fn configuration_errors_are_typed() {
    let base = QuantumConfig::default();
    check_config_err(q(base.clone()), 16, 0, "ZeroQubits");
    check_config_err(q(base.clone()), 0, 5, "ZeroInputs");
    check_config_err(PolicyConfig::Mlp(MlpConfig::default()), 0, 5, "ZeroInputs");
    check_config_err(
        PolicyConfig::Mlp(MlpConfig::default()),
        16,
        0,
        "ZeroActions",
    );
    for step in [f64::NAN, f64::INFINITY, 0.0, -1e-4] {
        let c = QuantumConfig {
            gradient: GradientMethod::FiniteDifference { step },
            ..base.clone()
        };
        let err = q(c).build(16, 5, &mut rng(0)).expect_err("bad step");
        assert!(matches!(err, PolicyError::InvalidStep(s) if s.to_bits() == step.to_bits()));
    }
    let invalid = |field: &str| format!("InvalidConfig {{ field: {field:?}, reason: ");
    let cases: Vec<(QuantumConfig, &str)> = vec![
        (
            QuantumConfig {
                n_blocks: 0,
                ..base.clone()
            },
            "n_blocks",
        ),
        (
            QuantumConfig {
                n_layers_per_block: 0,
                ..base.clone()
            },
            "n_layers_per_block",
        ),
        (
            QuantumConfig {
                encoder: vec![],
                ..base.clone()
            },
            "encoder",
        ),
        (
            QuantumConfig {
                layer: LayerKind::Cu3,
                ..base.clone()
            },
            "layer",
        ), // 1 qubit
        (
            QuantumConfig {
                learning_rate: f64::NAN,
                ..base.clone()
            },
            "learning_rate",
        ),
        (
            QuantumConfig {
                head: Head::Fixed {
                    scale: f64::INFINITY,
                },
                ..base.clone()
            },
            "head.fixed.scale",
        ),
        (
            QuantumConfig {
                init: AngleInit::SmallAngle { half_width: -1.0 },
                ..base.clone()
            },
            "init.small_angle.half_width",
        ),
    ];
    for (c, field) in cases {
        let err = q(c).build(4, 1, &mut rng(0)).expect_err(field);
        assert!(
            format!("{err:?}").starts_with(&invalid(field)),
            "{field}: {err:?}"
        );
    }
    let err = PolicyConfig::Mlp(MlpConfig {
        hidden: vec![8, 0],
        ..MlpConfig::default()
    })
    .build(4, 2, &mut rng(0))
    .expect_err("zero width");
    assert!(format!("{err:?}").starts_with(&invalid("hidden")));
}

#[test]
fn unknown_names_are_typed_errors() {
    assert!(
        matches!("u3cu4".parse::<LayerKind>(), Err(PolicyError::UnknownLayerKind(s)) if s == "u3cu4")
    );
    assert!(
        matches!("ryy".parse::<EncoderGate>(), Err(PolicyError::UnknownEncoderGate(s)) if s == "ryy")
    );
    assert_eq!("cu3".parse::<LayerKind>().ok(), Some(LayerKind::Cu3));
    assert_eq!("rz".parse::<EncoderGate>().ok(), Some(EncoderGate::Rz));
    // Through serde the typed error's message reaches the user.
    let e = serde_json::from_str::<PolicyConfig>(r#"{"quantum":{"layer":"u3cu4"}}"#)
        .expect_err("unknown layer");
    assert!(
        e.to_string().contains("unknown layer kind \"u3cu4\""),
        "{e}"
    );
    let e = serde_json::from_str::<PolicyConfig>(r#"{"quantum":{"encoder":["ry","xx"]}}"#)
        .expect_err("unknown gate");
    assert!(e.to_string().contains("unknown encoder gate \"xx\""), "{e}");
    let e = serde_json::from_str::<PolicyConfig>(r#"{"quantum":{"n_qubits":5}}"#)
        .expect_err("unknown field");
    assert!(e.to_string().contains("n_qubits"), "{e}");
}

#[test]
fn config_serde_defaults_and_variants() {
    let c: PolicyConfig = serde_json::from_str(r#"{"quantum":{}}"#).expect("parse");
    assert_eq!(c, PolicyConfig::Quantum(QuantumConfig::default()));
    let c: PolicyConfig = serde_json::from_str(
        r#"{"quantum":{"layer":"cu3","encoder":["rx","rz"],"head":{"fixed":{"scale":4.0}},
            "gradient":{"finite_difference":{}},"init":{"small_angle":{"half_width":0.2}}}}"#,
    )
    .expect("parse");
    let expected = QuantumConfig {
        layer: LayerKind::Cu3,
        encoder: vec![EncoderGate::Rx, EncoderGate::Rz],
        head: Head::Fixed { scale: 4.0 },
        gradient: GradientMethod::FiniteDifference { step: 1e-4 },
        init: AngleInit::SmallAngle { half_width: 0.2 },
        ..QuantumConfig::default()
    };
    assert_eq!(c, PolicyConfig::Quantum(expected));
    let c: PolicyConfig =
        serde_json::from_str(r#"{"quantum":{"gradient":"parameter_shift"}}"#).expect("parse");
    assert_eq!(
        c,
        q(QuantumConfig {
            gradient: GradientMethod::ParameterShift,
            ..QuantumConfig::default()
        })
    );
    let c: PolicyConfig = serde_json::from_str(r#"{"mlp":{"hidden":[8]}}"#).expect("parse");
    assert_eq!(
        c,
        PolicyConfig::Mlp(MlpConfig {
            hidden: vec![8],
            learning_rate: 1e-3
        })
    );
    for c in [
        c,
        PolicyConfig::MlpMatched(MlpMatchedConfig::default()),
        PolicyConfig::default(),
    ] {
        let text = serde_json::to_string(&c).expect("ser");
        assert_eq!(serde_json::from_str::<PolicyConfig>(&text).expect("de"), c);
        let bytes = postcard::to_stdvec(&c).expect("ser");
        assert_eq!(postcard::from_bytes::<PolicyConfig>(&bytes).expect("de"), c);
    }
}

fn all_policies() -> Vec<(&'static str, AnyPolicy)> {
    let configs = [
        ("quantum adjoint", q(QuantumConfig::default())),
        (
            "quantum cu3 rz",
            q(QuantumConfig {
                layer: LayerKind::Cu3,
                encoder: vec![EncoderGate::Rz],
                ..QuantumConfig::default()
            }),
        ),
        (
            "quantum fixed head ps",
            q(QuantumConfig {
                head: Head::Fixed { scale: 2.0 },
                gradient: GradientMethod::ParameterShift,
                ..QuantumConfig::default()
            }),
        ),
        (
            "quantum fd",
            q(QuantumConfig {
                gradient: GradientMethod::FiniteDifference { step: 1e-4 },
                ..QuantumConfig::default()
            }),
        ),
        ("mlp", PolicyConfig::Mlp(MlpConfig::default())),
        (
            "mlp matched",
            PolicyConfig::MlpMatched(MlpMatchedConfig::default()),
        ),
    ];
    configs
        .into_iter()
        .enumerate()
        .map(|(i, (n, c))| (n, c.build(16, 5, &mut rng(40 + i as u64)).expect("build")))
        .collect()
}

#[test]
fn a_batch_equals_its_samples_one_by_one() {
    for (name, mut p) in all_policies() {
        let batch = 9;
        let x = uniform(&mut rng(3), batch * 16, -1.0, 1.0);
        let loss = Loss::new(&mut rng(4), batch * 5);
        let v = values(&mut p, &x, batch);
        p.zero_grad();
        p.backward(&loss.grad(&v)).expect("backward");
        let g_batch = p.grads().to_vec();
        p.zero_grad();
        for s in 0..batch {
            let vs = values(&mut p, &x[s * 16..(s + 1) * 16], 1);
            let vb = &v[s * 5..(s + 1) * 5];
            assert!(rel_err(&vs, vb) < 1e-14, "{name}: values of sample {s}");
            p.backward(&loss.grad(&v)[s * 5..(s + 1) * 5])
                .expect("backward");
        }
        let err = rel_err(p.grads(), &g_batch);
        assert!(
            err < 1e-12,
            "{name}: accumulated gradient differs by {err:e}"
        );
        if p.kind() == "mlp" {
            assert_eq!(p.grads(), &g_batch[..], "{name}: MLP accumulation is exact");
        }
    }
}

#[test]
fn non_finite_observations_are_errors() {
    for (name, mut p) in all_policies() {
        let mut x = vec![0.25; 3 * 16];
        let mut v = vec![0.0; 3 * 5];
        p.forward(&x, 3, &mut v).expect("finite forward");
        for (bad, idx) in [(f64::NAN, 17), (f64::INFINITY, 47), (f64::NEG_INFINITY, 0)] {
            x[idx] = bad;
            let err = p.forward(&x, 3, &mut v).expect_err(name);
            assert!(
                matches!(err, PolicyError::NonFiniteObservation { sample, index, .. } if sample == idx / 16 && index == idx % 16),
                "{name}: {err:?}"
            );
            // No backward on the failed forward.
            assert!(matches!(
                p.backward(&[0.0; 15]),
                Err(PolicyError::BackwardWithoutForward)
            ));
            x[idx] = 0.25;
        }
        // Shape errors.
        assert!(matches!(
            p.forward(&x[..47], 3, &mut v),
            Err(PolicyError::ObsLength {
                expected: 48,
                got: 47
            })
        ));
        assert!(matches!(
            p.forward(&x, 3, &mut v[..14]),
            Err(PolicyError::ValuesLength {
                expected: 15,
                got: 14
            })
        ));
        assert!(matches!(
            p.forward(&[], 0, &mut []),
            Err(PolicyError::EmptyBatch)
        ));
        p.forward(&x, 3, &mut v).expect("forward");
        assert!(matches!(
            p.backward(&[0.0; 10]),
            Err(PolicyError::GradLength {
                expected: 15,
                got: 10
            })
        ));
        assert!(v.iter().all(|x| x.is_finite()));
    }
}

#[test]
fn serde_round_trip_and_target_copy() {
    for (name, mut p) in all_policies() {
        let x = uniform(&mut rng(5), 4 * 16, -1.0, 1.0);
        let v = values(&mut p, &x, 4);
        // postcard (the trainer's checkpoint format) round-trips exactly.
        let bytes = postcard::to_stdvec(&p).expect("serialise");
        let mut back: AnyPolicy = postcard::from_bytes(&bytes).expect("deserialise");
        assert_eq!(back.params(), p.params(), "{name}");
        assert_eq!(values(&mut back, &x, 4), v, "{name}");
        assert_eq!(back.learning_rate(), p.learning_rate());
        assert_eq!(back.kind(), p.kind());
        // JSON holds configuration and parameters only (serde_json's default float parser
        // may be 1 ulp off, so compare with a tolerance).
        let text = serde_json::to_string(&p).expect("serialise");
        assert!(
            !text.contains("st_re") && !text.contains("acts"),
            "{name}: buffers serialised"
        );
        let back: AnyPolicy = serde_json::from_str(&text).expect("deserialise");
        assert!(rel_err(back.params(), p.params()) < 1e-15, "{name}");
        // A corrupted checkpoint (one parameter missing) is an error, not a panic.
        let mut json: serde_json::Value = serde_json::from_str(&text).expect("json");
        let kind = p.kind();
        json[kind]["params"]
            .as_array_mut()
            .expect("params array")
            .pop();
        let err = serde_json::from_value::<AnyPolicy>(json).expect_err("short params");
        assert!(
            err.to_string().contains("parameter vector has length"),
            "{name}: {err}"
        );
        // Target network: a clone drifts, then copy_params_from restores it.
        let mut target = p.clone();
        let n = p.params().len();
        p.params_mut()
            .copy_from_slice(&uniform(&mut rng(6), n, -1.0, 1.0));
        assert_ne!(values(&mut target, &x, 4), values(&mut p, &x, 4), "{name}");
        target.copy_params_from(&p).expect("copy");
        assert_eq!(values(&mut target, &x, 4), values(&mut p, &x, 4), "{name}");
        let other = PolicyConfig::Mlp(MlpConfig {
            hidden: vec![3],
            ..MlpConfig::default()
        })
        .build(16, 5, &mut rng(0))
        .expect("build");
        assert!(matches!(
            target.copy_params_from(&other),
            Err(PolicyError::ParamLength { .. })
        ));
    }
}

#[test]
fn initialisation_is_seeded_and_in_range() {
    let build = |c: &PolicyConfig, seed| c.build(16, 5, &mut rng(seed)).expect("build");
    for c in [
        q(QuantumConfig::default()),
        PolicyConfig::Mlp(MlpConfig::default()),
    ] {
        assert_eq!(build(&c, 9).params(), build(&c, 9).params());
        assert_ne!(build(&c, 9).params(), build(&c, 10).params());
    }
    let p = build(&q(QuantumConfig::default()), 11);
    let (angles, head) = p.params().split_at(120);
    assert!(angles.iter().all(|a| a.abs() <= std::f64::consts::PI));
    assert!(
        angles.iter().any(|a| a.abs() > 2.0),
        "uniform in [−π, π] reaches beyond 2"
    );
    assert_eq!(head, &[1.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let small = q(QuantumConfig {
        init: AngleInit::SmallAngle { half_width: 0.05 },
        ..QuantumConfig::default()
    });
    assert!(
        build(&small, 11).params()[..120]
            .iter()
            .all(|a| a.abs() <= 0.05)
    );
    // He-uniform: first layer weights within √(6/16), biases 0.
    let m = build(&PolicyConfig::Mlp(MlpConfig::default()), 12);
    let bound = (6.0f64 / 16.0).sqrt();
    assert!(m.params()[..16 * 64].iter().all(|w| w.abs() <= bound));
    assert!(m.params()[16 * 64..16 * 64 + 64].iter().all(|&b| b == 0.0));
}

#[test]
fn action_helpers_on_policy_values() {
    let (_, mut p) = all_policies().remove(0);
    let x = uniform(&mut rng(8), 16, -1.0, 1.0);
    let v = values(&mut p, &x, 1);
    let mut probs = [0.0; 5];
    softmax(&v, &mut probs);
    assert!((probs.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    assert_eq!(greedy_action(&probs), greedy_action(&v));
    // Head w = 1, b = 0: values are ⟨Z⟩ ∈ [−1, 1].
    assert!(v.iter().all(|z| z.abs() <= 1.0));
}
