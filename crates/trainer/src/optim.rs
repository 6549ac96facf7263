//! Adam with bias correction, gradient-norm clipping, the one optimiser step every algorithm
//! takes ([`Optimiser::step`]) and target-network updates.

use serde::{Deserialize, Serialize};

/// Adam constants of TRAINING.md (β1 = 0.9, β2 = 0.999, ε = 1e-8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdamConfig {
    /// First-moment decay β1.
    pub beta1: f64,
    /// Second-moment decay β2.
    pub beta2: f64,
    /// Denominator offset ε.
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Adam's state for one parameter vector (serialisable, so checkpoints resume exactly).
///
/// Step `t` (from 1): `m ← β1 m + (1−β1) g`, `v ← β2 v + (1−β2) g²`,
/// `θ ← θ − lr · (m / (1−β1^t)) / (sqrt(v / (1−β2^t)) + ε)` — the bias-corrected form of
/// Kingma & Ba (2015), Algorithm 1, which is also what `torch.optim.Adam` computes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Constants.
    pub config: AdamConfig,
    /// Learning rate.
    pub lr: f64,
    /// Steps taken.
    pub t: u64,
    /// First moments.
    pub m: Vec<f64>,
    /// Second moments.
    pub v: Vec<f64>,
}

impl Adam {
    /// Fresh state for `n` parameters.
    pub fn new(n: usize, lr: f64, config: AdamConfig) -> Self {
        Self {
            config,
            lr,
            t: 0,
            m: vec![0.0; n],
            v: vec![0.0; n],
        }
    }

    /// One update of `params` with gradient `grads` (same length as the state).
    pub fn step(&mut self, params: &mut [f64], grads: &[f64]) {
        self.step_scaled(params, grads, 1.0);
    }

    /// [`Adam::step`] with gradient `scale · grads` (each entry multiplied by `scale` as a
    /// clipping pass would scale it, so the bits are those of clipping first: `scale = 1.0`
    /// is exact). Returns whether every updated parameter is finite.
    ///
    /// Once `1 − β^t` has rounded to 1.0 (for β1 = 0.9 from t ≈ 350, for β2 = 0.999 from
    /// t ≈ 36 700) the bias correction `m / 1.0` is `m` exactly, so its division is left out
    /// — the divider is what bounds this loop.
    pub fn step_scaled(&mut self, params: &mut [f64], grads: &[f64], scale: f64) -> bool {
        debug_assert_eq!(params.len(), self.m.len());
        self.t += 1;
        let t = self.t as i32;
        let c1 = 1.0 - self.config.beta1.powi(t);
        let c2 = 1.0 - self.config.beta2.powi(t);
        match (c1 == 1.0, c2 == 1.0) {
            (false, false) => self.update::<true, true>(params, grads, scale, c1, c2),
            (true, false) => self.update::<false, true>(params, grads, scale, c1, c2),
            (false, true) => self.update::<true, false>(params, grads, scale, c1, c2),
            (true, true) => self.update::<false, false>(params, grads, scale, c1, c2),
        }
    }

    /// The update loop; `CORRECT1` / `CORRECT2`: divide by `c1` / `c2` (not 1.0).
    fn update<const CORRECT1: bool, const CORRECT2: bool>(
        &mut self,
        params: &mut [f64],
        grads: &[f64],
        scale: f64,
        c1: f64,
        c2: f64,
    ) -> bool {
        let AdamConfig { beta1, beta2, eps } = self.config;
        let lr = self.lr;
        let mut finite = true;
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            let g = g * scale;
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            let m_hat = if CORRECT1 { *m / c1 } else { *m };
            let v_hat = if CORRECT2 { *v / c2 } else { *v };
            *p -= lr * m_hat / (v_hat.sqrt() + eps);
            finite &= p.is_finite();
        }
        finite
    }
}

/// Global L2 norm of `grads`, summed in index order (the norm every optimiser step clips).
pub fn grad_norm(grads: &[f64]) -> f64 {
    grads.iter().map(|g| g * g).sum::<f64>().sqrt()
}

