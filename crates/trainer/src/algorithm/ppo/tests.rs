//! PPO's tests: GAE against a trajectory computed by hand (a termination and a time limit in
//! the middle), the actor's and the critic's losses against hand-computed values and their
//! whole-loss gradients against central differences (clipped and unclipped rows, entropy
//! bonus, value clip), and IPPO and MAPPO on a cooperative matrix game.

use super::*;
use crate::algorithm::valuemix::tests::episode;
use crate::loss::Loss;
use marl_env::{Metric, MultiAgentEnv, ScriptedController, Step};
use mdrl::LinearQ;
use rand::{Rng, SeedableRng};

#[test]
fn gae_matches_a_hand_computed_trajectory() {
    // row 2 terminates its episode (no bootstrap, no carry), row 4 ends one by the time limit
    // (bootstrap, no carry), row 5 is the rollout's last (bootstrap, A_6 = 0)
    let x = GaeInputs {
        rewards: &[1.0, 0.0, 2.0, -1.0, 3.0, 0.5],
        values: &[0.5, 1.0, -0.5, 2.0, 1.0, 0.0],
        next_values: &[1.0, -0.5, 9.0, 1.0, 4.0, 2.0],
        terminal: &[false, false, true, false, false, false],
        end: &[false, false, true, false, true, false],
    };
    let mut got = Vec::new();
    gae(x, 0.9, 0.8, &mut got);
    // δ_t = r_t + γ (1 − terminal_t) V_{t+1} − V_t,  A_t = δ_t + γλ (1 − end_t) A_{t+1}, γλ = 0.72:
    // δ5 = 0.5 + 0.9·2 − 0 = 2.3                        A5 = 2.3
    // δ4 = 3 + 0.9·4 − 1 = 5.6                          A4 = 5.6            (end: no carry)
    // δ3 = −1 + 0.9·1 − 2 = −2.1                        A3 = −2.1 + 0.72·5.6 = 1.932
    // δ2 = 2 + 0 − (−0.5) = 2.5                         A2 = 2.5            (terminal)
    // δ1 = 0 + 0.9·(−0.5) − 1 = −1.45                   A1 = −1.45 + 0.72·2.5 = 0.35
    // δ0 = 1 + 0.9·1 − 0.5 = 1.4                        A0 = 1.4 + 0.72·0.35 = 1.652
    let want = [1.652, 0.35, 2.5, 1.932, 5.6, 2.3];
    for (t, (g, w)) in got.iter().zip(want).enumerate() {
        assert!((g - w).abs() < 1e-12, "A_{t}: {g} vs {w} ({got:?})");
    }
}

/// A linear network with the given parameters.
fn linear(d: usize, a: usize, params: &[f64]) -> LinearQ {
    let mut net = LinearQ::random(d, a, &mut mdrl::stream_rng(0, 0));
    net.set_params(params).expect("params");
    net
}

#[test]
fn losses_match_hand_computed_values() {
    // logits [0, ln 3] (biases, no weights): π = [1/4, 3/4]; action 1 taken with π_old = 1/2,
    // so ρ = 1.5 > 1 + ε = 1.2; A = 2: min(1.5·2, 1.2·2) = 2.4; H = −(¼ ln ¼ + ¾ ln ¾)
    let mut actor = linear(1, 2, &[0.0, 0.0, 0.0, 3f64.ln()]);
    let b = ActorBatch {
        inputs: &[0.7],
        actions: &[1],
        old_log_probs: &[0.5f64.ln()],
        advantages: &[2.0],
    };
    let mut w = ActorWork::default();
    let l = actor_loss(&mut actor, b, 0.2, 0.1, &mut w, true).expect("loss");
    let h = -(0.25 * 0.25f64.ln() + 0.75 * 0.75f64.ln());
    assert!((h - 0.562_335_144_618_808_3).abs() < 1e-15);
    assert!((l.surrogate + 2.4).abs() < 1e-12, "{l:?}");
    assert!((l.loss - (-2.4 - 0.1 * h)).abs() < 1e-12, "{l:?}");
    assert_eq!(l.clip_fraction, 1.0);
    // ρ − 1 − log ρ
    assert!((l.approx_kl - (0.5 - 1.5f64.ln())).abs() < 1e-12);
    // V = 1 (bias), V_old = 0.5, R = 2, c = 0.2: plain (1 − 2)² = 1, clipped (0.7 − 2)² = 1.69
    // wins and is outside the clip (no gradient); c_V = 0.5
    let mut critic = linear(1, 1, &[0.0, 1.0]);
    let cb = CriticBatch {
        inputs: &[0.3],
        old_values: &[0.5],
        returns: &[2.0],
    };
    let v = ValueLoss {
        loss: Loss::Mse,
        clip: 0.2,
        coef: 0.5,
    };
    let (mut values, mut d) = (Vec::new(), Vec::new());
    let got = critic_loss(&mut critic, cb, v, &mut values, &mut d, true).expect("loss");
    assert!((got - 0.845).abs() < 1e-12, "{got}");
    assert!(critic.grads().iter().all(|&g| g == 0.0));
    // without the clip: (1 − 2)² · 0.5, slope 0.5 · 2 (1 − 2) on the bias
    let off = ValueLoss {
        clip: f64::INFINITY,
        ..v
    };
    let got = critic_loss(&mut critic, cb, off, &mut values, &mut d, true).expect("loss");
    assert!((got - 0.5).abs() < 1e-12 && (critic.grads()[1] + 1.0).abs() < 1e-12);
}

