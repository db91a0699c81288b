"""A return surface on a Gymnasium environment, rlscape against the reward-surfaces way (issue 33).

    ~/.cache/rlscape/venv/bin/python benches/peers/gym_surface.py [RUN] [POINTS, default 16]

RUN is a run directory of SB3's SAC on Pendulum-v1 recorded by rlscape.sb3.RlscapeCallback
(default /tmp/rlscape-bench/sac-pendulum; recorded there once when absent: SAC's defaults, its
[256, 256] networks, 3000 steps). rlscape: `rlscape.surface(RUN, env=..., grid=31, episodes=8)`,
timed whole (the plane, 961 points × 8 seeded episodes of 200 steps on a 16-copy vector
environment, one batched call into the Rust actor a step). The peer is what Sullivan et al.'s
reward-surfaces project does at each grid point: load the point's weights into the SB3 model,
then `evaluate_policy(model, env, n_eval_episodes=8, deterministic=True)`; it is timed over
POINTS points of the same plane (torch threads 1, as reward-surfaces runs one job a point) and
its 961-point time is that rate times 961, on one core and on two jobs side by side.
"""
import os
import sys
import time

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import SAC
from stable_baselines3.common.evaluation import evaluate_policy

import rlscape
from rlscape.sb3 import RlscapeCallback

run = sys.argv[1] if len(sys.argv) > 1 else "/tmp/rlscape-bench/sac-pendulum"
points = int(sys.argv[2]) if len(sys.argv) > 2 else 16
if not os.path.exists(os.path.join(run, "run.json")):
    SAC("MlpPolicy", "Pendulum-v1", seed=0, device="cpu").learn(3000, callback=RlscapeCallback(run, snapshot_every=500))

t = time.perf_counter()
s = rlscape.surface(run, env=lambda: gym.make("Pendulum-v1"), grid=31, episodes=8)
ours = time.perf_counter() - t
print(f"rlscape.surface 31x31x8: {ours:.2f} s, {s.env_steps} env steps ({s.env_steps / ours:.0f} steps/s)")

th.set_num_threads(1)
model = SAC("MlpPolicy", "Pendulum-v1", seed=0, device="cpu")
latent = list(model.actor.latent_pi.parameters())
n = sum(p.numel() for p in latent)


def load(w):
    th.nn.utils.vector_to_parameters(th.as_tensor(w[:n], dtype=th.float32), latent)
    mu = model.actor.mu
    m, h = mu.weight.shape
    head = w[n:n + 2 * m * h].reshape(2 * m, h)
    with th.no_grad():
        mu.weight.copy_(th.as_tensor(head[:m], dtype=th.float32))
        mu.bias.copy_(th.as_tensor(w[n + 2 * m * h:][:m], dtype=th.float32))


env = gym.make("Pendulum-v1")
rng = np.random.default_rng(0)
picks = [(int(i), int(j)) for i, j in rng.integers(0, 31, size=(points, 2))]
evaluate_policy(model, env, n_eval_episodes=1, deterministic=True)  # warm-up
t = time.perf_counter()
for i, j in picks:
    load(s.center + s.alpha[i] * s.delta + s.beta[j] * s.eta)
    evaluate_policy(model, env, n_eval_episodes=8, deterministic=True)
per = (time.perf_counter() - t) / points
print(f"peer (load weights + evaluate_policy, 8 episodes): {per:.3f} s a point over {points} points; "
      f"961 points: {961 * per:.0f} s on one core, {961 * per / 2:.0f} s as two jobs")
print(f"ratio: {961 * per / ours:.1f}x (one core), {961 * per / 2 / ours:.1f}x (two jobs)")
