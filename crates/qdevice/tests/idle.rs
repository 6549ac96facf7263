//! Idle relaxation (`IdleNoise::Thermal`): the ALAP schedule against hand-computed times on
//! manila's calibration, the relaxation it adds against closed forms (T1 and T2), gradients
//! three ways with it, and `IdleNoise::None` unchanged bit for bit. Against Qiskit's own
//! scheduling and Aer's relaxation on the delays: `crates/qmdrl-py/python/tests/test_qiskit.py`.

mod common;

use common::{device, ring_policy};
use qdevice::{
    Device, DeviceCircuit, DeviceSimulator, IdleInterval, IdleNoise, LayoutChoice, NAngle,
    NativeCircuit, NativeOp, ReadoutModel, Source, TwoQubitBasis, shipped,
};
use qsim::{Batch, DensitySimulator, Simulate};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// manila's sample time (`dt` of conf_manila.json, qiskit-ibm-runtime 0.52.1): 2/9 ns. Its
/// lengths (devices/manila.toml) are whole samples: `sx`, `x` 160, `cx [0, 1]` 1248,
/// `cx [1, 2]` 2112, readout 24080.
const DT: f64 = 2.0 / 9.0;

/// A hand-built native circuit on positions 0…2 of `layout`, every position measured.
fn native(basis: TwoQubitBasis, layout: Vec<usize>, ops: Vec<NativeOp>) -> NativeCircuit {
    NativeCircuit {
        basis,
        layout,
        ops,
        measure: vec![0, 1, 2],
        n_params: 0,
        n_inputs: 0,
        swaps: 0,
        merged_swaps: 0,
    }
}

fn two(basis: TwoQubitBasis, a: usize, b: usize) -> NativeOp {
    NativeOp::Two {
        basis,
        wires: [a, b],
    }
}

#[test]
fn the_alap_schedule_on_manila_is_the_hand_computed_one() {
    let dev = shipped("manila").expect("manila");
    let cx = TwoQubitBasis::Cx;
    let rz = NativeOp::Rz {
        wire: 2,
        angle: NAngle {
            source: Source::Const,
            scale: 0.0,
            offset: 0.3,
        },
    };
    let ops = vec![
        NativeOp::X { wire: 0 },
        two(cx, 0, 1),
        two(cx, 1, 2),
        NativeOp::Sx { wire: 0 },
        NativeOp::Sx { wire: 2 },
        rz,
    ];
    let s = native(cx, vec![0, 1, 2], ops)
        .schedule(&dev)
        .expect("schedule");
    // Backward from the measurements (24080 each): sx 2 and sx 0 end them, cx [1, 2] ends
    // where sx 2 starts, cx [0, 1] before it, x 0 first. Forward, in samples: x 0 at 0,
    // cx [0, 1] at 160, cx [1, 2] at 1408, sx 2 at 3520, sx 0 at 3520, rz at 3680, the
    // measurements at 3680, the end at 27760. Waits: position 0 from cx [0, 1]'s end (1408)
    // to sx 0 (3520), position 1 from cx [1, 2]'s end (3520) to its measurement (3680).
    let want_start = [0.0, 160.0, 1408.0, 3520.0, 3520.0, 3680.0];
    for (i, (&got, want)) in s.start_ns.iter().zip(want_start).enumerate() {
        assert!(
            (got - want * DT).abs() < 1e-9,
            "op {i}: {got} vs {}",
            want * DT
        );
    }
    assert!(
        (s.duration_ns - 27760.0 * DT).abs() < 1e-9,
        "{}",
        s.duration_ns
    );
    for m in &s.measure_ns {
        assert!((m.expect("measured") - 3680.0 * DT).abs() < 1e-9);
    }
    let want = [
        IdleInterval {
            wire: 0,
            before: Some(3),
            ns: 2112.0 * DT,
        },
        IdleInterval {
            wire: 1,
            before: None,
            ns: 160.0 * DT,
        },
    ];
    assert_eq!(s.idle.len(), want.len(), "{:?}", s.idle);
    for (g, w) in s.idle.iter().zip(&want) {
        assert_eq!((g.wire, g.before), (w.wire, w.before));
        assert!((g.ns - w.ns).abs() < 1e-9, "{g:?} vs {w:?}");
    }
}