/// [`grad_norm`] of four gradients at once: the same four sums, each in its own order, side by
/// side (one sum is a chain of dependent additions; four independent chains run in the time
/// of one). The gradients must have one length.
pub fn grad_norms4(grads: [&[f64]; 4]) -> [f64; 4] {
    let n = grads[0].len();
    assert!(
        grads.iter().all(|g| g.len() == n),
        "gradients of one length"
    );
    let mut sums = [-0.0; 4];
    for i in 0..n {
        for (s, g) in sums.iter_mut().zip(&grads) {
            *s += g[i] * g[i];
        }
    }
    sums.map(f64::sqrt)
}

/// The factor global-norm clipping scales a gradient of norm `norm` by: `max_norm / norm` when
/// the norm exceeds `max_norm` (and is finite), else 1.0 — the one clipping rule, applied
/// inside Adam's loop by [`Optimiser`].
pub fn clip_scale(norm: f64, max_norm: Option<f64>) -> f64 {
    match max_norm {
        Some(max) if norm > max && norm.is_finite() => max / norm,
        _ => 1.0,
    }
}

/// A value that turned non-finite in an [`Optimiser`] step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NonFinite {
    /// The gradient's global L2 norm (nothing was changed).
    GradientNorm(f64),
    /// An updated parameter (the step was taken).
    Parameter(f64),
}

impl NonFinite {
    /// The run's error for this value in a step of a network named by `names`, at `epoch`,
    /// agent `agent`.
    pub fn at(self, names: &Names, epoch: usize, agent: usize) -> crate::TrainError {
        let (what, value) = match self {
            NonFinite::GradientNorm(v) => (names.norm, v),
            NonFinite::Parameter(v) => (names.parameter, v),
        };
        crate::TrainError::NonFinite {
            epoch,
            agent,
            what,
            value,
        }
    }
}

/// What a network's loss, gradient norm and parameters are called in
/// [`crate::TrainError::NonFinite`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Names {
    /// The loss (`TD loss`, `critic loss`, …).
    pub loss: &'static str,
    /// The gradient norm.
    pub norm: &'static str,
    /// A parameter.
    pub parameter: &'static str,
}

impl Names {
    /// The run's error for a non-finite loss `value` at `epoch`, agent `agent`.
    pub fn loss_error(&self, value: f64, epoch: usize, agent: usize) -> crate::TrainError {
        crate::TrainError::NonFinite {
            epoch,
            agent,
            what: self.loss,
            value,
        }
    }
}

/// One network's optimiser: Adam's state and the gradient buffer its step reads (a copy of
/// the network's gradient, so the step can write the network's parameters).
///
/// A step is, in this order: the gradient's global L2 norm ([`grad_norm`]); a non-finite norm
/// stops it ([`NonFinite::GradientNorm`]); Adam on the gradient clipped to `max_norm`
/// ([`clip_scale`] applied inside Adam's loop, the bits of clipping first); a non-finite
/// parameter is reported ([`NonFinite::Parameter`]). The norm it returns is the one before
/// clipping (what is logged).
#[derive(Debug, Clone, PartialEq)]
pub struct Optimiser {
    /// Adam's state (checkpointed).
    pub adam: Adam,
    grads: Vec<f64>,
}

impl Optimiser {
    /// Fresh state for `n` parameters.
    pub fn new(n: usize, lr: f64, config: AdamConfig) -> Self {
        Self {
            adam: Adam::new(n, lr, config),
            grads: vec![0.0; n],
        }
    }

    /// Copy a network's gradient (of this optimiser's length) into the buffer.
    pub fn load_gradient(&mut self, grads: &[f64]) {
        self.grads.copy_from_slice(grads);
    }

    /// The gradient in the buffer.
    pub fn gradient(&self) -> &[f64] {
        &self.grads
    }

    /// The step on the gradient in the buffer, whose norm `norm` the caller computed with
    /// [`grad_norm`] (or [`grad_norms4`], which gives the same bits).
    pub fn step_with_norm(
        &mut self,
        params: &mut [f64],
        norm: f64,
        max_norm: Option<f64>,
    ) -> Result<(), NonFinite> {
        if !norm.is_finite() {
            return Err(NonFinite::GradientNorm(norm));
        }
        let scale = clip_scale(norm, max_norm);
        if self.adam.step_scaled(params, &self.grads, scale) {
            return Ok(());
        }
        let p = params.iter().copied().find(|p| !p.is_finite());
        Err(NonFinite::Parameter(p.unwrap_or(f64::NAN)))
    }

