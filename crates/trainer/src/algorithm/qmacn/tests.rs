//! QMACN's tests: the hand-computed two-step episode, whole-loss gradients against central
//! differences on `smoke`, the critic's description, one stream table.

use super::losses::log_softmax;
use super::*;
use drone_env::DroneEnv;
use marl_env::{MultiAgentEnv, Step};
use mdrl::LinearQ;
use qpolicy::{AnyPolicy, PolicyConfig, QuantumCritic};

fn settings(gamma: f64, entropy_coef: f64) -> QmacnSettings {
    QmacnSettings {
        gamma,
        max_grad_norm: f64::INFINITY,
        adam: AdamConfig::default(),
        qmacn: QmacnConfig {
            entropy_coef,
            ..QmacnConfig::default()
        },
    }
}

/// A linear critic `V(s) = w · s + b` (an MLP without hidden layers; parameters
/// `[w_0, w_1, b]`).
fn linear_critic(w: [f64; 2], b: f64) -> Box<dyn Policy> {
    let mut c = mlp_critic(&[], 2, 1e-3, &mut stream_rng(0, 0)).expect("critic");
    c.set_params(&[w[0], w[1], b]).expect("params");
    Box::new(c)
}

/// A LinearQ actor (D = 2, A = 3) with every parameter 0: uniform π.
fn zero_actor(_: &mut ChaCha8Rng) -> Result<LinearQ, TrainError> {
    let mut a = LinearQ::random(2, 3, &mut stream_rng(0, 0));
    a.params_mut().iter_mut().for_each(|p| *p = 0.0);
    Ok(a)
}

/// QMACN.md's two-step episode: states s0 = (1, 0), s1 = (0, 1), s2 = (1, 1), team rewards
/// 1 and −4, time-limit end (bootstrapped); one agent acting at both steps with actions
/// 0 then 2 on observations (1, 0), (0, 1). V(s) = 0.5 s_x − s_y + 0.25, V⁻(s) = 2 s_x + s_y.
fn two_step(agent_steps: &[usize], last_done: bool) -> (Qmacn<LinearQ>, f64) {
    let gamma = 0.9;
    let mut q = Qmacn::new(
        settings(gamma, 0.01),
        1,
        3,
        Threads::Serial,
        zero_actor,
        |_| Ok(linear_critic([0.0, 0.0], 0.0)),
    )
    .expect("qmacn");
    q.critic = linear_critic([0.5, -1.0], 0.25);
    q.target = linear_critic([2.0, 1.0], 0.0);
    q.critic_opt = Optimiser::new(3, 1e-3, AdamConfig::default());
    q.start_rollout(&[1.0, 0.0]);
    let obs = [[1.0, 0.0], [0.0, 1.0]];
    let next = [[0.0, 1.0], [1.0, 1.0]];
    let rewards = [1.0, -4.0];
    let actions = [0usize, 2];
    for t in 0..2 {
        let done = last_done && t == 1;
        let step = Step {
            observations: next[t].to_vec(),
            rewards: vec![rewards[t]],
            terminated: vec![done],
            truncated: vec![t == 1 && !done],
            info: (),
        };
        let alive = [agent_steps.contains(&t)];
        q.record(
            &next[t],
            &Experience {
                obs: &obs[t],
                actions: &[actions[t]],
                alive_before: &alive,
                step: &step,
                epoch: 9,
                steps_total: t as u64 + 1,
                store_terminal: true,
            },
        );
    }
    (q, gamma)
}

fn close(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() < 1e-12, "{what}: {a} vs {b}");
}

#[test]
fn two_step_episode_matches_hand_computation() {
    let (mut q, _) = two_step(&[0, 1], false);
    q.learn(9).expect("learn");
    // δ0 = 1 + 0.9·V⁻(s1) − V(s0) = 1 + 0.9·1 − 0.75 = 1.15
    // δ1 = −4 + 0.9·V⁻(s2) − V(s1) = −4 + 0.9·3 + 0.75 = −0.55
    let d = &q.critic_work.deltas;
    close(d[0], 1.15, "δ0");
    close(d[1], -0.55, "δ1");
    let stats = q.take_statistics();
    // critic loss (1.15² + 0.55²) / 2 = 0.8125; mean |δ| = 0.85; V(s0) = 0.75
    close(stats[0], 0.8125, "critic loss");
    close(stats[3], 0.85, "mean |δ|");
    close(stats[4], 0.75, "V(s0)");
    // uniform π over 3 actions: log π = −ln 3, H = ln 3;
    // actor loss = −(1.15 − 0.55)(−ln 3)/2 − 0.01 ln 3 = 0.29 ln 3
    close(stats[1], 0.29 * 3f64.ln(), "actor loss");
    close(stats[2], 3f64.ln(), "entropy");
    // epoch 9 with target_every_epochs = 10: the target is now the updated critic
    assert_eq!(q.target.params(), q.critic.params());
}

