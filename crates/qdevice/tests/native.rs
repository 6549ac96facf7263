//! Native circuits: every qsim gate kind translated exactly (up to a global phase) on every
//! basis and orientation, layouts and routing that keep ⟨Z⟩ and its gradient, layout errors.

mod common;

use common::{device, max_abs, phase_distance, ring_policy, unitary};
use qdevice::{DeviceError, LayoutChoice, NativeOp, compile, shipped};
use qsim::{
    Angle, Batch, Circuit, Complex, GateKind, GradMethod, Matrix, Simulate, Simulator, Vjp,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random angle source for slot `j`: a parameter, an input with a scale, or a constant.
fn angle(j: usize, rng: &mut ChaCha8Rng) -> Angle {
    match j % 3 {
        0 => Angle::Param(j),
        1 => Angle::input(j, rng.random_range(-4.0..4.0)),
        _ => Angle::Const(rng.random_range(-4.0..4.0)),
    }
}

/// `kind` on `wires` of a 2-qubit circuit with random angle sources.
fn one_gate(kind: GateKind, wires: &[usize], rng: &mut ChaCha8Rng) -> Circuit {
    let mut c = Circuit::with_slots(2, 3, 3).expect("circuit");
    let angles: Vec<Angle> = (0..kind.n_angles()).map(|j| angle(j, rng)).collect();
    c.push(kind, wires, &angles).expect("push");
    c
}

#[test]
fn every_gate_kind_translates_exactly_on_every_basis_and_orientation() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let orientations: [&[[usize; 2]]; 3] = [&[[0, 1], [1, 0]], &[[0, 1]], &[[1, 0]]];
    let mut checked = 0;
    for basis in ["cx", "ecr", "cz"] {
        for pairs in orientations {
            let dev = device(2, basis, pairs);
            for kind in GateKind::ALL {
                let wire_sets: &[&[usize]] = if kind.n_wires() == 1 {
                    &[&[0], &[1]]
                } else {
                    &[&[0, 1], &[1, 0]]
                };
                for &wires in wire_sets {
                    for _ in 0..3 {
                        let logical = one_gate(kind, wires, &mut rng);
                        let native = compile(&logical, &dev, &LayoutChoice::Fixed(vec![0, 1]))
                            .expect("compiles");
                        assert_eq!(
                            native.measure,
                            vec![0, 1],
                            "no routing on two coupled qubits"
                        );
                        let lowered = native.lower().expect("lowers");
                        let params: Vec<f64> =
                            (0..3).map(|_| rng.random_range(-4.0..4.0)).collect();
                        let inputs: Vec<f64> =
                            (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
                        let u_logical = unitary(&logical, &params, &inputs);
                        let u_native = unitary(
                            &lowered.circuit,
                            &lowered.native_params(&params).expect("native parameters"),
                            &inputs,
                        );
                        let d = phase_distance(&u_native, &u_logical);
                        assert!(
                            d < 1e-12,
                            "{basis} {pairs:?} {kind:?} {wires:?}: distance {d}"
                        );
                        // only native gates, two-qubit ones in a calibrated orientation
                        for op in &native.ops {
                            if let NativeOp::Two { wires: [a, b], .. } = op {
                                assert!(pairs.contains(&[*a, *b]), "{basis} {op:?} not calibrated");
                            }
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    assert_eq!(checked, 3 * 3 * 17 * 2 * 3);
}

/// `(X ⊗ I − Y ⊗ X)/√2`, Qiskit's ECRGate matrix with its first qubit most significant.
fn ecr_matrix() -> Matrix {
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let (o, r, i) = (Complex::ZERO, Complex::new(s, 0.0), Complex::new(0.0, s));
    let mi = Complex::new(0.0, -s);
    // X⊗I = [[0,0,1,0],[0,0,0,1],[1,0,0,0],[0,1,0,0]]; Y⊗X = [[0,0,0,−i],[0,0,−i,0],[0,i,0,0],[i,0,0,0]]
    Matrix::from_rows(&[o, o, r, i, o, o, i, r, r, mi, o, o, mi, r, o, o]).expect("4×4")
}

#[test]
fn the_simulated_ecr_is_qiskits_ecr_and_sx_is_the_square_root_of_x() {
    let dev = device(2, "ecr", &[[0, 1]]);
    let mut native = compile(
        &Circuit::new(2).expect("c"),
        &dev,
        &LayoutChoice::Fixed(vec![0, 1]),
    )
    .expect("compiles");
    native.ops = vec![NativeOp::Two {
        basis: qdevice::TwoQubitBasis::Ecr,
        wires: [0, 1],
    }];
    let l = native.lower().expect("lowers");
    assert!(phase_distance(&unitary(&l.circuit, &[], &[]), &ecr_matrix()) < 1e-15);
    native.ops = vec![NativeOp::Sx { wire: 0 }, NativeOp::Sx { wire: 0 }];
    let l = native.lower().expect("lowers");
    let x = qsim::reference::expand(&qsim::Gate::new(GateKind::X, &[0], &[]).expect("x"), 2)
        .expect("x");
    assert!(phase_distance(&unitary(&l.circuit, &[], &[]), &x) < 1e-15);
}

/// `⟨Z_k⟩` of the logical circuit and of its native form read at the measured positions,
/// with the adjoint gradient of `Σ w_k ⟨Z_k⟩` both ways.
fn z_and_grad(c: &Circuit, params: &[f64], inputs: &[f64], w: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = c.n_qubits();
    let mut sim = Simulator::new(c, 1).expect("sim");
    let (mut z, mut g) = (vec![0.0; n], vec![0.0; params.len()]);
    let out = Vjp {
        d_expval: w,
        expval: &mut z,
        grad_params: &mut g,
        grad_inputs: None,
    };
    sim.vjp(GradMethod::Adjoint, Batch::new(params, inputs, 1), out)
        .expect("vjp");
    (z, g)
}

/// Asserts that `native` keeps the `⟨Z_k⟩` of `logical` (read at the measured positions) and
/// the adjoint gradient of a random `Σ w_k ⟨Z_k⟩`, at random parameters and inputs.
fn assert_keeps_z_and_gradient(
    logical: &Circuit,
    native: &qdevice::NativeCircuit,
    rng: &mut ChaCha8Rng,
    case: &str,
) {
    let q = logical.n_qubits();
    let lowered = native.lower().expect("lowers");
    let params: Vec<f64> = (0..logical.n_params())
        .map(|_| rng.random_range(-3.0..3.0))
        .collect();
    let inputs: Vec<f64> = (0..logical.n_inputs())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let w: Vec<f64> = (0..q).map(|_| rng.random_range(-1.0..1.0)).collect();
    let (z, g) = z_and_grad(logical, &params, &inputs, &w);
    // the native circuit's positions: logical k is read at measure[k]
    let mut wn = vec![0.0; q];
    for k in 0..q {
        wn[native.measure[k]] = w[k];
    }
    let native_params = lowered.native_params(&params).expect("native parameters");
    let (zn, gn) = z_and_grad(&lowered.circuit, &native_params, &inputs, &wn);
    let mut g_back = vec![0.0; params.len()];
    lowered.scatter_grad(&gn, &mut g_back);
    for k in 0..q {
        assert!(
            (zn[native.measure[k]] - z[k]).abs() < 1e-12,
            "{case}: ⟨Z_{k}⟩"
        );
    }
    assert!(max_abs(&g, &g_back) < 1e-11, "{case}: gradient");
}

#[test]
fn routed_policies_keep_expectations_and_gradients_on_every_shipped_device() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for name in ["manila", "brisbane", "torino"] {
        let dev = shipped(name).expect(name);
        for q in [3, 4, 5] {
            let logical = ring_policy(q, 2);
            let native = compile(&logical, &dev, &LayoutChoice::Auto).expect("compiles");
            assert_keeps_z_and_gradient(&logical, &native, &mut rng, &format!("{name} q={q}"));
            // the layout is a connected set of distinct physical qubits
            let mut l = native.layout.clone();
            l.sort_unstable();
            l.dedup();
            assert_eq!(l.len(), q);
        }
    }
}

#[test]
fn a_ring_on_a_line_needs_swaps_and_a_ring_on_a_triangle_none() {
    // a 3-ring on a line of 3: the closing CU3 needs one SWAP per re-upload, at most, and it
    // merges into the CU3 before it on its pair
    let line = device(3, "cx", &[[0, 1], [1, 0], [1, 2], [2, 1]]);
    let n = compile(&ring_policy(3, 1), &line, &LayoutChoice::Auto).expect("line");
    assert_eq!((n.swaps, n.merged_swaps), (0, 1));
    // CU3 = 2 CX; a SWAP merged into a CU3 = 1 CX more (alone it would be 3)
    assert_eq!(n.stats(&line).two_qubit, 3 * 2 + 1);
    let triangle = device(3, "cx", &[[0, 1], [1, 0], [1, 2], [2, 1], [0, 2], [2, 0]]);
    let n = compile(&ring_policy(3, 2), &triangle, &LayoutChoice::Auto).expect("triangle");
    assert_eq!((n.swaps, n.stats(&triangle).two_qubit), (0, 2 * 3 * 2));
}

/// Every arrangement of `0..n`.
fn placements(n: usize) -> Vec<Vec<usize>> {
    if n == 0 {
        return vec![Vec::new()];
    }
    let mut out = Vec::new();
    for p in placements(n - 1) {
        for i in 0..=p.len() {
            let mut q = p.clone();
            q.insert(i, n - 1);
            out.push(q);
        }
    }
    out
}

/// The fewest CX beyond the gates' own that run `rings` CU3 rings `(k, k+1 mod n)` on a
/// graph with `edges` (any initial placement): a SWAP costs 3, a SWAP of a gate's own pair
/// right after it 1 (merged into it), a gate nothing — a shortest-path search over (gates
/// done, placement) written apart from the router it checks.
fn fewest_extra_cx(n: usize, edges: &[[usize; 2]], rings: usize) -> usize {
    use std::cmp::Reverse;
    use std::collections::{BinaryHeap, HashSet};
    let coupled = |a: usize, b: usize| edges.contains(&[a, b]) || edges.contains(&[b, a]);
    let gates: Vec<(usize, usize)> = (0..rings)
        .flat_map(|_| (0..n).map(move |k| (k, (k + 1) % n)))
        .collect();
    let swapped = |at: &[usize], x: usize, y: usize| -> Vec<usize> {
        at.iter()
            .map(|&p| {
                if p == x {
                    y
                } else if p == y {
                    x
                } else {
                    p
                }
            })
            .collect()
    };
    // at[logical] = physical
    let mut heap: BinaryHeap<Reverse<(usize, usize, Vec<usize>)>> = placements(n)
        .into_iter()
        .map(|p| Reverse((0, 0, p)))
        .collect();
    let mut seen = HashSet::new();
    while let Some(Reverse((cost, g, at))) = heap.pop() {
        if !seen.insert((g, at.clone())) {
            continue;
        }
        if g == gates.len() {
            return cost;
        }
        let (a, b) = gates[g];
        if coupled(at[a], at[b]) {
            heap.push(Reverse((cost, g + 1, at.clone())));
            heap.push(Reverse((cost + 1, g + 1, swapped(&at, at[a], at[b]))));
        }
        for &[x, y] in edges {
            heap.push(Reverse((cost + 3, g, swapped(&at, x, y))));
        }
    }
    usize::MAX
}

#[test]
fn the_router_uses_the_fewest_cx_a_ring_allows() {
    // uniform errors: the least expected error is the fewest two-qubit gates (a one-qubit
    // gate's error is 1 % of theirs). On a path of 5 (manila's shape) and a T (a heavy-hex
    // degree-3 qubit with three neighbours, one of them continued), with SWAPs merged into the
    // gate before them where they can be.
    let line = [[0, 1], [1, 2], [2, 3], [3, 4]];
    let tee = [[0, 1], [1, 2], [2, 3], [1, 4]];
    for edges in [&line, &tee] {
        let want = fewest_extra_cx(5, edges, 4);
        let mut dev = device(5, "cz", edges);
        for g in &mut dev.gates {
            if g.name != "rz" {
                g.error = Some(if g.qubits.len() == 2 { 1e-2 } else { 1e-4 });
            }
        }
        for q in &mut dev.qubits {
            q.readout_error = 0.02;
        }
        let n = compile(&ring_policy(5, 4), &dev, &LayoutChoice::Auto).expect("compiles");
        assert_eq!(3 * n.swaps + n.merged_swaps, want, "{edges:?}");
        assert_eq!(n.stats(&dev).two_qubit, 4 * 5 * 2 + want, "{edges:?}");
        // a fixed placement is routed exactly from the identity: never fewer
        let fixed = compile(
            &ring_policy(5, 4),
            &dev,
            &LayoutChoice::Fixed((0..5).collect()),
        )
        .expect("fixed");
        assert!(fixed.stats(&dev).two_qubit >= 4 * 5 * 2 + want);
    }
    // without merging, the fewest SWAPs were 16 on the path and 13 on the T (48 and 39 CX);
    // merging does better on both
    assert!(fewest_extra_cx(5, &line, 4) < 48 && fewest_extra_cx(5, &tee, 4) < 39);
}

/// `c` followed by SWAPs that move logical qubit `k` to position `measure[k]`.
fn with_final_placement(c: &Circuit, measure: &[usize]) -> Circuit {
    let mut out = c.clone();
    let mut at: Vec<usize> = (0..measure.len()).collect();
    for (k, &want) in measure.iter().enumerate() {
        if at[k] != want {
            out.swap(at[k], want).expect("swap");
            let other = at
                .iter()
                .position(|&p| p == want)
                .expect("someone is there");
            at[other] = at[k];
            at[k] = want;
        }
    }
    out
}

#[test]
fn a_swap_merged_into_every_kind_that_takes_one_is_exact_on_every_basis() {
    // On a line 0–1–2 from the identity placement, a gate on (0, 1) then CNOT(0, 2): the
    // cheapest route merges the SWAP that brings 0 next to 2 into the gate (one CX) rather than
    // swapping 1 and 2 alone (three). The native circuit must equal the logical one followed
    // by the permutation it leaves, up to a global phase.
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let both = [[0, 1], [1, 0], [1, 2], [2, 1]];
    let orientations: [&[[usize; 2]]; 3] = [&both, &[[0, 1], [1, 2]], &[[1, 0], [2, 1]]];
    // every two-qubit kind but SWAP takes a merged SWAP
    let kinds: Vec<GateKind> = GateKind::ALL
        .into_iter()
        .filter(|k| k.n_wires() == 2 && *k != GateKind::SWAP)
        .collect();
    let mut checked = 0;
    for basis in ["cx", "ecr", "cz"] {
        for pairs in orientations {
            let dev = device(3, basis, pairs);
            for &kind in &kinds {
                for wires in [[0, 1], [1, 0]] {
                    let mut logical = Circuit::with_slots(3, 3, 3).expect("circuit");
                    let angles: Vec<Angle> =
                        (0..kind.n_angles()).map(|j| angle(j, &mut rng)).collect();
                    logical.push(kind, &wires, &angles).expect("push");
                    logical.cnot(0, 2).expect("cnot");
                    let fixed = LayoutChoice::Fixed(vec![0, 1, 2]);
                    let native = compile(&logical, &dev, &fixed).expect("compiles");
                    let case = format!("{basis} {pairs:?} {kind:?} {wires:?}");
                    assert_eq!((native.swaps, native.merged_swaps), (0, 1), "{case}");
                    let lowered = native.lower().expect("lowers");
                    let params: Vec<f64> = (0..3).map(|_| rng.random_range(-4.0..4.0)).collect();
                    let inputs: Vec<f64> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
                    let want = unitary(
                        &with_final_placement(&logical, &native.measure),
                        &params,
                        &inputs,
                    );
                    let got = unitary(
                        &lowered.circuit,
                        &lowered.native_params(&params).expect("native parameters"),
                        &inputs,
                    );
                    let d = phase_distance(&got, &want);
                    assert!(d < 1e-12, "{case}: distance {d}");
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 3 * 3 * 6 * 2);
}

#[test]
fn above_six_qubits_the_greedy_router_merges_a_swap_into_the_gate_before_it() {
    // A 7-ring on a line of 7 from the identity: the closing CU3(6, 0) moves logical 6 along
    // 6 → 5 → … → 1 (five SWAPs); the first is on the pair of the CU3(5, 6) just before it and
    // merges into it: 7 CU3 (14 CX) + 4 SWAPs (12) + 1.
    const { assert!(qdevice::EXACT_MAX_QUBITS < 7) };
    let edges: Vec<[usize; 2]> = (0..6).map(|k| [k, k + 1]).collect();
    let dev = device(7, "cx", &edges);
    let fixed = LayoutChoice::Fixed((0..7).collect());
    let n = compile(&ring_policy(7, 1), &dev, &fixed).expect("compiles");
    assert_eq!((n.swaps, n.merged_swaps), (4, 1));
    assert_eq!(n.stats(&dev).two_qubit, 14 + 12 + 1);
    // two re-uploads (one-qubit gates between the rings): ⟨Z⟩ and its gradient as logical
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let logical = ring_policy(7, 2);
    let native = compile(&logical, &dev, &fixed).expect("compiles");
    assert!(native.merged_swaps >= 2, "{}", native.merged_swaps);
    assert_keeps_z_and_gradient(&logical, &native, &mut rng, "7-ring, greedy");
}

#[test]
fn the_auto_layout_prefers_the_better_qubits() {
    // a line 0-1-2-3 whose edge 0-1 is bad: two qubits for a CNOT go on 2-3 (errors 0.01 + i·1e-3
    // grow with the pair index, so the first pair is best unless spoiled)
    let mut dev = device(4, "cx", &[[0, 1], [1, 2], [2, 3]]);
    dev.gates
        .iter_mut()
        .filter(|g| g.qubits == [0, 1])
        .for_each(|g| g.error = Some(0.5));
    let mut c = Circuit::new(2).expect("c");
    c.cnot(0, 1).expect("cx");
    let n = compile(&c, &dev, &LayoutChoice::Auto).expect("compiles");
    assert_eq!(n.layout, vec![1, 2]);
}

#[test]
fn bad_layouts_are_errors_naming_what_is_missing() {
    let dev = shipped("brisbane").expect("brisbane");
    let mut c = Circuit::new(2).expect("c");
    c.cnot(0, 1).expect("cx");
    let err = compile(&c, &dev, &LayoutChoice::Fixed(vec![0, 5])).expect_err("an error");
    assert_eq!(
        err,
        DeviceError::MissingEdge {
            backend: "ibm_brisbane".into(),
            edge: [0, 5]
        }
    );
    assert!(err.to_string().contains("lacks the edge [0, 5]"));
    for (layout, says) in [
        (vec![0], "1 qubits for a 2-qubit circuit"),
        (vec![0, 0], "qubit 0 appears twice"),
        (vec![0, 127], "qubit 127 does not exist"),
    ] {
        match compile(&c, &dev, &LayoutChoice::Fixed(layout)) {
            Err(DeviceError::Layout { message, .. }) => {
                assert!(message.contains(says), "{message}")
            }
            other => panic!("{other:?}"),
        }
    }
}
