//! Grouping the compiled steps into passes: maximal runs of consecutive steps on at most two
//! wires, each run as one sweep over the groups of 16 (two wires) or 4 (one wire) entries of
//! its wires. Inside a group the steps are local operations: a rotation on the local index
//! triples `(X, Y, Z)` of its wire, a Clifford as a relabelling of the 16 local slots (which
//! slot holds which Pauli pair; its signs as negations), a channel on the local quadruples
//! `(I, X, Y, Z)` of its wire, a two-qubit depolarizing channel — `f` on the 15 slots that
//! are not the identity pair — as `f` times a scaling of the identity pair's slot by `1/f`
//! (the factor `f` taken out of every pass into the simulator's `pair_scale`; in the pass of
//! the gate before it, so it costs no sweep and one multiplication per group).

use super::compile::{Clifford, Piece, Step};
use super::compose::Comp;
use super::kernels::channel_factors;

/// A step of a pass on the local entries of one group (`4·d_a + d_b` for the pass's wires
/// `[a, b]`, `d_a` for a one-wire pass).
#[derive(Debug, Clone, Copy)]
pub(super) enum LOp {
    /// A composite (see [`RotOp`]).
    Rot(RotOp),
    /// The entries `slots[..n]` change sign (what is left of a Clifford once its
    /// permutation is a relabelling of the local entries).
    Neg { slots: [u8; 16], n: u8 },
    /// A channel with factors `f = (fx, fy, fz, iz)` on the local quadruples `quad[..nq]`
    /// (channels moved into a composite are not here: it carries them).
    Chan {
        quad: [[u8; 4]; 4],
        nq: u8,
        f: [f64; 4],
    },
    /// A two-qubit depolarizing channel on the pass's two wires — every local entry but the
    /// identity pair (slot 0, which every Clifford keeps in place) scaled by `f` — run as the
    /// identity pair scaled by `inv = 1/f`, `f` itself in the simulator's `pair_scale`.
    Pair { f: f64, inv: f64 },
}

/// Composite `ci` on the local quadruples `(I, X, Y, Z)` `quad[..nt]` of a group (the map
/// reads `I` only when `affine`), of the shape `shape` (see [`Shape`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct RotOp {
    pub(super) ci: usize,
    pub(super) quad: [[u8; 4]; 4],
    pub(super) nt: u8,
    pub(super) shape: Shape,
    pub(super) affine: bool,
}

impl RotOp {
    /// Its quadruples as block offsets (`offs`: the offset of every local slot), and how many.
    #[inline(always)]
    pub(super) fn quads(&self, offs: &[usize; 16]) -> ([[usize; 4]; 4], usize) {
        let n = self.nt as usize;
        let mut t = [[0usize; 4]; 4];
        for (d, s) in t.iter_mut().zip(&self.quad[..n]) {
            *d = s.map(|q| offs[q as usize & 15]);
        }
        (t, n)
    }
}

/// Which entries of a rotation piece's matrix can be non-zero (a composite's diagonal channels
/// keep them): the kernels skip the others, and the adjoint accumulates only the entries of
/// `M` its derivative reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Shape {
    /// Any rotation.
    Full,
    /// `Ry(a₀)`: mixes X and Z.
    Xz,
    /// `Rz(a₁ + a₂)` (`a₀ ≡ 0`): mixes X and Y.
    Xy,
}

impl Shape {
    /// The shape of piece `p`'s rotation for every angle.
    pub(super) fn of(p: &Piece) -> Shape {
        if p.ry_only {
            Shape::Xz
        } else if p.a[0] == [0.0; 3] && p.b[0] == 0.0 {
            Shape::Xy
        } else {
            Shape::Full
        }
    }

    /// The shape of a product of rotations of shapes `self` and `other`.
    pub(super) fn join(self, other: Shape) -> Shape {
        if self == other { self } else { Shape::Full }
    }
}

/// Consecutive steps on at most two wires, run as one sweep over the block.
#[derive(Debug, Clone)]
pub(super) struct Local {
    /// Local entries: 4 (one wire) or 16 (two wires).
    pub(super) g: usize,
    pub(super) ops: Vec<LOp>,
    /// The first index of every group the pass runs (digits of the pass's wires 0): the
    /// groups where the adjoint sweep's observable can be non-zero first, `n_obs` of them.
    pub(super) bases: Vec<u32>,
    pub(super) n_obs: usize,
    /// Offset of slot `q` from its group's base, and where the entry slot `q` holds at the
    /// end of the pass belongs (`soffs[phys[q]] = offs[q]`: the Cliffords' permutations
    /// relabel the slots; `soffs == offs` when they cancel, as in a CU3).
    pub(super) offs: [usize; 16],
    pub(super) soffs: [usize; 16],
    /// Rotation ops, and those with a gradient.
    pub(super) n_rot: usize,
    pub(super) n_grad: usize,
}

