"""`rlscape hessian`'s top-k eigenvalues of the critic match loss against a published PyTorch
tool: hessian-eigenthings' Lanczos (exact double-backward HVPs, full reorthogonalisation,
float64) driven by benches/peers/torch_hessian.py on the same run. The run is a short
chapter-3 SAC on the spacecraft with an SB3-sized 10-256-256-1 ReLU critic (68 865 parameters;
the run's analysis section matches the one critic `critic`)."""

import json
import subprocess
import sys

import pytest

from test_runs import REPO, rlscape_bin


def test_hessian_top_against_eigenthings(tmp_path):
    pytest.importorskip("hessian_eigenthings")
    sys.path.insert(0, str(REPO / "benches" / "peers"))
    import torch_hessian

    run, out = tmp_path / "run", tmp_path / "hessian"
    sh = lambda *a: subprocess.run([rlscape_bin(), *a], check=True, capture_output=True)
    sh("train", str(REPO / "configs" / "ch3-sac-spacecraft.toml"), "--out", str(run),
       "--set", "sac.total_steps=3000", "--set", "sac.snapshot_every=1000",
       "--set", "sac.reference_steps=[]", "--no-figures")
    critic = json.loads((run / "run.json").read_text())["analysis"]["networks"]["critic"]
    assert critic["layers"][1:3] == [256, 256], critic
    sh("hessian", str(run), "--out", str(out), "--top", "10")
    got = json.loads((out / "hessian.json").read_text())

    pb = torch_hessian.Problem(run)  # the final reference at the last snapshot, float64
    want = torch_hessian.eigenthings_top(pb, 10)
    assert want["converged"], want["runs"]
    # the peer counts free parameters (these critics have biases, so every slot is free)
    free = got["free_parameters"]
    assert free == pb.parameters, (got["parameters"], free, pb.parameters)
    top = got["top"]
    assert len(top) == 10 and top == sorted(top, reverse=True), top
    for i, (g, w) in enumerate(zip(top, want["top"])):
        assert abs(g - w) <= 1e-4 * abs(w), (i, g, w)
    # the whole Hessian of 68 865 parameters is refused, naming the switch, and nothing written
    bad = tmp_path / "exact"
    p = subprocess.run([rlscape_bin(), "hessian", str(run), "--out", str(bad), "--method", "exact"],
                       capture_output=True, text=True)
    err = p.stderr.strip()
    assert p.returncode != 0 and len(err.splitlines()) == 1 and "--method" in err, err
    assert not bad.exists()
