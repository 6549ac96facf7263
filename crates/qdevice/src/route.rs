//! Layout and routing: a logical qsim circuit placed on `n` physical qubits of a device and
//! translated into native gates ([`compile`]).
//!
//! - **Layout.** `Auto` tries every connected set of `n` qubits of the coupling map (the ESU
//!   enumeration of Wernicke, 2006); each is routed and scored by its expected error,
//!   `Σ −ln(1 − e)` over its native gates' calibrated errors plus `−ln(1 − r)` per measured
//!   qubit (`r` its readout error); the lowest wins (ties: the first in enumeration order).
//!   `Fixed` uses the given physical qubits with logical qubit `k` on the `k`-th.
//! - **Routing.** For `n ≤ 6` ([`EXACT_MAX_QUBITS`]) exact ([`crate::optimal`]): among all
//!   SWAP insertions between the gates (kept in circuit order; a SWAP right after a two-qubit
//!   gate on its pair merged into it, [`crate::native`]) and, with `Auto`, all initial
//!   placements on the set, the one of least expected error. Wider circuits: a two-qubit
//!   gate on qubits that are not coupled moves its first qubit along a shortest path (inside
//!   the layout) with SWAPs until they are, from the identity placement (the first SWAP
//!   merged into the last two-qubit gate when that gate is on its pair). Either way the
//!   permutation is kept, never undone, and the measurement reads each logical qubit where it
//!   ends ([`NativeCircuit::measure`]). With no path inside the layout the result is an error
//!   naming the missing edge.

use std::collections::{HashMap, VecDeque};

use qsim::{Circuit, GateKind, Op};

use crate::native::{NativeOp, Translator, merges_swap};
use crate::optimal::{NoRoute, Start, route_exact};
use crate::{Device, DeviceError, TwoQubitBasis};

/// How the physical qubits are chosen.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LayoutChoice {
    /// The noise-aware search of the module docs.
    Auto,
    /// These physical qubits, logical qubit `k` on the `k`-th.
    Fixed(Vec<usize>),
}

/// A circuit in native gates on a device.
#[derive(Debug, Clone, PartialEq)]
pub struct NativeCircuit {
    /// The two-qubit basis gate.
    pub basis: TwoQubitBasis,
    /// Physical qubit of each position (the ops' wires are positions).
    pub layout: Vec<usize>,
    /// The native gates, in order.
    pub ops: Vec<NativeOp>,
    /// The position each logical qubit is measured at (after routing's permutation).
    pub measure: Vec<usize>,
    /// Logical parameter slots (of the qsim circuit compiled).
    pub n_params: usize,
    /// Logical input slots.
    pub n_inputs: usize,
    /// SWAPs routing inserted on their own (three CX each).
    pub swaps: usize,
    /// SWAPs routing merged into the two-qubit gate before them (one CX more than the gate).
    pub merged_swaps: usize,
}

/// Per forward pass: what the native circuit costs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct NativeStats {
    /// `sx` and `x` gates.
    pub one_qubit: usize,
    /// Virtual `rz` gates.
    pub rz: usize,
    /// Native two-qubit gates.
    pub two_qubit: usize,
    /// SWAPs inserted by routing on their own (three CX each, counted above).
    pub swaps: usize,
    /// SWAPs merged into the gate before them (one CX each, counted above).
    pub merged_swaps: usize,
    /// Layers of non-virtual gates in the as-soon-as-possible schedule.
    pub depth: usize,
    /// Duration of that schedule from the calibrated lengths (ns; readout excluded).
    pub duration_ns: f64,
    /// Π (1 − error) over the gates and `1 − readout error` over measured qubits.
    pub expected_fidelity: f64,
}

/// A logical gate placed on positions, a routing SWAP, or a two-qubit gate followed by a
/// SWAP of its positions merged into it ([`crate::native`]).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Placed {
    Op(usize, [usize; 2]),
    Swap(usize, usize),
    OpSwap(usize, [usize; 2]),
}

/// Whether the basis gate is calibrated on physical `(a, b)`.
fn calibrated(device: &Device, basis: TwoQubitBasis, a: usize, b: usize) -> bool {
    device.gate(basis.name(), &[a, b]).is_some()
}

