"""The built wheel, as a pip user gets it: installed alone into a fresh virtualenv (no site
packages, no cargo on the PATH), its `rlscape` command and the README's Python lines run from
there, importing the installed package, never this checkout.

scripts/test.sh builds the wheel once, installs it into the test virtualenv and names it in
RLSCAPE_WHEEL; without it these tests skip (a developer running pytest by hand), unless
RLSCAPE_REQUIRE_WHEEL=1 (CI sets it), when they fail. The wheel's one requirement, numpy, comes
from PyPI. The README's lines also record an SB3 run, which needs torch, Stable-Baselines3 and
gymnasium (gigabytes with torch's CUDA libraries): those are taken, read-only, from the
interpreter running pytest, by a .pth file added after the wheel is installed, so that Python
finds them after the fresh environment's own packages (docs/decisions.md, "The wheel").
"""

import importlib.util
import os
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_readme import check_readme_outputs, readme_python

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    """(the fresh virtualenv, the environment its commands run with): the wheel installed."""
    wheel = os.environ.get("RLSCAPE_WHEEL")
    if not wheel:
        why = (
            "RLSCAPE_WHEEL is unset: scripts/test.sh builds the wheel and names it there "
            "(or set it to one that `maturin build --release` in python/ made)"
        )
        if os.environ.get("RLSCAPE_REQUIRE_WHEEL") == "1":
            pytest.fail(f"RLSCAPE_REQUIRE_WHEEL=1 but {why}")
        pytest.skip(why)
    wheel = Path(wheel)
    assert wheel.is_file(), f"RLSCAPE_WHEEL={wheel}: no such file"
    # one file for every CPython from 3.9 and every x86-64 Linux from glibc 2.17
    assert wheel.name.endswith("-cp39-abi3-manylinux2014_x86_64.manylinux_2_17_x86_64.whl"), wheel
    root = tmp_path_factory.mktemp("wheel")
    env_dir = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True)
    bin_dir = env_dir / "bin"
    # the commands see the fresh environment and the system's tools, not ~/.cargo/bin
    path = f"{bin_dir}:/usr/bin:/bin"
    assert shutil.which("cargo", path=path) is None, path
    keep = ("HOME", "LANG", "LC_ALL", "TMPDIR", "TERM", "SSL_CERT_FILE")
    env = {k: v for k, v in os.environ.items() if k in keep or k.startswith("PIP_")}
    env["PATH"] = path
    p = subprocess.run(
        [str(bin_dir / "python"), "-m", "pip", "install", "-q", str(wheel)],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    env = {k: v for k, v in env.items() if not k.startswith("PIP_")}
    return env_dir, env


def run(venv, args, cwd, **kw):
    env_dir, env = venv
    return subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True, **kw)


def test_the_rlscape_command_comes_with_the_wheel(venv, tmp_path):
    env_dir, env = venv
    exe = shutil.which("rlscape", path=env["PATH"])
    assert exe is not None and Path(exe).parent == env_dir / "bin", exe
    p = run(venv, ["rlscape", "--help"], tmp_path)
    assert p.returncode == 0, p.stderr
    for c in ["train", "landscape", "report", "sweep", "reproduce"]:
        assert f"\n  {c} " in p.stdout, p.stdout
    p = run(venv, ["rlscape", "--version"], tmp_path)
    assert p.returncode == 0 and p.stdout.strip() == "rlscape 0.1.0", p.stdout + p.stderr
    # bad input: one line, exit 2, nothing written, as from the binary
    p = run(venv, ["rlscape", "train", "--no-such-flag"], tmp_path)
    assert p.returncode == 2, p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and p.stderr.startswith("error:"), p.stderr
    assert "--no-such-flag" in p.stderr and "; usage: rlscape train" in p.stderr, p.stderr
    p = run(venv, ["rlscape", "landscape", str(tmp_path / "none"), "--out", "x"], tmp_path)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert list(tmp_path.iterdir()) == []
    # python -m rlscape is the same command
    p = run(venv, [str(env_dir / "bin" / "python"), "-m", "rlscape", "--version"], tmp_path)
    assert p.returncode == 0 and p.stdout.strip() == "rlscape 0.1.0", p.stdout + p.stderr


def test_the_slurm_scripts_run_the_console_script(venv, tmp_path):
    """Under the console script this process's executable is Python: the scripts that `sweep
    --slurm` writes must run the `rlscape` command instead (RLSCAPE_EXE)."""
    env_dir, _ = venv
    plan = REPO / "plans" / "cartpole-seeds.toml"
    for how in (["rlscape"], [str(env_dir / "bin" / "python"), "-m", "rlscape"]):
        out = tmp_path / f"s{len(how)}"
        args = [*how, "sweep", str(plan), "--out", str(out), "--slurm", "--tasks", "2"]
        p = run(venv, args, tmp_path)
        assert p.returncode == 0, p.stderr
        script = (out / "sweep.sbatch").read_text()
        exe = (env_dir / "bin" / "rlscape").resolve()
        assert f"exec '{exe}' sweep '{plan}'" in script, script
        assert f"exec '{exe}' sweep merge" in (out / "merge.sbatch").read_text()


def test_ctrl_c_under_the_console_script_leaves_an_interrupted_run(venv, tmp_path):
    """Ctrl-C as for the binary: training stops at the episode's end, exit 130, and the run is
    marked interrupted and analysable."""
    env_dir, env = venv
    out = tmp_path / "run"
    cfg = REPO / "configs" / "ch3-sac-spacecraft.toml"
    p = subprocess.Popen(
        ["rlscape", "train", str(cfg), "--out", str(out)],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        # the first episodes are under way once the run's manifest is there
        deadline = time.monotonic() + 60
        while not (out / "run.json").exists() and p.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.0)
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=120)
    finally:
        p.kill()
    assert p.returncode == 130, stdout + stderr
    assert "interrupted" in stderr, stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    args = ["rlscape", "landscape", str(out), "--out", "l", "--directions", "random"]
    land = run(venv, args, tmp_path)
    assert land.returncode == 0, land.stderr


def test_the_readme_python_lines_run_from_the_wheel(venv, tmp_path):
    env_dir, _ = venv
    # the recorders' packages, from the interpreter running pytest (see the module's docstring)
    dirs = []
    for m in ["torch", "stable_baselines3", "gymnasium"]:
        spec = importlib.util.find_spec(m)
        if spec is None:
            pytest.skip(f"{m} is not installed here: the README's lines record an SB3 run")
        d = str(Path(spec.origin).parents[1])
        if d not in dirs:
            dirs.append(d)
    (site,) = (env_dir / "lib").glob("python3*/site-packages")
    (site / "zz_recorders.pth").write_text("".join(f"{d}\n" for d in dirs))
    where = "import rlscape, rlscape._rlscape as m; print(rlscape.__file__); print(m.__file__)"
    p = run(venv, [str(env_dir / "bin" / "python"), "-c", where], tmp_path)
    assert p.returncode == 0, p.stderr
    for f in p.stdout.split():
        assert Path(f).is_relative_to(site / "rlscape"), p.stdout
    p = run(venv, [str(env_dir / "bin" / "python"), "-c", readme_python()], tmp_path)
    check_readme_outputs(p, tmp_path)
