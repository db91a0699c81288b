"""`rlscape geometry` against numpy alone: the srank of the penultimate features (numpy's SVD),
the τ-dormant ratio and the layer norms and drift, recomputed from the run's own files for
every snapshot of a chapter-4 run."""

import csv
import json
import subprocess

import numpy as np
from safetensors.numpy import load_file

from test_runs import REPO, rlscape_bin


def forward(w, layers, x):
    """A tanh MLP in PyTorch's layout (per layer W [out, in] then b [out]); the hidden
    activations, last layer excluded."""
    hidden, at = [], 0
    for i, (n_in, n_out) in enumerate(zip(layers[:-1], layers[1:])):
        W = w[at:at + n_in * n_out].reshape(n_out, n_in)
        b = w[at + n_in * n_out:at + n_in * n_out + n_out]
        at += n_in * n_out + n_out
        x = x @ W.T + b
        if i < len(layers) - 2:
            x = np.tanh(x)
            hidden.append(x)
    return hidden


def test_geometry_against_numpy(tmp_path):
    run, out = tmp_path / "run", tmp_path / "geo"
    sh = lambda *a: subprocess.run([rlscape_bin(), *a], check=True, capture_output=True)
    sh("train", str(REPO / "configs" / "ch4-adhdp-basic.toml"), "--out", str(run),
       "--set", "adhdp.episodes=3", "--set", "record.reference_episodes=[2]", "--no-figures")
    sh("geometry", str(run), "--out", str(out))
    m = json.loads((run / "run.json").read_text())
    nets = m["analysis"]["networks"]
    assert nets["critic"]["hidden_activation"] == "tanh"
    snaps = load_file(str(run / "snapshots.safetensors"))
    ref = load_file(str(run / "reference" / "final.safetensors"))
    rows = list(csv.DictReader(open(out / "geometry.csv")))
    assert len(rows) == m["snapshots"]
    sa = np.concatenate([ref["states"], ref["actions"]], axis=1)
    for name, x in (("critic", sa), ("actor", ref["states"])):
        layers = nets[name]["layers"]
        w = snaps[name]
        for k, row in enumerate(rows):
            h = forward(w[k], layers, x)
            # srank_δ of the penultimate features, δ = 0.01
            s = np.linalg.svd(h[-1], compute_uv=False)
            c = np.cumsum(s) / s.sum()
            assert int(row[f"{name}_srank"]) == int(np.argmax(c >= 0.99) + 1), (name, k)
            # τ-dormant share, τ = 0.025
            dormant = sum(int(np.sum(np.abs(a).mean(0) / np.abs(a).mean() <= 0.025)) for a in h)
            total = sum(a.shape[1] for a in h)
            assert abs(float(row[f"{name}_dormant"]) - dormant / total) < 1e-15
            drift = np.linalg.norm(w[k] - w[0]) / np.linalg.norm(w[0])
            assert abs(float(row[f"{name}_drift"]) - drift) <= 1e-12 * max(drift, 1.0)
            W1 = w[k][: layers[0] * layers[1]]
            assert abs(float(row[f"{name}_norm_1"]) - np.linalg.norm(W1)) <= 1e-12 * np.linalg.norm(W1)