/// Raw `⟨Z⟩` (no readout) of every position of `nc` on `dev` with `idle`.
fn raw_z(nc: &NativeCircuit, dev: &Device, idle: IdleNoise) -> Vec<f64> {
    let lowered = nc.lower_noisy(dev, idle).expect("lowers");
    let mut sim = DensitySimulator::new(&lowered.circuit, 1).expect("sim");
    let mut z = vec![0.0; nc.layout.len()];
    sim.forward(Batch::new(&[], &[], 1), &mut z)
        .expect("forward");
    z
}

#[test]
fn a_qubit_waiting_for_a_two_qubit_gate_decays_with_t1() {
    // x 0, cx [0, 1], cx [1, 2] on manila's qubits 0, 1, 2 with their full noise: qubit 0 waits
    // the length of cx [1, 2] before its measurement, and amplitude damping maps ⟨Z⟩ to
    // 1 − (1 − ⟨Z⟩) e^{−t/T1} whatever the state (phase damping leaves ⟨Z⟩ alone)
    let dev = shipped("manila").expect("manila");
    let cx = TwoQubitBasis::Cx;
    let nc = native(
        cx,
        vec![0, 1, 2],
        vec![NativeOp::X { wire: 0 }, two(cx, 0, 1), two(cx, 1, 2)],
    );
    let t = dev.gate("cx", &[1, 2]).expect("cx [1, 2]").length_ns;
    let s = nc.schedule(&dev).expect("schedule");
    assert_eq!(s.idle.len(), 1, "{:?}", s.idle);
    assert!((s.idle[0].ns - t).abs() < 1e-9);
    let none = raw_z(&nc, &dev, IdleNoise::None);
    let thermal = raw_z(&nc, &dev, IdleNoise::Thermal);
    let decay = (-t * 1e-3 / dev.qubits[0].t1_us).exp();
    let want = 1.0 - (1.0 - none[0]) * decay;
    assert!(
        (thermal[0] - want).abs() < 1e-14,
        "{} vs {want}",
        thermal[0]
    );
    assert!(
        none[0] - thermal[0] < -1e-3,
        "the wait is visible: {none:?} {thermal:?}"
    );
    for k in 1..3 {
        assert!(
            (thermal[k] - none[k]).abs() < 1e-15,
            "qubit {k} does not wait"
        );
    }
}

#[test]
fn a_coherence_waiting_for_a_two_qubit_gate_decays_with_t2() {
    // a device without gate errors, one-qubit gates of length 0 (no noise on them), cz of 300
    // and 301 ns: sx 0, cz [0, 1], cz [1, 2], sx 0. Qubit 1 stays |0⟩, so the cz act as the
    // identity on qubit 0, which relaxes for cz [0, 1] (gate noise) and waits during cz [1, 2];
    // the Bloch vector (0, −1, 0) after the first sx decays to (0, −c, γ) and the second sx
    // maps y to z: ⟨Z_0⟩ = −c, c = e^{−t/T2} with t the relaxation time (T2 = 80 < 2·T1)
    let mut dev = device(3, "cz", &[[0, 1], [1, 2]]);
    for g in &mut dev.gates {
        g.error = Some(0.0);
        if g.qubits.len() == 1 {
            g.length_ns = 0.0;
        }
    }
    let cz = TwoQubitBasis::Cz;
    let nc = native(
        cz,
        vec![0, 1, 2],
        vec![
            NativeOp::Sx { wire: 0 },
            two(cz, 0, 1),
            two(cz, 1, 2),
            NativeOp::Sx { wire: 0 },
        ],
    );
    let (l01, l12, t2) = (300.0, 301.0, dev.qubits[0].t2_us);
    assert!(t2 < 2.0 * dev.qubits[0].t1_us);
    let coherence = |t_ns: f64| (-t_ns * 1e-3 / t2).exp();
    let none = raw_z(&nc, &dev, IdleNoise::None);
    let thermal = raw_z(&nc, &dev, IdleNoise::Thermal);
    assert!((none[0] + coherence(l01)).abs() < 1e-14, "{none:?}");
    assert!(
        (thermal[0] + coherence(l01 + l12)).abs() < 1e-14,
        "{thermal:?}"
    );
}

