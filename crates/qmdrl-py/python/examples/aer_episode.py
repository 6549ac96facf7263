"""One evaluation episode of a trained quantum run with every decision computed by Qiskit Aer
on a fake IBM backend, beside qsim's simulation of the same device.

Each step, every live drone's observation goes through the run's trained circuit (OpenQASM 3
from ``QuantumPolicy.to_qasm``, read once by ``qiskit.qasm3.loads``) in
``AerSimulator(method="density_matrix")`` with ``NoiseModel.from_backend`` of the device's
fake backend; the drone takes the greedy action of the head applied to Aer's ``<Z_k>``. qsim's
device simulation (``QuantumPolicy.expvals(obs, device)``) decides on the same observation,
and the example prints, one JSON object per line, each step's actions and the largest
``|<Z>_Aer - <Z>_qsim|``, then the episode's agreement and maximum difference.

    python aer_episode.py RUN_DIR [--device manila] [--steps N] [--train]

``RUN_DIR`` is a finished QMDRL run of the quantum policy (``qmdrl.train(..., "quantum", ...)``
or ``cargo xtask train --policy quantum``); without ``--train`` it must exist, with
``--train`` a 5-epoch smoke run is trained there first. The environment is the run's scenario
(its ``config.toml``), reset with the run's ``train.eval_seed``; drone ``i`` acts with agent
``i``'s actor (agent 0's with ``train.parameter_sharing``).
"""

from __future__ import annotations

import argparse
import json
import tomllib
from pathlib import Path

import numpy as np

import qmdrl
from qmdrl.qiskit import AerExpvals, bind_observation, noise_model, to_qiskit


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a finished quantum QMDRL run folder")
    p.add_argument("--device", default="manila", help="a shipped device (manila, brisbane, torino)")
    p.add_argument("--steps", type=int, default=None, help="stop after this many steps")
    p.add_argument("--train", action="store_true", help="first train a 5-epoch smoke run into RUN")
    return p.parse_args()


def main() -> None:
    args = parse_args()
    if args.train:
        qmdrl.train("smoke", "quantum", 0, args.run, {"train.epochs": 5}, threads=1)
    config = args.run / "config.toml"
    train = tomllib.loads(config.read_text())["train"]
    env = qmdrl.DroneEnv(str(config))
    n = len(env.possible_agents)
    agents = [0] * n if train["parameter_sharing"] else list(range(n))
    policies = [qmdrl.QuantumPolicy.from_run(args.run, agent=a) for a in agents]
    circuits = [to_qiskit(p, device=args.device) for p in policies]
    aer = AerExpvals(noise_model(args.device))

    obs, _ = env.reset(seed=train["eval_seed"])
    decisions = agree = 0
    worst = 0.0
    while env.agents and (args.steps is None or env.t < args.steps):
        live = list(env.agents)
        ids = [env.possible_agents.index(a) for a in live]
        z_aer = aer([bind_observation(circuits[i], obs[a]) for i, a in zip(ids, live)])
        z_qsim = np.vstack([policies[i].expvals(obs[a][None, :], args.device) for i, a in zip(ids, live)])
        act_aer = [int(np.argmax(policies[i].values_from_expval(z[None, :]))) for i, z in zip(ids, z_aer)]
        act_qsim = [int(np.argmax(policies[i].values_from_expval(z[None, :]))) for i, z in zip(ids, z_qsim)]
        dz = float(np.max(np.abs(z_aer - z_qsim)))
        decisions += len(live)
        agree += sum(a == b for a, b in zip(act_aer, act_qsim))
        worst = max(worst, dz)
        print(json.dumps({"t": env.t, "aer": act_aer, "qsim": act_qsim, "max_abs_dz": dz}))
        obs, _, _, _, _ = env.step(dict(zip(live, act_aer)))
    print(json.dumps({
        "device": args.device,
        "decisions": decisions,
        "agreement": agree / decisions if decisions else float("nan"),
        "max_abs_dz": worst,
    }))


if __name__ == "__main__":
    main()
