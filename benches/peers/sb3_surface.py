"""The reward-surfaces approach timed on this machine (issue 14): Sullivan et al.'s
RyanNavillus/reward-surfaces evaluates each grid point with Stable-Baselines3's
`evaluate_policy`. Here that is done on the chapter-3 spacecraft as a Gymnasium environment (the
`Spacecraft` of sb3_sac.py: 7 observations, 3 torques, 500-step episodes) with a TD3 actor of
rlscape's chapter-4 size (7-64-64-3, tanh), K = 8 deterministic episodes a point, the weights
moved on a random plane with `vector_to_parameters`, one torch thread per process as
reward-surfaces runs one job a point.

    ~/.cache/rlscape/venv/bin/python benches/peers/sb3_surface.py   [POINTS, default 12]

It prints the seconds per point and per environment step, and the time a 31 x 31 grid takes at
that rate on one core and on two (two jobs side by side).
"""
import sys
import time

import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from torch.nn.utils import parameters_to_vector, vector_to_parameters

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from sb3_sac import EP_LEN, Spacecraft  # noqa: E402

K, GRID = 8, 31


def main(points):
    torch.set_num_threads(1)
    env = Monitor(Spacecraft())
    model = TD3("MlpPolicy", env, policy_kwargs=dict(net_arch=[64, 64]), device="cpu", seed=0)
    actor = model.policy.actor
    center = parameters_to_vector(actor.parameters()).detach().clone()
    g = torch.Generator().manual_seed(0)
    delta, eta = torch.randn(center.numel(), generator=g), torch.randn(center.numel(), generator=g)
    axis = np.linspace(-1.0, 1.0, points)
    evaluate_policy(model, env, n_eval_episodes=1, deterministic=True)  # warm-up
    t0 = time.perf_counter()
    for a, b in zip(axis, axis[::-1]):
        vector_to_parameters(center + 0.01 * (a * delta + b * eta), actor.parameters())
        evaluate_policy(model, env, n_eval_episodes=K, deterministic=True)
    dt = (time.perf_counter() - t0) / points
    steps = K * EP_LEN
    print(f"SB3 evaluate_policy: {points} points, {dt:.3f} s a point ({K} episodes of {EP_LEN} steps), "
          f"{steps / dt:.0f} steps/s on one core; a {GRID}x{GRID} grid: {GRID * GRID * dt:.0f} s on one "
          f"core, {GRID * GRID * dt / 2:.0f} s on two")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 12)
