"""qmdrl: quantum multi-drone reinforcement learning, simulated exactly in Rust.

- :class:`DroneEnv` -- the multi-drone mobile-access environment as a PettingZoo
  ``ParallelEnv`` (observations equal the Rust environment's, bit for bit);
- :class:`QuantumPolicy` -- the paper's Q-policy with a batched numpy ``forward`` and its
  vector-Jacobian product ``vjp`` (qsim's adjoint method); ``QuantumPolicy.from_run`` reads a
  finished run's trained actor, ``to_qasm`` writes its circuit as OpenQASM 3 / 2.0 (logical or
  on a device) and ``expvals`` gives qsim's ``<Z>`` of it, noiseless or on a device;
- :mod:`qmdrl.torch` -- ``QuantumLayer``, the Q-policy as a ``torch.nn.Module`` (float64);
- :mod:`qmdrl.qiskit` -- the exported circuit in Qiskit and Qiskit Aer, with the fake
  backends' noise models (optional: ``pip install 'qmdrl[qiskit]'``);
- :func:`train` -- the Rust trainer (QMDRL, MLP baselines), GIL released, Ctrl-C checkpoints;
- :func:`sweep` -- a sweep file (scenarios x policies x seeds), as ``cargo xtask sweep``;
- :func:`load_decisions` -- a run's decision records (per step and drone: observation, the
  network's values, the action, the quantum readout), as the run wrote them.

Scenarios are given as a built-in name (``"nominal"``, ``"malfunction"``, ``"smoke"``), the path
of a TOML scenario file, or a dict with that file's structure; ``overrides`` is a dict of dotted
keys as in ``cargo xtask ... --set`` (``{"env.drones.count": 3}``). Bad input raises
``ValueError`` with the Rust library's message; other failures ``RuntimeError``.
"""

from qmdrl._qmdrl import (
    QuantumPolicy,
    __version__,
    builtin_scenarios,
    load_decisions,
    resolve_scenario,
    sweep,
    train,
)
from qmdrl.env import DroneEnv

__all__ = [
    "DroneEnv",
    "QuantumPolicy",
    "__version__",
    "builtin_scenarios",
    "load_decisions",
    "resolve_scenario",
    "sweep",
    "train",
]