/// Undirected adjacency of the physical qubits through calibrated basis gates.
fn coupling(device: &Device, basis: TwoQubitBasis) -> Vec<Vec<usize>> {
    let mut adj = vec![Vec::new(); device.n_qubits()];
    for g in &device.gates {
        if g.name == basis.name() {
            let (a, b) = (g.qubits[0], g.qubits[1]);
            if !adj[a].contains(&b) {
                adj[a].push(b);
                adj[b].push(a);
            }
        }
    }
    for a in &mut adj {
        a.sort_unstable();
    }
    adj
}

/// Every connected set of `k` vertices, each sorted (ESU).
fn connected_subsets(adj: &[Vec<usize>], k: usize) -> Vec<Vec<usize>> {
    fn extend(
        adj: &[Vec<usize>],
        k: usize,
        v: usize,
        sub: &mut Vec<usize>,
        mut ext: Vec<usize>,
        out: &mut Vec<Vec<usize>>,
    ) {
        if sub.len() == k {
            let mut s = sub.clone();
            s.sort_unstable();
            out.push(s);
            return;
        }
        while let Some(w) = ext.pop() {
            let mut next = ext.clone();
            for &u in &adj[w] {
                let exclusive = u > v
                    && !sub.contains(&u)
                    && u != w
                    && !sub.iter().any(|&s| adj[s].contains(&u))
                    && !next.contains(&u);
                if exclusive {
                    next.push(u);
                }
            }
            sub.push(w);
            extend(adj, k, v, sub, next, out);
            sub.pop();
        }
    }
    let mut out = Vec::new();
    for v in 0..adj.len() {
        let ext: Vec<usize> = adj[v].iter().copied().filter(|&u| u > v).collect();
        extend(adj, k, v, &mut vec![v], ext, &mut out);
    }
    out
}

/// Shortest path between positions `from` and `to` in the layout's coupling graph.
fn path(adj: &[Vec<bool>], from: usize, to: usize) -> Option<Vec<usize>> {
    let n = adj.len();
    let mut prev = vec![usize::MAX; n];
    let mut queue = VecDeque::from([from]);
    prev[from] = from;
    while let Some(p) = queue.pop_front() {
        if p == to {
            let mut route = vec![to];
            while *route.last()? != from {
                route.push(prev[*route.last()?]);
            }
            route.reverse();
            return Some(route);
        }
        for q in 0..n {
            if adj[p][q] && prev[q] == usize::MAX {
                prev[q] = p;
                queue.push_back(q);
            }
        }
    }
    None
}

/// Routes `ops` with logical qubit `k` starting at position `place[k]`; returns the placed
/// ops and each logical qubit's final position, or the first unroutable pair of positions.
fn route(
    ops: &[Op],
    adj: &[Vec<bool>],
    place: &[usize],
) -> Result<(Vec<Placed>, Vec<usize>), (usize, usize)> {
    let mut pos_of = place.to_vec();
    let mut log_at = vec![usize::MAX; adj.len()];
    for (l, &p) in place.iter().enumerate() {
        log_at[p] = l;
    }
    let mut out = Vec::with_capacity(ops.len());
    for (i, op) in ops.iter().enumerate() {
        let w = op.wires();
        if w.len() == 1 {
            out.push(Placed::Op(i, [pos_of[w[0]], 0]));
            continue;
        }
        let (pa, pb) = (pos_of[w[0]], pos_of[w[1]]);
        if !adj[pa][pb] {
            let route = path(adj, pa, pb).ok_or((pa, pb))?;
            for step in route.windows(2).take(route.len() - 2) {
                let (x, y) = (step[0], step[1]);
                if !merge_swap(&mut out, ops, (x, y)) {
                    out.push(Placed::Swap(x, y));
                }
                let (lx, ly) = (log_at[x], log_at[y]);
                log_at.swap(x, y);
                if lx != usize::MAX {
                    pos_of[lx] = y;
                }
                if ly != usize::MAX {
                    pos_of[ly] = x;
                }
            }
        }
        out.push(Placed::Op(i, [pos_of[w[0]], pos_of[w[1]]]));
    }
    Ok((out, pos_of))
}

