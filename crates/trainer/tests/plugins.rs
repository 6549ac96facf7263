//! The training core is open: a second environment written here (not in `drone-env`) and a
//! user-defined policy type train through the public entry point [`trainer::train`].

use std::path::Path;

use marl_env::{Aggregate, Metric, MultiAgentEnv, ScriptedController, Step, TrainEnv};
use qpolicy::{ParamCount, Policy, PolicyError, QuantumConfig, QuantumPolicy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trainer::{
    Algorithm, Qmdrl, RunIdentity, RunOptions, RunOutcome, RunSetup, Schedule, Threads, TrainConfig,
};

/// A cooperative gridworld: `N` agents on a `W × W` grid cover goal cells; stepping onto the
/// trap cell terminates an agent. Actions: stay, up, down, left, right.
#[derive(Clone)]
struct Grid {
    w: i64,
    t_max: usize,
    t: usize,
    agents: Vec<(i64, i64)>,
    goals: Vec<(i64, i64)>,
    trap: (i64, i64),
    alive: Vec<bool>,
    rng: ChaCha8Rng,
}

const GRID_METRICS: [Metric; 3] = [
    Metric {
        name: "coverage",
        aggregate: Aggregate::Mean,
    },
    Metric {
        name: "team_return",
        aggregate: Aggregate::Sum,
    },
    Metric {
        name: "coverage_after_loss",
        aggregate: Aggregate::MeanFromFirstTermination,
    },
];

impl Grid {
    fn new(seed: u64) -> Self {
        Self {
            w: 4,
            t_max: 12,
            t: 0,
            agents: vec![(0, 0); 2],
            goals: vec![(0, 0); 2],
            trap: (1, 1),
            alive: vec![true; 2],
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
    fn coverage(&self) -> f64 {
        let covered = self
            .goals
            .iter()
            .filter(|g| {
                self.agents
                    .iter()
                    .zip(&self.alive)
                    .any(|(a, &l)| l && a == *g)
            })
            .count();
        covered as f64 / self.goals.len() as f64
    }
    fn observations(&self) -> Vec<f64> {
        let s = (self.w - 1) as f64;
        let mut o = Vec::new();
        for (i, a) in self.agents.iter().enumerate() {
            let on = if self.alive[i] { 1.0 } else { 0.0 };
            o.extend([on * a.0 as f64 / s, on * a.1 as f64 / s]);
            for g in &self.goals {
                o.extend([g.0 as f64 / s, g.1 as f64 / s]);
            }
        }
        o
    }
}

impl MultiAgentEnv for Grid {
    type Error = std::convert::Infallible;
    type Info = f64; // the coverage after the step

    fn n_agents(&self) -> usize {
        self.agents.len()
    }
    fn observation_dim(&self) -> usize {
        2 + 2 * self.goals.len()
    }
    fn action_count(&self) -> usize {
        5
    }
    fn state_dim(&self) -> usize {
        self.n_agents() * self.observation_dim()
    }
    fn reset(&mut self, seed: Option<u64>) -> (Vec<f64>, f64) {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        self.t = 0;
        let w = self.w;
        for g in &mut self.goals {
            *g = (self.rng.random_range(2..w), self.rng.random_range(0..w));
        }
        for (i, a) in self.agents.iter_mut().enumerate() {
            *a = (0, i as i64 * (w - 1));
        }
        self.alive.iter_mut().for_each(|l| *l = true);
        (self.observations(), self.coverage())
    }
    fn step(&mut self, actions: &[usize]) -> Result<Step<f64>, Self::Error> {
        self.t += 1;
        for (i, &a) in actions.iter().enumerate() {
            if !self.alive[i] {
                continue;
            }
            let (dx, dy) = [(0, 0), (0, 1), (0, -1), (-1, 0), (1, 0)][a.min(4)];
            let p = &mut self.agents[i];
            *p = (
                (p.0 + dx).clamp(0, self.w - 1),
                (p.1 + dy).clamp(0, self.w - 1),
            );
            if *p == self.trap {
                self.alive[i] = false;
            }
        }
        let c = self.coverage();
        let n = self.n_agents();
        Ok(Step {
            observations: self.observations(),
            rewards: self
                .alive
                .iter()
                .map(|&l| if l { c } else { 0.0 })
                .collect(),
            terminated: self.alive.iter().map(|l| !l).collect(),
            truncated: vec![self.t >= self.t_max; n],
            info: c,
        })
    }
    fn state(&self) -> Vec<f64> {
        self.observations()
    }
    fn alive(&self) -> &[bool] {
        &self.alive
    }
    fn metric_specs(&self) -> &'static [Metric] {
        &GRID_METRICS
    }
    fn metric_values(&self, step: &Step<f64>, out: &mut [f64]) {
        let ret = step.rewards.iter().sum::<f64>();
        out.copy_from_slice(&[step.info, ret, step.info]);
    }
}

/// Always moves right.
struct Right;

impl ScriptedController<Grid> for Right {
    fn reset(&mut self, _env: &Grid) {}
    fn actions_into(&mut self, env: &Grid, out: &mut Vec<usize>) {
        out.clear();
        out.resize(env.n_agents(), 4);
    }
}

impl TrainEnv for Grid {
    type Record = Vec<Vec<(i64, i64)>>;
    fn rng_state(&self) -> ChaCha8Rng {
        self.rng.clone()
    }
    fn set_rng_state(&mut self, rng: ChaCha8Rng) {
        self.rng = rng;
    }
    fn start_record(&self, _seed: Option<u64>) -> Self::Record {
        vec![self.agents.clone()]
    }
    fn push_frame(&self, record: &mut Self::Record) {
        record.push(self.agents.clone());
    }
    fn scripted_names() -> &'static [&'static str] {
        &["right"]
    }
    fn scripted(name: &str, _seed: u64) -> Option<Box<dyn ScriptedController<Self>>> {
        (name == "right").then(|| Box::new(Right) as Box<dyn ScriptedController<Self>>)
    }
}

fn train_config() -> TrainConfig {
    TrainConfig {
        epochs: 24,
        warmup: 16,
        batch_size: 8,
        buffer_capacity: 1000,
        eval_every: 8,
        eval_episodes: 3,
        checkpoint_every: 8,
        ..TrainConfig::default()
    }
}

fn setup<'a>(dir: &'a Path, policy: &str, tc: &TrainConfig) -> RunSetup<'a> {
    RunSetup {
        dir,
        identity: RunIdentity {
            scenario: "grid".into(),
            policy: policy.into(),
            seed: 3,
            config_hash: "grid-test".into(),
        },
        config_toml: "name = \"grid\"\n".into(),
        schedule: Schedule::of(tc),
    }
}

