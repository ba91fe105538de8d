"""SB3 callbacks: the physics of finished episodes, logged to TensorBoard (and a CSV).

GranularIntruder-v0 puts an ``episode_summary`` into the info of an episode's last step (outcome,
net progress, dissipated energy, progress per energy, mean velocity, transit time).
:class:`PhysicsLoggerCallback` collects them from ``self.locals["infos"]`` at every step and, at the
end of each rollout, records their means under ``physics/`` with SB3's logger (so they land in
TensorBoard, ``progress.csv`` and stdout next to SB3's own metrics), plus the outcome rates
``physics/rate_reached_target``, ``rate_jammed`` and ``rate_time_cap`` (the outcomes of
:mod:`dem_core.measurement.jam`). With ``csv_path`` every episode is
also appended as a row of a CSV file (the learning curves of the README are drawn from it).
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from dem_core.measurement.jam import EPISODE_OUTCOMES as OUTCOMES

from .checkpoints import save_checkpoint

#: episode_summary key -> logged name (under ``physics/``).
LOGGED = {
    "net_progress": "progress_m",
    "total_dissipated_energy": "dissipated_energy_J",
    "progress_per_energy": "progress_per_energy",
    "mean_velocity": "mean_velocity_m_s",
    "transit_time": "transit_time_s",
}
CSV_FIELDS = ("timesteps", "env", "packing_seed", "outcome", "episode_return", *LOGGED)


class PhysicsLoggerCallback(BaseCallback):
    """Log the means of the episode summaries finished during each rollout under ``physics/``."""

    def __init__(self, csv_path: str | os.PathLike[str] | None = None, verbose: int = 0):
        super().__init__(verbose)
        self.csv_path = None if csv_path is None else Path(csv_path)
        self._pending: list[dict[str, Any]] = []
        self.n_episodes = 0
        self.history: list[dict[str, Any]] = []

    def _on_training_start(self) -> None:
        if self.csv_path is not None and not self.csv_path.exists():
            self.csv_path.parent.mkdir(parents=True, exist_ok=True)
            with open(self.csv_path, "w", newline="") as f:
                csv.writer(f).writerow(CSV_FIELDS)

    def _on_step(self) -> bool:
        infos = self.locals.get("infos") or []
        for i, info in enumerate(infos):
            summary = info.get("episode_summary")
            if summary is None:
                continue
            ep = info.get("episode") or {}
            row = {
                "timesteps": int(self.num_timesteps),
                "env": i,
                "packing_seed": int(info.get("packing_seed", -1)),
                "outcome": str(summary["outcome"]),
                "episode_return": float(ep.get("r", np.nan)),
                **{k: float(summary[k]) for k in LOGGED},
            }
            self._pending.append(row)
        return True

    def _on_rollout_end(self) -> None:
        self.flush()

    def _on_training_end(self) -> None:
        self.flush()

    def flush(self) -> None:
        """Record the pending episodes' means with the logger and append them to the CSV."""
        rows, self._pending = self._pending, []
        if not rows:
            return
        self.n_episodes += len(rows)
        for key, name in LOGGED.items():
            self.logger.record(f"physics/{name}", float(np.mean([r[key] for r in rows])))
        for outcome in OUTCOMES:
            rate = float(np.mean([r["outcome"] == outcome for r in rows]))
            self.logger.record(f"physics/rate_{outcome}", rate)
        self.logger.record("physics/episodes", self.n_episodes)
        self.history.extend(rows)
        if self.csv_path is not None:
            with open(self.csv_path, "a", newline="") as f:
                w = csv.DictWriter(f, fieldnames=CSV_FIELDS)
                for r in rows:
                    w.writerow({k: r[k] for k in CSV_FIELDS})


__all__ = ["LOGGED", "OUTCOMES", "PhysicsLoggerCallback"]


