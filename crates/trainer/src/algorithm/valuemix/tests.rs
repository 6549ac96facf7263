//! VDN's and QMIX's tests: `Q_tot` against a hand-computed sum, the mixer's monotonicity and
//! whole-loss gradients against central differences, the team reward, one-hot sharing, and
//! QMIX's two-step game (Rashid et al. 2018, §6.1), where QMIX reaches the optimal return 8
//! and VDN settles at 7.

use super::*;
use marl_env::{Metric, MultiAgentEnv, ScriptedController, Step};
use mdrl::{EpsilonSchedule, LinearQ};
use rand::{Rng, SeedableRng};

use crate::optim::TargetUpdate;

/// `params[a · D + j]` is `W[a][j]`, `params[A · D + a]` the bias of action `a`
/// (`mdrl::LinearQ`'s layout): its `Q(o, a)` by hand.
fn linear_q_by_hand(p: &[f64], d: usize, a_count: usize, o: &[f64], a: usize) -> f64 {
    (0..d).map(|j| p[a * d + j] * o[j]).sum::<f64>() + p[a_count * d + a]
}

fn settings(kind: ValueMixKind, share: bool) -> ValueMixSettings {
    ValueMixSettings {
        train: TrainConfig {
            share_parameters: share,
            ..TrainConfig::default()
        },
        kind,
    }
}

fn linear_team(kind: ValueMixKind, share: bool, dims: Dims) -> ValueMix<LinearQ> {
    ValueMix::new(settings(kind, share), dims, 3, Threads::Serial, |d, rng| {
        Ok(LinearQ::random(d, 3, rng))
    })
    .expect("team")
}

#[test]
fn vdn_q_tot_is_the_sum_of_the_agents_values() {
    let dims = Dims {
        agents: 3,
        obs_dim: 2,
        state_dim: 4,
    };
    let obs = [0.5, -1.0, 2.0, 0.25, -0.75, 1.5];
    for share in [false, true] {
        let mut t = linear_team(ValueMixKind::Vdn(VdnConfig::default()), share, dims);
        let actions = [2, 0, 1];
        let got = t.q_tot(&obs, &[0.0; 4], &actions).expect("q_tot");
        let want: f64 = (0..3)
            .map(|i| {
                let net = &t.nets()[if share { 0 } else { i }];
                let mut o = obs[2 * i..2 * i + 2].to_vec();
                if share {
                    // the shared network's input ends with the agent's one-hot
                    o.extend((0..3).map(|j| if j == i { 1.0 } else { 0.0 }));
                }
                linear_q_by_hand(net.net.params(), o.len(), 3, &o, actions[i])
            })
            .sum();
        assert!((got - want).abs() < 1e-12, "share {share}: {got} vs {want}");
        assert_eq!(t.nets().len(), if share { 1 } else { 3 });
    }
    // the sum's gradient is ∂Q_tot/∂Q_i = 1 for every agent
    let mut d_q = vec![0.0; 6];
    Mixer::Sum
        .backward(&[0.5, -2.0], &mut d_q)
        .expect("backward");
    assert_eq!(d_q, [0.5, 0.5, 0.5, -2.0, -2.0, -2.0]);
}

#[test]
fn team_reward_is_the_mean_over_the_agents_that_acted() {
    assert_eq!(team_reward(&[1.0, 3.0, 8.0], &[true, true, false]), 2.0);
    assert_eq!(team_reward(&[1.0, 3.0], &[false, false]), 0.0);
}

/// A QMIX mixer on `n` agents and `state_dim` inputs with every parameter drawn from
/// N(0, scale²)-ish uniform values (wider than the initialisation, so many signs occur).
fn random_mixer(n: usize, state_dim: usize, seed: u64, scale: f64) -> Hypernet {
    let config = QmixConfig {
        embed_dim: 4,
        hypernet_hidden: vec![5],
        ..QmixConfig::default()
    };
    let mut rng = mdrl::stream_rng(seed, 0);
    let mut h = Hypernet::new(&config, n, state_dim, &mut rng).expect("mixer");
    let p: Vec<f64> = (0..h.param_len())
        .map(|_| scale * rng.random_range(-1.0..1.0))
        .collect();
    h.set_params(&p).expect("params");
    h
}

