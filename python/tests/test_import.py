"""The package refuses, at import, what the command line refuses before any work: an unknown
RLSCAPE_GEMM (the matrix kernels are chosen once per process)."""

import os
import subprocess
import sys


def _import_with(value):
    env = dict(os.environ, RLSCAPE_GEMM=value)
    return subprocess.run(
        [sys.executable, "-c", "import rlscape"], env=env, capture_output=True, text=True
    )


def test_an_unknown_gemm_choice_fails_the_import_naming_it():
    p = _import_with("fast")
    assert p.returncode != 0
    last = p.stderr.strip().splitlines()[-1]
    assert last.startswith("ValueError") and "RLSCAPE_GEMM=fast" in last, p.stderr


def test_the_default_choice_imports():
    p = _import_with("auto")
    assert p.returncode == 0, p.stderr
