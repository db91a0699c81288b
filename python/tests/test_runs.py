"""rlscape.load_run against readers we did not write: the safetensors package, numpy's CSV
reader and the zstandard package, on runs of the current format (/3) and the first (/1); and
the numpy readers of docs/run-format.md, as written there."""

import csv
import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file

import rlscape

REPO = Path(__file__).resolve().parents[2]
V1 = REPO / "tests" / "fixtures" / "runs-v1"


def rlscape_bin():
    b = Path(os.environ.get("RLSCAPE_BIN", REPO / "target" / "release" / "rlscape"))
    assert b.is_file(), f"{b}: build the binary first (cargo build --release)"
    return str(b)


@pytest.fixture(scope="module")
def v2_run(tmp_path_factory):
    """A chapter-4 ADHDP run written by `rlscape train` in f32, with a trace."""
    d = tmp_path_factory.mktemp("v2") / "run"
    subprocess.run(
        [rlscape_bin(), "train", str(REPO / "configs" / "ch4-adhdp-basic.toml"), "--out", str(d),
         "--set", "adhdp.episodes=4", "--set", "plant.max_steps=120", "--set", "adhdp.critic_hidden=[16]",
         "--set", "adhdp.actor_hidden=[16]", "--set", 'adhdp.dtype="f32"', "--set", "record.reference_episodes=[2]",
         "--set", "record.trace_every=40", "--set", "record.state_every=10", "--no-figures"],
        check=True, capture_output=True,
    )
    return d


def doc_block(word):
    """The ```python block of docs/run-format.md that mentions ``word``."""
    doc = (REPO / "docs" / "run-format.md").read_text()
    return next(b for b in re.findall(r"```python\n(.*?)```", doc, re.S) if word in b)


def zst_columns(d, n):
    """The per-step log of the run in ``d`` by the format doc's own numpy reader (zstandard)."""
    ns = {"run": json.loads((d / "run.json").read_text())}
    exec(doc_block("zstandard").replace("RUN/", f"{d}/"), ns)
    cols = ns["steps"]
    names = list(cols)
    assert names[:6] == ["step", "episode", "td_error", "critic_loss", "actor_signal", "cost"]
    assert all(len(v) == n for v in cols.values())
    cols["u"] = np.stack([cols[k] for k in names[6:]], axis=1)
    return cols


def csv_columns(path, n, named):
    """The first ``named`` columns by their header names, the rest as one [n, k] array "u" (a
    /1 SAC run's steps.csv header names 2m action columns, its rows hold m)."""
    with open(path) as f:
        rows = list(csv.reader(f))
    header, body = rows[0], np.array([[float(x) for x in r] for r in rows[1 : 1 + n]])
    body = body.reshape(len(rows[1 : 1 + n]), -1)
    cols = {h: body[:, i] for i, h in enumerate(header[:named])}
    cols["u"] = body[:, named:]
    return cols


@pytest.mark.parametrize("which", ["v1/adhdp-ch2", "v1/adhdp-ch4", "v1/sac-ch3", "v2"])
def test_load_run_gives_what_the_files_hold(which, v2_run):
    d = v2_run if which == "v2" else V1 / which.split("/")[1]
    run = rlscape.load_run(d)
    m = json.loads((d / "run.json").read_text())
    n = m["snapshots"]
    st = load_file(str(d / "snapshots.safetensors"))
    assert set(run.snapshots) | {"step", "episode"} == set(st)
    for k, v in run.snapshots.items():
        assert v.dtype == st[k].dtype and np.array_equal(v, st[k][:n]), k
    assert np.array_equal(run.step, st["step"][:n]) and np.array_equal(run.episode, st["episode"][:n])
    for label in m["references"]:
        ref = load_file(str(d / "reference" / f"{label}.safetensors"))
        assert set(run.references[label]) == set(ref)
        for k in ref:
            assert np.array_equal(run.references[label][k], ref[k]), (label, k)
    if which == "v2":
        cols = zst_columns(d, m["steps_logged"])
    else:
        cols = csv_columns(d / "steps.csv", m["steps_logged"], 6)
    assert np.array_equal(run.steps["step"], cols["step"].astype(np.int64))
    for k in ("td_error", "critic_loss", "actor_signal", "cost"):
        assert np.array_equal(run.steps[k], cols[k], equal_nan=True), k
    assert np.array_equal(run.steps["action"], cols["u"])
    ep = csv_columns(d / "episodes.csv", m["episodes_logged"], 5)
    assert np.array_equal(run.episodes["return"], ep["return"])
    if (d / "trace.safetensors").exists():
        tr = load_file(str(d / "trace.safetensors"))
        assert all(np.array_equal(run.trace[k], tr[k]) for k in tr)
    # the analysis section: written by the trainer (/3) or derived from the /1 algorithm
    a = run.analysis
    assert a["networks"]["critic"]["layers"][0] == a["state_dim"] + len(a["action"]["low"])
    assert run.manifest["format"] == ("rlscape-run/3" if which == "v2" else "rlscape-run/1")
    if which == "v2":
        assert run.snapshots["critic"].dtype == np.float32 and a["dtype"] == "f32"
        assert run.role("actor") is run.snapshots["actor"]


