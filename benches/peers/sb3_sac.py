"""SAC peer measurement for rlscape: Stable-Baselines3 and a lean PyTorch loop, side by side.

Not a dependency of rlscape: it is only run to measure peer numbers on the same machine as
rlscape's Rust SAC. Run it from a scratch virtualenv:
    python3 -m venv /tmp/sb3env
    /tmp/sb3env/bin/pip install torch stable-baselines3 gymnasium numpy
    /tmp/sb3env/bin/python benches/peers/sb3_sac.py
Environment variables:
    SAC_PEER_N        timed env steps per measurement (default 3000)
    SAC_PEER_REPEATS  how many times each measurement is run (default 2)
    SAC_PEER_SKIP     comma list of measurements to skip: sb3, lean2, lean1

Workload (identical for all rows): the chapter-3 rigid spacecraft (quaternion, scalar first,
J = diag(3, 2, 1), RK4 dt 0.02, torque in [-5, 5]^3, 500-step episodes truncated, never
terminated), SAC with actor 7-256-256-(3 mean, 3 log_std), twin critics 10-256-256-1, ReLU,
Adam 3e-4 (actor, critics, log_alpha), batch 256 from a 1e6 replay buffer, gamma 0.99,
tau 0.005, target entropy -3, one gradient step per env step, f32.
Rows:
  sb3     SB3 SAC("MlpPolicy"), 2 torch threads: model.learn(N) timed after a 300-step
          warm-up learn (so every timed step trains; learning_starts=100 is already passed).
  lean2   a plain PyTorch SAC loop in SB3's update order (temperature loss+step, target from
          s', critic loss 0.5*(MSE1+MSE2)+step, actor loss+step, Polyak), 2 threads; includes
          action selection, the env step and the buffer write, like SB3. "update only" is the
          time spent in the gradient step alone.
  lean1   the same loop at 1 thread.
"""
import os
import time

import gymnasium as gym
import numpy as np
import torch
from torch import nn

J = np.array([3.0, 2.0, 1.0])
DT = 0.02
U_MAX = 5.0
EP_LEN = 500


def euler321_to_quat(yaw, pitch, roll):
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def deriv(x, m):
    q, w = x[:4], x[4:]
    # q_dot = 1/2 q (x) [0, w]
    qd = 0.5 * np.array([-q[1] * w[0] - q[2] * w[1] - q[3] * w[2],
                         q[0] * w[0] + q[2] * w[2] - q[3] * w[1],
                         q[0] * w[1] - q[1] * w[2] + q[3] * w[0],
                         q[0] * w[2] + q[1] * w[1] - q[2] * w[0]])
    wd = (m - np.cross(w, J * w)) / J  # J w_dot = M - w x J w
    return np.concatenate([qd, wd])


def rk4(x, m, dt=DT):
    k1 = deriv(x, m); k2 = deriv(x + dt / 2 * k1, m); k3 = deriv(x + dt / 2 * k2, m); k4 = deriv(x + dt * k3, m)
    x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    x[:4] /= np.linalg.norm(x[:4])
    return x