fn random_vec(rng: &mut impl Rng, len: usize, scale: f64) -> Vec<f64> {
    (0..len)
        .map(|_| scale * rng.random_range(-1.0..1.0))
        .collect()
}

/// `max_k |g_k − fd_k| ≤ 1e-6 (1 + |fd_k|)` for the central differences of `loss` at `p`.
fn check_gradient(p: &[f64], grads: &[f64], loss: impl Fn(&[f64]) -> f64, what: &str) {
    let eps = 1e-6;
    for k in 0..p.len() {
        let (mut lo, mut hi) = (p.to_vec(), p.to_vec());
        lo[k] -= eps;
        hi[k] += eps;
        let fd = (loss(&hi) - loss(&lo)) / (2.0 * eps);
        assert!(
            (fd - grads[k]).abs() < 1e-6 * (1.0 + fd.abs()),
            "{what} param {k}: backward {} vs central difference {fd}",
            grads[k]
        );
    }
}

#[test]
fn actor_loss_gradient_matches_central_differences() {
    let (d, a, rows) = (3, 4, 8);
    for seed in [1u64, 2, 3] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let p = random_vec(&mut rng, a * d + a, 0.8);
        let inputs = random_vec(&mut rng, rows * d, 1.0);
        let actions: Vec<usize> = (0..rows).map(|j| j % a).collect();
        let advantages = [1.3, -0.7, 0.4, -1.9, 2.2, -0.1, 0.8, -1.2];
        // π_old = π · e^{−offset}: ratios e^{offset} from 0.55 to 1.82, so with ε = 0.2 some
        // rows are clipped (no surrogate gradient) and some are not
        let offsets = [0.6, -0.6, 0.05, -0.1, 0.45, -0.35, 0.1, 0.0];
        let mut net = linear(d, a, &p);
        let mut logits = vec![0.0; rows * a];
        net.forward(&inputs, rows, &mut logits).expect("fwd");
        let old: Vec<f64> = (0..rows)
            .map(|j| {
                let (mut pr, mut lp) = (vec![0.0; a], vec![0.0; a]);
                log_softmax(&logits[j * a..(j + 1) * a], &mut pr, &mut lp);
                lp[actions[j]] - offsets[j]
            })
            .collect();
        let b = ActorBatch {
            inputs: &inputs,
            actions: &actions,
            old_log_probs: &old,
            advantages: &advantages,
        };
        let mut w = ActorWork::default();
        let l = actor_loss(&mut net, b, 0.2, 0.05, &mut w, true).expect("loss");
        assert!(
            l.clip_fraction > 0.2 && l.clip_fraction < 0.8,
            "both branches: {l:?}"
        );
        let grads = net.grads().to_vec();
        let loss = |q: &[f64]| {
            let mut n = linear(d, a, q);
            let mut w = ActorWork::default();
            actor_loss(&mut n, b, 0.2, 0.05, &mut w, false)
                .expect("loss")
                .loss
        };
        check_gradient(&p, &grads, loss, &format!("actor seed {seed}"));
    }
}

