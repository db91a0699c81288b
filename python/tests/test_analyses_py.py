"""`rlscape.hessian`, `geometry`, `stability` and `robustness` against their commands: with
`out=`, every file written is the command's, byte for byte, for the same arguments; the arrays
returned are the JSON's values; a bad argument raises ValueError naming the parameter."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from safetensors.numpy import load_file

import rlscape
from test_runs import REPO, rlscape_bin


def sh(*a):
    return subprocess.run([rlscape_bin(), *map(str, a)], check=True, capture_output=True, text=True)


@pytest.fixture(scope="module")
def cartpole(tmp_path_factory):
    d = tmp_path_factory.mktemp("ch2") / "run"
    # seed 2: seed 0's critic never moves (docs/results-chapter2.md)
    sh("train", REPO / "configs" / "ch2-adhdp-cartpole.toml", "--out", d, "--seed", "2",
       "--set", "adhdp.episodes=5", "--set", "record.reference_episodes=[]", "--no-figures")
    return d


@pytest.fixture(scope="module")
def spacecraft(tmp_path_factory):
    d = tmp_path_factory.mktemp("sc") / "run"
    # a physical inertia: robustness judges perturbations of a rigid body's moments
    sh("train", REPO / "configs" / "ch2-adhdp-spacecraft.toml", "--out", d,
       "--set", "adhdp.episodes=4", "--set", "record.reference_episodes=[]",
       "--set", "plant.inertia=[[1,0,0],[0,0.8,0],[0,0,0.9]]", "--no-figures")
    return d


def same_files(py: Path, cli: Path):
    """Every file under `py` and `cli`, the same names and the same bytes."""
    names = lambda d: sorted(p.relative_to(d) for p in d.rglob("*") if p.is_file())
    assert names(py) == names(cli)
    assert names(py), "nothing written"
    for n in names(py):
        assert (py / n).read_bytes() == (cli / n).read_bytes(), f"{n} differs"
    return names(py)


def test_hessian_writes_the_commands_files(cartpole, tmp_path):
    h = rlscape.hessian(cartpole, out=tmp_path / "py", top=6, bottom=3, trace_samples=10,
                        density_vectors=2, density_steps=20, seed=3)
    sh("hessian", cartpole, "--out", tmp_path / "cli", "--top", "6", "--bottom", "3",
       "--trace-samples", "10", "--density-vectors", "2", "--density-steps", "20", "--seed", "3")
    names = same_files(tmp_path / "py", tmp_path / "cli")
    assert Path("hessian.json") in names and Path("hessian_top.svg") in names
    j = json.loads((tmp_path / "cli" / "hessian.json").read_text())
    assert h.json == j
    assert h.method == "exact" and len(h.top) == 6 and len(h.bottom) == 3
    np.testing.assert_array_equal(h.top, j["top"])
    np.testing.assert_array_equal(h.bottom, j["bottom"])
    np.testing.assert_array_equal(h.spectrum, j["spectrum"])
    np.testing.assert_array_equal(h.density_lambda, j["density"]["lambda"])
    np.testing.assert_array_equal(h.density, j["density"]["density"])
    assert h.trace == j["trace"]
    assert set(h.seconds) == {"extremes", "trace", "density"}
    assert "λmax" in h._repr_html_()
    # the actor's loss by Lanczos, no file written without `out`
    a = rlscape.hessian(cartpole, net="actor", method="lanczos", top=2, bottom=1,
                        trace_samples=5, density_vectors=1, density_steps=10)
    assert a.json["net"] == "actor" and a.method == "lanczos" and a.spectrum is None
    assert a.out is None


def test_geometry_writes_the_commands_files(cartpole, tmp_path):
    g = rlscape.geometry(cartpole, out=tmp_path / "py", tau=0.05, hessian_every=2)
    sh("geometry", cartpole, "--out", tmp_path / "cli", "--tau", "0.05", "--hessian-every", "2")
    names = same_files(tmp_path / "py", tmp_path / "cli")
    assert Path("geometry.csv") in names
    j = json.loads((tmp_path / "cli" / "geometry.json").read_text())
    assert g.json == j and j["tau"] == 0.05
    np.testing.assert_array_equal(g.steps, j["snapshot_steps"])
    np.testing.assert_array_equal(g.episodes, j["snapshot_episodes"])
    for net in ("critic", "actor"):
        m = j[net]
        np.testing.assert_array_equal(getattr(g, f"{net}_dormant"), [r["dormant_ratio"] for r in m])
        np.testing.assert_array_equal(getattr(g, f"{net}_srank"), [r["srank"] for r in m])
        np.testing.assert_array_equal(getattr(g, f"{net}_drift"), [r["drift"] for r in m])
        np.testing.assert_array_equal(getattr(g, f"{net}_layer_norms"), [r["layer_norms"] for r in m])
    for k, c in enumerate(j["critic_curvature"]):
        if c is None:
            assert np.isnan(g.curvature[k]).all()
        else:
            np.testing.assert_array_equal(g.curvature[k], [c["top"], c["bottom"], c["ratio"], c["trace"]])
    assert any(c is None for c in j["critic_curvature"]) and any(j["critic_curvature"])
    assert "dormant" in g._repr_html_()


def test_stability_writes_the_commands_files(spacecraft, tmp_path):
    # a landscape's indices are drawn beside the spectral radius
    sh("landscape", spacecraft, "--grid", "7", "--out", tmp_path / "land")
    s = rlscape.stability(spacecraft, out=tmp_path / "py", landscape=[tmp_path / "land"])
    sh("stability", spacecraft, "--out", tmp_path / "cli", "--landscape", tmp_path / "land")
    names = same_files(tmp_path / "py", tmp_path / "cli")
    assert Path("stability.csv") in names
    j = json.loads((tmp_path / "cli" / "stability.json").read_text())
    assert s.json == j
    np.testing.assert_array_equal(s.steps, j["snapshot_steps"])
    for k in ("spectral_radius", "slowest_damping", "slowest_time_constant"):
        want = np.array([np.nan if r[k] is None else r[k] for r in j["snapshots"]], dtype=float)
        np.testing.assert_array_equal(getattr(s, k), want)
    want = np.array([np.nan if v is None else v for v in j["j_tilde_h"]], dtype=float)
    np.testing.assert_array_equal(s.j_tilde_h, want)
    assert "spectral radius" in s._repr_html_()


def test_robustness_writes_the_commands_files(spacecraft, tmp_path):
    r = rlscape.robustness(spacecraft, out=tmp_path / "py", plants=3, sizes=(0, 10),
                           attitude=5.0, horizon=200, seed=1)
    sh("robustness", spacecraft, "--out", tmp_path / "cli", "--plants", "3", "--sizes", "0,10",
       "--attitude", "5", "--horizon", "200", "--seed", "1")
    names = same_files(tmp_path / "py", tmp_path / "cli")
    assert Path("robustness.safetensors") in names
    j = json.loads((tmp_path / "cli" / "robustness.json").read_text())
    t = load_file(str(tmp_path / "cli" / "robustness.safetensors"))
    assert r.json == j and j["plants"] == 3 and j["horizon"] == 200
    np.testing.assert_array_equal(r.sizes, [0, 10])
    np.testing.assert_array_equal(r.j_tilde_h_median, [s["j_tilde_h_median"] for s in j["sizes"]])
    np.testing.assert_array_equal(r.success_rate, [s["success_rate"] for s in j["sizes"]])
    assert r.inertia.shape == (2, 3, 3, 3) and r.j_tilde_h.shape == (2, 3)
    for k in ("inertia", "j_tilde_h", "success"):
        np.testing.assert_array_equal(getattr(r, k), t[k])
    assert "stabilised" in r._repr_html_()


@pytest.mark.parametrize("call, param", [
    (lambda d: rlscape.hessian(d, net="value"), "net"),
    (lambda d: rlscape.hessian(d, method="svd"), "method"),
    (lambda d: rlscape.hessian(d, reference="middle"), "reference"),
    (lambda d: rlscape.hessian(d, snapshot=10**6), "snapshot"),
    (lambda d: rlscape.geometry(d, tau=2.0), "tau"),
    (lambda d: rlscape.geometry(d, delta=0.0), "delta"),
    (lambda d: rlscape.robustness(d, plants=0), "plants"),
    (lambda d: rlscape.robustness(d, horizon=0), "horizon"),
    (lambda d: rlscape.robustness(d, sizes=(150,)), "sizes"),
])
def test_a_bad_argument_raises_value_error_naming_it(spacecraft, call, param):
    with pytest.raises(ValueError) as e:
        call(spacecraft)
    msg = str(e.value)
    assert msg.startswith(f"{param} = ") or f" {param} " in f" {msg} ", msg
    assert "--" not in msg, msg


def test_out_that_is_a_file_raises_value_error(spacecraft, tmp_path):
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(ValueError, match="^out = "):
        rlscape.stability(spacecraft, out=f)


def test_landscape_and_views_write_the_commands_files(spacecraft, tmp_path):
    for net in ("critic", "actor"):
        land = rlscape.landscape(spacecraft, out=tmp_path / f"py-{net}", net=net, grid=7, directions="random",
                                 seed=3)
        sh("landscape", spacecraft, "--out", tmp_path / f"cli-{net}", "--net", net, "--grid", "7",
           "--directions", "random", "--seed", "3")
        names = same_files(tmp_path / f"py-{net}", tmp_path / f"cli-{net}")
        assert Path("landscape.json") in names
        j = json.loads((tmp_path / f"cli-{net}" / "landscape.json").read_text())
        np.testing.assert_array_equal(land.alpha, j["alpha"])
        assert land.json["indices"] == j["indices"]
    v = rlscape.views(spacecraft, out=tmp_path / "py-views", window=50)
    sh("views", spacecraft, "--out", tmp_path / "cli-views", "--window", "50")
    assert Path("views.json") in same_files(tmp_path / "py-views", tmp_path / "cli-views")
    assert v == json.loads((tmp_path / "cli-views" / "views.json").read_text())