fn random_vec(rng: &mut impl Rng, len: usize, scale: f64) -> Vec<f64> {
    (0..len)
        .map(|_| scale * rng.random_range(-1.0..1.0))
        .collect()
}

#[test]
fn qmix_q_tot_is_monotonic_in_every_agent_value() {
    let (n, s, rows) = (3, 4, 16);
    for seed in 0..20 {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut mixer = Mixer::Monotonic(Box::new(random_mixer(n, s, seed, 1.5)));
        let q = random_vec(&mut rng, rows * n, 3.0);
        let states = random_vec(&mut rng, rows * s, 2.0);
        let mut tot = vec![0.0; rows];
        mixer.forward(&q, &states, rows, &mut tot).expect("fwd");
        let mut d_q = vec![0.0; rows * n];
        mixer.backward(&vec![1.0; rows], &mut d_q).expect("bwd");
        assert!(d_q.iter().all(|&d| d >= 0.0), "seed {seed}: {d_q:?}");
        // and by differences: raising any Q_i never lowers Q_tot
        for k in 0..rows * n {
            let mut up = q.clone();
            up[k] += 0.5;
            let mut tot_up = vec![0.0; rows];
            mixer.forward(&up, &states, rows, &mut tot_up).expect("fwd");
            assert!(tot_up[k / n] >= tot[k / n], "seed {seed}, entry {k}");
        }
    }
}

/// `L = mean_b (Q_tot,b − y_b)²` of the mixer with flat parameters `p` at `q`.
fn mixer_loss(h: &Hypernet, p: &[f64], q: &[f64], states: &[f64], y: &[f64]) -> f64 {
    let mut m = Mixer::Monotonic(Box::new(h.clone()));
    m.hypernet_mut().expect("qmix").set_params(p).expect("p");
    let mut tot = vec![0.0; y.len()];
    m.forward(q, states, y.len(), &mut tot).expect("fwd");
    tot.iter().zip(y).map(|(t, y)| (t - y).powi(2)).sum::<f64>() / y.len() as f64
}

#[test]
fn mixer_gradients_match_central_differences() {
    let (n, s, rows) = (2, 3, 5);
    for seed in [1u64, 2, 3] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + seed);
        let h = random_mixer(n, s, seed, 0.8);
        let q = random_vec(&mut rng, rows * n, 2.0);
        let states = random_vec(&mut rng, rows * s, 1.0);
        let y = random_vec(&mut rng, rows, 2.0);
        let mut p = Vec::new();
        h.params_into(&mut p);
        // analytic: dL/dQ_tot = 2 (Q_tot − y) / B through backward
        let mut m = Mixer::Monotonic(Box::new(h.clone()));
        let mut tot = vec![0.0; rows];
        m.forward(&q, &states, rows, &mut tot).expect("fwd");
        let d_tot: Vec<f64> = tot
            .iter()
            .zip(&y)
            .map(|(t, y)| 2.0 * (t - y) / rows as f64)
            .collect();
        let mut d_q = vec![0.0; rows * n];
        m.hypernet_mut().expect("qmix").zero_grad();
        m.backward(&d_tot, &mut d_q).expect("bwd");
        let mut grads = Vec::new();
        m.hypernet().expect("qmix").grads_into(&mut grads);
        let eps = 1e-6;
        for k in 0..p.len() {
            let (mut lo, mut hi) = (p.clone(), p.clone());
            lo[k] -= eps;
            hi[k] += eps;
            let fd = (mixer_loss(&h, &hi, &q, &states, &y) - mixer_loss(&h, &lo, &q, &states, &y))
                / (2.0 * eps);
            assert!(
                (fd - grads[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                "seed {seed} param {k}: backward {} vs central difference {fd}",
                grads[k]
            );
        }
        for k in 0..rows * n {
            let (mut lo, mut hi) = (q.clone(), q.clone());
            lo[k] -= eps;
            hi[k] += eps;
            let fd = (mixer_loss(&h, &p, &hi, &states, &y) - mixer_loss(&h, &p, &lo, &states, &y))
                / (2.0 * eps);
            assert!(
                (fd - d_q[k]).abs() < 1e-6 * (1.0 + fd.abs()),
                "seed {seed} Q entry {k}: backward {} vs central difference {fd}",
                d_q[k]
            );
        }
    }
}

