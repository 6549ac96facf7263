"""Speed of the Python package (a benchmark, not a test): docs/performance.md, "From Python".

    python crates/qmdrl-py/python/benchmarks/bench_python.py [--quick] [--no-torchquantum]

Measures, with one torch thread and best of 5 repeats:
- ``qmdrl.torch.QuantumLayer`` forward + backward (``(layer(x) * g).sum().backward()``), per
  sample, at B = 1, 32, 1024, for the 4-qubit and the default 5-qubit Q-policy (D = 16);
- the same circuit in TorchQuantum 0.1.8 (U3CU3Layer0 per re-upload, RY encoder, MeasureAll
  PauliZ, the affine head) when it is installed;
- ``QuantumPolicy.vjp`` on numpy arrays (no torch);
- ``DroneEnv.step`` (PettingZoo dicts) and ``RawDroneEnv.step`` (arrays) steps per second,
  random actions, resets included.
Prints a markdown table.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
import torch

import qmdrl
from qmdrl._qmdrl import RawDroneEnv
from qmdrl.torch import QuantumLayer

D = 16


def best_seconds(fn, min_time: float, repeats: int = 5) -> float:
    """Best time of one call of ``fn`` over ``repeats`` rounds of at least ``min_time`` s."""
    fn()  # warm-up (buffers sized for the batch)
    best = math.inf
    for _ in range(repeats):
        n, start = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            elapsed = time.perf_counter() - start
            if elapsed >= min_time:
                break
        best = min(best, elapsed / n)
    return best


def layer_step(layer: torch.nn.Module, batch: int):
    x = torch.rand(batch, D, dtype=torch.float64)
    g = torch.randn(batch, layer_actions(layer), dtype=torch.float64)

    def run():
        layer.zero_grad(set_to_none=True)
        (layer(x) * g).sum().backward()

    return run


def layer_actions(layer) -> int:
    return layer.n_actions


def torchquantum_layer(q: int):
    """The Q-policy circuit in TorchQuantum 0.1.8, or None when it is not installed."""
    try:
        import torchquantum as tq
        import torchquantum.functional as tqf
    except Exception:  # noqa: BLE001 - any import failure means "not available"
        return None

    class TQPolicy(tq.QuantumModule):
        def __init__(self):
            super().__init__()
            self.n_actions, self.reps = q, math.ceil(D / q)
            self.layers = tq.QuantumModuleList(
                [tq.U3CU3Layer0({"n_wires": q, "n_blocks": 1}) for _ in range(self.reps)]
            )
            self.measure = tq.MeasureAll(tq.PauliZ)
            self.w = torch.nn.Parameter(torch.ones(q))
            self.b = torch.nn.Parameter(torch.zeros(q))

        def forward(self, x):
            qdev = tq.QuantumDevice(n_wires=q, bsz=x.shape[0], device=x.device)
            for r in range(self.reps):
                for k in range(min(q, D - r * q)):
                    tqf.ry(qdev, wires=k, params=math.pi * x[:, r * q + k])
                self.layers[r](qdev)
            return self.measure(qdev) * self.w + self.b

    return TQPolicy()


def env_steps_per_s(step_fn, reset_fn, n_agents: int, t_max: int, steps: int) -> float:
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 5, size=(steps, n_agents))
    reset_fn()
    start = time.perf_counter()
    t = 0
    for i in range(steps):
        if t == t_max:
            reset_fn()
            t = 0
        step_fn(actions[i])
        t += 1
    return steps / (time.perf_counter() - start)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter rounds (noisier)")
    ap.add_argument("--no-torchquantum", action="store_true")
    args = ap.parse_args()
    torch.set_num_threads(1)
    min_time = 0.05 if args.quick else 0.3
    print(f"cores: {os.cpu_count()}, torch threads: {torch.get_num_threads()}, qmdrl {qmdrl.__version__}")
    print()
    print("| circuit | B | QuantumLayer fwd+bwd µs/sample | QuantumPolicy.vjp µs/sample | TorchQuantum 0.1.8 µs/sample |")
    print("|---|---|---|---|---|")
    for q in (4, 5):
        layer = QuantumLayer(obs_dim=D, n_actions=q, seed=0)
        tq_layer = None if args.no_torchquantum else torchquantum_layer(q)
        for batch in (1, 32, 1024):
            t_layer = best_seconds(layer_step(layer, batch), min_time) / batch * 1e6
            obs = np.random.default_rng(1).uniform(-1, 1, (batch, D))
            g = np.random.default_rng(2).normal(size=(batch, q))
            t_vjp = best_seconds(lambda: layer.policy.vjp(obs, g), min_time) / batch * 1e6
            if tq_layer is not None:
                t_tq = best_seconds(layer_step(tq_layer, batch), min_time, repeats=3) / batch * 1e6
                tq_cell = f"{t_tq:,.1f} ({t_tq / t_layer:,.0f}×)"
            else:
                tq_cell = "not installed"
            print(f"| {q} qubits | {batch} | {t_layer:,.2f} | {t_vjp:,.2f} | {tq_cell} |", flush=True)
    print()
    steps = 20_000 if args.quick else 200_000
    env = qmdrl.DroneEnv("nominal")
    names = env.possible_agents
    py_rate = env_steps_per_s(
        lambda a: env.step(dict(zip(names, a.tolist()))),
        lambda: env.reset(),
        len(names),
        env.episode_steps,
        steps,
    )
    raw = RawDroneEnv("nominal")
    raw_rate = env_steps_per_s(
        lambda a: raw.step(a.tolist()), lambda: raw.reset(), len(names), raw.episode_steps, steps
    )
    print("| environment (nominal, 4 drones, random actions, resets included) | steps/s |")
    print("|---|---|")
    print(f"| `DroneEnv.step` (PettingZoo dicts) | {py_rate:,.0f} |")
    print(f"| `RawDroneEnv.step` (arrays) | {raw_rate:,.0f} |")


if __name__ == "__main__":
    main()
