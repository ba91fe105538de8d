"""Why were the PPO curves flat? The untrained policy of each config, replayed on held-out packings.

    PYTHONPATH=. python benchmarks/ppo_diagnosis.py --out runs/diag/untrained.csv [--n 8]

For each action mode (the old configs' policy: log_std_init -0.5, net [64, 64], tanh) a PPO
model is built and *not* trained; it is replayed deterministically (the mean action) and
stochastically (sampled actions, as during training), beside the constant push, on held-out
packings (rows as agents.rl.ppo_study writes them, plus the mean |action| and the per-step action
std). One line per group is printed.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from agents.rl.ppo_study import HELD_OUT, append_rows, constant_actor, omega_action, rollout


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--out", required=True)
    p.add_argument("--n", type=int, default=8)
    p.add_argument("--log-std", type=float, default=-0.5)
    p.add_argument("--modes", nargs="+", default=["angle", "frequency"])
    args = p.parse_args()
    import torch
    from stable_baselines3 import PPO

    from undulate_env.sb3 import make_sb3_vec_env

    torch.set_num_threads(1)
    packings = list(HELD_OUT[: args.n])
    kw = {"n_packings": 8, "max_episode_steps": 250, "reward_mode": "lagrangian",
          "energy_cost_weight": 0.1}
    jobs = [("constant", {**kw, "action_mode": "angle"}, lambda: constant_actor(0.0))]
    jobs.append(("sinusoid_31.6", {**kw, "action_mode": "frequency", "omega": 31.62},
                 lambda: constant_actor(omega_action(31.62))))
    for mode in args.modes:
        venv = make_sb3_vec_env(num_envs=1, **{**kw, "action_mode": mode})
        model = PPO("MlpPolicy", venv, seed=0, device="cpu", policy_kwargs={
            "net_arch": [64, 64], "log_std_init": args.log_std, "activation_fn": torch.nn.Tanh})
        venv.close()
        for det in (True, False):
            def factory(model=model, det=det):
                torch.manual_seed(0)
                return lambda o: model.predict(o, deterministic=det)[0]
            jobs.append((f"untrained_{mode}_{'det' if det else 'stoch'}",
                         {**kw, "action_mode": mode}, factory))
    for name, ekw, factory in jobs:
        t0 = time.perf_counter()
        summ, ser = rollout(ekw, packings, factory(), record=True)
        wall = time.perf_counter() - t0
        a = ser["action"]
        rows = [{**s, "policy": name, "deterministic": "stoch" not in name, "basal_rule": "coulomb",
                 "omega": ""} for s in summ]
        append_rows(args.out, rows)
        v = np.array([s["mean_velocity"] for s in summ]) * 1e3
        e = np.array([s["progress_per_energy"] for s in summ])
        r = np.array([s["episode_return"] for s in summ])
        print(f"{name:28s} v={v.mean():6.2f}+-{v.std():5.2f} mm/s ppe={e.mean():5.3f} "
              f"ret={r.mean():6.3f}+-{r.std():5.3f} |a|={np.nanmean(np.abs(a)):.3f} "
              f"a_std_t={np.nanmean(np.nanstd(a, axis=1)):.3f} peak_w="
              f"{np.mean([s['spectral_peak_omega'] for s in summ]):.0f} "
              f"|sin|={np.mean([s['mean_abs_sin_theta'] for s in summ]):.3f} "
              f"wall={wall:.1f}s ({a.size / wall:.0f} steps/s)", flush=True)


if __name__ == "__main__":
    main()
