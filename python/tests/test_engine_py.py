"""`rlscape.surface`/`scan` on rlscape's plants, `rlscape.report` and `rlscape.sweep` against
their commands: with the same arguments every file written is the command's, byte for byte
(a sweep's wall-clock seconds aside), and the arrays returned are the files' values."""

import json
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file

import rlscape
from test_analyses_py import same_files, sh, spacecraft  # noqa: F401 (a fixture)
from test_runs import REPO


def test_plant_surface_writes_the_commands_files(spacecraft, tmp_path):  # noqa: F811
    s = rlscape.surface(spacecraft, grid=5, episodes=2, spread=0.1, seed=4, out=tmp_path / "py")
    sh("surface", spacecraft, "--out", tmp_path / "cli", "--grid", "5", "--episodes", "2", "--spread", "0.1",
       "--seed", "4")
    names = same_files(tmp_path / "py", tmp_path / "cli")
    assert Path("surface.json") in names and Path("side_by_side.png") in names
    t = load_file(str(tmp_path / "cli" / "surface.safetensors"))
    j = json.loads((tmp_path / "cli" / "surface.json").read_text())
    assert isinstance(s, rlscape.Surface) and s.json == j
    for k in ("mean_return", "j_tilde_h", "failure_rate", "center", "delta", "eta"):
        np.testing.assert_array_equal(getattr(s, k), t[k], err_msg=k)
    np.testing.assert_array_equal(s.alpha, j["alpha"])
    # a surface that is not flat, so equal files say something
    assert np.ptp(s.j_tilde_h) > 0
    assert "J̃_H at the reference" in s._repr_html_()
    # no out: nothing written, the same numbers
    again = rlscape.surface(spacecraft, grid=5, episodes=2, spread=0.1, seed=4)
    np.testing.assert_array_equal(again.mean_return, s.mean_return)


def test_plant_scan_writes_the_commands_files(spacecraft, tmp_path):  # noqa: F811
    c = rlscape.scan(spacecraft, grid=4, max_step=2.0, episodes=2, out=tmp_path / "py")
    sh("surface", spacecraft, "--out", tmp_path / "cli", "--scan", "gradient", "--grid", "4", "--max-step", "2",
       "--episodes", "2")
    names = same_files(tmp_path / "py", tmp_path / "cli")
    assert Path("scan.png") in names
    t = load_file(str(tmp_path / "cli" / "scan.safetensors"))
    j = json.loads((tmp_path / "cli" / "scan.json").read_text())
    assert isinstance(c, rlscape.Scan) and c.json == j
    np.testing.assert_array_equal(c.mean_return, t["mean_return"])
    np.testing.assert_array_equal(c.steps, [0, 2 / 3, 4 / 3, 2])
    assert c.cliffs == [tuple(x) for x in j["cliffs"]]


def test_bad_surface_arguments_are_the_commands_lines(spacecraft, tmp_path):  # noqa: F811
    with pytest.raises(ValueError, match="spread = -1: give a half-width"):
        rlscape.surface(spacecraft, grid=3, episodes=1, spread=-1.0)
    with pytest.raises(ValueError, match="max_step = 0"):
        rlscape.scan(spacecraft, grid=3, max_step=0.0)
    for f in (rlscape.surface, rlscape.scan):
        with pytest.raises(ValueError, match="precision = 'f64': a plant's episodes"):
            f(spacecraft, grid=3, precision="f64")
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="out = .*file: is a file"):
        rlscape.surface(spacecraft, grid=3, episodes=1, out=tmp_path / "file")


def test_report_writes_the_commands_page(spacecraft, tmp_path):  # noqa: F811
    r = rlscape.report(spacecraft, out=tmp_path / "py", grid=9)
    sh("report", spacecraft, "--out", tmp_path / "cli", "--grid", "9")
    names = same_files(tmp_path / "py", tmp_path / "cli")
    assert names == [Path("plotly.min.js"), Path("report.html")]
    assert Path(r.page) == tmp_path / "py" / "report.html" and r.movies == []
    with pytest.raises(ValueError, match="grid = 2"):
        rlscape.report(spacecraft, out=tmp_path / "bad", grid=2)
    assert not (tmp_path / "bad").exists()


def test_report_of_a_sweep_writes_the_commands_pages(tmp_path):
    """One sweep directory: its page, each run's page and plotly.js in SWEEP_DIR/report by
    default, the same files `rlscape report SWEEP_DIR --out` writes; a run directory still
    needs `out`."""
    plan = tmp_path / "plan.toml"
    plan.write_text(f'configs = ["{REPO / "configs" / "ch2-adhdp-cartpole.toml"}"]\nseeds = [0, 1]\n'
                    'sets = ["adhdp.episodes=6", "record.reference_episodes=[]"]\n[[landscapes]]\ngrid = 5\n')
    sweep = tmp_path / "s"
    sh("sweep", plan, "--out", sweep)
    r = rlscape.report(sweep)
    sh("report", sweep, "--out", tmp_path / "cli")
    names = same_files(sweep / "report", tmp_path / "cli")
    ids = ["ch2-adhdp-cartpole.seed0", "ch2-adhdp-cartpole.seed1"]
    assert names == [Path("plotly.min.js"), *(Path("runs") / f"{i}.html" for i in ids), Path("sweep.html")]
    assert Path(r.page) == sweep / "report" / "sweep.html"
    assert [Path(m) for m in r.movies] == [sweep / "report" / "runs" / f"{i}.html" for i in ids]
    with pytest.raises(ValueError, match="out"):
        rlscape.report(sweep / "runs" / ids[0] / "run")