class CheckpointCallback(BaseCallback):
    """A checkpoint every ``save_freq`` calls (env steps / n_envs), named as SB3's own checkpoint
    callback names them and written atomically (:func:`agents.rl.checkpoints.save_checkpoint`);
    with ``initial`` also the untrained model, ``ppo_0_steps``, before the first step, so that
    the initial policy of a run is evaluated like any other checkpoint.

    With ``at_loop_top`` (the off-policy algorithms) a checkpoint due at a step is written at
    the top of ``learn``'s next loop iteration instead (:func:`agents.rl.algorithms.on_loop_top`:
    after the gradient steps that follow the step, before the next rollout, or at the end of the
    training), the one point where the model, its replay buffer and the random generators are of
    the same moment, so that a training resumed from it is the same training."""

    def __init__(self, save_freq: int, save_path: str | os.PathLike[str], initial: bool = False,
                 at_loop_top: bool = False):  # fmt: skip
        super().__init__(0)
        self.save_freq = max(int(save_freq), 1)
        self.save_path = Path(save_path)
        self.initial = initial
        self.at_loop_top = at_loop_top
        self.pending = False

    def save(self) -> None:
        save_checkpoint(self.model, self.save_path, int(self.num_timesteps))
        self.pending = False

    def save_pending(self) -> None:
        if self.pending:
            self.save()

    def _on_training_start(self) -> None:
        if self.at_loop_top:
            from .algorithms import on_loop_top

            on_loop_top(self.model, self.save_pending)
        if self.initial:
            self.save()

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            if self.at_loop_top:
                self.pending = True
            else:
                self.save()
        return True

    def _on_training_end(self) -> None:
        if self.at_loop_top:
            from .algorithms import on_loop_top

            self.save_pending()
            on_loop_top(self.model, None)


class NormalizeAfterReset(BaseCallback):
    """A resumed off-policy training's VecNormalize, loaded with ``training`` off so that the
    fresh reset of its envs leaves the statistics as checkpointed (from a checkpoint at the end
    of an episode they already hold those first observations, counted when the envs were reset
    after it), turned back on once ``learn`` has reset the envs."""

    def __init__(self, vecnormalize: Any):
        super().__init__(0)
        self.vecnormalize = vecnormalize

    def _on_training_start(self) -> None:
        self.vecnormalize.training = True

    def _on_step(self) -> bool:
        return True


class TimingCallback(BaseCallback):
    """Wall time in rollouts (env stepping plus the policy's forward passes and SB3's buffer)
    and in the PPO updates between them; ``env_timer`` (a :class:`TimedVecEnv`) gives the env's
    own share of the rollouts."""

    def __init__(self, env_timer: Any = None):
        super().__init__(0)
        self.env_timer = env_timer
        self.rollout_s = 0.0
        self.update_s = 0.0
        self._t_rollout: float | None = None
        self._t_update: float | None = None

    def _on_rollout_start(self) -> None:
        import time

        now = time.perf_counter()
        if self._t_update is not None:
            self.update_s += now - self._t_update
            self._t_update = None
        self._t_rollout = now

    def _on_rollout_end(self) -> None:
        import time

        now = time.perf_counter()
        if self._t_rollout is not None:
            self.rollout_s += now - self._t_rollout
            self._t_rollout = None
        self._t_update = now

    def _on_training_end(self) -> None:
        import time

        if self._t_update is not None:
            self.update_s += time.perf_counter() - self._t_update
            self._t_update = None

    def _on_step(self) -> bool:
        return True

    def summary(self) -> dict[str, float]:
        env_s = float(self.env_timer.step_s) if self.env_timer is not None else float("nan")
        return {
            "rollout_s": self.rollout_s,
            "update_s": self.update_s,
            "env_step_s": env_s,
            "env_steps_timed": int(getattr(self.env_timer, "n_steps", 0)),
        }


def timed_vec_env(venv):
    """``venv`` wrapped so that the wall time of its ``step_wait`` calls is summed (``step_s``)."""
    import time

    from stable_baselines3.common.vec_env import VecEnvWrapper

    class TimedVecEnv(VecEnvWrapper):
        def __init__(self, venv):
            super().__init__(venv)
            self.step_s = 0.0
            self.n_steps = 0

        def reset(self):
            return self.venv.reset()

        def step_wait(self):
            t0 = time.perf_counter()
            out = self.venv.step_wait()
            self.step_s += time.perf_counter() - t0
            self.n_steps += self.num_envs
            return out

    return TimedVecEnv(venv)


__all__ += ["CheckpointCallback", "NormalizeAfterReset", "TimingCallback", "timed_vec_env"]
