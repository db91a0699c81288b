"""The critic match loss's curvature that `rlscape geometry` reports (issue 13, part 1) against
PyTorch: the loss written in torch from the run's files, its exact Hessian by
torch.autograd.functional.hessian, its eigenvalues by torch.linalg.eigvalsh. The chapter-2
cart-pole critic (5-6-1, no biases: 36 free weights) is small enough for the whole spectrum."""

import csv
import json
import subprocess

import numpy as np
import torch
from safetensors.numpy import load_file

from test_runs import REPO, rlscape_bin


def test_geometry_curvature_against_torch(tmp_path):
    run, out = tmp_path / "run", tmp_path / "geo"
    sh = lambda *a: subprocess.run([rlscape_bin(), *a], check=True, capture_output=True)
    sh("train", str(REPO / "configs" / "ch2-adhdp-cartpole.toml"), "--out", str(run),
       "--set", "adhdp.episodes=5", "--set", "record.reference_episodes=[]", "--no-figures")
    sh("geometry", str(run), "--out", str(out))
    m = json.loads((run / "run.json").read_text())
    a = m["analysis"]
    net = a["networks"]["critic"]
    assert not net["bias"] and net["hidden_activation"] == "tanh", net
    layers, scale = net["layers"], net["output_scale"]
    ref = load_file(str(run / "reference" / "final.safetensors"))
    x = torch.tensor(np.concatenate([ref["states"], ref["actions"]], axis=1), dtype=torch.float64)
    y = torch.tensor(ref["td_targets"], dtype=torch.float64)
    coef = a["critic_loss"]["coefficient"]
    out_act = {"identity": lambda z: z, "tanh": torch.tanh,
               "bipolar": lambda z: torch.tanh(z / 2)}[net["output_activation"]]
    hid = {"tanh": torch.tanh, "bipolar": lambda z: torch.tanh(z / 2)}[net["hidden_activation"]]
    shapes = list(zip(layers[1:], layers[:-1]))

    def loss(wfree):
        h, at = x, 0
        for i, (o, n_in) in enumerate(shapes):
            W = wfree[at:at + o * n_in].reshape(o, n_in)
            at += o * n_in
            h = h @ W.T
            h = hid(h) if i < len(shapes) - 1 else out_act(h)
        q = scale * h[:, 0]
        return coef * ((q - y) ** 2).mean()

    snaps = load_file(str(run / "snapshots.safetensors"))["critic"]
    rows = list(csv.DictReader(open(out / "geometry.csv")))
    # the run's vectors hold the (zero) bias slots after each layer's weights: drop them
    keep = []
    at = 0
    for o, n_in in shapes:
        keep += list(range(at, at + o * n_in))
        at += o * n_in + o
    for k in (0, len(rows) // 2, len(rows) - 1):
        w = torch.tensor(snaps[k][keep], dtype=torch.float64)
        H = torch.autograd.functional.hessian(loss, w)
        ev = torch.linalg.eigvalsh(H)
        top, bottom = float(ev[-1]), float(ev[0])
        r = rows[k]
        assert abs(float(r["hessian_top"]) - top) <= 1e-8 * abs(top), (k, r["hessian_top"], top)
        assert abs(float(r["hessian_bottom"]) - bottom) <= 1e-6 * abs(top), (k, r["hessian_bottom"], bottom)
