"""A PyTorch peer of rlscape's value landscape: PPO's value loss on a 51×51 plane, torch.func.vmap.

Not a dependency of rlscape: run it from the test virtualenv (scripts/test.sh makes one):

    ~/.cache/rlscape/venv/bin/python benches/peers/value_landscape_vmap.py [RUN] [LANDSCAPE]

RUN is a run directory recorded by rlscape.sb3.RlscapeCallback from SB3's PPO on Pendulum-v1
(default /tmp/rlscape-bench/ppo-pendulum; recorded there once when absent: PPO's defaults, one
environment, 2 rollouts of 2048 steps). The peer reads, with safetensors and json alone:
- the `final` reference batch: the 2048-sample rollout buffer the last update saw (its states
  and returns);
- the critic snapshot that batch names (the first one at its step: the weights that collected
  the rollout), loaded into SB3's default value net, nn.Sequential(Linear(3, 64), Tanh,
  Linear(64, 64), Tanh, Linear(64, 1)) (mlp_extractor.value_net + value_net);
- the plane: with LANDSCAPE (a directory `rlscape landscape` / `rlscape.landscape(out=...)` wrote
  for this run's critic), its landscape.safetensors center, delta, eta and landscape.json alpha,
  beta, so both tools compute the same grid (and the peer prints the largest relative
  difference from rlscape's loss); else two random Gaussian directions (seed 0), each scaled to
  the centre's norm, α, β ∈ [−1, 1].
The loss at each point is run.json's critic loss: coefficient · mean (V(s) − R)² (SB3's
vf_coef · value loss; the clipped form when the run has value_clip). The 2601 points are
batched in chunks of CHUNK (default 16) parameter vectors, each evaluated by
torch.func.functional_call inside torch.func.vmap, float32 as SB3 computes, on the CPU with
torch's threads set to 2. It prints the grid's seconds (best of 3) and the centre loss.
"""

import json
import os
import sys
import time

import numpy as np
import torch as th
from safetensors.numpy import load_file
from torch.func import functional_call, vmap

N = 51
# 16 points a vmap call: the fastest of 1, 8, 16, 32, 256 and 1024 on machine G (BENCHMARKS.md)
CHUNK = int(os.environ.get("CHUNK", "16"))
run_dir = sys.argv[1] if len(sys.argv) > 1 else "/tmp/rlscape-bench/ppo-pendulum"
land_dir = sys.argv[2] if len(sys.argv) > 2 else None
th.set_num_threads(2)

if not os.path.exists(os.path.join(run_dir, "run.json")):
    from stable_baselines3 import PPO

    from rlscape.sb3 import RlscapeCallback

    model = PPO("MlpPolicy", "Pendulum-v1", seed=0, device="cpu")
    model.learn(2 * model.n_steps, callback=RlscapeCallback(run_dir))

manifest = json.load(open(os.path.join(run_dir, "run.json")))
analysis = manifest["analysis"]
loss_spec = analysis["critic_loss"]
if loss_spec.get("of") != "v" or loss_spec.get("targets") != "returns":
    sys.exit(f"{run_dir}: its critic is not a value function V(s) fitted to returns (critic_loss {loss_spec}); record a PPO or A2C run")
layers = analysis["networks"]["critic"]["layers"]
act = {"tanh": th.nn.Tanh, "relu": th.nn.ReLU}[analysis["networks"]["critic"]["hidden_activation"]]
mods = []
for i in range(len(layers) - 1):
    mods.append(th.nn.Linear(layers[i], layers[i + 1]))
    if i < len(layers) - 2:
        mods.append(act())
net = th.nn.Sequential(*mods)
names = [k for k, _ in net.named_parameters()]
shapes = [p.shape for _, p in net.named_parameters()]
P = sum(p.numel() for p in net.parameters())