#[test]
fn critic_loss_gradient_matches_central_differences() {
    let (d, rows) = (3, 8);
    for (seed, loss_kind) in [(1u64, Loss::Mse), (2, Loss::Huber { delta: 0.5 })] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let p = random_vec(&mut rng, d + 1, 0.8);
        let inputs = random_vec(&mut rng, rows * d, 1.0);
        let returns = random_vec(&mut rng, rows, 2.0);
        let mut net = linear(d, 1, &p);
        let mut v = vec![0.0; rows];
        net.forward(&inputs, rows, &mut v).expect("fwd");
        // V − V_old of ±0.05 (inside the clip 0.2) and ±0.5 (outside)
        let steps = [0.5, -0.5, 0.05, -0.05, 0.5, -0.5, 0.05, -0.5];
        let old: Vec<f64> = v.iter().zip(steps).map(|(v, s)| v - s).collect();
        let b = CriticBatch {
            inputs: &inputs,
            old_values: &old,
            returns: &returns,
        };
        let vl = ValueLoss {
            loss: loss_kind,
            clip: 0.2,
            coef: 0.7,
        };
        // both maxima occur: rows where the clipped value is farther from R than V
        let clipped_wins = (0..rows)
            .filter(|&j| {
                let c = old[j] + (v[j] - old[j]).clamp(-0.2, 0.2);
                (c - returns[j]).abs() > (v[j] - returns[j]).abs()
            })
            .count();
        assert!(clipped_wins > 0 && clipped_wins < rows, "{clipped_wins}");
        let (mut values, mut dv) = (Vec::new(), Vec::new());
        critic_loss(&mut net, b, vl, &mut values, &mut dv, true).expect("loss");
        let grads = net.grads().to_vec();
        let loss = |q: &[f64]| {
            let mut n = linear(d, 1, q);
            let (mut values, mut dv) = (Vec::new(), Vec::new());
            critic_loss(&mut n, b, vl, &mut values, &mut dv, false).expect("loss")
        };
        check_gradient(&p, &grads, loss, &format!("critic {loss_kind:?}"));
    }
}

/// A one-step cooperative matrix game: two agents, three actions, both rewarded
/// `PAYOFF[a_0][a_1]`; the optimum (1, 1) pays 2, and (0, 0) and (2, 2) are equilibria too
/// (a constant observation, `state()` the same).
#[derive(Debug, Clone, Default)]
struct Matrix {
    alive: [bool; 2],
}

const PAYOFF: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.5]];

impl MultiAgentEnv for Matrix {
    type Error = std::convert::Infallible;
    type Info = ();
    fn n_agents(&self) -> usize {
        2
    }
    fn observation_dim(&self) -> usize {
        1
    }
    fn action_count(&self) -> usize {
        3
    }
    fn state_dim(&self) -> usize {
        1
    }
    fn reset(&mut self, _seed: Option<u64>) -> (Vec<f64>, ()) {
        self.alive = [true; 2];
        (vec![1.0; 2], ())
    }
    fn step(&mut self, actions: &[usize]) -> Result<Step<()>, Self::Error> {
        self.alive = [false; 2];
        Ok(Step {
            observations: vec![1.0; 2],
            rewards: vec![PAYOFF[actions[0]][actions[1]]; 2],
            terminated: vec![true; 2],
            truncated: vec![false; 2],
            info: (),
        })
    }
    fn state(&self) -> Vec<f64> {
        vec![1.0]
    }
    fn alive(&self) -> &[bool] {
        &self.alive
    }
    fn metric_specs(&self) -> &'static [Metric] {
        &[]
    }
    fn metric_values(&self, _step: &Step<()>, _out: &mut [f64]) {}
}

