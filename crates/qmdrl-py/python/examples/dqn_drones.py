"""Independent DQN drones with a quantum Q-network, CleanRL style (one file, top to bottom).

Each drone of ``qmdrl.DroneEnv`` learns its own ``qmdrl.torch.QuantumLayer`` (the paper's
Q-policy, simulated in Rust) from its own replay buffer: act epsilon-greedily, store, learn
(one Adam step on the TD loss per drone per step after warm-up), sync the target network.

    python dqn_drones.py --epochs 50 --scenario malfunction

One epoch is one episode. Prints one JSON line per epoch (mean episode reward over drones,
support rate, QoS, epsilon) and a last line with the final figures.
"""

from __future__ import annotations

import argparse
import copy
import json
import random

import numpy as np
import torch

import qmdrl
from qmdrl.torch import QuantumLayer


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", default="nominal", help="built-in name or TOML path")
    p.add_argument("--epochs", type=int, default=100, help="episodes to train")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--learning-rate", type=float, default=1e-2)
    p.add_argument("--gamma", type=float, default=0.95)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--buffer-size", type=int, default=50_000)
    p.add_argument("--learning-starts", type=int, default=100, help="transitions per drone")
    p.add_argument("--target-every", type=int, default=200, help="gradient steps per sync")
    p.add_argument("--eps-start", type=float, default=1.0)
    p.add_argument("--eps-end", type=float, default=0.05)
    p.add_argument("--eps-fraction", type=float, default=0.5, help="of the epochs")
    return p.parse_args()


class ReplayBuffer:
    """A ring buffer of (obs, action, reward, next_obs, terminated) for one drone."""

    def __init__(self, capacity: int, obs_dim: int, rng: np.random.Generator) -> None:
        self.obs = np.zeros((capacity, obs_dim))
        self.next_obs = np.zeros((capacity, obs_dim))
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity)
        self.dones = np.zeros(capacity)
        self.capacity, self.size, self.pos, self.rng = capacity, 0, 0, rng

    def add(self, o, a, r, o2, done) -> None:
        i = self.pos
        self.obs[i], self.actions[i], self.rewards[i], self.next_obs[i], self.dones[i] = o, a, r, o2, done
        self.pos, self.size = (i + 1) % self.capacity, min(self.size + 1, self.capacity)

    def sample(self, n: int):
        idx = self.rng.integers(0, self.size, n)
        as_t = torch.from_numpy
        return (as_t(self.obs[idx]), as_t(self.actions[idx]), as_t(self.rewards[idx]),
                as_t(self.next_obs[idx]), as_t(self.dones[idx]))


def main() -> dict:
    args = parse_args()
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)

    env = qmdrl.DroneEnv(args.scenario)
    agents = env.possible_agents
    obs_dim = env.observation_space(agents[0]).shape[0]
    n_actions = int(env.action_space(agents[0]).n)
    q = {a: QuantumLayer(obs_dim, n_actions, seed=args.seed * 1000 + i) for i, a in enumerate(agents)}
    target = {a: copy.deepcopy(q[a]) for a in agents}
    optim = {a: torch.optim.Adam(q[a].parameters(), lr=args.learning_rate) for a in agents}
    buffers = {a: ReplayBuffer(args.buffer_size, obs_dim, rng) for a in agents}
    grad_steps = dict.fromkeys(agents, 0)

    row = {}
    for epoch in range(args.epochs):
        frac = min(1.0, epoch / max(1.0, args.eps_fraction * args.epochs))
        eps = args.eps_start + frac * (args.eps_end - args.eps_start)
        obs, _ = env.reset(seed=args.seed + epoch)
        totals, support, qos, steps = dict.fromkeys(agents, 0.0), 0.0, 0.0, 0
        while env.agents:
            # act: epsilon-greedy on each live drone's own Q-network
            actions = {}
            for a in env.agents:
                if rng.random() < eps:
                    actions[a] = int(rng.integers(n_actions))
                else:
                    with torch.no_grad():
                        actions[a] = int(q[a](torch.from_numpy(obs[a][None])).argmax())
            next_obs, rewards, terms, truncs, infos = env.step(actions)
            # store
            for a in actions:
                buffers[a].add(obs[a], actions[a], rewards[a], next_obs[a], float(terms[a]))
                totals[a] += rewards[a]
            any_info = next(iter(infos.values()))
            support, qos, steps = support + any_info["support_rate"], qos + any_info["qos"], steps + 1
            # learn: one TD step per drone with enough transitions
            for a in actions:
                if buffers[a].size < args.learning_starts:
                    continue
                o, act, r, o2, done = buffers[a].sample(args.batch_size)
                with torch.no_grad():
                    y = r + args.gamma * (1.0 - done) * target[a](o2).max(dim=1).values
                q_sa = q[a](o).gather(1, act[:, None]).squeeze(1)
                loss = torch.nn.functional.mse_loss(q_sa, y)
                optim[a].zero_grad()
                loss.backward()
                optim[a].step()
                grad_steps[a] += 1
                if grad_steps[a] % args.target_every == 0:
                    target[a].load_state_dict(q[a].state_dict())
            obs = {a: next_obs[a] for a in env.agents}
        # log
        row = {
            "epoch": epoch + 1,
            "reward": float(np.mean(list(totals.values()))),
            "support_rate": support / steps,
            "qos": qos / steps,
            "epsilon": eps,
        }
        print(json.dumps(row), flush=True)
    final = {"final_reward": row.get("reward"), "final_support_rate": row.get("support_rate")}
    print(json.dumps(final), flush=True)
    return final


if __name__ == "__main__":
    main()
