"""PyTorch peers for rlscape's chapter-2 benchmarks, run side by side on the same machine.

Not a dependency of rlscape: run it from a scratch virtualenv (`pip install torch numpy`).
    python benches/peers/torch_peers.py
Prints seconds per operation for:
  0. one chapter-4 basic-variant ADHDP step (2x64, Adam, clipping, one critic and one actor
     update, quaternion plant in numpy);
  1. one chapter-2 spacecraft ADHDP step: RK4 step of eq. 2.19-2.20 (numpy) + 30 critic and
     30 actor SGD passes (critic 9-10-1, actor 6-10-3, tanh, batch 1), as a plain PyTorch loop;
  2. a 51x51 critic-match-loss grid, the per-point loop of loss-landscape (Li et al.), and the
     same with torch.func.vmap over the grid rows: ch.2 spacecraft critic on 2000 samples and the
     SAC-sized critic 10-256-256-1 ReLU on 64 samples.
"""
import time
import numpy as np
import torch
from torch import nn

import os
DT = torch.float32 if os.environ.get("PEER_DTYPE") == "f32" else torch.float64
torch.set_default_dtype(DT)
J = np.array([[1, .1, .1], [.1, .1, .1], [.1, .1, .9]])
JI = np.linalg.inv(J)


def deriv(x, u):
    p, t = x[0], x[1]
    w = x[3:]
    sp, cp, st, ct = np.sin(p), np.cos(p), np.sin(t), np.cos(t)
    k = np.array([[ct, sp * st, cp * st], [0, cp * ct, -sp * ct], [0, sp, cp]]) / ct  # eq. 2.19
    return np.concatenate([k @ w, JI @ (u - np.cross(w, J @ w))])  # eq. 2.20


def rk4(x, u, dt=0.05):
    k1 = deriv(x, u); k2 = deriv(x + dt / 2 * k1, u); k3 = deriv(x + dt / 2 * k2, u); k4 = deriv(x + dt * k3, u)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def mlp(i, h, o, out=None):
    layers = [nn.Linear(i, h), nn.Tanh(), nn.Linear(h, o)]
    return nn.Sequential(*(layers + ([out] if out else [])))


def adhdp_step_seconds(n=300):
    critic, actor = mlp(9, 10, 1), mlp(6, 10, 3, nn.Tanh())
    oc, oa = torch.optim.SGD(critic.parameters(), 1e-2), torch.optim.SGD(actor.parameters(), 1e-3)
    x = np.array([0.1, -0.05, 0.08, 0.01, 0.02, -0.01])
    with torch.no_grad():
        u = actor(torch.tensor(x, dtype=DT)).numpy().astype(np.float64)
        j_prev = critic(torch.tensor(np.concatenate([x, u]), dtype=DT)).item()
    t0 = time.perf_counter()
    for _ in range(n):
        x1 = rk4(x, np.clip(u, -1, 1))
        r = 0.01 * float(x1 @ x1)
        xt = torch.tensor(x1, dtype=DT)
        with torch.no_grad():
            u1 = actor(xt)
        for _ in range(30):  # critic: thesis form, gradient through J(t)
            jt = critic(torch.cat([xt, u1]))
            e = r + 0.95 * jt - j_prev
            oc.zero_grad(); (0.5 * e.pow(2)).sum().backward(); oc.step()
        for _ in range(30):  # actor: drive J(t) to 0 through dJ/du
            jt = critic(torch.cat([xt, actor(xt)]))
            oa.zero_grad(); (0.5 * jt.pow(2)).sum().backward(); oa.step()
    return (time.perf_counter() - t0) / n


JQ = np.array([[1, .02, .02], [.02, .8, .03], [.02, .03, .9]])
JQI = np.linalg.inv(JQ)


def qderiv(x, m):
    q, w = x[:4], x[4:]
    qd = 0.5 * np.array([-q[1] * w[0] - q[2] * w[1] - q[3] * w[2], q[0] * w[0] + q[2] * w[2] - q[3] * w[1],
                         q[0] * w[1] - q[1] * w[2] + q[3] * w[0], q[0] * w[2] + q[1] * w[1] - q[2] * w[0]])
    return np.concatenate([qd, JQI @ (m - np.cross(w, JQ @ w))])


def qrk4(x, m, dt=0.01):
    k1 = qderiv(x, m); k2 = qderiv(x + dt / 2 * k1, m); k3 = qderiv(x + dt / 2 * k2, m); k4 = qderiv(x + dt * k3, m)
    x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    x[:4] /= np.linalg.norm(x[:4])
    return x