/// Merges `SWAP(x, y)`, about to follow `out`, into the last two-qubit gate of `out` when that
/// gate is on positions `{x, y}` and its kind takes a merged SWAP ([`crate::native`]): the
/// one-qubit gates after it commute with the SWAP once their position `x` or `y` is exchanged.
/// Returns whether it merged.
fn merge_swap(out: &mut [Placed], ops: &[Op], (x, y): (usize, usize)) -> bool {
    let one_qubit = |p: &Placed| matches!(*p, Placed::Op(i, _) if ops[i].wires().len() == 1);
    let Some(last) = out.iter().rposition(|p| !one_qubit(p)) else {
        return false;
    };
    let Placed::Op(i, [a, b]) = out[last] else {
        return false;
    };
    if !(merges_swap(ops[i].kind()) && ((a, b) == (x, y) || (a, b) == (y, x))) {
        return false;
    }
    out[last] = Placed::OpSwap(i, [a, b]);
    for p in &mut out[last + 1..] {
        if let Placed::Op(_, [w, _]) = p {
            *w = exchanged(*w, x, y);
        }
    }
    true
}

/// Position `p` after a SWAP of positions `x` and `y`.
pub(crate) fn exchanged(p: usize, x: usize, y: usize) -> usize {
    match p {
        _ if p == x => y,
        _ if p == y => x,
        _ => p,
    }
}

/// The calibrated error of a native gate on physical qubits (`rz` is virtual: 0), or `None`
/// when the device has no such gate there.
fn native_error(device: &Device, op: &NativeOp, layout: &[usize]) -> Option<f64> {
    if let NativeOp::Rz { .. } = op {
        return Some(0.0);
    }
    let qubits: Vec<usize> = op.wires().iter().map(|&p| layout[p]).collect();
    device
        .gate(op.name(), &qubits)
        .map(|g| g.error.unwrap_or(0.0))
}

/// `−ln(1 − e)`, infinite for `e = 1`.
fn neg_log_fidelity(e: f64) -> f64 {
    -(1.0 - e).ln()
}

/// One candidate: a set of physical qubits and a placement, scored.
struct Candidate {
    layout: Vec<usize>,
    placed: Vec<Placed>,
    measure: Vec<usize>,
    cost: f64,
}

/// Translates placed ops into native gates on `layout`.
fn translate(
    ops: &[Op],
    placed: &[Placed],
    device: &Device,
    basis: TwoQubitBasis,
    layout: &[usize],
) -> Vec<NativeOp> {
    let oriented = |a: usize, b: usize| calibrated(device, basis, layout[a], layout[b]);
    let mut t = Translator {
        basis,
        oriented: &oriented,
        out: Vec::new(),
    };
    for p in placed {
        match *p {
            Placed::Op(i, w) => t.op(&ops[i], &w[..ops[i].kind().n_wires()]),
            Placed::Swap(a, b) => t.swap(a, b),
            Placed::OpSwap(i, w) => t.op_then_swap(&ops[i], &w),
        }
    }
    t.out
}

/// The native cost `Σ −ln(1 − e)` of placed ops on a layout, memoised by gate kind and
/// physical qubits (the memo serves every layout of one compilation).
pub(crate) struct OpCosts<'a> {
    ops: &'a [Op],
    device: &'a Device,
    basis: TwoQubitBasis,
    layout: &'a [usize],
    /// By gate kind (SWAP for a routing SWAP), physical qubits, and whether a SWAP is merged.
    memo: &'a mut HashMap<(GateKind, [usize; 2], bool), f64>,
}

