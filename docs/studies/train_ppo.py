"""Train a small PPO policy on ``bioloid/Handstand-v0`` and compare it with the DLQR (issue 30).

Study code (docs/studies/): needs the optional ``rl`` extra (``pip install bioloid[rl]``:
stable-baselines3 and PyTorch), which neither the package nor the test suite depends on.

    python docs/studies/train_ppo.py train --steps 300000 --out docs/studies/data/ppo_handstand
    python docs/studies/train_ppo.py compare --model docs/studies/data/ppo_handstand.zip \
        --samples 200 --duration 5 --json docs/studies/data/ppo_montecarlo.json

``train``: PPO (stable-baselines3's defaults but ``n_steps``/``batch_size``/``gamma`` below)
on the handstand with domain randomisation (``randomize=True``: the Monte Carlo's draws of
body, friction, dead zone and start at every reset), 5 s episodes, every sensor non-ideality
of the ``all-nonidealities`` scenario on; seed 0. ``compare``: the trained network as a
:class:`bioloid.envs.PolicyController` registered as controller ``ppo``, beside ``dlqr``, on
the same Monte Carlo samples (``run_montecarlo``, in one process: the factory lives here).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any


def train(steps: int, out: Path, seed: int, resume: Path | None = None) -> None:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = gym.make("bioloid/Handstand-v0", randomize=True, duration=5.0)
    before: dict[str, Any] = {}
    if resume is None:
        model = PPO(
            "MlpPolicy", env, n_steps=2048, batch_size=256, gamma=0.995, verbose=1, seed=seed
        )
    else:  # go on training a saved model (its optimiser state and step count)
        model = PPO.load(resume, env=env, device="cpu")
        meta_path = resume.with_suffix(".json")
        before = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=resume is None)
    wall = time.perf_counter() - t0
    model.save(out)
    meta = {"steps": before.get("steps", 0) + steps, "seed": seed,
            "wall_s": round(before.get("wall_s", 0.0) + wall, 1), "env": "Handstand-v0",
            "options": {"randomize": True, "duration": 5.0}}  # fmt: skip
    out.with_suffix(".json").write_text(json.dumps(meta, indent=1) + "\n")
    print(json.dumps(meta))


def compare(model_path: Path, samples: int, duration: float, seed: int, out: Path | None) -> None:
    from stable_baselines3 import PPO

    from bioloid.control.registry import ControllerSpec, register_controller
    from bioloid.envs import PolicyController
    from bioloid.studies.montecarlo import MonteCarloConfig, run_montecarlo
    from bioloid.viz.plots import success_rate

    model = PPO.load(model_path, device="cpu")

    def ppo(robot: Any, *, ts: float = 0.01, **options: Any) -> PolicyController:
        return PolicyController(
            lambda obs: model.predict(obs, deterministic=True), ts=ts, name="ppo"
        )

    register_controller("ppo", ControllerSpec(ppo, description="PPO policy (train_ppo.py)"))
    config = MonteCarloConfig(samples=samples, duration=duration, seed=seed)
    t0 = time.perf_counter()
    mc = run_montecarlo(("dlqr", "ppo"), config, workers=1)
    wall = time.perf_counter() - t0
    report: dict[str, Any] = {"samples": samples, "duration": duration, "seed": seed,
                              "wall_s": round(wall, 1), "model": str(model_path)}  # fmt: skip
    for name, s in mc.summary.items():
        _, lo, hi = success_rate([r.success for r in mc.results[name]])
        report[name] = {"balanced": s.successes, "samples": s.samples,
                        "rate": s.success_rate, "wilson95": [lo, hi],
                        "median_fell_at": s.median_fell_at}  # fmt: skip
        print(f"{name}: {s.successes}/{s.samples} balanced (Wilson 95 % {lo:.3f}-{hi:.3f})")
    if out is not None:
        out.write_text(json.dumps(report, indent=1) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("train")
    t.add_argument("--steps", type=int, default=300_000)
    t.add_argument("--out", type=Path, default=Path("ppo_handstand"))
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--resume", type=Path, default=None, help="a saved model to train on")
    c = sub.add_parser("compare")
    c.add_argument("--model", type=Path, default=Path("ppo_handstand.zip"))
    c.add_argument("--samples", type=int, default=200)
    c.add_argument("--duration", type=float, default=5.0)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    if a.cmd == "train":
        train(a.steps, a.out, a.seed, a.resume)
    else:
        compare(a.model, a.samples, a.duration, a.seed, a.json)


if __name__ == "__main__":
    main()