fn quantum(
    obs_dim: usize,
) -> impl FnMut(&mut ChaCha8Rng) -> Result<QuantumPolicy, trainer::TrainError> {
    move |rng| {
        Ok(QuantumPolicy::new(
            QuantumConfig::default(),
            obs_dim,
            5,
            rng,
        )?)
    }
}

#[test]
fn a_second_environment_trains_with_the_quantum_policy_and_logs_its_own_metrics() {
    let tmp = tempfile::tempdir().expect("tmp");
    let tc = train_config();
    let d = Grid::new(0).observation_dim();
    let mut alg = Qmdrl::new(&tc, 2, 3, Threads::Serial, quantum(d)).expect("qmdrl");
    let out = trainer::train(
        setup(tmp.path(), "quantum", &tc),
        Grid::new(3),
        Grid::new(99),
        &mut alg,
        RunOptions::default(),
        &mut [],
    )
    .expect("train");
    let RunOutcome::Finished(s) = out else {
        panic!("interrupted")
    };
    // the environment's names, everywhere
    let metrics = std::fs::read_to_string(tmp.path().join("metrics.csv")).expect("metrics");
    assert_eq!(
        metrics.lines().next(),
        Some("epoch,coverage,team_return,coverage_after_loss,td_loss,epsilon,grad_norm")
    );
    assert_eq!(metrics.lines().count(), 1 + 24);
    let eval = trainer::read_eval(tmp.path()).expect("eval");
    assert_eq!(
        eval.iter().map(|r| r.epoch).collect::<Vec<_>>(),
        [7, 15, 23]
    );
    assert!(s.final_metrics.contains_key("coverage"));
    let c = s.metric("coverage").expect("coverage");
    assert!((0.0..=1.0).contains(&c), "{c}");
    assert_eq!(s.actor_params().map(|p| p.quantum > 0), Some(true));
    // an agent that walks into the trap yields its last transition, marked terminated
    let terminated: usize = alg
        .team()
        .agents
        .iter()
        .flat_map(|a| &a.drones)
        .map(|dr| {
            (0..dr.replay.capacity())
                .filter_map(|k| dr.replay.get(k))
                .filter(|t| t.terminated)
                .count()
        })
        .sum();
    assert!(terminated > 0, "no terminated transition was stored");
    // the environment's record type lands in episodes/ as JSON
    let ep =
        std::fs::read_to_string(tmp.path().join("episodes/final_eval_0.json")).expect("episode");
    let frames: Vec<Vec<(i64, i64)>> = serde_json::from_str(&ep).expect("record");
    assert_eq!(frames.len(), 13, "reset frame + 12 steps");
    decisions_replay_through_the_saved_network(tmp.path(), &tc, d);
}