impl OpCosts<'_> {
    /// The cost of one placed op.
    pub(crate) fn of(&mut self, p: &Placed) -> f64 {
        let (kind, w, merged) = match *p {
            Placed::Op(i, w) => (self.ops[i].kind(), w, false),
            Placed::Swap(a, b) => (GateKind::SWAP, [a, b], false),
            Placed::OpSwap(i, w) => (self.ops[i].kind(), w, true),
        };
        let second = if kind.n_wires() == 1 {
            usize::MAX
        } else {
            self.layout[w[1]]
        };
        let key = (kind, [self.layout[w[0]], second], merged);
        if let Some(&c) = self.memo.get(&key) {
            return c;
        }
        let natives = translate(
            self.ops,
            std::slice::from_ref(p),
            self.device,
            self.basis,
            self.layout,
        );
        let c = natives
            .iter()
            .map(|n| {
                native_error(self.device, n, self.layout).map_or(f64::INFINITY, neg_log_fidelity)
            })
            .sum();
        self.memo.insert(key, c);
        c
    }

    /// The readout's share of the score: every measured position's `−ln(1 − r)`.
    fn readout(&self, measure: &[usize]) -> f64 {
        measure
            .iter()
            .map(|&p| neg_log_fidelity(self.device.qubits[self.layout[p]].readout_error))
            .sum()
    }

    /// The expected error of a candidate (module docs).
    fn score(&mut self, placed: &[Placed], measure: &[usize]) -> f64 {
        placed.iter().map(|p| self.of(p)).sum::<f64>() + self.readout(measure)
    }
}

/// Every permutation of `0..n` in lexicographic order.
pub(crate) fn permutations(n: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut p: Vec<usize> = (0..n).collect();
    loop {
        out.push(p.clone());
        let Some(i) = (0..n.saturating_sub(1)).rev().find(|&i| p[i] < p[i + 1]) else {
            return out;
        };
        let j = (i + 1..n).rev().find(|&j| p[j] > p[i]).unwrap_or(i);
        p.swap(i, j);
        p[i + 1..].reverse();
    }
}

/// Position adjacency of a layout.
fn layout_adjacency(layout: &[usize], coupling: &[Vec<usize>]) -> Vec<Vec<bool>> {
    layout
        .iter()
        .map(|&a| layout.iter().map(|b| coupling[a].contains(b)).collect())
        .collect()
}

fn check_fixed(layout: &[usize], n: usize, device: &Device) -> Result<(), DeviceError> {
    let bad = |message: String| DeviceError::Layout {
        backend: device.provenance.backend.clone(),
        message,
    };
    if layout.len() != n {
        return Err(bad(format!(
            "{} qubits for a {n}-qubit circuit",
            layout.len()
        )));
    }
    for (i, &q) in layout.iter().enumerate() {
        if q >= device.n_qubits() {
            return Err(bad(format!(
                "qubit {q} does not exist (the device has {})",
                device.n_qubits()
            )));
        }
        if layout[..i].contains(&q) {
            return Err(bad(format!("qubit {q} appears twice")));
        }
    }
    Ok(())
}

/// Circuits of at most this many qubits are routed exactly ([`crate::optimal`]); wider ones by
/// the greedy shortest-path router from the identity placement.
pub const EXACT_MAX_QUBITS: usize = 6;

