"""One timed window of a benchmark and the machine's conditions around it.

A shared machine's speed drifts, so each window of ``benchmarks/throughput.py`` records beside its
wall and CPU time the load average before it and, from ``/proc/stat`` diffed across it, the share
of steal time and how many CPUs were busy (see that module's docstring, point 5).
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass, field


def load_average() -> float | None:
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def cpu_model() -> str | None:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or None


def usable_cpus() -> int:
    """What ``nproc`` prints: the CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def proc_stat() -> tuple[int, ...] | None:
    """The aggregate ``cpu`` line of /proc/stat (ticks since boot), or None where there is none.

    Fields: user nice system idle iowait irq softirq steal [guest guest_nice]; guest time is
    already counted in user, so only the first eight add up to the total.
    """
    try:
        with open("/proc/stat") as f:
            fields = f.readline().split()
    except OSError:
        return None
    if not fields or fields[0] != "cpu" or len(fields) < 5:
        return None
    return tuple(int(v) for v in fields[1:])


def cpu_window(before: tuple[int, ...] | None, after: tuple[int, ...] | None,
               n_cpus: int) -> dict[str, float | None]:  # fmt: skip
    """Steal share and busy CPUs over a window, from two :func:`proc_stat` readings."""
    out: dict[str, float | None] = {"steal_frac": None, "busy_cpus": None}
    if before is None or after is None:
        return out
    d = [b - a for a, b in zip(before[:8], after[:8], strict=False)]
    total = sum(d)
    if total <= 0:  # a window shorter than one tick
        return out
    idle = d[3] + (d[4] if len(d) > 4 else 0)
    steal = d[7] if len(d) > 7 else 0
    if len(d) > 7:
        out["steal_frac"] = steal / total
    # busy = user + nice + system + irq + softirq: what this machine's CPUs ran, anyone's work
    out["busy_cpus"] = (total - idle - steal) / total * n_cpus
    return out


@dataclass
class Window:
    """One timed window of one variant in one round."""

    rate: float | None = None  # particle-steps/s
    wall_s: float | None = None  # the timed window (peers: their own "Loop time")
    cpu_s: float | None = None  # ours: over the window; peers: the whole engine process
    process_wall_s: float | None = None  # peers: the whole engine process
    load_avg: float | None = None  # 1-minute load average just before
    steal_frac: float | None = None
    busy_cpus: float | None = None
    extra: dict = field(default_factory=dict)
    error: str | None = None

    @property
    def cpu_use(self) -> float | None:
        """CPU time per second of wall time: ~1 for one busy thread, ~2 for two."""
        wall = self.process_wall_s if self.process_wall_s is not None else self.wall_s
        if self.cpu_s is None or not wall:
            return None
        return self.cpu_s / wall