    /// The whole step on `net`'s current gradient; returns the norm before clipping.
    pub fn step<P: qpolicy::Policy + ?Sized>(
        &mut self,
        net: &mut P,
        max_norm: Option<f64>,
    ) -> Result<f64, NonFinite> {
        self.load_gradient(net.grads());
        let norm = grad_norm(&self.grads);
        self.step_with_norm(net.params_mut(), norm, max_norm)?;
        Ok(norm)
    }

    /// Restore a checkpointed Adam state, refused unless it has this optimiser's length.
    pub fn restore(&mut self, adam: Adam) -> Result<(), crate::CheckpointError> {
        let n = self.grads.len();
        if adam.m.len() != n || adam.v.len() != n {
            return Err(crate::CheckpointError::Shape(
                "optimiser state length".into(),
            ));
        }
        self.adam = adam;
        Ok(())
    }
}

/// How the target actor follows the actor: two variants, not one overloaded number.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TargetUpdate {
    /// Copy the actor every `every` gradient steps of that agent.
    Hard {
        /// Period in gradient steps (≥ 1).
        every: u64,
    },
    /// After every gradient step `θ⁻ ← τ θ + (1 − τ) θ⁻`.
    Soft {
        /// Mixing weight τ in (0, 1].
        tau: f64,
    },
}

impl Default for TargetUpdate {
    fn default() -> Self {
        TargetUpdate::Hard { every: 200 }
    }
}

