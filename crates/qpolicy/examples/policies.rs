//! Build the paper's Q-policy and the two MLP baselines for a 16-dimensional observation and
//! 5 actions, print their parameter counts, Q-values, action distribution (softmax) and greedy
//! action for one observation, and take one gradient of a scalar loss.
//!
//! `cargo run --release -p qpolicy --example policies`

use qpolicy::{MlpConfig, Policy, PolicyConfig, QuantumConfig, greedy_action, softmax};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn main() -> Result<(), qpolicy::PolicyError> {
    let (obs_dim, actions) = (16, 5);
    let quantum = QuantumConfig::default();
    let target = quantum.param_count(obs_dim, actions).total();
    let configs = [
        ("quantum", PolicyConfig::Quantum(quantum)),
        ("mlp", PolicyConfig::Mlp(MlpConfig::default())),
        (
            "mlp-small",
            PolicyConfig::Mlp(MlpConfig::param_matched(obs_dim, actions, target)?),
        ),
    ];
    let obs: Vec<f64> = (0..obs_dim)
        .map(|i| (i as f64 / obs_dim as f64) - 0.3)
        .collect();
    for (name, cfg) in configs {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut policy = cfg.build(obs_dim, actions, &mut rng)?;
        let count = policy.param_count();
        let mut q = vec![0.0; actions];
        policy.forward(&obs, 1, &mut q)?;
        let mut p = vec![0.0; actions];
        softmax(&q, &mut p);
        // loss = Q(o, a*)  →  ∂L/∂Q = one-hot(a*)
        let a = greedy_action(&q);
        let mut dq = vec![0.0; actions];
        dq[a] = 1.0;
        policy.zero_grad();
        policy.backward(&dq)?;
        let gnorm = policy.grads().iter().map(|g| g * g).sum::<f64>().sqrt();
        println!(
            "{name:>9}: {} parameters ({} quantum + {} classical), lr {}, Q = {q:.3?}, softmax = {p:.3?}, greedy {a}, |∂Q_a/∂θ| = {gnorm:.3}",
            count.total(),
            count.quantum,
            count.classical,
            policy.learning_rate(),
        );
    }
    Ok(())
}
