"""Type stubs of the compiled module ``qmdrl._qmdrl`` (crates/qmdrl-py/src)."""

from os import PathLike
from typing import Any

import numpy as np
import numpy.typing as npt

__version__: str

Scenario = str | PathLike[str] | dict[str, Any]

def builtin_scenarios() -> list[str]:
    """The names of the scenarios embedded in the package."""

def resolve_scenario(scenario: Scenario, overrides: dict[str, Any] | None = None) -> str:
    """The resolved configuration as TOML text. Raises ValueError for bad keys or values."""

def train(
    scenario: Scenario,
    policy: str,
    seed: int,
    out: str | PathLike[str],
    overrides: dict[str, Any] | None = None,
    *,
    resume: bool = False,
    threads: int | None = None,
) -> dict[str, Any]:
    """Train ``policy`` ("quantum", "mlp", "mlp-small", "random", "greedy") on ``scenario``
    with ``seed`` into the run folder ``out``; returns ``summary.json`` as a dict. Releases
    the GIL; on Ctrl-C checkpoints after the current epoch and raises KeyboardInterrupt
    (``resume=True`` continues)."""

def load_decisions(
    run_dir: str | PathLike[str], episode: str = "final_eval_0"
) -> dict[str, Any] | None:
    """The decisions recorded beside evaluation episode ``episode`` of the run folder
    ``run_dir``: ``{"values": "q_values" | "probabilities", "steps": [[{"agent", "obs",
    "values", "action", "greedy", "readout"?}, ...], ...]}`` (``steps[t - 1]``: step ``t``, one
    entry per drone alive before it; ``readout``, the quantum policy's <Z_k>, only for a network
    with one), the recorded floats bit for bit; ``None`` when the run recorded none."""

def sweep(
    file: str | PathLike[str],
    out: str | PathLike[str] | None = None,
    overrides: dict[str, Any] | None = None,
    *,
    jobs: int | None = None,
    shard: str | None = None,
) -> dict[str, Any]:
    """Run the sweep file ``file`` into ``out`` (default ``runs/{sweep name}``) as
    ``cargo xtask sweep`` does: finished runs are skipped, interrupted ones resumed, then
    ``summary.csv``/``summary.md`` and the figures are written. ``shard="K/N"`` runs one slice.
    Returns ``{"runs", "finished", "skipped", "written"}``. Releases the GIL; Ctrl-C lets the
    running runs checkpoint and raises KeyboardInterrupt (call again to continue)."""

class RawDroneEnv:
    """The Rust environment indexed by drone id (``qmdrl.DroneEnv`` wraps it)."""

    def __init__(
        self,
        scenario: Scenario | None = None,
        overrides: dict[str, Any] | None = None,
        seed: int = 0,
    ) -> None: ...
    @property
    def n_agents(self) -> int: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def action_count(self) -> int: ...
    @property
    def state_dim(self) -> int: ...
    @property
    def episode_steps(self) -> int: ...
    @property
    def scenario_name(self) -> str: ...
    @property
    def t(self) -> int: ...
    def reset(self, seed: int | None = None) -> tuple[npt.NDArray[np.float64], dict[str, Any]]: ...
    def step(
        self, actions: list[int]
    ) -> tuple[
        npt.NDArray[np.float64], npt.NDArray[np.float64], list[bool], list[bool], dict[str, Any]
    ]: ...
    def observations(self) -> npt.NDArray[np.float64]: ...
    def state(self) -> npt.NDArray[np.float64]: ...
    def alive(self) -> list[bool]: ...
    def frame(self) -> dict[str, Any]: ...
    def render(self) -> npt.NDArray[np.uint8]: ...

class QuantumPolicy:
    """The paper's Q-policy: ``forward(obs) -> values`` and ``vjp`` by qsim's adjoint."""

    def __init__(
        self,
        config: dict[str, Any] | None = None,
        *,
        obs_dim: int = 16,
        n_actions: int = 5,
        seed: int = 0,
    ) -> None: ...
    @property
    def obs_dim(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def reps(self) -> int: ...
    @property
    def param_count(self) -> dict[str, int]: ...
    @property
    def params(self) -> npt.NDArray[np.float64]:
        """The parameter array itself (writes change the policy)."""
    @params.setter
    def params(self, values: npt.ArrayLike) -> None: ...
    def forward(
        self, obs: npt.ArrayLike, params: npt.ArrayLike | None = None
    ) -> npt.NDArray[np.float64]:
        """``(B, D) -> (B, A)`` action values."""
    def vjp(
        self, obs: npt.ArrayLike, grad_out: npt.ArrayLike, params: npt.ArrayLike | None = None
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """``(dL/dparams, dL/dobs)`` for ``L = sum(grad_out * forward(obs))``."""
    def to_bytes(self) -> bytes:
        """The policy (configuration, shape, parameters) as bytes; exact f64 bits."""
    @staticmethod
    def from_bytes(data: bytes) -> QuantumPolicy:
        """A policy from ``to_bytes``'s output (pickle and deepcopy use the pair)."""
    @staticmethod
    def from_run(run_dir: str | PathLike[str], agent: int = 0) -> QuantumPolicy:
        """Agent ``agent``'s trained actor of a finished QMDRL quantum run (its configuration,
        dimensions and final parameters). ValueError for another kind of run or an agent out
        of range; RuntimeError for a folder that is not a finished run."""
    def to_qasm(
        self,
        device: str | None = None,
        format: str = "qasm3",
        obs: npt.ArrayLike | None = None,
    ) -> str:
        """The circuit with this policy's angles as OpenQASM, as ``cargo xtask export``:
        logical (``device=None``) or native on a shipped device; ``format`` "qasm3" or
        "qasm2"; ``obs`` one observation baked in, or ``None`` for OpenQASM 3 inputs
        ``x<i>`` (OpenQASM 2.0 needs it). Logical qubit k is measured into c[k]."""
    def expvals(
        self,
        obs: npt.ArrayLike,
        device: str | None = None,
        idle: str = "none",
        readout: str = "aer",
    ) -> npt.NDArray[np.float64]:
        """qsim's ``<Z_k>`` at ``obs`` (``(B, D) -> (B, A)``): noiseless, or under the shipped
        device's model (Qiskit Aer's noise model, readout error applied); ``idle="thermal"``
        adds the relaxation of idle qubits over the native circuit's as-late-as-possible
        schedule (Aer's model on the circuit :func:`qmdrl.qiskit.schedule` returns);
        ``readout="asymmetric"`` reads out with the calibration's ``P(1|0)``, ``P(0|1)``
        per qubit instead of Aer's symmetric ``readout_error``."""
    def values_from_expval(self, z: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """The head applied to readouts ``z`` (``(B, A) -> (B, A)``): the values ``forward``
        gives for them."""
