"""How a run or an episode ends: the outcome names and the one jam detector.

Outcomes (the same strings in run files, sweep summaries, plots, env ``episode_summary`` and
evaluation tables):

* :data:`REACHED` ``"reached_target"``: the intruder reached x_f;
* :data:`JAMMED` ``"jammed"``: it gained less than a given distance of new ground over a window;
* :data:`TIME_CAP` ``"time_cap"``: the physical time cap (or the episode's step limit) ended it;
* :data:`ERROR` ``"error"``: the simulation blew up (:class:`dem_core.SimulationError`).

These are the names sweep files have always stored, kept so that finished runs on disk stay
valid; the environment's former ``"reached"`` and ``"truncated"`` map to ``REACHED`` and
``TIME_CAP`` (:data:`LEGACY_OUTCOMES`).

Jam detection (:class:`JamDetector`) uses an *anchor*: the anchor is the last sample at which the
intruder had gained ``min_progress`` of new ground along ``direction`` since the previous anchor,
and the intruder is jammed while ``window`` has passed since the anchor. This algorithm was kept
over the sliding comparison x(t) - x(t - window) the environment used, because

* it counts new ground only: an intruder rattling back and forth by more than ``min_progress``
  without advancing is jammed, whereas a sliding difference can catch it at a forward swing and
  call that progress;
* it needs O(1) state and no fixed sample interval: runs sample every ``sample_every`` steps,
  episodes every control step, and the window is a plain time (or step count) in both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

REACHED = "reached_target"
JAMMED = "jammed"
TIME_CAP = "time_cap"
ERROR = "error"
#: Every outcome, in the order tables list them.
OUTCOMES = (REACHED, JAMMED, TIME_CAP, ERROR)
#: Outcomes an environment episode can have (the env stops on error by raising).
EPISODE_OUTCOMES = (REACHED, JAMMED, TIME_CAP)
#: Names older environment outputs used, and what they mean now.
LEGACY_OUTCOMES = {"reached": REACHED, "truncated": TIME_CAP}


@dataclass
class JamDetector:
    """Jammed while no ``min_progress`` of new ground was gained during the last ``window``.

    Feed samples in time order with :meth:`update`. Times are in any unit (seconds for runs,
    control steps for episodes), as long as ``window`` uses the same one. Progress is counted along
    ``direction`` (+1: increasing x). The comparison is exact (``>=``), so a caller whose times are
    integers gets an exact window.
    """

    window: float
    min_progress: float
    direction: float = 1.0
    t_anchor: float = field(default=0.0, init=False)
    x_anchor: float = field(default=0.0, init=False)
    jammed: bool = field(default=False, init=False)
    #: Time at which the detector first reported a jam since the last :meth:`reset`.
    jammed_at: float | None = field(default=None, init=False)

    def __post_init__(self) -> None:
        if not self.window > 0:
            raise ValueError(f"JamDetector: window = {self.window}: must be > 0")
        if not self.min_progress >= 0:
            raise ValueError(f"JamDetector: min_progress = {self.min_progress}: must be >= 0")

    def reset(self, t: float, x: float) -> None:
        """Start afresh with the anchor at (t, x): a new run or episode, or the policy reacted."""
        self.t_anchor, self.x_anchor = t, float(x)
        self.jammed, self.jammed_at = False, None

    def state(self) -> dict:
        """The detector's memory (JSON-able), for a run checkpoint."""
        return {"t_anchor": self.t_anchor, "x_anchor": self.x_anchor, "jammed": self.jammed,
                "jammed_at": self.jammed_at}  # fmt: skip

    def restore(self, state: dict) -> None:
        """Take up where :meth:`state` left off."""
        self.t_anchor, self.x_anchor = float(state["t_anchor"]), float(state["x_anchor"])
        self.jammed = bool(state["jammed"])
        at = state["jammed_at"]
        self.jammed_at = None if at is None else float(at)

    def update(self, t: float, x: float) -> bool:
        """Feed one sample; whether the intruder is jammed now.

        New ground moves the anchor to this sample (and clears a jam); otherwise the intruder is
        jammed once ``t - t_anchor >= window``.
        """
        if self.direction * (x - self.x_anchor) >= self.min_progress:
            self.t_anchor, self.x_anchor = t, float(x)
            self.jammed = False
        elif t - self.t_anchor >= self.window:
            self.jammed = True
            if self.jammed_at is None:
                self.jammed_at = t
        return self.jammed


def reached_target(x0: float, x: float, target_x: float) -> bool:
    """Whether x has reached x_f, coming from x0 (either direction)."""
    return x >= target_x if target_x >= x0 else x <= target_x


__all__ = [
    "EPISODE_OUTCOMES",
    "ERROR",
    "JAMMED",
    "LEGACY_OUTCOMES",
    "OUTCOMES",
    "REACHED",
    "TIME_CAP",
    "JamDetector",
    "reached_target",
]