impl TrainEnv for Matrix {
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

/// Train `kind` on the matrix game (tabular actors and critics: linear on a constant input;
/// the actors start uniform, where `E[r | a_i = 1] = 2/3` beats `1/3` and `1/6`, so the
/// gradient leads to the payoff-dominant of the game's three equilibria); the greedy return
/// and `π(1 | o)` of both agents.
fn matrix_game(kind: PpoKind, share: bool, seed: u64) -> (f64, Vec<f64>) {
    let settings = PpoSettings {
        kind,
        ppo: PpoConfig {
            rollout_steps: 16,
            epochs: 4,
            minibatches: 2,
            ..PpoConfig::default()
        },
        train: TrainConfig {
            share_parameters: share,
            ..TrainConfig::default()
        },
    };
    let dims = Dims {
        agents: 2,
        obs_dim: 1,
        state_dim: 1,
    };
    let mut alg = Ppo::new(
        settings,
        dims,
        seed,
        Threads::Serial,
        |d, rng| {
            let mut uniform = LinearQ::random(d, 3, rng);
            uniform.set_params(&vec![0.0; 3 * d + 3])?;
            Ok(uniform)
        },
        |d, rng| Ok(Box::new(LinearQ::random(d, 1, rng)) as Box<dyn Policy>),
    )
    .expect("learner");
    let mut env = Matrix::default();
    let (epochs, mut steps) = (1500, 0);
    for epoch in 0..epochs {
        let start = EpisodeStart::Training { epoch, epochs };
        episode(&mut alg, &mut env, Mode::Train, start, &mut steps);
    }
    let eval = EpisodeStart::Evaluation { seed: 0 };
    let ret = episode(&mut alg, &mut env, Mode::Evaluate, eval, &mut steps);
    let (mut actions, mut decisions) = (Vec::new(), Vec::new());
    env.reset(None);
    alg.act(
        &env,
        &[1.0, 1.0],
        Mode::Evaluate,
        &mut actions,
        Some(&mut decisions),
    )
    .expect("act");
    (ret, decisions.iter().map(|d| d.values[1]).collect())
}

#[test]
fn ippo_and_mappo_find_the_optimum_of_a_cooperative_matrix_game() {
    for (kind, share) in [
        (PpoKind::Mappo, false),
        (PpoKind::Ippo, false),
        (PpoKind::Mappo, true),
        (PpoKind::Ippo, true),
    ] {
        for seed in [0, 1, 2] {
            let (ret, p1) = matrix_game(kind, share, seed);
            eprintln!("{kind:?} shared {share} seed {seed}: greedy return {ret}, π(1) {p1:?}");
            assert_eq!(ret, 2.0, "{kind:?} shared {share} seed {seed}: π(1) {p1:?}");
            assert!(
                p1.iter().all(|&p| p > 0.9),
                "{kind:?} {share} {seed}: {p1:?}"
            );
        }
    }
}

/// A step of two agents with one observation entry each.
fn step(rewards: [f64; 2], terminated: [bool; 2], truncated: bool) -> Step<()> {
    Step {
        observations: vec![10.0, 20.0],
        rewards: rewards.to_vec(),
        terminated: terminated.to_vec(),
        truncated: vec![truncated; 2],
        info: (),
    }
}

#[test]
fn rollouts_record_team_rewards_and_close_the_track_of_an_agent_that_fails() {
    let steps = [
        step([1.0, 3.0], [false, false], false),
        // agent 1 fails in this step, which its action took no part in (store_terminal false)
        step([5.0, -9.0], [false, true], false),
        step([2.0, 0.0], [false, true], true),
    ];
    let alive = [[true, true], [true, true], [true, false]];
    let record = |c: Centralised| {
        let mut r = Rollout::new(c, 2);
        for (t, (s, alive)) in steps.iter().zip(alive).enumerate() {
            let e = Experience {
                obs: &[t as f64, -(t as f64)],
                actions: &[t, t + 1],
                alive_before: &alive,
                step: s,
                epoch: 0,
                steps_total: t as u64 + 1,
                store_terminal: false,
            };
            r.record(&e, (&[t as f64], &[t as f64 + 1.0]), &[-0.5, -1.5]);
        }
        r
    };
    let ippo = record(Centralised::No);
    assert_eq!(ippo.steps, 3);
    // agent 0 acted thrice; the team reward is the mean over the agents that acted
    let t0 = &ippo.tracks[0];
    assert_eq!(t0.rewards, [2.0, 5.0, 2.0]);
    assert_eq!(t0.inputs, [0.0, 1.0, 2.0]);
    assert_eq!(t0.next_inputs, [10.0, 10.0, 10.0]);
    assert_eq!(t0.terminal, [false, false, false]);
    assert_eq!(
        t0.end,
        [false, false, true],
        "the time limit ends the episode"
    );
    // agent 1 acted once, then failed: its only row ends its episode without a bootstrap
    let t1 = &ippo.tracks[1];
    assert_eq!(
        (t1.rewards.as_slice(), t1.inputs.as_slice()),
        (&[2.0][..], &[-0.0][..])
    );
    assert_eq!(
        (t1.terminal.as_slice(), t1.end.as_slice()),
        (&[true][..], &[true][..])
    );
    assert_eq!(ippo.agents[0].track_rows, [0, 1, 2]);
    assert_eq!(ippo.agents[1].actions, [1]);
    assert_eq!(ippo.agents[1].log_probs, [-1.5]);
    // MAPPO: one track of the team on the states, every agent's rows pointing into it
    let mappo = record(Centralised::State);
    let t = &mappo.tracks[0];
    assert_eq!(mappo.tracks.len(), 1);
    assert_eq!(t.rewards, [2.0, 5.0, 2.0]);
    assert_eq!(t.inputs, [0.0, 1.0, 2.0]);
    assert_eq!(t.next_inputs, [1.0, 2.0, 3.0]);
    assert_eq!(
        t.terminal,
        [false, false, false],
        "not every agent terminated"
    );
    assert_eq!(t.end, [false, false, true]);
    assert_eq!(mappo.agents[0].track_rows, [0, 1, 2]);
    assert_eq!(mappo.agents[1].track_rows, [0]);
}
