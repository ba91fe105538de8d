"""Rendering (undulate_env.render): frames of the right shape and content, fast enough for the
paper system, and a clear failure for "human" without a display."""

from __future__ import annotations

import time

import numpy as np
import pytest

from dem_core import load_config, system_from_config
from dem_core.configuration.system import GRAIN, INTRUDER
from dem_core.engine.simulation import Simulation
from undulate_env.granular_intruder import GranularIntruderEnv
from undulate_env.render import ARROW, render_frame
from undulate_env.render import INTRUDER as INTRUDER_RGB


def _paper_sized() -> Simulation:
    """The paper's body count (phi = 0.807) on a jittered lattice: what a paper frame costs."""
    cfg = load_config("paper")
    counts = cfg.packings[0.807].counts
    radius = np.concatenate(
        [[0.008], np.full(counts["small"], 0.002), np.full(counts["large"], 0.0025)]
    )
    kind = np.full(radius.size, GRAIN)
    kind[0] = INTRUDER
    side = int(np.ceil(np.sqrt(radius.size)))
    g = np.linspace(-0.197, 0.197, side)
    gx, gy = (a.ravel()[: radius.size] for a in np.meshgrid(g, g))
    gx, gy = gx.copy(), gy.copy()
    gx[0], gy[0] = -0.16, 0.0
    sim = Simulation(system_from_config(cfg, radius, kind), gx, gy)
    sim.set_drive(F0=0.8, omega=100.0, phase=0.5)
    return sim


def _pixel(sim: Simulation, frame: np.ndarray, x: float, y: float) -> np.ndarray:
    x_lo, x_hi, y_lo, y_hi = sim.system.box
    h, w = frame.shape[:2]
    scale = min((w - 2) / (x_hi - x_lo), (h - 2) / (y_hi - y_lo))
    ox, oy = 0.5 * (w - scale * (x_hi - x_lo)), 0.5 * (h - scale * (y_hi - y_lo))
    return frame[int(oy + (y_hi - y) * scale), int(ox + (x - x_lo) * scale)]


def test_rgb_array_frames() -> None:
    env = GranularIntruderEnv(render_mode="rgb_array", n_packings=1, width=400, height=300)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (300, 400, 3) and frame.dtype == np.uint8
    sim = env.sim
    x, y = sim.intruder_position
    np.testing.assert_array_equal(_pixel(sim, frame, x, y - 0.004), INTRUDER_RGB)
    # the drive arrow points along +x at phase 0, drawn over the intruder's right half
    np.testing.assert_array_equal(_pixel(sim, frame, x + 0.006, y), ARROW)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5
    chains = GranularIntruderEnv(render_mode="rgb_array", n_packings=1, render_force_chains=True)
    chains.reset(seed=0)
    assert not np.array_equal(chains.render(), render_frame(chains.sim, 512, 512))
    with pytest.warns(UserWarning, match="render_mode"):
        assert GranularIntruderEnv(n_packings=1).render() is None


def test_paper_system_frame_rate() -> None:
    sim = _paper_sized()
    for chains in (False, True):
        render_frame(sim, 512, 512, force_chains=chains)  # compile
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            frame = render_frame(sim, 512, 512, force_chains=chains)
            best = min(best, time.perf_counter() - t0)
        assert frame.shape == (512, 512, 3)
        assert best < 0.1, f"{1e3 * best:.1f} ms per 512x512 frame (force_chains={chains})"


def test_human_mode_fails_clearly_without_a_display(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr("sys.platform", "linux")
    env = GranularIntruderEnv(render_mode="human", n_packings=1)
    with pytest.raises(RuntimeError, match="needs a display"):
        env.reset(seed=0)
    with pytest.raises(ValueError, match="render_mode"):
        GranularIntruderEnv(render_mode="ascii")
