"""``DroneEnv``: the Rust drone environment as a PettingZoo ``ParallelEnv``.

The Rust side (``qmdrl._qmdrl.RawDroneEnv``) works on drone ids and arrays and draws the
frames; this module only names the agents (``"drone_0"`` ...), builds the per-agent dicts
PettingZoo expects, removes failed drones from ``agents`` and, for ``render_mode="human"``,
shows the Rust frame in a pygame window (``_Window``).
"""

from __future__ import annotations

import os
import operator
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from qmdrl._qmdrl import RawDroneEnv

# Every observation entry lies in [-1, 1]: own position / L in [0, 1], other drones' relative
# positions / L in [-1, 1], alive flags, unserved-user fractions and load / M in [0, 1]
# (docs/environment.md, "Observation of drone i"). The global state (positions / L, alive flags,
# unserved fractions per grid cell) lies in [0, 1].
OBS_LOW, OBS_HIGH = -1.0, 1.0
STATE_LOW, STATE_HIGH = 0.0, 1.0


class DroneEnv(ParallelEnv):
    """The multi-drone mobile-access environment (docs/environment.md) as a ``ParallelEnv``.

    Args:
        scenario: a built-in scenario name (``"nominal"``, ``"malfunction"``, ``"smoke"``), the
            path of a TOML scenario file, or a dict with that file's structure.
        overrides: dotted keys set on top of the scenario, e.g. ``{"env.users.count": 20}``.
        render_mode: ``None``, ``"rgb_array"`` (``render()`` returns an ``H x W x 3`` uint8
            array drawn by the project's snapshot renderer, also with ``None``) or ``"human"``
            (the same frame shown live in a window after every ``reset`` and ``step``, at most
            ``metadata["render_fps"]`` frames a second; needs the optional ``pygame``:
            ``pip install pygame``).

    Agents are ``"drone_0"`` ... ``"drone_{N-1}"``. A drone that fails is *terminated* at that
    step and leaves ``agents``; at the time limit every agent is *truncated*. Infos carry the
    step metrics (``support_rate``, ``qos``, ``served_qos``, ``mean_rate_gbps``,
    ``coverage_overlap``), the step ``t`` and the agent's ``boundary_hit``, ``collision`` and
    ``failed`` flags. Observations are ``float64`` arrays equal to the Rust environment's.

    Raises:
        ValueError: an unknown scenario, an unknown or out-of-range key (the Rust message), an
            unknown render mode.
        ModuleNotFoundError: ``render_mode="human"`` without ``pygame`` installed.
    """

    metadata = {
        "name": "qmdrl_drones_v0",
        "render_modes": ["human", "rgb_array"],
        "render_fps": 5,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str | dict[str, Any] = "nominal",
        overrides: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode {render_mode!r} is not supported: "
                f"expected None, 'human' or 'rgb_array'"
            )
        self.render_mode = render_mode
        self._window = _Window(self.metadata["render_fps"]) if render_mode == "human" else None
        self._raw = RawDroneEnv(scenario, overrides)
        n, dim = self._raw.n_agents, self._raw.obs_dim
        self.possible_agents = [f"drone_{i}" for i in range(n)]
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        self.agents = self.possible_agents[:]
        self.observation_spaces = {
            a: spaces.Box(OBS_LOW, OBS_HIGH, shape=(dim,), dtype=np.float64)
            for a in self.possible_agents
        }
        self.action_spaces = {
            a: spaces.Discrete(self._raw.action_count) for a in self.possible_agents
        }
        self.state_space = spaces.Box(
            STATE_LOW, STATE_HIGH, shape=(self._raw.state_dim,), dtype=np.float64
        )

    @property
    def scenario_name(self) -> str:
        """The scenario's ``name``."""
        return self._raw.scenario_name

    @property
    def episode_steps(self) -> int:
        """Steps per episode ``T``."""
        return self._raw.episode_steps

    @property
    def t(self) -> int:
        """The step counter (0 after reset)."""
        return self._raw.t

    def observation_space(self, agent: str) -> spaces.Box:
        """The observation space of ``agent`` (the same object on every call)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Discrete:
        """The action space of ``agent``: 0 hover, 1 north, 2 south, 3 east, 4 west."""
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
        """Start an episode. ``seed`` restarts the environment's random stream (``None``
        continues it). ``options`` is accepted and ignored."""
        if seed is not None:
            seed = operator.index(seed)
            if seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed}")
        obs, info = self._raw.reset(seed)
        self.agents = self.possible_agents[:]
        if self._window is not None:
            self.render()
        return self._per_agent(self.agents, obs), self._infos(self.agents, info)

    def step(self, actions: dict[str, Any]):
        """Advance every live drone by its action (an integer id in ``[0, 5)``).

        Returns ``(observations, rewards, terminations, truncations, infos)``, dicts over the
        agents that were live before the step; terminated and truncated agents then leave
        ``agents``.

        Raises:
            ValueError: an unknown agent, a missing action for a live agent, a non-integer or
                out-of-range action id (the Rust message for ids >= 5).
            RuntimeError: stepping after the time limit without ``reset``.
        """
        live = self.agents
        ids = [0] * len(self.possible_agents)
        for agent, action in actions.items():
            i = self._index.get(agent)
            if i is None:
                raise ValueError(
                    f"unknown agent {agent!r}: expected one of {self.possible_agents}"
                )
            ids[i] = _action_id(agent, action)
        missing = [a for a in live if a not in actions]
        if missing:
            raise ValueError(f"no action for the live agent(s) {missing}")
        obs, rewards, terminated, truncated, info = self._raw.step(ids)
        out_obs = self._per_agent(live, obs)
        idx = [self._index[a] for a in live]
        out_rew = {a: float(rewards[i]) for a, i in zip(live, idx)}
        out_term = {a: terminated[i] for a, i in zip(live, idx)}
        out_trunc = {a: truncated[i] for a, i in zip(live, idx)}
        out_info = self._infos(live, info)
        self.agents = [a for a in live if not (out_term[a] or out_trunc[a])]
        if self._window is not None:
            self.render()
        return out_obs, out_rew, out_term, out_trunc, out_info

    def state(self) -> np.ndarray:
        """The global state: per drone ``x/L, y/L, alive``, then the fraction of users unserved
        in each cell of a ``G x G`` grid."""
        return self._raw.state()

    def render(self) -> np.ndarray | None:
        """The current state and the episode's trails as an ``H x W x 3`` uint8 RGB array; with
        ``render_mode="human"`` that frame is drawn in the window instead and ``None``
        returned."""
        if self.render_mode is None:
            gymnasium.logger.warn(
                "render() called with render_mode=None; returning the rgb_array anyway"
            )
        frame = self._raw.render()
        if self._window is not None:
            self._window.show(frame)
            return None
        return frame

    def close(self) -> None:
        """Close the window of ``render_mode="human"`` (a later ``render`` opens a new one)."""
        if self._window is not None:
            self._window.close()

    def _per_agent(self, agents: list[str], obs: np.ndarray) -> dict[str, np.ndarray]:
        return {a: obs[self._index[a]] for a in agents}

    def _infos(self, agents: list[str], info: dict) -> dict[str, dict]:
        failed = set(info["failed"])
        shared = {"t": info["t"], **info["metrics"]}
        out = {}
        for a in agents:
            i = self._index[a]
            out[a] = {
                **shared,
                "boundary_hit": info["boundary_hit"][i],
                "collision": info["collision"][i],
                "failed": i in failed,
            }
        return out


class _Window:
    """A pygame window showing RGB frames, opened at the first frame.

    Only blits the frame the Rust renderer drew: no drawing logic lives here.
    """

    def __init__(self, fps: int) -> None:
        try:
            import pygame
        except ModuleNotFoundError as e:
            raise ModuleNotFoundError(
                "render_mode='human' needs the optional package pygame, which is not installed: "
                "pip install pygame (or pip install 'qmdrl[render]'); "
                "render_mode='rgb_array' needs nothing extra",
                name="pygame",
            ) from e
        self._pygame = pygame
        self._fps = fps
        self._open = False
        self._clock = None

    def show(self, frame: np.ndarray) -> None:
        """Draw ``frame`` (``H x W x 3`` uint8) in the window, at most ``fps`` frames a second."""
        pg = self._pygame
        h, w, _ = frame.shape
        # pygame has one window per process: (re)open it when it is closed or another size
        screen = pg.display.get_surface() if pg.display.get_init() else None
        if screen is None or screen.get_size() != (w, h):
            # blit into the window's own (shared-memory) surface, never through OpenGL: the
            # frame needs no GPU, and the system's OpenGL driver (Mesa) loads its LLVM into the
            # process, which crashes PyTorch's Triton (its own LLVM) when both are in one process
            os.environ.setdefault("SDL_FRAMEBUFFER_ACCELERATION", "0")
            pg.display.init()
            pg.display.set_caption("qmdrl")
            screen = pg.display.set_mode((w, h))
        if self._clock is None:
            self._clock = pg.time.Clock()
        # pygame surfaces are indexed (x, y); the frame is (row, column)
        screen.blit(pg.surfarray.make_surface(frame.transpose(1, 0, 2)), (0, 0))
        pg.event.pump()
        pg.display.flip()
        self._open = True
        self._clock.tick(self._fps)

    def close(self) -> None:
        """Close the window, if this environment opened it."""
        if self._open:
            self._pygame.display.quit()
            self._open = False
            self._clock = None


def _action_id(agent: str, action: Any) -> int:
    """An integer action id (Python or numpy integer); range is checked by the Rust side."""
    if isinstance(action, (bool, np.bool_)):
        raise ValueError(f"action of {agent} must be an integer id, got {action!r}")
    try:
        a = operator.index(action)
    except TypeError:
        if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
            return _action_id(agent, action.item())
        raise ValueError(
            f"action of {agent} must be an integer id, got {action!r} ({type(action).__name__})"
        ) from None
    if a < 0:
        raise ValueError(f"action {a} of {agent} is out of range: expected an id in [0, 5)")
    return a
