"""The README's "Analyse your own SB3 or PyTorch agent" lines, run exactly as written."""

import re
import subprocess
import sys
from pathlib import Path

import rlscape

README = Path(__file__).resolve().parents[2] / "README.md"


def readme_python():
    """The README's Python lines, as written (test_wheel.py runs them from the wheel too)."""
    text = README.read_text()
    section = text.split("## Analyse your own SB3 or PyTorch agent", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) == 10, code
    return code


def check_readme_outputs(p, tmp_path):
    """What the README's lines, run in `tmp_path` as the process `p`, print and write."""
    assert p.returncode == 0, p.stderr
    assert "log_kappa" in p.stdout and "mean_abs" in p.stdout, p.stdout
    for f in ["landscape.json", "landscape.safetensors", "surface.png", "contour.svg"]:
        assert (tmp_path / "runs" / "sac" / "landscape" / f).is_file(), f
    assert (tmp_path / "runs" / "sac" / "views" / "views.json").is_file()


def test_the_readme_lines_run_as_written(tmp_path):
    code = readme_python()
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    check_readme_outputs(p, tmp_path)
    run = rlscape.load_run(tmp_path / "runs" / "sac")
    assert run.manifest["algorithm"] == "sb3:SAC" and run.status == "complete"
