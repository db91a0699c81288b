"""`rlscape surface` read by an outside reader (`safetensors.numpy`, numpy's own ranks): the
rank correlation it reports is Spearman's ρ of the grids it writes, its actor-loss grid is the
one `landscape --net actor` writes on the same plane, and the grid's centre scores as the
reference snapshot does."""

import json
import subprocess

import numpy as np
from safetensors.numpy import load_file

from test_runs import REPO, rlscape_bin


def ranks(x):
    # average ranks of ties, as scipy's rankdata
    order = np.argsort(x, kind="mergesort")
    r = np.empty(len(x))
    r[order] = np.arange(1, len(x) + 1)
    for v in np.unique(x):
        tie = x == v
        r[tie] = r[tie].mean()
    return r


def test_surface_grids_against_numpy_and_the_actor_landscape(tmp_path):
    run, surf, land = tmp_path / "run", tmp_path / "surf", tmp_path / "land"
    cfg = str(REPO / "configs" / "ch2-adhdp-spacecraft.toml")
    sh = lambda *a: subprocess.run([rlscape_bin(), *a], check=True, capture_output=True)
    sh("train", cfg, "--out", str(run), "--set", "adhdp.episodes=4",
       "--set", "record.reference_episodes=[2]", "--no-figures")
    sh("surface", str(run), "--out", str(surf), "--grid", "7", "--episodes", "3",
       "--horizon", "150")
    sh("landscape", str(run), "--net", "actor", "--grid", "7", "--out", str(land))
    j = json.loads((surf / "surface.json").read_text())
    t = load_file(str(surf / "surface.safetensors"))
    lt = load_file(str(land / "landscape.safetensors"))
    assert t["mean_return"].shape == (7, 7)
    np.testing.assert_array_equal(t["actor_loss"], lt["loss"])
    np.testing.assert_array_equal(t["center"], lt["center"])
    # Spearman's ρ from numpy alone, over the finite points
    a, r = t["actor_loss"].ravel(), t["mean_return"].ravel()
    ok = np.isfinite(a) & np.isfinite(r)
    rho = np.corrcoef(ranks(a[ok]), ranks(r[ok]))[0, 1]
    c = j["actor_loss_rank_correlation"]
    assert c["points"] == ok.sum()
    assert abs(c["all"] - rho) < 1e-12, (c, rho)
    # the plane's origin is the reference snapshot itself: it scores as that snapshot does
    assert j["alpha"][3] == 0.0 and j["beta"][3] == 0.0
    assert t["mean_return"][3, 3] == j["trajectory_return"][j["reference_snapshot"]]
    assert t["mean_return"][3, 3] == j["return_at_reference"]
    # the failure rate counts episodes: multiples of 1/K
    k = j["episodes"]
    fr = t["failure_rate"] * k
    np.testing.assert_array_equal(fr, np.round(fr))