/// The decisions beside `final_eval_0`: one step per environment step, each alive agent's
/// observation run through the network of the run's final checkpoint (a fresh algorithm that
/// loads it) gives the recorded values and readout bit for bit and the recorded (greedy)
/// action; the file is within its size bound. Without the file (a run folder from before
/// decisions were recorded) the reader says "none".
fn decisions_replay_through_the_saved_network(dir: &Path, tc: &TrainConfig, d: usize) {
    let record = trainer::load_decisions(dir, "final_eval_0")
        .expect("readable")
        .expect("a network's run records its decisions");
    assert_eq!(record.values, trainer::ValueKind::QValues);
    assert_eq!(record.steps.len(), 12);
    let bytes = std::fs::read(trainer::RunDir::new(dir).checkpoint_path()).expect("checkpoint");
    let Ok((_, trainer::checkpoint::Body::Final { policy, .. })) =
        trainer::checkpoint::decode(&bytes, None)
    else {
        panic!("a finished run keeps its final policy")
    };
    let mut saved = Qmdrl::new(tc, 2, 3, Threads::Serial, quantum(d)).expect("qmdrl");
    trainer::Persistence::<Grid>::load_policy(&mut saved, &policy).expect("load");
    let mut values = [0.0; 5];
    let mut decisions = 0;
    for step in &record.steps {
        assert!(step.windows(2).all(|w| w[0].agent < w[1].agent));
        for dec in step {
            let agent = saved.team().agent_of(dec.agent).expect("agent");
            let mut actor = saved.team().agents[agent].actor.clone();
            actor.forward(&dec.obs, 1, &mut values).expect("forward");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&dec.values), bits(&values));
            assert_eq!(bits(&dec.readout), bits(actor.last_readout()));
            assert_eq!(dec.readout.len(), 5);
            assert_eq!(dec.action, qpolicy::greedy_action(&values));
            assert!(dec.greedy);
            decisions += 1;
        }
    }
    assert!(decisions > 12, "both agents decide at least once");
    let path = trainer::RunDir::new(dir).decisions_path("final_eval_0");
    let size = std::fs::metadata(&path).expect("file").len() as usize;
    assert!(size <= trainer::DecisionRecord::json_bound(12, 2, d, 5, 5));
    std::fs::remove_file(&path).expect("remove");
    assert_eq!(
        trainer::load_decisions(dir, "final_eval_0").expect("ok"),
        None
    );
    std::fs::write(&path, b"{\"values\": 3}").expect("write");
    let err = trainer::load_decisions(dir, "final_eval_0").expect_err("not a record");
    assert!(err.to_string().contains("final_eval_0.json"), "{err}");
}

#[test]
fn a_second_environment_resumes_identically_and_runs_its_scripted_baseline() {
    let tmp = tempfile::tempdir().expect("tmp");
    let tc = train_config();
    let d = Grid::new(0).observation_dim();
    let run = |dir: &Path, stop_after: Option<usize>, resume: bool| {
        let mut alg = Qmdrl::new(&tc, 2, 3, Threads::Serial, quantum(d)).expect("qmdrl");
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = stop.clone();
        let opts = RunOptions {
            resume,
            stop: Some(stop),
            progress: Some(Box::new(move |p| {
                if Some(p.epoch) == stop_after {
                    flag.store(true, std::sync::atomic::Ordering::SeqCst);
                }
            })),
            ..RunOptions::default()
        };
        trainer::train(
            setup(dir, "quantum", &tc),
            Grid::new(3),
            Grid::new(99),
            &mut alg,
            opts,
            &mut [],
        )
        .expect("train")
    };
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    assert!(matches!(run(&a, None, false), RunOutcome::Finished(_)));
    assert!(matches!(
        run(&b, Some(8), false),
        RunOutcome::Interrupted { epoch: 8, .. }
    ));
    assert!(matches!(run(&b, None, true), RunOutcome::Finished(_)));
    for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
        assert_eq!(
            std::fs::read(a.join(f)).expect("a"),
            std::fs::read(b.join(f)).expect("b"),
            "{f}"
        );
    }
    // the scripted baseline by name: no statistics columns, no checkpoint
    let mut right = trainer::ScriptedAlgorithm::<Grid>::new("right", 0).expect("scripted");
    assert!(trainer::ScriptedAlgorithm::<Grid>::new("left", 0).is_none());
    let c = tmp.path().join("right");
    let out = trainer::train(
        setup(&c, "right", &tc),
        Grid::new(3),
        Grid::new(99),
        &mut right,
        RunOptions::default(),
        &mut [],
    )
    .expect("scripted run");
    assert!(matches!(out, RunOutcome::Finished(_)));
    let header = std::fs::read_to_string(c.join("metrics.csv")).expect("m");
    assert_eq!(
        header.lines().next(),
        Some("epoch,coverage,team_return,coverage_after_loss")
    );
    assert!(!c.join("checkpoint/state.bin").exists());
}