impl TargetUpdate {
    /// Apply the rule after gradient step number `grad_steps` (counted from 1).
    pub fn apply(&self, grad_steps: u64, actor: &[f64], target: &mut [f64]) {
        match *self {
            TargetUpdate::Hard { every } => {
                if every > 0 && grad_steps.is_multiple_of(every) {
                    target.copy_from_slice(actor);
                }
            }
            TargetUpdate::Soft { tau } => {
                for (t, &a) in target.iter_mut().zip(actor) {
                    *t = tau * a + (1.0 - tau) * *t;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use qpolicy::Policy;

    /// Clipping as a pass of its own, the reference [`Optimiser`]'s in-loop scale is checked
    /// against: `grads` scaled by `max_norm / norm` when the norm exceeds `max_norm`; returns
    /// the norm before clipping.
    fn clip_grad_norm(grads: &mut [f64], max_norm: Option<f64>) -> f64 {
        let norm = grad_norm(grads);
        let s = clip_scale(norm, max_norm);
        if s != 1.0 {
            grads.iter_mut().for_each(|g| *g *= s);
        }
        norm
    }

    #[test]
    fn adam_first_steps_match_closed_form() {
        // With bias correction the first step is −lr·sign(g) (m̂ = g, v̂ = g²), up to ε.
        let mut a = Adam::new(3, 0.1, AdamConfig::default());
        let mut p = [1.0, -2.0, 0.5];
        a.step(&mut p, &[0.3, -4.0, 0.0]);
        assert!((p[0] - 0.9).abs() < 1e-6);
        assert!((p[1] - -1.9).abs() < 1e-6);
        assert_eq!(p[2], 0.5);
        // Second step with g2: m = 0.9·0.1·g1... computed by hand from the update rule.
        let g1 = 0.3f64;
        let g2 = 0.1f64;
        a.step(&mut p, &[g2, 0.0, 0.0]);
        let m = 0.9 * 0.1 * g1 + 0.1 * g2;
        let v = 0.999 * 0.001 * g1 * g1 + 0.001 * g2 * g2;
        let upd = 0.1 * (m / (1.0 - 0.81)) / ((v / (1.0 - 0.999f64.powi(2))).sqrt() + 1e-8);
        assert!((p[0] - (0.9 - 1e-8 * 0.0 - upd)).abs() < 1e-6, "{}", p[0]);
        assert_eq!(a.t, 2);
    }

    /// Adam as TRAINING.md writes it, every division kept: the reference for the bits of
    /// `step_scaled`, which leaves out divisions by an exact 1.0.
    fn reference_step(a: &mut Adam, params: &mut [f64], grads: &[f64]) {
        a.t += 1;
        let AdamConfig { beta1, beta2, eps } = a.config;
        let c1 = 1.0 - beta1.powi(a.t as i32);
        let c2 = 1.0 - beta2.powi(a.t as i32);
        for (((p, &g), m), v) in params.iter_mut().zip(grads).zip(&mut a.m).zip(&mut a.v) {
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            *p -= a.lr * (*m / c1) / ((*v / c2).sqrt() + eps);
        }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn scaled_steps_match_clipping_then_the_reference_bit_for_bit() {
        // 40 000 steps: past t ≈ 350 (1 − β1^t is 1.0) and t ≈ 36 700 (1 − β2^t is 1.0)
        let n = 7;
        let (mut fast, mut slow) = (
            Adam::new(n, 1e-3, AdamConfig::default()),
            Adam::new(n, 1e-3, AdamConfig::default()),
        );
        let (mut p_fast, mut p_slow) = (vec![0.5; n], vec![0.5; n]);
        let mut x = 0.3f64;
        for step in 0..40_000 {
            // a deterministic, irregular gradient, large every 100th step (clipped)
            let g: Vec<f64> = (0..n)
                .map(|k| {
                    x = (x * 3.7 + 0.1 * k as f64).fract();
                    let big = if step % 100 == 0 { 40.0 } else { 1.0 };
                    big * (x - 0.5)
                })
                .collect();
            let mut clipped = g.clone();
            let norm = clip_grad_norm(&mut clipped, Some(1.0));
            reference_step(&mut slow, &mut p_slow, &clipped);
            assert_eq!(grad_norm(&g).to_bits(), norm.to_bits());
            assert!(fast.step_scaled(&mut p_fast, &g, clip_scale(norm, Some(1.0))));
        }
        assert_eq!(bits(&p_fast), bits(&p_slow));
        assert_eq!(
            (bits(&fast.m), bits(&fast.v)),
            (bits(&slow.m), bits(&slow.v))
        );
        // a non-finite parameter is reported
        let mut p = [1.0, f64::MAX];
        let mut a = Adam::new(2, -1e308, AdamConfig::default());
        assert!(!a.step_scaled(&mut p, &[1.0, 1.0], 1.0));
    }

    /// The optimiser step as the three learners wrote it before it had one home: copy,
    /// `clip_grad_norm` in place, a finite norm, `Adam::step`, finite parameters.
    fn clip_then_step(adam: &mut Adam, params: &mut [f64], grads: &[f64], max: f64) -> f64 {
        let mut g = grads.to_vec();
        let norm = clip_grad_norm(&mut g, Some(max));
        adam.step(params, &g);
        norm
    }

    #[test]
    fn the_optimiser_step_is_clipping_then_adam_bit_for_bit() {
        let mut net = mdrl::LinearQ::random(3, 2, &mut mdrl::stream_rng(3, 0));
        let mut reference = Adam::new(net.params().len(), 0.01, AdamConfig::default());
        let mut opt = Optimiser::new(net.params().len(), 0.01, AdamConfig::default());
        let mut params = net.params().to_vec();
        for step in 0..50 {
            let big = if step % 7 == 0 { 30.0 } else { 0.5 };
            net.zero_grad();
            let d: Vec<f64> = (0..2)
                .map(|k| big * (step as f64 - 2.0 * k as f64).sin())
                .collect();
            let mut v = vec![0.0; 2];
            net.forward(&[0.3, -0.1, step as f64 * 0.01], 1, &mut v)
                .expect("fwd");
            net.backward(&d).expect("bwd");
            let grads = net.grads().to_vec();
            let want = clip_then_step(&mut reference, &mut params, &grads, 1.0);
            let got = opt.step(&mut net, Some(1.0)).expect("finite");
            assert_eq!(got.to_bits(), want.to_bits(), "norm at step {step}");
            assert_eq!(bits(net.params()), bits(&params), "step {step}");
        }
        assert_eq!(opt.adam, reference);
    }

    #[test]
    fn the_optimiser_step_reports_what_turned_non_finite() {
        let mut opt = Optimiser::new(2, 0.1, AdamConfig::default());
        let mut p = [1.0, 2.0];
        opt.load_gradient(&[f64::NAN, 1.0]);
        let norm = grad_norm(opt.gradient());
        assert!(matches!(
            opt.step_with_norm(&mut p, norm, Some(10.0)),
            Err(NonFinite::GradientNorm(n)) if n.is_nan()
        ));
        assert_eq!((p, opt.adam.t), ([1.0, 2.0], 0), "nothing changed");
        let mut opt = Optimiser::new(2, -1e308, AdamConfig::default());
        let mut p = [1.0, f64::MAX];
        opt.load_gradient(&[1.0, 1.0]);
        assert_eq!(
            opt.step_with_norm(&mut p, 2f64.sqrt(), None),
            Err(NonFinite::Parameter(f64::INFINITY))
        );
        let fresh = Optimiser::new(3, 0.1, AdamConfig::default());
        assert!(
            opt.restore(fresh.adam).is_err(),
            "three moments for two parameters"
        );
    }

    #[test]
    fn four_norms_at_once_are_the_single_norms() {
        let g: Vec<Vec<f64>> = (0..4)
            .map(|k| {
                (0..1001)
                    .map(|i| ((i * 7 + k * 13) % 17) as f64 * 0.37 - 3.0)
                    .collect()
            })
            .collect();
        let four = grad_norms4(std::array::from_fn(|k| g[k].as_slice()));
        for k in 0..4 {
            assert_eq!(four[k].to_bits(), grad_norm(&g[k]).to_bits());
        }
        // 3² + 4² = 5²
        assert_eq!(grad_norms4([&[3.0, 4.0]; 4]), [5.0; 4]);
    }

    #[test]
    fn adam_minimises_a_quadratic() {
        let mut a = Adam::new(2, 0.05, AdamConfig::default());
        let mut p = [3.0, -1.0];
        for _ in 0..2000 {
            let g = [2.0 * (p[0] - 1.0), 2.0 * (p[1] + 0.5)];
            a.step(&mut p, &g);
        }
        assert!(
            (p[0] - 1.0).abs() < 1e-3 && (p[1] + 0.5).abs() < 1e-3,
            "{p:?}"
        );
    }

    #[test]
    fn clipping_reports_norm_before() {
        let mut g = [3.0, 4.0];
        assert_eq!(clip_grad_norm(&mut g, Some(10.0)), 5.0);
        assert_eq!(g, [3.0, 4.0]);
        assert_eq!(clip_grad_norm(&mut g, Some(1.0)), 5.0);
        assert!((g[0] - 0.6).abs() < 1e-15 && (g[1] - 0.8).abs() < 1e-15);
        let mut g = [30.0, 40.0];
        assert_eq!(clip_grad_norm(&mut g, None), 50.0);
        assert_eq!(g, [30.0, 40.0]);
    }

    #[test]
    fn target_updates() {
        let actor = [1.0, 2.0];
        let mut t = [0.0, 0.0];
        let hard = TargetUpdate::Hard { every: 3 };
        hard.apply(1, &actor, &mut t);
        hard.apply(2, &actor, &mut t);
        assert_eq!(t, [0.0, 0.0]);
        hard.apply(3, &actor, &mut t);
        assert_eq!(t, actor);
        let soft = TargetUpdate::Soft { tau: 0.25 };
        let mut t = [0.0, 4.0];
        soft.apply(1, &actor, &mut t);
        assert_eq!(t, [0.25, 3.5]);
        // after k steps toward a fixed actor: θ⁻ = a + (1−τ)^k (θ⁻₀ − a)
        for k in 2..=10 {
            soft.apply(k, &actor, &mut t);
        }
        assert!((t[0] - (1.0 - 0.75f64.powi(10))).abs() < 1e-12);
    }
}