/// Places, routes and translates `circuit` (gates only; its channels are ignored) on
/// `device`.
pub fn compile(
    circuit: &Circuit,
    device: &Device,
    choice: &LayoutChoice,
) -> Result<NativeCircuit, DeviceError> {
    let basis = device.two_qubit_basis()?;
    let coupling = coupling(device, basis);
    let n = circuit.n_qubits();
    let ops = circuit.ops();
    let fixed = matches!(choice, LayoutChoice::Fixed(_));
    let sets = match choice {
        LayoutChoice::Fixed(l) => {
            check_fixed(l, n, device)?;
            vec![l.clone()]
        }
        LayoutChoice::Auto => connected_subsets(&coupling, n),
    };
    let mut memo = HashMap::new();
    let mut best: Option<Candidate> = None;
    for layout in sets {
        let adj = layout_adjacency(&layout, &coupling);
        let mut costs = OpCosts {
            ops,
            device,
            basis,
            layout: &layout,
            memo: &mut memo,
        };
        let routed = if n <= EXACT_MAX_QUBITS {
            let start = if fixed { Start::Identity } else { Start::Free };
            let all: Vec<usize> = (0..n).collect();
            let bound = best
                .as_ref()
                .map_or(f64::INFINITY, |b| b.cost - costs.readout(&all));
            match route_exact(ops, &adj, start, bound, &mut costs) {
                Ok(r) => Ok(Some((r.placed, r.measure))),
                Err(NoRoute::Bound) => Ok(None),
                // the greedy router names the pair that cannot meet
                Err(NoRoute::Unreachable) => route(ops, &adj, &all).map(|_| None),
            }
        } else {
            route(ops, &adj, &(0..n).collect::<Vec<_>>()).map(Some)
        };
        let (placed, measure) = match routed {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err((a, b)) if fixed => {
                return Err(DeviceError::MissingEdge {
                    backend: device.provenance.backend.clone(),
                    edge: [layout[a], layout[b]],
                });
            }
            Err(_) => continue,
        };
        let cost = costs.score(&placed, &measure);
        if best.as_ref().is_none_or(|b| cost < b.cost) {
            best = Some(Candidate {
                layout: layout.clone(),
                placed,
                measure,
                cost,
            });
        }
    }
    let Some(best) = best else {
        return Err(DeviceError::Layout {
            backend: device.provenance.backend.clone(),
            message: format!("no connected set of {n} qubits"),
        });
    };
    let native = translate(ops, &best.placed, device, basis, &best.layout);
    for op in &native {
        if native_error(device, op, &best.layout).is_none() {
            let qubits: Vec<usize> = op.wires().iter().map(|&p| best.layout[p]).collect();
            return Err(DeviceError::Uncalibrated {
                backend: device.provenance.backend.clone(),
                gate: op.name().to_string(),
                qubits,
            });
        }
    }
    let count = |merged: bool| {
        best.placed
            .iter()
            .filter(|p| match p {
                Placed::Swap(..) => !merged,
                Placed::OpSwap(..) => merged,
                Placed::Op(..) => false,
            })
            .count()
    };
    let (swaps, merged_swaps) = (count(false), count(true));
    Ok(NativeCircuit {
        basis,
        layout: best.layout,
        ops: native,
        measure: best.measure,
        n_params: circuit.n_params(),
        n_inputs: circuit.n_inputs(),
        swaps,
        merged_swaps,
    })
}

impl NativeCircuit {
    /// Physical qubit each logical qubit is measured on.
    pub fn measured_physical(&self) -> Vec<usize> {
        self.measure.iter().map(|&p| self.layout[p]).collect()
    }

    /// Gate counts, depth, duration and expected fidelity from `device`'s calibration (the
    /// device it was compiled for).
    pub fn stats(&self, device: &Device) -> NativeStats {
        let mut s = NativeStats {
            one_qubit: 0,
            rz: 0,
            two_qubit: 0,
            swaps: self.swaps,
            merged_swaps: self.merged_swaps,
            depth: 0,
            duration_ns: 0.0,
            expected_fidelity: 1.0,
        };
        let mut time = vec![0.0f64; self.layout.len()];
        let mut layer = vec![0usize; self.layout.len()];
        for op in &self.ops {
            match op {
                NativeOp::Rz { .. } => {
                    s.rz += 1;
                    continue;
                }
                NativeOp::Two { .. } => s.two_qubit += 1,
                _ => s.one_qubit += 1,
            }
            let w = op.wires();
            let qubits: Vec<usize> = w.iter().map(|&p| self.layout[p]).collect();
            let cal = device.gate(op.name(), &qubits);
            s.expected_fidelity *= 1.0 - cal.and_then(|g| g.error).unwrap_or(0.0);
            let start = w.iter().map(|&p| time[p]).fold(0.0, f64::max);
            let depth = w.iter().map(|&p| layer[p]).max().unwrap_or(0) + 1;
            for &p in &w {
                time[p] = start + cal.map_or(0.0, |g| g.length_ns);
                layer[p] = depth;
            }
        }
        for &p in &self.measure {
            let q = &device.qubits[self.layout[p]];
            s.expected_fidelity *= 1.0 - q.readout_error;
        }
        s.depth = layer.into_iter().max().unwrap_or(0);
        s.duration_ns = time.into_iter().fold(0.0, f64::max);
        s
    }
}