/// QMIX's two-step game (Rashid et al. 2018, §6.1). State 0: every joint action rewards 0
/// and agent 0's action picks the next state (0 → 2A, 1 → 2B); 2A rewards 7 for every joint
/// action; 2B rewards `[[0, 1], [1, 8]]` (rows agent 0, columns agent 1); the episode ends
/// after the second step. Both agents observe the state's one-hot, which is also `state()`.
#[derive(Debug, Clone, Default)]
struct TwoStep {
    state: usize,
    alive: [bool; 2],
}

const PAYOFF_2B: [[f64; 2]; 2] = [[0.0, 1.0], [1.0, 8.0]];

impl TwoStep {
    fn one_hot(&self) -> Vec<f64> {
        (0..3)
            .map(|k| if k == self.state { 1.0 } else { 0.0 })
            .collect()
    }
}

impl MultiAgentEnv for TwoStep {
    type Error = std::convert::Infallible;
    type Info = ();
    fn n_agents(&self) -> usize {
        2
    }
    fn observation_dim(&self) -> usize {
        3
    }
    fn action_count(&self) -> usize {
        2
    }
    fn state_dim(&self) -> usize {
        3
    }
    fn reset(&mut self, _seed: Option<u64>) -> (Vec<f64>, ()) {
        self.state = 0;
        self.alive = [true; 2];
        (self.one_hot().repeat(2), ())
    }
    fn step(&mut self, actions: &[usize]) -> Result<Step<()>, Self::Error> {
        let (reward, next, done) = match self.state {
            0 => (0.0, 1 + actions[0], false),
            1 => (7.0, 1, true),
            _ => (PAYOFF_2B[actions[0]][actions[1]], 2, true),
        };
        self.state = next;
        self.alive = [!done; 2];
        Ok(Step {
            observations: self.one_hot().repeat(2),
            rewards: vec![reward; 2],
            terminated: vec![done; 2],
            truncated: vec![false; 2],
            info: (),
        })
    }
    fn state(&self) -> Vec<f64> {
        self.one_hot()
    }
    fn alive(&self) -> &[bool] {
        &self.alive
    }
    fn metric_specs(&self) -> &'static [Metric] {
        &[]
    }
    fn metric_values(&self, _step: &Step<()>, _out: &mut [f64]) {}
}

impl TrainEnv for TwoStep {
    type Record = ();
    fn rng_state(&self) -> ChaCha8Rng {
        mdrl::stream_rng(0, 0)
    }
    fn set_rng_state(&mut self, _rng: ChaCha8Rng) {}
    fn start_record(&self, _seed: Option<u64>) {}
    fn push_frame(&self, _record: &mut ()) {}
    fn scripted(_name: &str, _seed: u64) -> Option<Box<dyn ScriptedController<Self>>> {
        None
    }
}

/// Play one episode of `env` with `alg` (`Mode::Train`: store and learn); the return (agent
/// 0's rewards).
pub(crate) fn episode<E: TrainEnv, A: Algorithm<E> + ?Sized>(
    alg: &mut A,
    env: &mut E,
    mode: Mode,
    start: EpisodeStart,
    steps_total: &mut u64,
) -> f64 {
    let (mut obs, _) = env.reset(None);
    alg.begin_episode(env, start);
    let mut actions = Vec::new();
    let mut ret = 0.0;
    loop {
        let alive_before = env.alive().to_vec();
        alg.act(env, &obs, mode, &mut actions, None).expect("act");
        let step = env.step(&actions).expect("step");
        ret += step.rewards[0];
        if mode == Mode::Train {
            *steps_total += 1;
            let epoch = match start {
                EpisodeStart::Training { epoch, .. } => epoch,
                EpisodeStart::Evaluation { .. } => 0,
            };
            let e = Experience {
                obs: &obs,
                actions: &actions,
                alive_before: &alive_before,
                step: &step,
                epoch,
                steps_total: *steps_total,
                store_terminal: true,
            };
            alg.observe(env, &e).expect("observe");
        }
        if step.ends_episode() {
            return ret;
        }
        obs = step.observations;
    }
}