#[test]
fn a_terminal_step_does_not_bootstrap() {
    let (mut q, _) = two_step(&[0, 1], true);
    q.learn(0).expect("learn");
    // every agent terminated at step 1: no bootstrap, and no agent is alive after it, so
    // the team reward is 0 (not the −4 of the terminated agent): δ1 = 0 − V(s1) = 0.75
    // (bootstrapping would give 0 + 0.9·3 + 0.75 = 3.45)
    close(q.critic_work.deltas[1], 0.75, "δ1");
    // epoch 0: no target copy yet
    assert_eq!(q.target.params(), &[2.0, 1.0, 0.0]);
}

fn log_pi(q: &mut Qmacn<LinearQ>, obs: &[f64], action: usize) -> f64 {
    let mut v = vec![0.0; 3];
    q.actors[0].net.forward(obs, 1, &mut v).expect("fwd");
    let (mut p, mut l) = (vec![0.0; 3], vec![0.0; 3]);
    log_softmax(&v, &mut p, &mut l);
    l[action]
}

#[test]
fn positive_td_error_raises_log_pi_and_negative_lowers_it() {
    // the agent acts only at step 0 (δ0 = 1.15 > 0) or only at step 1 (δ1 = −0.55 < 0)
    for (t, obs, action, rises) in [(0, [1.0, 0.0], 0, true), (1, [0.0, 1.0], 2, false)] {
        let (mut q, _) = two_step(&[t], false);
        let before = log_pi(&mut q, &obs, action);
        q.learn(0).expect("learn");
        let after = log_pi(&mut q, &obs, action);
        assert_eq!(after > before, rises, "step {t}: {before} → {after}");
    }
}

/// The sections of `scenarios/smoke.toml` these tests use (the drone application's whole
/// configuration lives in `drone-run`, above this crate).
#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct SmokeConfig {
    env: drone_env::Scenario,
    train: crate::TrainConfig,
    qmacn: QmacnConfig,
    policy: SmokePolicies,
}

#[derive(serde::Deserialize, Default)]
#[serde(default)]
struct SmokePolicies {
    quantum: qpolicy::QuantumConfig,
    mlp: qpolicy::MlpConfig,
}

impl SmokeConfig {
    fn load(path: &std::path::Path) -> Self {
        let text = std::fs::read_to_string(path).expect("smoke.toml");
        toml::from_str(&text).expect("smoke.toml parses")
    }
}

/// One episode of `smoke` (20 steps) played by a fresh QMACN with `kind` actors and critic.
fn smoke_episode(quantum: bool) -> Qmacn<AnyPolicy> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml");
    let cfg = SmokeConfig::load(&path);
    let pc = if quantum {
        PolicyConfig::Quantum(cfg.policy.quantum.clone())
    } else {
        PolicyConfig::Mlp(cfg.policy.mlp.clone())
    };
    let (d, a) = (cfg.env.observation_dim(), drone_env::ACTION_COUNT);
    let s = cfg.env.state_dim();
    let critic = Critic::for_actors(&pc, &cfg.qmacn.critic);
    let mut q = Qmacn::new(
        QmacnSettings::of(&cfg.train, &cfg.qmacn),
        cfg.env.drones.count,
        11,
        Threads::Serial,
        |rng| pc.build(d, a, rng).map_err(TrainError::from),
        |rng| Ok(critic.build(s, rng)?),
    )
    .expect("qmacn");
    // a target that differs from the critic, so that δ mixes the two
    let shifted: Vec<f64> = q.critic.params().iter().map(|p| p * 0.9 + 0.01).collect();
    q.target.set_params(&shifted).expect("target");
    let mut env = DroneEnv::new(cfg.env.clone(), 11).expect("env");
    let (mut obs, _) = env.reset(None);
    Algorithm::<DroneEnv>::begin_episode(
        &mut q,
        &env,
        EpisodeStart::Training {
            epoch: 0,
            epochs: 1,
        },
    );
    let mut actions = Vec::new();
    let mut alive = vec![true; env.n_agents()];
    loop {
        alive.copy_from_slice(env.alive());
        Algorithm::<DroneEnv>::act(&mut q, &env, &obs, Mode::Train, &mut actions, None)
            .expect("act");
        let step = env.step(&actions).expect("step");
        let e = Experience {
            obs: &obs,
            actions: &actions,
            alive_before: &alive,
            step: &step,
            epoch: 0,
            steps_total: 1,
            store_terminal: env.transition_on_termination(),
        };
        q.record(&env.state(), &e);
        obs.clone_from(&step.observations);
        if step.ends_episode() {
            break;
        }
    }
    assert_eq!(q.rollout.len(), cfg.env.world.episode_steps);
    q
}

