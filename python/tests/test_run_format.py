"""Runs written by `rlscape train` against docs/run-format.md, read by an outside reader
(`safetensors.numpy`): every tensor the files hold is one the document names for that file,
with the shape and dtype it gives — an ADHDP run in f64 with a trace, a SAC run in f32."""

import json
import re
import subprocess

import numpy as np
import pytest
from safetensors.numpy import load_file

from test_runs import REPO, rlscape_bin

DOC = (REPO / "docs" / "run-format.md").read_text()


def section(title):
    """The text of the document's section whose heading is `title`."""
    m = re.search(r"^## " + re.escape(title) + r".*?$(.*?)(?=^## |\Z)", DOC, re.M | re.S)
    assert m, title
    return m.group(1)


def names(text):
    return set(re.findall(r"`([a-z_0-9]+)`", text))


def n_params(net):
    # per layer the weight [out, in] and, with biases, the bias [out]
    l = net["layers"]
    return sum(o * i + (o if net["bias"] else 0) for i, o in zip(l[:-1], l[1:]))


@pytest.fixture(scope="module", params=["adhdp-f64", "sac-f32"])
def run(request, tmp_path_factory):
    d = tmp_path_factory.mktemp(request.param) / "run"
    if request.param == "adhdp-f64":
        args = [str(REPO / "configs" / "ch4-adhdp-basic.toml"), "--set", "adhdp.episodes=3",
                "--set", "record.reference_episodes=[2]", "--set", "record.trace_every=50",
                "--set", "record.state_every=10"]
    else:
        args = [str(REPO / "configs" / "ch3-sac-spacecraft.toml"), "--set", "sac.total_steps=600",
                "--set", "sac.hidden=16", "--set", "sac.snapshot_every=200", "--set", "sac.reference_steps=[400]"]
    subprocess.run([rlscape_bin(), "train", *args, "--out", str(d), "--no-figures"], check=True, capture_output=True)
    return d, json.loads((d / "run.json").read_text())


def test_snapshots_are_as_documented(run):
    d, m = run
    a = m["analysis"]
    st = load_file(str(d / "snapshots.safetensors"))
    # one tensor per entry of analysis.snapshots, and step, episode
    assert set(st) == set(a["snapshots"]) | {"step", "episode"}
    assert {"step", "episode"} <= names(section("`snapshots.safetensors`"))
    n = m["snapshots"]
    assert n >= 3 and st["step"].shape == (n,) and st["episode"].shape == (n,)
    assert st["step"].dtype == np.int64 and st["episode"].dtype == np.int64
    want = np.float32 if a["dtype"] == "f32" else np.float64
    for key, role in a["snapshots"].items():
        if role == "log-alpha":
            assert st[key].shape == (n,) and st[key].dtype == np.float64
            continue
        net = a["networks"]["actor" if role.startswith("actor") else "critic"]
        assert st[key].shape == (n, n_params(net)), key
        assert st[key].dtype == want, (key, st[key].dtype)
    assert np.all(np.diff(st["step"]) > 0)


def test_reference_batches_are_as_documented(run):
    d, m = run
    a = m["analysis"]
    doc = names(section("`reference/LABEL.safetensors`"))
    n, k = a["networks"]["actor"]["layers"][0], len(a["action"]["low"])
    assert "final" in m["references"]
    for label in m["references"]:
        b = load_file(str(d / "reference" / f"{label}.safetensors"))
        assert set(b) <= doc, set(b) - doc
        mm = b["states"].shape[0]
        shapes = {"states": (mm, n), "actions": (mm, k), "next_states": (mm, n), "next_actions": (mm, k),
                  "dones": (mm,), "td_targets": (mm,), "next_noise": (mm, k)}
        signal = "rewards" if a["signal"] == "reward" else "costs"
        assert b[signal].shape == (mm,)
        for t, s in shapes.items():
            if t in b:
                assert b[t].shape == s and b[t].dtype == np.float64, t
        assert {"states", "actions", "next_states", "next_actions", "dones", "td_targets", signal} <= set(b)
        # the snapshot that gave the targets: step [1] or episode [1], int64, the other empty
        sizes = sorted((b["step"].size, b["episode"].size))
        assert sizes == [0, 1] and b["step"].dtype == np.int64 and b["episode"].dtype == np.int64
        assert np.all(np.isin(b["dones"], [0.0, 1.0]))


def test_the_trace_is_as_documented(run):
    d, m = run
    if not (d / "trace.safetensors").exists():
        assert m["algorithm"] == "sac"
        return
    t = load_file(str(d / "trace.safetensors"))
    assert set(t) <= names(section("`trace.safetensors` (optional)")), set(t)
    pa = n_params(m["analysis"]["networks"]["actor"])
    kk, s = t["actor_step"].shape[0], t["state_step"].shape[0]
    assert kk >= 3 and s >= 3
    assert t["actor"].shape == (kk, pa) and t["states"].shape[0] == s and t["state_td"].shape == (s,)
    assert t["actor_step"].dtype == np.int64 and t["state_step"].dtype == np.int64
    if "peak_step" in t:
        b = t["peak_step"].shape[0]
        assert t["peak_states"].shape[0] == b and t["peak_td"].shape == (b,)