ref = load_file(os.path.join(run_dir, "reference", "final.safetensors"))
x = th.as_tensor(ref["states"], dtype=th.float32)
R = th.as_tensor(ref["returns"], dtype=th.float32)
v_old = th.as_tensor(ref["old_values"], dtype=th.float32)
n_snap = manifest["snapshots"]
if os.path.exists(os.path.join(run_dir, "snapshots.safetensors")):
    snaps = load_file(os.path.join(run_dir, "snapshots.safetensors"))
    critic = snaps["critic"][:n_snap]
    steps = snaps["step"][:n_snap]
else:  # a run still appending
    critic = np.fromfile(os.path.join(run_dir, "snapshots", "critic.f32"), dtype="<f4")[: n_snap * P].reshape(n_snap, P)
    steps = np.fromfile(os.path.join(run_dir, "snapshots", "step.i64"), dtype="<i8")[:n_snap]
k = int(np.flatnonzero(steps == int(ref["step"][0]))[0])  # the rollout's snapshot

if land_dir is not None:
    lt = load_file(os.path.join(land_dir, "landscape.safetensors"))
    lj = json.load(open(os.path.join(land_dir, "landscape.json")))
    if lt["center"].shape != (P,):
        sys.exit(f"{land_dir}: its center has {lt['center'].shape[0]} parameters; the critic has {P} (give the critic's landscape)")
    center, delta, eta = (th.as_tensor(lt[n], dtype=th.float32) for n in ("center", "delta", "eta"))
    alpha = th.as_tensor(lj["alpha"], dtype=th.float32)
    beta = th.as_tensor(lj["beta"], dtype=th.float32)
    theirs = lt["loss"]
else:
    center = th.as_tensor(critic[k], dtype=th.float32)
    g = th.Generator().manual_seed(0)
    delta, eta = (th.randn(P, generator=g) for _ in range(2))
    delta, eta = (v * (center.norm() / v.norm()) for v in (delta, eta))
    alpha = beta = th.linspace(-1.0, 1.0, N)
    theirs = None
clip = loss_spec.get("value_clip")
coef = float(loss_spec["coefficient"])


def unflat(w):
    out, i = {}, 0
    for n, s in zip(names, shapes):
        m = int(np.prod(s))
        out[n] = w[i:i + m].reshape(s)
        i += m
    return out


def loss_of(w):
    v = functional_call(net, unflat(w), (x,)).reshape(-1)
    if clip is None:
        return coef * ((v - R) ** 2).mean()
    vc = v_old + th.clamp(v - v_old, -clip["range"], clip["range"])
    sq = (vc - R) ** 2
    return coef * (th.maximum((v - R) ** 2, sq) if clip["pessimistic"] else sq).mean()


batched = vmap(loss_of)
ab = th.cartesian_prod(alpha, beta)  # row-major: (alpha[i], beta[j]) at i·Nβ + j


def grid():
    out = []
    with th.no_grad():
        for s in range(0, len(ab), CHUNK):
            c = ab[s:s + CHUNK]
            w = center + c[:, :1] * delta + c[:, 1:] * eta
            out.append(batched(w))
    return th.cat(out).double().numpy().reshape(len(alpha), len(beta))


times = []
for _ in range(3):
    t = time.perf_counter()
    loss = grid()
    times.append(time.perf_counter() - t)
ci, cj = len(alpha) // 2, len(beta) // 2
print(f"run {run_dir}: batch {len(R)}, value net {layers} ({P} parameters), grid {len(alpha)}x{len(beta)}, chunks of {CHUNK}, torch threads {th.get_num_threads()}")
print(f"torch.func.vmap value landscape  {min(times):.3f} s  (best of 3: {', '.join(f'{t:.3f}' for t in times)})")
print(f"centre loss                      {loss[ci, cj]:.9g}")
if theirs is not None:
    rel = np.max(np.abs(loss - theirs) / np.maximum(np.abs(theirs), 1e-30))
    print(f"rlscape's grid                   max rel. diff {rel:.1e}")
