"""rlscape.landscape beside a PyTorch torch.func.vmap peer, side by side in one run (BENCHMARKS.md).

Not a dependency of rlscape: run it from the test virtualenv (scripts/test.sh makes one):

    ~/.cache/rlscape/venv/bin/python benches/peers/py_landscape.py [DIR]

It trains (once; kept in DIR, default /tmp/rlscape-bench) SB3's SAC on Pendulum-v1 for 4000
steps with its default 2×256 networks, recorded by rlscape's callback every 20 steps (201
snapshots); then times, best of 5 each, in one process:
- rlscape.load_run of that run;
- rlscape.landscape(run, grid=51): the whole call (reading the run, PCA of the 201 snapshots
  of both critics, the 51×51 grid of SB3's critic loss ½·Σ MSE over the twin critics on the
  64-transition reference batch, the trajectory, the indices), float32 as SB3 computes;
- two PyTorch peers, float32 like SB3, each point's parameters put into SB3's own critic
  networks by torch.func.functional_call and vmapped over the 51 points of a grid row
  (torch.func.vmap):
  - the grid alone, on rlscape's plane (its center, δ and η);
  - the whole pipeline as a PyTorch user would write it: the snapshots read with safetensors,
    PCA through the snapshots' Gram matrix and torch.linalg.eigh (f64, as rlscape), the 201
    snapshots' coordinates and their true and plane losses, the grid sized as rlscape sizes it,
    and the grid (not the indices, which take rlscape a millisecond).
Each peer grid is compared with rlscape's (max relative difference): all compute the same thing.
"""

import json
import os
import sys
import time

import numpy as np
import torch as th
from torch.func import functional_call, vmap

import rlscape

out = sys.argv[1] if len(sys.argv) > 1 else "/tmp/rlscape-bench"
run_dir = os.path.join(out, "sac-pendulum-201")
if not os.path.exists(os.path.join(run_dir, "run.json")):
    from stable_baselines3 import SAC

    from rlscape.sb3 import RlscapeCallback

    model = SAC("MlpPolicy", "Pendulum-v1", seed=0, device="cpu")
    model.learn(4000, callback=RlscapeCallback(run_dir, snapshot_every=20, log_td=False))
    model.save(os.path.join(out, "sac-pendulum-201.zip"))
from stable_baselines3 import SAC

model = SAC.load(os.path.join(out, "sac-pendulum-201.zip"), device="cpu")
th.set_num_threads(2)


def best(f, k=5):
    ts = []
    for _ in range(k):
        t = time.perf_counter()
        r = f()
        ts.append(time.perf_counter() - t)
    return min(ts), r


t_load, run = best(lambda: rlscape.load_run(run_dir))
t_land, land = best(lambda: rlscape.landscape(run_dir, grid=51))
b = run.references["final"]
x = th.as_tensor(np.concatenate([b["states"], b["actions"]], 1), dtype=th.float32)
y = th.as_tensor(b["td_targets"], dtype=th.float32)
nets = list(model.critic.q_networks)
names = [[n for n, _ in net.named_parameters()] for net in nets]
shapes = [[p.shape for _, p in net.named_parameters()] for net in nets]
P = sum(p.numel() for p in nets[0].parameters())
c, d, e = (th.as_tensor(v, dtype=th.float32) for v in (land.center, land.delta, land.eta))
alpha = th.as_tensor(land.alpha, dtype=th.float32)
beta = th.as_tensor(land.beta, dtype=th.float32)


def unflat(k, w):
    out, i = {}, 0
    for n, s in zip(names[k], shapes[k]):
        m = int(np.prod(s))
        out[n] = w[i:i + m].reshape(s)
        i += m
    return out


def loss_of(w, x=x, y=y):
    """SB3's critic loss, ½·Σ MSE over the twin critics, at the flat parameters w."""
    total = 0.0
    for k, net in enumerate(nets):
        q = functional_call(net, unflat(k, w[k * P:(k + 1) * P]), (x,)).reshape(-1)
        total = total + ((q - y) ** 2).mean()
    return 0.5 * total


batched = vmap(loss_of)


def peer():
    rows = []
    with th.no_grad():
        for a in alpha:
            w = c + a * d + beta[:, None] * e  # the 51 points of one grid row
            rows.append(batched(w))
    return th.stack(rows).double().numpy()


t_peer, grid = best(peer)


def peer_pipeline():
    from safetensors.numpy import load_file

    n = json.load(open(os.path.join(run_dir, "run.json")))["snapshots"]
    st = load_file(os.path.join(run_dir, "snapshots.safetensors"))
    ref = load_file(os.path.join(run_dir, "reference", "final.safetensors"))
    xs = th.as_tensor(np.concatenate([ref["states"], ref["actions"]], 1), dtype=th.float32)
    ys = th.as_tensor(ref["td_targets"], dtype=th.float32)
    snaps = th.as_tensor(np.concatenate([st["critic"][:n], st["critic2"][:n]], 1)).double()
    # PCA (eq. 2.4-2.7) through the Gram matrix of the centred snapshots
    xc = snaps - snaps.mean(0)
    vals, vecs = th.linalg.eigh(xc @ xc.T)
    dirs = []
    for k in (-1, -2):  # eigh sorts ascending
        v = xc.T @ vecs[:, k]
        v = v / v.norm()
        if xc[0] @ v > xc[-1] @ v:
            v = -v
        dirs.append(v)
    center = snaps[-1]
    coords = (snaps - center) @ th.stack(dirs, 1)
    cf, df, ef = center.float(), dirs[0].float(), dirs[1].float()
    with th.no_grad():
        l_true = vmap(lambda w: loss_of(w, xs, ys))(snaps.float())
        l_plane = vmap(lambda w: loss_of(w, xs, ys))(
            cf + coords[:, :1].float() * df + coords[:, 1:].float() * ef)
        ha, hb = (max(1.25 * coords[:, c].abs().max().item(), 1.0) for c in (0, 1))
        al = th.linspace(-ha, ha, 51, dtype=th.float64).float()
        be = th.linspace(-hb, hb, 51, dtype=th.float64).float()
        rows = [vmap(lambda w: loss_of(w, xs, ys))(cf + a * df + be[:, None] * ef) for a in al]
    return th.stack(rows).double().numpy(), l_true, l_plane


t_pipe, (grid_pipe, _, _) = best(peer_pipeline)
rel_pipe = np.max(np.abs(grid_pipe - land.loss) / np.abs(land.loss))
rel = np.max(np.abs(grid - land.loss) / np.abs(land.loss))
print(f"snapshots {run.snapshots['critic'].shape[0]}, critics 2 x {P} parameters, batch {len(y)}")
print(f"rlscape.load_run            {t_load:.3f} s")
print(f"rlscape.landscape (51x51)   {t_land:.3f} s  (the whole call: {', '.join(f'{k} {v:.3f} s' for k, v in land.seconds.items())})")
print(f"torch.func.vmap peer grid   {t_peer:.3f} s  (grid only)")
print(f"torch whole pipeline        {t_pipe:.3f} s  (load, PCA, trajectory, grid; max rel. diff of its grid {rel_pipe:.1e})")
print(f"ratio torch / rlscape       {t_pipe / t_land:.2f}x whole pipeline against the whole call")
print(f"ratio peer / rlscape        {t_peer / t_land:.2f}x the whole call, {t_peer / land.seconds['grid']:.2f}x the grid   max rel. diff of the grids {rel:.1e}")
