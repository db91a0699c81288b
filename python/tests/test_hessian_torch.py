"""The Hessians rlscape reports (issue 13, part 1) against PyTorch: each loss written in torch
from the run's files, its exact Hessian by torch.autograd.functional.hessian, its spectrum by
torch.linalg.eigh. The chapter-2 cart-pole networks (critic 5-6-1 and actor 4-4-1, no biases)
are small enough for the whole spectrum:
- `geometry`'s curvature columns (Lanczos at every snapshot);
- `hessian`: the whole spectrum and trace of the critic match loss and of the actor loss, and
  Lanczos's extremes;
- `landscape --directions hessian`: its plane is torch's two leading eigenvectors."""

import csv
import json
import subprocess

import numpy as np
import pytest
import torch
from safetensors.numpy import load_file

from test_runs import REPO, rlscape_bin

ACT = {"identity": lambda z: z, "tanh": torch.tanh, "bipolar": lambda z: torch.tanh(z / 2)}


def sh(*a):
    return subprocess.run([rlscape_bin(), *a], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("ch2") / "run"
    # seed 2: seed 0's critic never moves (docs/results-chapter2.md), so its snapshots are one
    sh("train", str(REPO / "configs" / "ch2-adhdp-cartpole.toml"), "--out", str(d), "--seed", "2",
       "--set", "adhdp.episodes=5", "--set", "record.reference_episodes=[]", "--no-figures")
    return d


class Net:
    """A run's NET without biases as a function of its free weights (the run's vectors hold
    the zero bias slots after each layer's weights: `keep` drops them)."""

    def __init__(self, net):
        assert not net["bias"], net
        self.layers, self.scale = net["layers"], net["output_scale"]
        self.hid, self.out = ACT[net["hidden_activation"]], ACT[net["output_activation"]]
        self.shapes = list(zip(self.layers[1:], self.layers[:-1]))
        self.keep, at = [], 0
        for o, n_in in self.shapes:
            self.keep += list(range(at, at + o * n_in))
            at += o * n_in + o

    def __call__(self, wfree, x):
        h, at = x, 0
        for i, (o, n_in) in enumerate(self.shapes):
            W = wfree[at:at + o * n_in].reshape(o, n_in)
            at += o * n_in
            h = h @ W.T
            h = self.hid(h) if i < len(self.shapes) - 1 else self.out(h)
        return self.scale * h


def t64(a):
    return torch.tensor(np.asarray(a), dtype=torch.float64)


def losses(run):
    """(critic match loss, actor loss at critic weights wc, the two Nets, snapshots, manifest)."""
    m = json.loads((run / "run.json").read_text())
    a = m["analysis"]
    critic, actor = Net(a["networks"]["critic"]), Net(a["networks"]["actor"])
    ref = load_file(str(run / "reference" / "final.safetensors"))
    x = t64(np.concatenate([ref["states"], ref["actions"]], axis=1))
    y = t64(ref["td_targets"])
    coef = a["critic_loss"]["coefficient"]
    al = a["actor_loss"]
    assert al["kind"] == "critic-value" and al["critic"] == "critic", al
    # probe states: the trace's when the run has one with states, else the reference batch's
    trace = run / "trace.safetensors"
    probe = load_file(str(trace)).get("states") if trace.exists() else None
    s = t64(ref["states"] if probe is None or len(probe) == 0 else probe)

    def critic_loss(w):
        return coef * ((critic(w, x)[:, 0] - y) ** 2).mean()

    def actor_loss(w, wc):
        return al["sign"] * critic(wc, torch.cat([s, actor(w, s)], dim=1))[:, 0].mean()

    return critic_loss, actor_loss, critic, actor, load_file(str(run / "snapshots.safetensors")), m


def test_geometry_curvature_against_torch(run, tmp_path):
    out = tmp_path / "geo"
    sh("geometry", str(run), "--out", str(out))
    critic_loss, _, critic, _, snaps, _ = losses(run)
    rows = list(csv.DictReader(open(out / "geometry.csv")))
    for k in (0, len(rows) // 2, len(rows) - 1):
        w = t64(snaps["critic"][k][critic.keep])
        ev = torch.linalg.eigvalsh(torch.autograd.functional.hessian(critic_loss, w))
        top, bottom = float(ev[-1]), float(ev[0])
        r = rows[k]
        assert abs(float(r["hessian_top"]) - top) <= 1e-8 * abs(top), (k, r["hessian_top"], top)
        assert abs(float(r["hessian_bottom"]) - bottom) <= 1e-6 * abs(top), (k, r["hessian_bottom"], bottom)


def test_hessian_spectra_and_plane_against_torch(run, tmp_path):
    critic_loss, actor_loss, critic, actor, snaps, m = losses(run)
    h = tmp_path / "h"
    sh("hessian", str(run), "--out", str(h), "--top", "5", "--bottom", "3")
    rep = json.loads((h / "hessian.json").read_text())
    k = rep["snapshot"]
    assert rep["method"] == "exact" and rep["free_parameters"] == len(critic.keep)
    wc = t64(snaps["critic"][k][critic.keep])
    H = torch.autograd.functional.hessian(critic_loss, wc)
    ev, vec = torch.linalg.eigh(H)
    ev = ev.flip(0).numpy()
    scale = abs(ev[0])
    assert np.abs(np.array(rep["spectrum"]) - ev).max() <= 1e-10 * scale
    assert np.abs(np.array(rep["top"]) - ev[:5]).max() <= 1e-10 * scale
    assert np.abs(np.array(rep["bottom"]) - ev[::-1][:3]).max() <= 1e-10 * scale
    assert abs(rep["trace_exact"] - float(torch.trace(H))) <= 1e-10 * scale * len(ev)
    for f in ("hessian_density.png", "hessian_density.svg", "hessian_top.png", "hessian_top.svg"):
        assert (h / f).is_file(), f

    # Lanczos on the same loss
    hl = tmp_path / "hl"
    sh("hessian", str(run), "--out", str(hl), "--method", "lanczos", "--top", "3", "--bottom", "2")
    lz = json.loads((hl / "hessian.json").read_text())
    assert lz["method"] == "lanczos" and lz["converged"]
    assert np.abs(np.array(lz["top"]) - ev[:3]).max() <= 1e-8 * scale
    assert np.abs(np.array(lz["bottom"]) - ev[::-1][:2]).max() <= 1e-8 * scale

    # the landscape's plane: torch's two leading eigenvectors, on the free weights
    land = tmp_path / "land"
    sh("landscape", str(run), "--out", str(land), "--directions", "hessian", "--grid", "5")
    lj = json.loads((land / "landscape.json").read_text())
    assert lj["directions"] == "hessian" and lj["reference_snapshot"] == k
    assert np.abs(np.array(lj["hessian_eigenvalues"]) - ev[:2]).max() <= 1e-8 * scale
    lt = load_file(str(land / "landscape.safetensors"))
    for name, i in (("delta", -1), ("eta", -2)):
        d = lt[name]
        off = np.delete(d, critic.keep)
        assert np.all(off == 0.0), f"{name} moves a bias slot"
        cos = abs(float(np.dot(d[critic.keep], vec[:, i].numpy())))
        assert cos >= 1 - 1e-8, (name, cos)

    # the actor loss at the same snapshot, its critic frozen there
    ha = tmp_path / "ha"
    sh("hessian", str(run), "--out", str(ha), "--net", "actor", "--top", "4", "--bottom", "2")
    ra = json.loads((ha / "hessian.json").read_text())
    assert ra["net"] == "actor" and ra["method"] == "exact" and ra["snapshot"] == k
    wa = t64(snaps["actor"][k][actor.keep])
    Ha = torch.autograd.functional.hessian(lambda w: actor_loss(w, wc), wa)
    eva = torch.linalg.eigvalsh(Ha).flip(0).numpy()
    sa = abs(eva).max()
    assert np.abs(np.array(ra["spectrum"]) - eva).max() <= 1e-10 * sa, (ra["spectrum"][:3], eva[:3])


def test_hessian_bad_input_is_one_line_and_writes_nothing(run, tmp_path):
    free = 36  # the 5-6-1 critic's weights (the 4-4-1 actor has 20)
    for args, field in (
        (["--top", str(free + 1)], "--top"),
        (["--bottom", str(free + 1)], "--bottom"),
        (["--snapshot", "100000"], "--snapshot"),
        (["--top", "0"], "--top"),
        (["--net", "actor", "--top", "21"], "--top"),
    ):
        out = tmp_path / "bad"
        p = subprocess.run([rlscape_bin(), "hessian", str(run), "--out", str(out), *args],
                           capture_output=True, text=True)
        assert p.returncode != 0, args
        err = p.stderr.strip()
        assert len(err.splitlines()) == 1 and field in err, (args, err)
        assert not out.exists(), (args, "wrote output")