def without_clock(v):
    """A sweep's JSON without its clock's fields: when it ran and how long it took (the only
    things two sweeps may differ in)."""
    if isinstance(v, dict):
        clock = ("wall_seconds", "env_steps_per_second", "started", "finished")
        return {k: without_clock(x) for k, x in v.items() if k not in clock}
    if isinstance(v, list):
        return [without_clock(x) for x in v]
    return v


def test_sweep_writes_the_commands_files(tmp_path):
    plan = tmp_path / "plan.toml"
    plan.write_text(f"""configs = [{json.dumps(str(REPO / "configs" / "ch2-adhdp-cartpole.toml"))}]
seeds = {{ start = 3, end = 5 }}
sets = ["adhdp.episodes=6", "record.reference_episodes=[]"]
[[factors]]
name = "clr"
levels = ["adhdp.critic_lr=0.3", "adhdp.critic_lr=0.2"]
[[landscapes]]
grid = 5
""")
    w = rlscape.sweep(plan, out=tmp_path / "py", jobs=2)
    sh("sweep", plan, "--out", tmp_path / "cli", "--jobs", "2")
    py, cli = tmp_path / "py", tmp_path / "cli"
    names = sorted(p.relative_to(cli) for p in cli.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(py) for p in py.rglob("*") if p.is_file())
    timed = 0
    for n in names:
        a, b = (py / n).read_bytes(), (cli / n).read_bytes()
        if a != b and n.suffix == ".json":
            # only the clock may differ
            assert without_clock(json.loads(a)) == without_clock(json.loads(b)), n
            timed += 1
        else:
            assert a == b, n
    assert timed > 0 and (cli / "sweep.csv").read_bytes() == (py / "sweep.csv").read_bytes()
    assert w.ids == ["ch2-adhdp-cartpole.clr0.seed3", "ch2-adhdp-cartpole.clr0.seed4",
                     "ch2-adhdp-cartpole.clr1.seed3", "ch2-adhdp-cartpole.clr1.seed4"]
    runs = {r["id"]: r for r in w.json["runs"]} if "runs" in w.json else None
    for k, i in enumerate(w.ids):
        summary = json.loads((py / "runs" / i / "run" / "summary.json").read_text())
        assert w.table["j_tilde_h"][k] == summary["j_tilde_h"], i
        if runs is not None:
            assert runs[i]["j_tilde_h"] == summary["j_tilde_h"]
    assert w.stats == (py / "stats.md").read_text() != ""
    with pytest.raises(ValueError, match="jobs = 0"):
        rlscape.sweep(plan, out=tmp_path / "bad", jobs=0)


CHILD = r"""
import json, signal, sys, rlscape
plan, out = sys.argv[1], sys.argv[2]
print("start", flush=True)
try:
    rlscape.sweep(plan, out=out, jobs=1)
    print("finished")
except KeyboardInterrupt as e:
    print("interrupted:", e)
# the interpreter's own Ctrl-C is still Python's
print("handler", signal.getsignal(signal.SIGINT) is signal.default_int_handler)
import glob, os
runs = sorted(glob.glob(os.path.join(out, "runs", "*", "run", "run.json")))
print("results", len(glob.glob(os.path.join(out, "results", "*.json"))),
      "statuses", [json.load(open(r))["status"] for r in runs])
w = rlscape.sweep(plan, out=out, jobs=1, resume=True)
print("resumed", len(w.ids))
"""


def test_ctrl_c_stops_a_python_sweep_as_it_stops_the_command(tmp_path):
    """KeyboardInterrupt in a sweep: the run in flight is marked interrupted, the sweep writes
    no table, Python keeps its own Ctrl-C, and resume=True finishes the sweep."""
    import signal
    import subprocess
    import sys
    import time

    plan = tmp_path / "plan.toml"
    plan.write_text(f"""configs = [{json.dumps(str(REPO / "configs" / "ch3-sac-spacecraft.toml"))}]
seeds = {{ start = 0, end = 2 }}
sets = ["sac.total_steps=3000", "sac.snapshot_every=1000", "sac.reference_steps=[]"]
""")
    out = tmp_path / "sweep"
    p = subprocess.Popen([sys.executable, "-c", CHILD, str(plan), str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "start"
    # into the first run's training (a run takes seconds here), before it ends
    deadline = time.time() + 60
    while not list(out.glob("runs/*/run/run.json")) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    stdout, stderr = p.communicate(timeout=600)
    lines = stdout.splitlines()
    assert lines[0].startswith("interrupted: interrupted; ") and "resume=True" in lines[0], (stdout, stderr)
    assert lines[1] == "handler True", stdout
    # the run cut off has no result (resume trains it again) and says it was interrupted
    assert lines[2] == "results 0 statuses ['interrupted']", stdout
    assert lines[-1] == "resumed 2", (stdout, stderr)
    assert p.returncode == 0, stderr