/// A user-defined policy: a linear Q-function `Q(o) = W o + b`, written here.
#[derive(Clone)]
struct Linear {
    d: usize,
    a: usize,
    p: Vec<f64>,
    g: Vec<f64>,
    last: Vec<f64>,
}

impl Linear {
    fn new(d: usize, a: usize, rng: &mut ChaCha8Rng) -> Self {
        let n = a * d + a;
        Self {
            d,
            a,
            p: (0..n).map(|_| rng.random_range(-0.1..0.1)).collect(),
            g: vec![0.0; n],
            last: Vec::new(),
        }
    }
}

impl Policy for Linear {
    fn obs_dim(&self) -> usize {
        self.d
    }
    fn action_count(&self) -> usize {
        self.a
    }
    fn param_count(&self) -> ParamCount {
        ParamCount {
            quantum: 0,
            classical: self.p.len(),
        }
    }
    fn learning_rate(&self) -> f64 {
        0.01
    }
    fn forward(
        &mut self,
        obs: &[f64],
        batch: usize,
        values: &mut [f64],
    ) -> Result<(), PolicyError> {
        let (d, a) = (self.d, self.a);
        for s in 0..batch {
            for j in 0..a {
                let w = &self.p[j * d..(j + 1) * d];
                let o = &obs[s * d..(s + 1) * d];
                values[s * a + j] =
                    w.iter().zip(o).map(|(w, o)| w * o).sum::<f64>() + self.p[a * d + j];
            }
        }
        self.last = obs[..batch * d].to_vec();
        Ok(())
    }
    fn backward(&mut self, dv: &[f64]) -> Result<(), PolicyError> {
        let (d, a) = (self.d, self.a);
        for (s, o) in self.last.chunks(d).enumerate() {
            for j in 0..a {
                let g = dv[s * a + j];
                for (gw, ok) in self.g[j * d..(j + 1) * d].iter_mut().zip(o) {
                    *gw += g * ok;
                }
                self.g[a * d + j] += g;
            }
        }
        Ok(())
    }
    fn params(&self) -> &[f64] {
        &self.p
    }
    fn params_mut(&mut self) -> &mut [f64] {
        &mut self.p
    }
    fn grads(&self) -> &[f64] {
        &self.g
    }
    fn zero_grad(&mut self) {
        self.g.iter_mut().for_each(|g| *g = 0.0);
    }
}

#[test]
fn a_user_defined_policy_trains_on_the_drone_environment() {
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml"),
    )
    .expect("smoke");
    // the sections this test needs (the drone runs' whole configuration is drone-run's)
    #[derive(serde::Deserialize)]
    struct Smoke {
        env: drone_env::Scenario,
        train: trainer::TrainConfig,
    }
    let cfg: Smoke = toml::from_str(&text).expect("smoke parses");
    let tmp = tempfile::tempdir().expect("tmp");
    let (d, a) = (cfg.env.observation_dim(), drone_env::ACTION_COUNT);
    let n = cfg.env.drones.count;
    let mut alg = Qmdrl::new(&cfg.train, n, 5, Threads::Serial, |rng| {
        Ok::<_, trainer::TrainError>(Linear::new(d, a, rng))
    })
    .expect("qmdrl");
    let env = drone_env::DroneEnv::new(cfg.env.clone(), 5).expect("env");
    let eval_env = drone_env::DroneEnv::new(cfg.env.clone(), cfg.train.eval_seed).expect("env");
    let out = trainer::train(
        setup(tmp.path(), "linear", &cfg.train),
        env,
        eval_env,
        &mut alg,
        RunOptions::default(),
        &mut [],
    )
    .expect("train");
    let RunOutcome::Finished(s) = out else {
        panic!("interrupted")
    };
    assert_eq!(s.policy, "linear");
    assert_eq!(
        s.actor_params(),
        Some(ParamCount {
            quantum: 0,
            classical: a * d + a
        })
    );
    // it learned: its parameters moved and it took gradient steps
    let m = trainer::read_metrics(tmp.path()).expect("metrics");
    assert!(
        m.iter()
            .any(|r| r.get("td_loss").is_some_and(f64::is_finite))
    );
    assert!(Algorithm::<drone_env::DroneEnv>::networks(&alg) == n);
    assert!(alg.team().agents.iter().all(|ag| ag.grad_steps > 0));
}