/// Central differences of `f` at every parameter of `net` against `grad`.
fn check_fd(name: &str, params: &[f64], grad: &[f64], mut f: impl FnMut(&[f64]) -> f64) {
    let h = 1e-5;
    let mut p = params.to_vec();
    let mut worst: f64 = 0.0;
    for i in 0..p.len() {
        let x = p[i];
        p[i] = x + h;
        let up = f(&p);
        p[i] = x - h;
        let down = f(&p);
        p[i] = x;
        let fd = (up - down) / (2.0 * h);
        let err = (fd - grad[i]).abs() / (1.0 + grad[i].abs());
        worst = worst.max(err);
        assert!(
            err < 1e-6,
            "{name} parameter {i}: analytic {} vs fd {fd}",
            grad[i]
        );
    }
    assert!(
        grad.iter().any(|g| g.abs() > 1e-6),
        "{name}: all-zero gradient"
    );
    eprintln!(
        "{name}: {} parameters, worst relative error {worst:.2e}",
        p.len()
    );
}

fn check_whole_loss_gradients(quantum: bool) {
    let mut q = smoke_episode(quantum);
    let kind = if quantum { "quantum" } else { "mlp" };
    let gamma = q.settings.gamma;
    let mut w = CriticWork::default();
    target_values(q.target.as_mut(), &q.rollout, &mut w).expect("target");
    td_errors(q.critic.as_mut(), &q.rollout, gamma, &mut w).expect("td");
    critic_backward(q.critic.as_mut(), &mut w).expect("backward");
    let (params, grad) = (q.critic.params().to_vec(), q.critic.grads().to_vec());
    let deltas = w.deltas.clone();
    {
        let (critic, rollout) = (&mut q.critic, &q.rollout);
        check_fd(&format!("{kind} critic loss"), &params, &grad, |p| {
            critic.set_params(p).expect("set");
            let mut w2 = w.clone();
            td_errors(critic.as_mut(), rollout, gamma, &mut w2).expect("td")
        });
    }
    let (beta, c_h) = (1.3, 0.05);
    for i in 0..q.actors.len() {
        let steps = q.rollout.agents[i].clone();
        let mut aw = ActorWork::default();
        let net = &mut q.actors[i].net;
        actor_loss(net, &steps, &deltas, beta, c_h, &mut aw, true)
            .expect("loss")
            .expect("steps");
        let (params, grad) = (net.params().to_vec(), net.grads().to_vec());
        check_fd(&format!("{kind} actor {i} loss"), &params, &grad, |p| {
            net.set_params(p).expect("set");
            actor_loss(net, &steps, &deltas, beta, c_h, &mut aw, false)
                .expect("loss")
                .expect("steps")
                .loss
        });
    }
}

#[test]
fn quantum_whole_loss_gradients_match_central_differences() {
    check_whole_loss_gradients(true);
}

#[test]
fn mlp_whole_loss_gradients_match_central_differences() {
    check_whole_loss_gradients(false);
}

#[test]
fn team_reward_is_the_mean_over_agents_alive_after_the_step() {
    assert_eq!(team_reward(&[1.0, 3.0, 8.0], &[false, false, true]), 2.0);
    assert_eq!(team_reward(&[1.0, 3.0], &[true, true]), 0.0);
}

