"""Fast frames of a DEM state: disks rasterised by a Numba kernel into a uint8 (H, W, 3) array.

:func:`render_frame` draws the box, the grains (two shades by size, a dark rim so that touching
disks stay distinct), the intruder, the target line x = x_f, the drive force as an arrow from the
intruder's centre (length proportional to |F| / F0) and, optionally, the grain-grain contact
forces as lines between centres whose width and shade grow with |F| (force chains). No matplotlib
in this path; :class:`HumanViewer` shows frames in a matplotlib window for ``render_mode="human"``.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np

from dem_core import GRAIN, Simulation
from dem_core.measurement.observables import contact_forces
from dem_core.support.jit import guard, njit

BACKGROUND = np.array([40, 40, 46], dtype=np.uint8)
FLOOR = np.array([236, 233, 226], dtype=np.uint8)
SMALL_GRAIN = np.array([120, 160, 205], dtype=np.uint8)
LARGE_GRAIN = np.array([70, 110, 170], dtype=np.uint8)
INTRUDER = np.array([200, 60, 50], dtype=np.uint8)
RIM = np.array([30, 40, 60], dtype=np.uint8)
ARROW = np.array([250, 170, 20], dtype=np.uint8)
CHAIN = np.array([20, 20, 20], dtype=np.uint8)
TARGET = np.array([60, 170, 80], dtype=np.uint8)


@njit
def _stamp(img, px, py, r, color, alpha):
    """Blend a filled disk of radius r pixels centred at (px, py) (pixel coordinates)."""
    h, w = img.shape[0], img.shape[1]
    i0 = max(int(math.floor(py - r)), 0)
    i1 = min(int(math.ceil(py + r)), h - 1)
    j0 = max(int(math.floor(px - r)), 0)
    j1 = min(int(math.ceil(px + r)), w - 1)
    r2 = r * r
    for i in range(i0, i1 + 1):
        dy = i + 0.5 - py
        for j in range(j0, j1 + 1):
            dx = j + 0.5 - px
            if dx * dx + dy * dy <= r2:
                for c in range(3):
                    img[i, j, c] = np.uint8(alpha * color[c] + (1.0 - alpha) * img[i, j, c])


@njit
def _line(img, x0, y0, x1, y1, half_width, color, alpha):
    """A thick line from (x0, y0) to (x1, y1) in pixel coordinates, stamped every half pixel."""
    length = math.hypot(x1 - x0, y1 - y0)
    n = max(int(2.0 * length) + 1, 2)
    r = max(half_width, 0.5)
    for s in range(n):
        t = s / (n - 1)
        _stamp(img, x0 + t * (x1 - x0), y0 + t * (y1 - y0), r, color, alpha)


#: The frame's colours, rows of :data:`PALETTE` in this order (what :func:`raster_kernel` reads).
PALETTE = np.stack(
    [BACKGROUND, FLOOR, SMALL_GRAIN, LARGE_GRAIN, INTRUDER, RIM, ARROW, CHAIN, TARGET]
)


@njit
def raster_kernel(
    img, x, y, radius, kind, intruder, box, r_split, target_x, chains, f_ref, drive, F0, palette
):  # fmt: skip
    """Draw everything into ``img`` (H, W, 3) uint8, in place.

    ``box`` = (x_lo, x_hi, y_lo, y_hi) of the frame; ``chains`` = (i, j, |F|) of the force chains
    to draw; ``drive`` = (F_x, F_y), the drive force; ``palette``: :data:`PALETTE`.
    """
    x_lo, x_hi, y_lo, y_hi = box
    chain_i, chain_j, chain_f = chains
    drive_fx, drive_fy = drive
    background, floor, small, large = palette[0], palette[1], palette[2], palette[3]
    intr, rim, arrow, chain, target = palette[4], palette[5], palette[6], palette[7], palette[8]
    h, w = img.shape[0], img.shape[1]
    width = x_hi - x_lo
    height = y_hi - y_lo
    scale = min((w - 2) / width, (h - 2) / height)  # pixels per metre
    ox = 0.5 * (w - scale * width)
    oy = 0.5 * (h - scale * height)
    for i in range(h):
        for j in range(w):
            inside = ox <= j + 0.5 <= w - ox and oy <= i + 0.5 <= h - oy
            for c in range(3):
                img[i, j, c] = floor[c] if inside else background[c]
    # the target line x = x_f
    tx = ox + (target_x - x_lo) * scale
    if ox <= tx <= w - ox:
        for i in range(int(oy), int(h - oy)):
            if (i // 6) % 2 == 0:
                jt = int(tx)
                for j in range(max(jt - 1, 0), min(jt + 1, w)):
                    for c in range(3):
                        img[i, j, c] = target[c]
    rim_px = max(0.6, 0.12 * scale * r_split)
    for b in range(x.shape[0]):
        px = ox + (x[b] - x_lo) * scale
        py = oy + (y_hi - y[b]) * scale
        r = radius[b] * scale
        if kind[b] == GRAIN:
            fill = small if radius[b] <= r_split else large
        else:
            fill = intr
        _stamp(img, px, py, r, rim, 1.0)
        _stamp(img, px, py, max(r - rim_px, 0.4), fill, 1.0)
    # force chains
    for m in range(chain_i.shape[0]):
        a = chain_i[m]
        b = chain_j[m]
        level = min(chain_f[m] / f_ref, 3.0)
        if level < 0.15:
            continue
        x0 = ox + (x[a] - x_lo) * scale
        y0 = oy + (y_hi - y[a]) * scale
        x1 = ox + (x[b] - x_lo) * scale
        y1 = oy + (y_hi - y[b]) * scale
        hw = 0.25 * level * radius[a] * scale
        _line(img, x0, y0, x1, y1, hw, chain, min(0.25 + 0.25 * level, 1.0))
    # the drive arrow
    if intruder >= 0 and F0 > 0.0:
        fmag = math.hypot(drive_fx, drive_fy)
        if fmag > 0.0:
            cx = ox + (x[intruder] - x_lo) * scale
            cy = oy + (y_hi - y[intruder]) * scale
            L = 3.0 * radius[intruder] * scale * min(fmag / F0, 2.0)
            ux = drive_fx / fmag
            uy = -drive_fy / fmag  # image rows grow downwards
            ex = cx + L * ux
            ey = cy + L * uy
            hw = max(1.0, 0.12 * radius[intruder] * scale)
            _line(img, cx, cy, ex, ey, hw, arrow, 1.0)
            head = 0.35 * L
            for sgn in (-1.0, 1.0):
                ca = math.cos(2.6 * sgn)
                sa = math.sin(2.6 * sgn)
                hx = ux * ca - uy * sa
                hy = ux * sa + uy * ca
                _line(img, ex, ey, ex + head * hx, ey + head * hy, hw, arrow, 1.0)


guard([_stamp, _line, raster_kernel])  # recompile when dem_core changes


def render_frame(
    sim: Simulation,
    width: int = 512,
    height: int = 512,
    *,
    force_chains: bool = False,
    F0: float | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """An RGB frame (height, width, 3) uint8 of the current state (the state is not changed)."""
    if width < 8 or height < 8:
        raise ValueError(f"frame size {width}x{height}: must be at least 8x8")
    s, st, b = sim.system, sim.state, sim.system.bodies
    if s.box is not None:
        x_lo, x_hi, y_lo, y_hi = s.box
    else:
        pad = float(b.radius.max())
        x_lo, x_hi = float(st.x.min()) - pad, float(st.x.max()) + pad
        y_lo, y_hi = float(st.y.min()) - pad, float(st.y.max()) + pad
    img = out if out is not None else np.empty((int(height), int(width), 3), dtype=np.uint8)
    grains = b.kind == GRAIN
    r_split = float(np.median(b.radius[grains])) if grains.any() else float(b.radius.max())
    if grains.any() and np.unique(b.radius[grains]).size == 2:
        r_split = float(np.unique(b.radius[grains])[0])
    if force_chains:
        cf = contact_forces(sim)
        pair = cf.j >= 0
        ci, cj = cf.i[pair], cf.j[pair]
        keep = (b.kind[ci] == GRAIN) & (b.kind[cj] == GRAIN)
        ci, cj = ci[keep], cj[keep]
        fm = cf.magnitude[pair][keep]
        f_ref = float(fm.mean()) if fm.size else 1.0
    else:
        ci = cj = np.zeros(0, dtype=np.int64)
        fm = np.zeros(0)
        f_ref = 1.0
    fx, fy = sim.drive_force() if s.intruder >= 0 else (0.0, 0.0)
    F0_ref = float(F0) if F0 is not None else abs(sim.drive_amplitude)
    target = s.target_x if s.target_x is not None else np.inf
    raster_kernel(
        img, st.x, st.y, b.radius, b.kind, s.intruder,
        (float(x_lo), float(x_hi), float(y_lo), float(y_hi)), r_split, float(target),
        (ci, cj, fm), max(f_ref, 1e-12), (float(fx), float(fy)), F0_ref, PALETTE,
    )  # fmt: skip
    return img


def display_available() -> bool:
    """Whether a GUI window can be opened (a display on Linux; assumed elsewhere)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