/// One sweep over the groups of the block.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // a few dozen per circuit, built once
pub(super) enum Pass {
    Local(Local),
    /// A channel whose input is kept on the tape (step index into the steps).
    Tape(usize),
}

/// The wires a step touches.
fn step_wires(st: &Step, comps: &[Comp], cliffs: &[Clifford]) -> ([usize; 2], usize) {
    match *st {
        Step::Rot(ci) => ([comps[ci].wire, 0], 1),
        Step::Cliff(ci) => ([cliffs[ci].w0, cliffs[ci].w1], 2),
        Step::Channel { wire, .. } | Step::Chans { wire, .. } => ([wire, 0], 1),
        Step::Pair { wires, .. } => (wires, 2),
    }
}

/// The steps grouped into passes (greedily: a step joins the current pass while the pass
/// stays on at most two wires; a tape channel is a pass of its own).
pub(super) fn passes(steps: &[Step], comps: &[Comp], cliffs: &[Clifford], n: usize) -> Vec<Pass> {
    let mut out = Vec::new();
    let mut cur: Vec<usize> = Vec::new();
    let mut wires: Vec<usize> = Vec::new();
    for (i, st) in steps.iter().enumerate() {
        if let Step::Channel { slot: Some(_), .. } | Step::Pair { slot: Some(_), .. } = st {
            if !cur.is_empty() {
                out.push(local_pass(&cur, &wires, steps, comps, cliffs, n));
            }
            (cur, wires) = (Vec::new(), Vec::new());
            out.push(Pass::Tape(i));
            continue;
        }
        let (sw, k) = step_wires(st, comps, cliffs);
        let mut union = wires.clone();
        for &x in &sw[..k] {
            if !union.contains(&x) {
                union.push(x);
            }
        }
        if union.len() > 2 {
            out.push(local_pass(&cur, &wires, steps, comps, cliffs, n));
            cur.clear();
            union = sw[..k].to_vec();
        }
        cur.push(i);
        wires = union;
    }
    if !cur.is_empty() {
        out.push(local_pass(&cur, &wires, steps, comps, cliffs, n));
    }
    skip_zero_groups(&mut out, steps, n);
    order_by_observable(&mut out, steps, n);
    out
}

/// Drops from every pass the groups that are zero whatever the angles: the initial state
/// `|0…0⟩⟨0…0|` has its support on `{I, Z}ⁿ`, and a pass can make non-zero only the groups
/// where some entry is non-zero before it (every step acts within a group), so the first
/// passes sweep a fraction of the block. Exact in both sweeps: a dropped group stays zero
/// forward, and the adjoint sweep, running the same groups, reads only entries that every
/// later pass runs (an entry non-zero before a pass lies in one of its kept groups); the
/// accumulators lose only products with exact zeros.
fn skip_zero_groups(passes: &mut [Pass], steps: &[Step], n: usize) {
    let stride = |k: usize| 1usize << (2 * (n - 1 - k));
    let mut live: Vec<bool> = (0..1usize << (2 * n))
        .map(|e| (0..n).all(|k| matches!((e / stride(k)) % 4, 0 | 3)))
        .collect();
    for pass in passes {
        if let Pass::Local(l) = pass {
            l.bases
                .retain(|&b| l.offs[..l.g].iter().any(|&o| live[b as usize + o]));
            l.n_obs = l.bases.len();
        }
        spread(pass, steps, n, &mut live);
    }
}

/// Puts first in every pass the groups where the adjoint sweep's observable can be
/// non-zero — it starts on the strings `Z_k` and, run backwards, a pass makes non-zero only
/// groups where it is non-zero after the pass — and counts them (`n_obs`): in the others
/// the adjoint only un-applies the state (the observable there is zero, so are its
/// products in the accumulators).
fn order_by_observable(passes: &mut [Pass], steps: &[Step], n: usize) {
    let stride = |k: usize| 1usize << (2 * (n - 1 - k));
    let mut live = vec![false; 1usize << (2 * n)];
    for k in 0..n {
        live[3 * stride(k)] = true;
    }
    for pass in passes.iter_mut().rev() {
        if let Pass::Local(l) = pass {
            let (obs, rest): (Vec<u32>, Vec<u32>) = l
                .bases
                .iter()
                .partition(|&&b| l.offs[..l.g].iter().any(|&o| live[b as usize + o]));
            l.n_obs = obs.len();
            l.bases = obs.into_iter().chain(rest).collect();
        }
        spread(pass, steps, n, &mut live);
    }
}