/// The critic values of `critic` built on three `state_dim`-dimensional states from stream
/// `CRITIC_INIT` of seed 3, as bits.
fn critic_bits(critic: &Critic, state_dim: usize) -> Vec<u64> {
    let mut net = critic
        .build(state_dim, &mut stream_rng(3, streams::CRITIC_INIT))
        .expect("critic");
    let states: Vec<f64> = (0..3 * state_dim)
        .map(|i| (i as f64 * 0.41).cos())
        .collect();
    let mut v = vec![0.0; 3];
    net.forward(&states, 3, &mut v).expect("forward");
    v.iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_quantum_critic_stays_f64_when_the_actors_run_in_f32() {
    let c = crate::config::QmacnCriticConfig::default();
    let layers = qpolicy::QuantumConfig::default();
    let single = qpolicy::QuantumConfig {
        precision: qpolicy::Precision::F32,
        ..layers.clone()
    };
    let exact = Critic::for_actors(&PolicyConfig::Quantum(layers.clone()), &c);
    let for_f32 = Critic::for_actors(&PolicyConfig::Quantum(single), &c);
    assert_eq!(critic_bits(&for_f32, 22), critic_bits(&exact, 22));
    // the description is what the critic's constructor from the actors' layers builds
    let old = QuantumCritic::new(
        &layers,
        22,
        c.qubits,
        c.scale,
        c.learning_rate,
        &mut stream_rng(3, streams::CRITIC_INIT),
    )
    .expect("critic");
    let built = exact
        .build(22, &mut stream_rng(3, streams::CRITIC_INIT))
        .expect("critic");
    assert_eq!(old.params(), built.params());
    assert_eq!(old.learning_rate(), c.learning_rate);
    // MLP actors get the MLP critic of `[qmacn.critic]`'s hidden widths
    let mlp = Critic::for_actors(&PolicyConfig::Mlp(qpolicy::MlpConfig::default()), &c);
    assert_eq!(
        mlp,
        Critic::Mlp(qpolicy::MlpConfig {
            hidden: c.hidden.clone(),
            learning_rate: c.mlp_learning_rate,
        })
    );
}

#[test]
fn critic_validation_refuses_exactly_what_building_refuses() {
    let layers = PolicyConfig::Quantum(qpolicy::QuantumConfig::default());
    let mlp = PolicyConfig::Mlp(qpolicy::MlpConfig::default());
    let good = crate::config::QmacnCriticConfig::default();
    let bad = [
        crate::config::QmacnCriticConfig {
            qubits: 0,
            ..good.clone()
        },
        crate::config::QmacnCriticConfig {
            scale: f64::INFINITY,
            ..good.clone()
        },
        crate::config::QmacnCriticConfig {
            hidden: vec![8, 0],
            ..good.clone()
        },
    ];
    for actors in [&layers, &mlp] {
        for (config, state_dim) in bad.iter().map(|b| (b, 22)).chain([(&good, 0), (&good, 22)]) {
            let critic = Critic::for_actors(actors, config);
            let valid = critic.validate(state_dim).is_ok();
            let builds = critic.build(state_dim, &mut stream_rng(0, 2)).is_ok();
            assert_eq!(valid, builds, "{critic:?} on {state_dim}");
        }
    }
    assert!(Critic::for_actors(&layers, &good).validate(22).is_ok());
    assert!(Critic::for_actors(&layers, &bad[0]).validate(22).is_err());
    assert!(Critic::for_actors(&mlp, &bad[2]).validate(22).is_err());
}

/// From 100 drones on, `base + i` made actor 100's initialisation stream actor 0's
/// action-sampling stream (200): every actor's generators must differ from every other's.
#[test]
fn actors_draw_from_distinct_streams_beyond_a_hundred() {
    let n = 150;
    let mut inits = Vec::new();
    let q = Qmacn::new(
        settings(0.9, 0.01),
        n,
        4,
        Threads::Serial,
        |rng| {
            inits.push(rng.clone());
            zero_actor(rng)
        },
        |_| Ok(linear_critic([0.0, 0.0], 0.0)),
    )
    .expect("qmacn");
    let mut rngs: Vec<(String, ChaCha8Rng)> = Vec::new();
    for (i, init) in inits.into_iter().enumerate() {
        rngs.push((format!("initialisation {i}"), init));
        rngs.push((format!("sampling {i}"), q.actors[i].rng.clone()));
    }
    for (i, (a, ra)) in rngs.iter().enumerate() {
        for (b, rb) in &rngs[i + 1..] {
            assert_ne!(ra, rb, "{a} and {b} share a stream");
        }
    }
}