class HumanViewer:
    """A matplotlib window updated with each frame (``render_mode="human"``)."""

    def __init__(self, title: str = "GranularIntruder-v0"):
        if not display_available():
            raise RuntimeError(
                "render_mode='human' needs a display (DISPLAY / WAYLAND_DISPLAY is not set); "
                "use render_mode='rgb_array' and save or stream the frames instead"
            )
        try:
            import matplotlib
            import matplotlib.pyplot as plt
        except ImportError as exc:  # pragma: no cover - matplotlib is a dependency
            raise RuntimeError("render_mode='human' needs matplotlib") from exc
        backend = matplotlib.get_backend().lower()
        if backend in ("agg", "pdf", "ps", "svg", "cairo", "template") or "inline" in backend:
            raise RuntimeError(
                f"render_mode='human' needs an interactive matplotlib backend (got {backend!r}); "
                "set MPLBACKEND (e.g. TkAgg, QtAgg) or use render_mode='rgb_array'"
            )
        self._plt = plt
        plt.ion()
        self._fig, self._ax = plt.subplots(num=title)
        self._ax.set_axis_off()
        self._im = None

    def show(self, frame: np.ndarray) -> None:
        if self._im is None:
            self._im = self._ax.imshow(frame, interpolation="nearest")
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        self._plt.pause(0.001)

    def close(self) -> None:
        self._plt.close(self._fig)


__all__ = ["HumanViewer", "display_available", "raster_kernel", "render_frame"]