/// Marks `live` every entry of the groups of `pass` (the quadruples of a tape channel's
/// wire) that hold a `live` entry: what can be non-zero after the pass.
fn spread(pass: &Pass, steps: &[Step], n: usize, live: &mut [bool]) {
    let (bases, offs): (Vec<usize>, Vec<usize>) = match pass {
        Pass::Local(l) => (
            l.bases.iter().map(|&b| b as usize).collect(),
            l.offs[..l.g].to_vec(),
        ),
        &Pass::Tape(i) => {
            // A diagonal pair channel makes nothing non-zero.
            let Step::Channel { wire, .. } = steps[i] else {
                return;
            };
            let s = 1usize << (2 * (n - 1 - wire));
            let b = (0..live.len())
                .filter(|&e| (e / s).is_multiple_of(4))
                .collect();
            (b, (0..4).map(|d| d * s).collect())
        }
    };
    for b in bases {
        if offs.iter().any(|&o| live[b + o]) {
            for &o in &offs {
                live[b + o] = true;
            }
        }
    }
}

/// The pass of steps `idx` on `wires` (one or two).
fn local_pass(
    idx: &[usize],
    wires: &[usize],
    steps: &[Step],
    comps: &[Comp],
    cliffs: &[Clifford],
    n: usize,
) -> Pass {
    let stride = |k: usize| 1usize << (2 * (n - 1 - k));
    let two = wires.len() == 2;
    let g = if two { 16 } else { 4 };
    // Local index of digits (d_a, d_b).
    let loc = |da: usize, db: usize| if two { 4 * da + db } else { da } as u8;
    // The local quadruples of wire `x`'s digits.
    let digits_of = |x: usize| -> ([[u8; 4]; 4], u8) {
        let mut out = [[0u8; 4]; 4];
        let others = if two { 4 } else { 1 };
        for (o, row) in out.iter_mut().enumerate().take(others) {
            for (d, slot) in row.iter_mut().enumerate() {
                *slot = if x == wires[0] { loc(d, o) } else { loc(o, d) };
            }
        }
        (out, others as u8)
    };
    let mut ops = Vec::new();
    let (mut n_rot, mut n_grad) = (0, 0);
    // phys[q]: the slot holding local entry q now.
    let mut phys: [u8; 16] = std::array::from_fn(|q| q as u8);
    let at = |q: [[u8; 4]; 4], phys: &[u8; 16]| q.map(|r| r.map(|e| phys[e as usize]));
    for &i in idx {
        match steps[i] {
            Step::Rot(ci) => {
                let (q, nt) = digits_of(comps[ci].wire);
                n_rot += 1;
                n_grad += usize::from(comps[ci].grad);
                ops.push(LOp::Rot(RotOp {
                    ci,
                    quad: at(q, &phys),
                    nt,
                    shape: comps[ci].shape,
                    affine: comps[ci].affine,
                }));
            }
            Step::Cliff(ci) => {
                let (perm, sign) = local_perm(&cliffs[ci], wires);
                let mut next = phys;
                let (mut slots, mut n) = ([0u8; 16], 0);
                for q in 0..16 {
                    next[perm[q] as usize] = phys[q];
                    if sign[q] < 0.0 {
                        slots[n] = phys[q];
                        n += 1;
                    }
                }
                phys = next;
                if n > 0 {
                    ops.push(LOp::Neg { slots, n: n as u8 });
                }
            }
            Step::Channel { wire, ch, .. } => {
                let (quad, nq) = digits_of(wire);
                let (fx, fy, fz, iz) = channel_factors(&ch);
                ops.push(LOp::Chan {
                    quad: at(quad, &phys),
                    nq,
                    f: [fx, fy, fz, iz],
                });
            }
            Step::Chans { wire, f } => {
                let (quad, nq) = digits_of(wire);
                ops.push(LOp::Chan {
                    quad: at(quad, &phys),
                    nq,
                    f,
                });
            }
            Step::Pair { f, .. } => ops.push(LOp::Pair { f, inv: 1.0 / f }),
        }
    }
    let mut offs = [0usize; 16];
    for (q, o) in offs.iter_mut().enumerate().take(g) {
        *o = if two {
            (q / 4) * stride(wires[0]) + (q % 4) * stride(wires[1])
        } else {
            q * stride(wires[0])
        };
    }
    let mut soffs = offs;
    for q in 0..g {
        soffs[phys[q] as usize] = offs[q];
    }
    let len = 1usize << (2 * n);
    let bases: Vec<u32> = (0..len)
        .filter(|&e| wires.iter().all(|&x| (e / stride(x)).is_multiple_of(4)))
        .map(|e| e as u32)
        .collect();
    Pass::Local(Local {
        g,
        ops,
        n_obs: bases.len(),
        bases,
        offs,
        soffs,
        n_rot,
        n_grad,
    })
}

/// A Clifford's signed permutation in the local indices of a two-wire pass on `wires`.
fn local_perm(c: &Clifford, wires: &[usize]) -> ([u8; 16], [f64; 16]) {
    let swap = |q: usize| 4 * (q % 4) + q / 4;
    let same = c.w0 == wires[0];
    let mut perm = [0u8; 16];
    let mut sign = [1.0; 16];
    for l in 0..16 {
        let q = if same { l } else { swap(l) };
        let r = c.perm[q];
        perm[l] = if same { r } else { swap(r) } as u8;
        sign[l] = c.sign[q];
    }
    (perm, sign)
}