/// Train on the two-step game with uniform exploration (ε = 1 throughout, as the paper's
/// didactic run) and γ = 1; the greedy return and the learnt `Q_tot` table of state 2B.
fn two_step(kind: ValueMixKind, seed: u64) -> (f64, [[f64; 2]; 2], f64) {
    let epochs = 3000;
    let train = TrainConfig {
        epochs,
        gamma: 1.0,
        batch_size: 256,
        buffer_capacity: 500,
        warmup: 64,
        target_update: TargetUpdate::Hard { every: 50 },
        max_grad_norm: 10.0,
        exploration: Exploration::EpsilonGreedy {
            schedule: EpsilonSchedule {
                start: 1.0,
                end: 1.0,
                fraction: 0.0,
            },
        },
        ..TrainConfig::default()
    };
    let dims = Dims {
        agents: 2,
        obs_dim: 3,
        state_dim: 3,
    };
    let settings = ValueMixSettings { train, kind };
    let mut alg = ValueMix::new(settings, dims, seed, Threads::Serial, |d, rng| {
        Ok(LinearQ::random(d, 2, rng))
    })
    .expect("learner");
    let mut env = TwoStep::default();
    let mut steps = 0;
    for epoch in 0..epochs {
        let start = EpisodeStart::Training { epoch, epochs };
        episode(&mut alg, &mut env, Mode::Train, start, &mut steps);
    }
    let eval = EpisodeStart::Evaluation { seed: 0 };
    let ret = episode(&mut alg, &mut env, Mode::Evaluate, eval, &mut steps);
    let s2b = [0.0, 0.0, 1.0];
    let obs = s2b.repeat(2);
    let mut table = [[0.0; 2]; 2];
    for (a0, row) in table.iter_mut().enumerate() {
        for (a1, v) in row.iter_mut().enumerate() {
            *v = alg.q_tot(&obs, &s2b, &[a0, a1]).expect("q_tot");
        }
    }
    let s0 = [1.0, 0.0, 0.0];
    let greedy_s0 = alg.q_tot(&s0.repeat(2), &s0, &[1, 1]).expect("q_tot");
    (ret, table, greedy_s0)
}

#[test]
fn qmix_reaches_8_and_vdn_settles_at_7_in_the_two_step_game() {
    let qmix = ValueMixKind::Qmix(QmixConfig {
        embed_dim: 8,
        hypernet_hidden: vec![16],
        learning_rate: 5e-3,
        ..QmixConfig::default()
    });
    for seed in [0, 1, 2] {
        let (ret, table, q_s0_b) = two_step(qmix.clone(), seed);
        eprintln!(
            "qmix seed {seed}: greedy return {ret}, Q_tot(2B) {table:?}, Q_tot(s0, B, B) {q_s0_b:.3}"
        );
        assert_eq!(ret, 8.0, "qmix seed {seed}: {table:?}");
        // the optimum's value is learnt, 8 (γ = 1) both in 2B and, bootstrapped, in state 0
        assert!((table[1][1] - 8.0).abs() < 0.5, "qmix {table:?}");
        assert!((q_s0_b - 8.0).abs() < 0.5, "qmix Q_tot(s0, B, ·) {q_s0_b}");
        let (ret, table, q_s0_b) = two_step(ValueMixKind::Vdn(VdnConfig::default()), seed);
        eprintln!(
            "vdn seed {seed}: greedy return {ret}, Q_tot(2B) {table:?}, Q_tot(s0, B, B) {q_s0_b:.3}"
        );
        assert_eq!(ret, 7.0, "vdn seed {seed}: {table:?}");
        // under uniform data VDN's best additive fit of 2B is 2.5 ± 2 ± 2: (B, B) ≈ 6.5 < 7
        assert!((table[1][1] - 6.5).abs() < 0.5, "vdn {table:?}");
    }
}