class Spacecraft(gym.Env):
    """Chapter-3 rigid spacecraft: obs = (q0..q3, wx, wy, wz), action = torque in [-5, 5]^3."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (7,), np.float32)
        self.action_space = gym.spaces.Box(-U_MAX, U_MAX, (3,), np.float32)
        self.x0 = np.concatenate([euler321_to_quat(0.2, 0.2, 0.2), [0.1, 0.2, -0.1]])
        self.x, self.t = self.x0.copy(), 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x, self.t = self.x0.copy(), 0
        return self.x.astype(np.float32), {}

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=np.float64), -U_MAX, U_MAX)
        self.x = rk4(self.x, u)
        self.t += 1
        theta = 2.0 * np.arccos(min(1.0, abs(self.x[0])))
        w = self.x[4:]
        reward = -(10.0 * theta ** 2 + float(w @ w) + 0.1 * float(u @ u))
        return self.x.astype(np.float32), reward, False, self.t >= EP_LEN, {}


# ---------------------------------------------------------------- SB3

def sb3_steps_per_second(n, threads=2):
    from stable_baselines3 import SAC
    torch.set_num_threads(threads)
    model = SAC("MlpPolicy", Spacecraft(), batch_size=256, learning_starts=100, train_freq=1,
                gradient_steps=1, buffer_size=1_000_000, policy_kwargs=dict(net_arch=[256, 256]),
                device="cpu", seed=0)
    # SB3's default logger makes a /tmp/SB3-<time> folder on every learn(); this one records
    # the same values in memory and writes nowhere
    from stable_baselines3.common.logger import Logger
    model.set_logger(Logger(folder=None, output_formats=[]))
    model.learn(total_timesteps=300)  # warm-up: fills past learning_starts, first updates
    t0 = time.perf_counter()
    model.learn(total_timesteps=n, reset_num_timesteps=False)
    dt = time.perf_counter() - t0
    assert torch.get_num_threads() == threads
    return n / dt, dt


# ---------------------------------------------------------------- lean PyTorch SAC

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0


class Actor(nn.Module):
    def __init__(self, o=7, a=3, h=256):
        super().__init__()
        self.body = nn.Sequential(nn.Linear(o, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU())
        self.mu, self.log_std = nn.Linear(h, a), nn.Linear(h, a)

    def forward(self, s):
        z = self.body(s)
        mu, log_std = self.mu(z), self.log_std(z).clamp(LOG_STD_MIN, LOG_STD_MAX)
        std = log_std.exp()
        eps = torch.randn_like(mu)
        pre = mu + std * eps
        a = torch.tanh(pre)
        logp = (-0.5 * eps.pow(2) - log_std - 0.5 * np.log(2 * np.pi)).sum(-1)
        logp = logp - torch.log(1 - a.pow(2) + 1e-6).sum(-1)  # tanh correction, as SB3
        return a, logp


def critic(i=10, h=256):
    return nn.Sequential(nn.Linear(i, h), nn.ReLU(), nn.Linear(h, h), nn.ReLU(), nn.Linear(h, 1))


class Buffer:
    def __init__(self, cap=1_000_000, o=7, a=3):
        self.s = np.zeros((cap, o), np.float32); self.a = np.zeros((cap, a), np.float32)
        self.r = np.zeros((cap, 1), np.float32); self.s2 = np.zeros((cap, o), np.float32)
        self.d = np.zeros((cap, 1), np.float32); self.n, self.cap = 0, cap

    def add(self, s, a, r, s2, d):
        i = self.n % self.cap
        self.s[i], self.a[i], self.r[i], self.s2[i], self.d[i] = s, a, r, s2, d
        self.n += 1

    def sample(self, rng, b=256):
        idx = rng.integers(0, min(self.n, self.cap), b)
        return tuple(torch.from_numpy(x[idx]) for x in (self.s, self.a, self.r, self.s2, self.d))


def lean_steps_per_second(n, threads, warm=300, starts=100, seed=0):
    torch.set_num_threads(threads)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    actor, q1, q2 = Actor(), critic(), critic()
    q1t, q2t = critic(), critic()
    q1t.load_state_dict(q1.state_dict()); q2t.load_state_dict(q2.state_dict())
    for p in list(q1t.parameters()) + list(q2t.parameters()):
        p.requires_grad_(False)
    log_alpha = torch.zeros(1, requires_grad=True)
    oa = torch.optim.Adam(actor.parameters(), 3e-4)
    oq = torch.optim.Adam(list(q1.parameters()) + list(q2.parameters()), 3e-4)
    oal = torch.optim.Adam([log_alpha], 3e-4)
    q_params = list(q1.parameters()) + list(q2.parameters())
    qt_params = list(q1t.parameters()) + list(q2t.parameters())
    gamma, tau, target_entropy = 0.99, 0.005, -3.0
    buf, env = Buffer(), Spacecraft()
    s, _ = env.reset(seed=seed)

    def update():
        bs, ba, br, bs2, bd = buf.sample(rng)
        # 1. temperature
        a_pi, logp = actor(bs)
        alpha_loss = -(log_alpha * (logp + target_entropy).detach()).mean()
        alpha = log_alpha.detach().exp()
        oal.zero_grad(); alpha_loss.backward(); oal.step()
        # 2. target from s'
        with torch.no_grad():
            a2, logp2 = actor(bs2)
            sa2 = torch.cat([bs2, a2], 1)
            qn = torch.min(q1t(sa2), q2t(sa2)) - alpha * logp2.unsqueeze(1)
            y = br + (1 - bd) * gamma * qn
        # 3. critics
        sa = torch.cat([bs, ba], 1)
        q_loss = 0.5 * (nn.functional.mse_loss(q1(sa), y) + nn.functional.mse_loss(q2(sa), y))
        oq.zero_grad(); q_loss.backward(); oq.step()
        # 4. actor (reuses a_pi, logp from step 1, as SB3)
        spi = torch.cat([bs, a_pi], 1)
        a_loss = (alpha * logp.unsqueeze(1) - torch.min(q1(spi), q2(spi))).mean()
        oa.zero_grad(); a_loss.backward(); oa.step()
        # 5. Polyak
        with torch.no_grad():
            torch._foreach_mul_(qt_params, 1 - tau)
            torch._foreach_add_(qt_params, q_params, alpha=tau)

    def run(steps, total):
        nonlocal s
        t_upd = 0.0
        for _ in range(steps):
            if total < starts:
                a = rng.uniform(-1, 1, 3).astype(np.float32)
            else:
                with torch.no_grad():
                    a = actor(torch.from_numpy(s).unsqueeze(0))[0][0].numpy()
            s2, r, term, trunc, _ = env.step(U_MAX * a)
            buf.add(s, a, r, s2, float(term))
            s = s2
            if term or trunc:
                s, _ = env.reset()
            total += 1
            if total > starts:
                t1 = time.perf_counter(); update(); t_upd += time.perf_counter() - t1
        return total, t_upd

    total, _ = run(warm, 0)
    t0 = time.perf_counter()
    _, t_upd = run(n, total)
    dt = time.perf_counter() - t0
    return n / dt, dt, n / t_upd


def main():
    n = int(os.environ.get("SAC_PEER_N", "3000"))
    reps = int(os.environ.get("SAC_PEER_REPEATS", "2"))
    skip = set(filter(None, os.environ.get("SAC_PEER_SKIP", "").split(",")))
    import stable_baselines3, gymnasium
    print(f"torch {torch.__version__}, stable-baselines3 {stable_baselines3.__version__}, "
          f"gymnasium {gymnasium.__version__}, numpy {np.__version__}; N = {n} timed env steps, "
          f"1 gradient step each, f32")
    rows = []
    for rep in range(1, reps + 1):
        if "sb3" not in skip:
            sps, dt = sb3_steps_per_second(n, 2)
            rows.append(("sb3 SAC, 2 threads", rep, sps, dt, None))
            print(f"  done: {rows[-1][0]} run {rep}: {sps:.1f} steps/s", flush=True)
        for th, key in ((2, "lean2"), (1, "lean1")):
            if key not in skip:
                sps, dt, ups = lean_steps_per_second(n, th)
                rows.append((f"lean torch SAC, {th} thread{'s' if th > 1 else ''}", rep, sps, dt, ups))
                print(f"  done: {rows[-1][0]} run {rep}: {sps:.1f} steps/s", flush=True)
    print()
    print(f"| {'measurement':<28} | run | env steps/s | wall (s) | update only (steps/s) |")
    print(f"| {'-' * 28} | --- | ----------- | -------- | --------------------- |")
    for name, rep, sps, dt, ups in sorted(rows, key=lambda r: (r[0], r[1])):
        u = f"{ups:.1f}" if ups else "-"
        print(f"| {name:<28} | {rep:>3} | {sps:>11.1f} | {dt:>8.2f} | {u:>21} |")


if __name__ == "__main__":
    main()
