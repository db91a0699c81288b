"""PPO peer measurement for rlscape's native PPO: Stable-Baselines3's PPO on the same plant.

Not a dependency of rlscape: run only to measure the peer on the machine that runs
`rlscape train configs/ch3-ppo-spacecraft.toml` beside it. From any virtualenv with torch,
stable-baselines3 and gymnasium (the test venv has them):
    ~/.cache/rlscape/venv/bin/python benches/peers/sb3_ppo.py
Environment variables:
    PPO_PEER_N        timed env steps per measurement (default 20480: 10 rollouts)
    PPO_PEER_REPEATS  how many times the measurement is run (default 2)

Workload: the chapter-3 spacecraft of sb3_sac.py (quaternion, J = diag(3, 2, 1), RK4 dt 0.02,
torque in [-5, 5]^3, 500-step episodes) with the plant's own stage cost (`Ch3Spacecraft`:
10(1 − q0²) + |w|² + 0.1|u|², crates/plants/src/spacecraft_quat.rs; sb3_sac.py's 10θ² is up to
~10× larger, which matters to PPO's unnormalised returns, not to a timing), SB3 PPO("MlpPolicy") with its defaults, as
configs/ch3-ppo-spacecraft.toml sets them: n_steps 2048, batch 64, 10 epochs, lr 3e-4, pi and vf
[64, 64] tanh, f32, 2 torch threads. model.learn(N) is timed whole (rollouts and updates).
"""
import os
import sys
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger

sys.path.insert(0, os.path.dirname(__file__))
from sb3_sac import U_MAX, Spacecraft, rk4  # noqa: E402  (the same plant as the SAC peer)


class Ch3Spacecraft(Spacecraft):
    """sb3_sac.py's spacecraft with rlscape's chapter-3 stage cost (spacecraft-quat-ch3): the
    reward is -(10 (1 - q0^2) + |w|^2 + 0.1 |u|^2) at the new state."""

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=np.float64), -U_MAX, U_MAX)
        self.x = rk4(self.x, u)
        self.t += 1
        w = self.x[4:]
        reward = -(10.0 * (1.0 - self.x[0] ** 2) + float(w @ w) + 0.1 * float(u @ u))
        return self.x.astype(np.float32), reward, False, self.t >= 500, {}


def sb3_steps_per_second(n, threads=2):
    torch.set_num_threads(threads)
    model = PPO("MlpPolicy", Ch3Spacecraft(), seed=0, device="cpu", verbose=0)
    model.set_logger(Logger(folder=None, output_formats=[]))
    t = time.perf_counter()
    model.learn(total_timesteps=n)
    return n / (time.perf_counter() - t)


if __name__ == "__main__":
    n = int(os.environ.get("PPO_PEER_N", "20480"))
    reps = int(os.environ.get("PPO_PEER_REPEATS", "2"))
    for _ in range(reps):
        print(f"sb3 PPO: {sb3_steps_per_second(n):.1f} steps/s over {n} steps")