def test_the_numpy_reader_of_the_format_doc_runs_as_written(v2_run):
    code = doc_block("load_file")
    assert len(code.strip().splitlines()) == 5
    ns = {}
    exec(code.replace("RUN/", f"{v2_run}/"), ns)
    run = rlscape.load_run(v2_run)
    assert set(ns["snaps"]) == set(run.snapshots) | {"step", "episode"}
    assert all(np.array_equal(ns["snaps"][k], v) for k, v in run.snapshots.items())


def test_a_snapshot_file_ahead_of_the_manifest_is_read_to_the_manifest(tmp_path, v2_run):
    d = tmp_path / "run"
    subprocess.run(["cp", "-r", str(v2_run), str(d)], check=True)
    m = json.loads((d / "run.json").read_text())
    m["snapshots"] -= 2
    (d / "run.json").write_text(json.dumps(m))
    run = rlscape.load_run(d)
    assert run.snapshots["critic"].shape[0] == m["snapshots"] == len(run.step)


def test_what_is_not_a_run_is_one_value_error_naming_the_file(tmp_path, v2_run):
    with pytest.raises(ValueError, match=r"nope/run.json: missing"):
        rlscape.load_run(tmp_path / "nope")
    d = tmp_path / "cut"
    subprocess.run(["cp", "-r", str(v2_run), str(d)], check=True)
    p = d / "snapshots.safetensors"
    p.write_bytes(p.read_bytes()[:1000])
    with pytest.raises(ValueError, match=r"snapshots.safetensors: truncated or corrupt"):
        rlscape.load_run(d)
    with pytest.raises(ValueError, match=r"snapshots.safetensors: truncated or corrupt"):
        rlscape.landscape(d, grid=5)
    with pytest.raises(ValueError, match=r'net = "value"'):
        rlscape.landscape(v2_run, net="value")


def test_reading_and_analysing_need_only_numpy(tmp_path):
    """torch, SB3 and gymnasium are optional: with them unimportable, load_run, landscape and
    views still work."""
    code = f"""
import sys
for m in ("torch", "stable_baselines3", "gymnasium"):
    sys.modules[m] = None  # import fails
import rlscape
run = rlscape.load_run({str(V1 / 'sac-ch3')!r})
land = rlscape.landscape({str(V1 / 'sac-ch3')!r}, grid=5, out={str(tmp_path / 'land')!r})
v = rlscape.views({str(V1 / 'adhdp-ch4')!r})
print(run.snapshots["critic"].shape, land.loss.shape, v["performance"]["outcome"])
try:
    import rlscape.sb3
except ImportError as e:
    print("sb3:", e)
"""
    p = subprocess.run([os.sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "(7, 169) (5, 5) not-settled" in p.stdout, p.stdout
    assert "rlscape.sb3 needs torch and stable-baselines3" in p.stdout, p.stdout


def test_a_grid_that_cannot_fit_is_refused_up_front(v2_run, tmp_path):
    """The command line's bound holds in Python: refused before any work (a grid of 10¹⁰ points
    would otherwise run for hours), nothing written."""
    with pytest.raises(ValueError, match=r"^--grid 100000: .* use at most --grid \d+$"):
        rlscape.landscape(v2_run, out=tmp_path / "land", grid=100000)
    assert not (tmp_path / "land").exists()
