"""TD3 peer measurement for rlscape's native TD3: Stable-Baselines3's TD3 on the same plant.

Not a dependency of rlscape: run only to measure the peer on the machine that runs
`rlscape train configs/ch3-td3-spacecraft.toml` beside it. From any virtualenv with torch,
stable-baselines3 and gymnasium (the test venv has them):
    ~/.cache/rlscape/venv/bin/python benches/peers/sb3_td3.py
Environment variables:
    TD3_PEER_N        timed env steps per measurement (default 3000)
    TD3_PEER_REPEATS  how many times the measurement is run (default 2)

Workload: the chapter-3 spacecraft of sb3_sac.py (quaternion, J = diag(3, 2, 1), RK4 dt 0.02,
torque in [-5, 5]^3, 500-step episodes), SB3 TD3("MlpPolicy") with configs/ch3-td3-spacecraft's
settings: actor 7-400-300-3 (tanh), twin critics 10-400-300-1, ReLU, Adam 1e-3, batch 256 from
a 1e6 buffer, gamma 0.99, tau 0.005, policy_delay 2, target noise 0.2 clipped at 0.5, Gaussian
action noise sigma 0.1 of the bound, one gradient step per env step, f32, 2 torch threads.
model.learn(N) is timed after a 300-step warm-up learn, so every timed step trains.
"""
import os
import sys
import time

import numpy as np
import torch
from stable_baselines3 import TD3
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.noise import NormalActionNoise

sys.path.insert(0, os.path.dirname(__file__))
from sb3_sac import U_MAX, Spacecraft  # noqa: E402  (the same plant as the SAC peer)


def sb3_steps_per_second(n, threads=2):
    torch.set_num_threads(threads)
    model = TD3(
        "MlpPolicy", Spacecraft(), learning_rate=1e-3, buffer_size=1_000_000,
        learning_starts=100, batch_size=256, tau=0.005, gamma=0.99, train_freq=1,
        gradient_steps=1, policy_delay=2, target_policy_noise=0.2, target_noise_clip=0.5,
        action_noise=NormalActionNoise(np.zeros(3), 0.1 * U_MAX * np.ones(3)),
        policy_kwargs={"net_arch": [400, 300]}, seed=0, device="cpu", verbose=0,
    )
    # no log folder per learn()
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=300)
    t = time.perf_counter()
    model.learn(total_timesteps=n, reset_num_timesteps=False)
    return n / (time.perf_counter() - t)


if __name__ == "__main__":
    n = int(os.environ.get("TD3_PEER_N", "3000"))
    reps = int(os.environ.get("TD3_PEER_REPEATS", "2"))
    for _ in range(reps):
        print(f"sb3 TD3: {sb3_steps_per_second(n):.1f} steps/s over {n} steps")
