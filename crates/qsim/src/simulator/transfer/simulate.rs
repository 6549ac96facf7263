//! [`Simulate`] for [`TransferSimulator`]: the hooks of the shared API, shot sampling from the
//! Pauli vector, and `forward_each` — every uniform piece and composite made lane-varying for
//! that call.

use super::TransferSimulator;
use super::compile::Piece;
use super::compose::Comp;
use crate::channel::Readout;
use crate::circuit::Circuit;
use crate::error::QsimError;
use crate::simulator::COp;
use crate::simulator::api::{Batch, Engine, Scratch, Shift, Simulate};

/// The pieces `forward_each` runs over the same passes: every uniform piece becomes
/// per-sample, reading slot `n_ps + uni` of the per-sample rotations, its folded channel
/// factors kept (the pass kernels scale each lane's copy of the rotation by them exactly as
/// they scale the uniform one, so every lane's bits are a forward of that sample alone).
pub(super) fn each_pieces(pieces: &[Piece], n_ps: usize) -> Vec<Piece> {
    pieces
        .iter()
        .map(|p| match p.ps {
            None => Piece {
                ps: Some(n_ps + p.uni),
                ..*p
            },
            Some(_) => *p,
        })
        .collect()
}

/// The composites `forward_each` runs: every one lane-varying, a uniform one at slot
/// `n_lane + uni` (its members are all per-sample there); and `n_lane`, the lane-varying
/// composites of the ordinary calls.
pub(super) fn each_comps(comps: &[Comp]) -> (Vec<Comp>, usize) {
    let n_lane = comps.iter().filter(|c| c.lane.is_some()).count();
    let each = comps
        .iter()
        .map(|c| Comp {
            lane: Some(c.lane.unwrap_or(n_lane + c.uni)),
            ..c.clone()
        })
        .collect();
    (each, n_lane)
}

impl TransferSimulator {
    /// The rotations of every sample of `b` (one parameter set each) as a forward pass of that
    /// sample alone computes them — `resolve` with batch 1, lane 0 then copied to the
    /// sample's lane; a uniform piece's rotation into its `forward_each` slot, recomputed only
    /// when the lane's parameters changed since its last `forward_each`.
    fn resolve_each(&mut self, b: &Batch<'_>) {
        let (np, ni) = (self.circuit.n_params(), self.circuit.n_inputs());
        let mb = self.sv.max_batch;
        for s in (0..b.batch).rev() {
            let (row, x) = (
                &b.params[s * np..(s + 1) * np],
                &b.inputs[s * ni..(s + 1) * ni],
            );
            let kept = self.lanes_seen.hit(s, row);
            self.keep_uniform = kept;
            self.resolve_pieces(row, x, 1, None);
            self.keep_uniform = false;
            for p in &self.pieces {
                match p.ps {
                    None if kept => {}
                    Some(q) => {
                        for m in 0..9 {
                            self.prot[(q * 9 + m) * mb + s] = self.prot[(q * 9 + m) * mb];
                        }
                    }
                    None => {
                        let q = self.n_ps + p.uni;
                        for (m, x) in self.urot[p.uni].iter().enumerate() {
                            self.prot[(q * 9 + m) * mb + s] = *x;
                        }
                    }
                }
            }
        }
    }
}

impl Engine for TransferSimulator {
    fn gates(&self) -> &[COp] {
        &self.sv.ops
    }
    fn scratch(&mut self) -> &mut Scratch {
        &mut self.sv.scratch
    }
    fn readout_mut(&mut self) -> &mut Readout {
        &mut self.readout
    }
    fn d_ro(&mut self) -> &mut Vec<f64> {
        &mut self.d_ro
    }
    fn run(&mut self, b: &Batch<'_>, shift: Shift, expval: &mut [f64]) {
        self.holds_each = false;
        self.forward_impl(b.params, b.inputs, b.batch, shift, expval);
    }
    fn run_each(&mut self, b: &Batch<'_>, expval: &mut [f64]) {
        self.resolve_each(b);
        std::mem::swap(&mut self.pieces, &mut self.each_pieces);
        std::mem::swap(&mut self.comps, &mut self.each_comps);
        self.compose_rotations(b.batch);
        let n = self.n;
        let mut b0 = 0;
        while b0 < b.batch {
            let w = self.lanes.min(b.batch - b0);
            self.run_block(b0, w, false);
            self.block_expval(b0, w, &mut expval[b0 * n..(b0 + w) * n]);
            b0 += w;
        }
        std::mem::swap(&mut self.pieces, &mut self.each_pieces);
        std::mem::swap(&mut self.comps, &mut self.each_comps);
        self.last_batch = Some(b.batch);
        self.holds_each = true;
    }
    fn holds_each(&self) -> bool {
        self.holds_each
    }
    fn prepare(&mut self, b: &Batch<'_>) {
        self.resolve(b.params, b.inputs, b.batch, None);
        self.last_batch = Some(b.batch);
        self.holds_each = false;
    }
    fn adjoint(
        &mut self,
        batch: usize,
        d: &[f64],
        gp: &mut [f64],
        gi: Option<&mut [f64]>,
        expval: Option<&mut [f64]>,
    ) {
        self.adjoint_impl(batch, d, gp, gi, expval);
    }
    /// The distribution is the Walsh–Hadamard transform of the `{I, Z}ⁿ` components.
    fn distribution(&mut self, sample: usize) -> Result<(&mut [f64], &Readout), QsimError> {
        let (off, w, l) = self.locate(sample)?;
        let n = self.n;
        let dim = 1usize << n;
        // diag[x] starts as v of the string with Z where x has a 1 bit.
        for x in 0..dim {
            let e: usize = (0..n)
                .filter(|&k| (x >> (n - 1 - k)) & 1 == 1)
                .map(|k| 3 << (2 * (n - 1 - k)))
                .sum();
            self.diag[x] = self.entry(off + e * w + l);
        }
        // p(y) = 2⁻ⁿ Σ_x v_x (−1)^{x·y}: in-place Walsh–Hadamard transform.
        let mut h = 1;
        while h < dim {
            for i in (0..dim).step_by(2 * h) {
                for j in i..i + h {
                    let (a, c) = (self.diag[j], self.diag[j + h]);
                    self.diag[j] = a + c;
                    self.diag[j + h] = a - c;
                }
            }
            h *= 2;
        }
        for p in &mut self.diag {
            *p /= dim as f64;
        }
        Ok((&mut self.diag, &self.readout))
    }
}

impl Simulate for TransferSimulator {
    fn circuit(&self) -> &Circuit {
        &self.circuit
    }
    fn max_batch(&self) -> usize {
        self.sv.max_batch
    }
    fn last_batch(&self) -> Option<usize> {
        self.last_batch
    }
    fn readout(&self) -> &Readout {
        &self.readout
    }
}
