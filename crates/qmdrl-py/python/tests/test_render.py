"""``render_mode="human"``: PettingZoo's own ``render_test``, the window showing exactly the Rust
frame, ``close``, and the error without pygame. CI runs this suite under Xvfb (a real X11
display, so pygame opens a real window)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from pettingzoo.test import render_test
from pettingzoo.utils.conversions import parallel_to_aec

import qmdrl

pygame = pytest.importorskip("pygame")


def test_pettingzoo_render_test_passes_through_parallel_to_aec():
    envs = []

    def env_fn(render_mode=None):
        env = parallel_to_aec(qmdrl.DroneEnv("smoke", render_mode=render_mode))
        envs.append(env)
        return env

    render_test(env_fn)
    assert qmdrl.DroneEnv.metadata["render_modes"] == ["human", "rgb_array"]
    for env in envs:  # render_test does not close the env it reads the metadata from
        env.close()


def window_pixels() -> np.ndarray:
    """The window's pixels as an ``H x W x 3`` array (pygame's surfaces are ``W x H``)."""
    return pygame.surfarray.array3d(pygame.display.get_surface()).transpose(1, 0, 2)


def test_the_window_shows_the_rust_frame_of_the_current_step():
    human = qmdrl.DroneEnv("malfunction", render_mode="human")
    pictures = qmdrl.DroneEnv("malfunction", render_mode="rgb_array")
    human.reset(seed=3)
    pictures.reset(seed=3)
    # reset drew the first frame
    assert np.array_equal(window_pixels(), pictures.render())
    first = window_pixels()
    for _ in range(12):
        actions = {a: 1 for a in human.agents}
        human.step(actions)
        pictures.step({a: 1 for a in pictures.agents})
        # every step draws its frame
        assert np.array_equal(window_pixels(), pictures.render())
    assert not np.array_equal(window_pixels(), first), "the window follows the drones"
    assert human.render() is None
    if os.environ.get("CI") == "true":
        # CI runs the suite under Xvfb: a real X11 window, not SDL's offscreen fallback
        assert pygame.display.get_driver() == "x11", pygame.display.get_driver()
    assert pygame.display.get_surface().get_size() == (256, 256)
    human.close()
    assert not pygame.display.get_init(), "close() closes the window"
    # a render after close opens a new window
    human.render()
    assert np.array_equal(window_pixels(), pictures.render())
    human.close()


def test_human_mode_without_pygame_names_the_package(monkeypatch):
    monkeypatch.setitem(sys.modules, "pygame", None)  # `import pygame` now fails
    with pytest.raises(ModuleNotFoundError, match=r"needs the optional package pygame.*pip install pygame"):
        qmdrl.DroneEnv("smoke", render_mode="human")
    # the other modes need nothing extra
    env = qmdrl.DroneEnv("smoke", render_mode="rgb_array")
    env.reset(seed=0)
    assert env.render().shape == (256, 256, 3)


def test_an_unknown_render_mode_is_refused():
    with pytest.raises(ValueError, match=r"'ansi' is not supported: expected None, 'human' or 'rgb_array'"):
        qmdrl.DroneEnv("smoke", render_mode="ansi")


def loaded_libraries() -> set[str]:
    """File names of the shared libraries mapped into this process (Linux's /proc/self/maps)."""
    with open("/proc/self/maps") as maps:
        return {os.path.basename(line.split()[-1]) for line in maps if ".so" in line}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/maps")
def test_the_window_loads_no_opengl_driver():
    # Mesa's OpenGL driver links LLVM; with it in the process, importing PyTorch's Triton (its own
    # LLVM) segfaults. The window is a plain blit and must not pull OpenGL in.
    env = qmdrl.DroneEnv("smoke", render_mode="human")
    env.reset(seed=0)
    env.step({a: 0 for a in env.agents})
    opengl = sorted(lib for lib in loaded_libraries() if lib.startswith(("libGL", "libLLVM", "libEGL")))
    env.close()
    assert opengl == []


WINDOW_THEN_TORCH = """
import importlib.util
import qmdrl, torch
env = qmdrl.DroneEnv("smoke", render_mode="human")
env.reset(seed=0)
while env.agents:
    env.step({a: 0 for a in env.agents})
env.close()
from qmdrl.torch import QuantumLayer
layer = QuantumLayer(obs_dim=16, n_actions=5, seed=0)
layer(torch.rand(4, 16)).pow(2).mean().backward()
torch.optim.Adam(layer.parameters(), lr=1e-2).step()
if importlib.util.find_spec("triton") is not None:  # PyPI's Linux torch wheels bring it
    import triton
print("ok")
"""


def test_a_window_and_pytorch_share_one_process():
    pytest.importorskip("torch")
    # a fresh interpreter: a crash there is this test's failure, not the end of the suite
    done = subprocess.run([sys.executable, "-c", WINDOW_THEN_TORCH], capture_output=True, text=True)
    assert done.returncode == 0, f"exit {done.returncode}: {done.stderr[-2000:]}"
    assert done.stdout.strip() == "ok"
