"""``render_mode="human"``: PettingZoo's own ``render_test``, the window showing exactly the Rust
frame, ``close``, and the error without pygame. CI runs this suite under Xvfb (a real X11
display, so pygame opens a real window)."""

from __future__ import annotations

import os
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