#[test]
fn the_schedule_accounts_for_every_position_s_time_and_matches_the_stats_duration() {
    // per position: its first gate's start + its gate lengths + its waits + its readout = the
    // schedule's duration; the ALAP makespan minus the (uniform) readout is the ASAP one
    // `NativeCircuit::stats` reports, an independent computation
    for name in ["manila", "brisbane", "torino"] {
        let dev = shipped(name).expect(name);
        let dc = DeviceCircuit::new(&ring_policy(4, 2), &dev, &LayoutChoice::Auto, None)
            .expect("compiles");
        let nc = &dc.native;
        let s = nc.schedule(&dev).expect("schedule");
        for p in 0..nc.layout.len() {
            let mine: Vec<usize> = (0..nc.ops.len())
                .filter(|&i| nc.ops[i].wires().contains(&p))
                .collect();
            let busy: f64 = mine.iter().map(|&i| s.length_ns[i]).sum();
            let first = s.start_ns[mine[0]];
            let readout = dev.qubits[nc.layout[p]].readout_length_ns;
            let total = first + busy + s.idle_ns(p) + readout;
            assert!((total - s.duration_ns).abs() < 1e-6, "{name} position {p}");
        }
        let readout = dev.qubits[nc.layout[0]].readout_length_ns;
        let stats = nc.stats(&dev);
        assert!(
            (s.duration_ns - readout - stats.duration_ns).abs() < 1e-6,
            "{name}: {} vs {}",
            s.duration_ns - readout,
            stats.duration_ns
        );
    }
}

#[test]
fn idle_none_is_aers_model_bit_for_bit_and_thermal_only_adds_relaxation() {
    for name in ["manila", "brisbane", "torino"] {
        let dev = shipped(name).expect(name);
        let logical = ring_policy(4, 2);
        let layout = LayoutChoice::Auto;
        let aer =
            DeviceCircuit::new(&logical, &dev, &layout, Some(ReadoutModel::Aer)).expect("compiles");
        let none =
            DeviceCircuit::with_idle(&logical, &dev, &layout, ReadoutModel::Aer, IdleNoise::None)
                .expect("compiles");
        assert_eq!(none.lowered, aer.lowered, "{name}");
        assert_eq!(none.readout, aer.readout);
        let thermal = DeviceCircuit::with_idle(
            &logical,
            &dev,
            &layout,
            ReadoutModel::Aer,
            IdleNoise::Thermal,
        )
        .expect("compiles");
        let s = thermal.native.schedule(&dev).expect("schedule");
        let extra = thermal.lowered.circuit.channels().len() - aer.lowered.circuit.channels().len();
        assert!(!s.idle.is_empty(), "{name}: the ring makes qubits wait");
        assert_eq!(
            extra,
            2 * s.idle.len(),
            "{name}: amplitude + phase damping per wait"
        );
        assert_eq!(
            thermal.lowered.circuit.ops(),
            aer.lowered.circuit.ops(),
            "{name}: the same gates"
        );
        assert_eq!(thermal.lowered.slots, aer.lowered.slots);
    }
}

#[test]
fn gradients_with_idle_relaxation_agree_three_ways_and_with_differences_of_the_forward() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    for name in ["manila", "brisbane", "torino"] {
        let dev = shipped(name).expect(name);
        let logical = ring_policy(3, 2);
        let dc = DeviceCircuit::with_idle(
            &logical,
            &dev,
            &LayoutChoice::Auto,
            ReadoutModel::Aer,
            IdleNoise::Thermal,
        )
        .expect("compiles");
        let plain =
            DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(ReadoutModel::Aer))
                .expect("compiles");
        let batch = 3;
        let (np, ni, q) = (logical.n_params(), logical.n_inputs(), 3);
        let params: Vec<f64> = (0..np).map(|_| rng.random_range(-3.0..3.0)).collect();
        let inputs: Vec<f64> = (0..batch * ni)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let d: Vec<f64> = (0..batch * q)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let mut sim = DeviceSimulator::new(dc, batch).expect("sim");
        let za = common::check_gradients(&mut sim, (&params, &inputs, batch), &d, 4, name);
        // and the idle relaxation is there
        let mut zp = vec![0.0; batch * q];
        DeviceSimulator::new(plain, batch)
            .expect("sim")
            .forward(&params, &inputs, batch, &mut zp)
            .expect("forward");
        let diff = common::max_abs(&za, &zp);
        assert!(diff > 1e-5, "{name}: {diff}");
    }
}