def adhdp_ch4_step_seconds(n=2000):
    """Chapter-4 basic variant: semi-gradient TD with the policy bootstrap, Adam, clip 1.0,
    one critic and one actor update per step, 2x64 tanh, batch 1."""
    critic = nn.Sequential(nn.Linear(10, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 1))
    actor = nn.Sequential(nn.Linear(7, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, 3), nn.Tanh())
    oc, oa = torch.optim.Adam(critic.parameters(), 1e-3), torch.optim.Adam(actor.parameters(), 1e-4)
    x = np.array([0.98, 0.16, -0.08, 0.03, 0.0, 0.0, 0.0])
    t0 = time.perf_counter()
    for _ in range(n):
        xt = torch.tensor(x, dtype=DT)
        with torch.no_grad():
            u = (0.5 * actor(xt)).numpy().astype(np.float64) + np.random.normal(0, 0.01, 3)
        x1 = qrk4(x, np.clip(u, -0.5, 0.5))
        c = 20 * (1 - x1[0] ** 2) + 2 * float(x1[4:] @ x1[4:]) + 0.1 * float(u @ u)
        x1t = torch.tensor(x1, dtype=DT)
        with torch.no_grad():
            y = c + 0.95 * critic(torch.cat([x1t, 0.5 * actor(x1t)]))
        jp = critic(torch.cat([xt, torch.tensor(u, dtype=DT)]))
        oc.zero_grad(); (0.5 * (jp - y).pow(2)).sum().backward()
        torch.nn.utils.clip_grad_norm_(critic.parameters(), 1.0); oc.step()
        j = critic(torch.cat([x1t, 0.5 * actor(x1t)]))
        oa.zero_grad(); (0.5 * j.pow(2)).sum().backward()
        torch.nn.utils.clip_grad_norm_(actor.parameters(), 1.0); oa.step()
        x = x1 if abs(x1[0]) > 0.2 else np.array([0.98, 0.16, -0.08, 0.03, 0.0, 0.0, 0.0])
    return (time.perf_counter() - t0) / n


def grid_seconds(layers, act, batch, vmap):
    mods = []
    for a, b in zip(layers[:-1], layers[1:]):
        mods += [nn.Linear(a, b), act()]
    net = nn.Sequential(*mods[:-1])
    names = [k for k, _ in net.named_parameters()]
    center = torch.nn.utils.parameters_to_vector(net.parameters()).detach()
    d, e = torch.randn_like(center) * 0.01, torch.randn_like(center) * 0.01
    x, y = torch.randn(batch, layers[0]), torch.randn(batch, 1)
    alphas = torch.linspace(-1, 1, 51)
    shapes = [p.shape for p in net.parameters()]

    def unflat(w):
        out, i = {}, 0
        for k, s in zip(names, shapes):
            n = s.numel(); out[k] = w[i:i + n].view(s); i += n
        return out

    def loss(w):
        return ((torch.func.functional_call(net, unflat(w), (x,)) - y) ** 2).mean()

    t0 = time.perf_counter()
    with torch.no_grad():
        if vmap:
            row = torch.func.vmap(loss)
            for a in alphas:
                row(center + a * d + alphas[:, None] * e)
        else:  # loss-landscape's loop: set the weights, evaluate, one point at a time
            for a in alphas:
                for b in alphas:
                    torch.nn.utils.vector_to_parameters(center + a * d + b * e, net.parameters())
                    ((net(x) - y) ** 2).mean().item()
    return time.perf_counter() - t0


if __name__ == "__main__":
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, dtype {torch.get_default_dtype()}")
    print(f"adhdp_ch2_spacecraft_step_30_epochs: {adhdp_step_seconds() * 1e6:.1f} us")
    s = adhdp_ch4_step_seconds()
    print(f"adhdp_ch4_basic_step: {s * 1e6:.1f} us ({1 / s:.0f} steps/s)")
    for name, layers, act, batch in [("ch2_spacecraft_critic_9_10_1_batch_2000", [9, 10, 1], nn.Tanh, 2000),
                                     ("sac_critic_10_256_256_1_batch_64", [10, 256, 256, 1], nn.ReLU, 64)]:
        for vmap in (False, True):
            print(f"grid_51x51_{name} ({'vmap' if vmap else 'per-point loop'}): {grid_seconds(layers, act, batch, vmap):.3f} s")
