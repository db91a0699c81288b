"""Issue 33, part 2: in a notebook every result shows itself (``_repr_html_``: a line and a small
table of its key numbers, escaped) and draws itself (``.figure()``, a plotly figure). Each result
here is computed from a real run, and its figure must hold the result's own arrays, exactly: a
plane's contour is α across and β up (``z`` = the grid transposed, as rlscape's PNGs draw it),
the trajectory on it starts green and ends red. Without plotly, ``.figure()`` says how to get it
and everything else works."""

import dataclasses
import html
import os
import subprocess
import sys

import numpy as np
import pytest

import rlscape
from rlscape.analyses import _g
from rlscape.figures import END, MISSING, START
from test_analyses_py import cartpole, spacecraft  # noqa: F401  (the runs, module fixtures)

go = pytest.importorskip("plotly.graph_objects")


def eq(a, b):
    np.testing.assert_array_equal(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))


def trace(fig, name):
    found = [t for t in fig.data if t.name == name]
    assert len(found) == 1, (name, [t.name for t in fig.data])
    return found[0]


@pytest.fixture(scope="module")
def land(cartpole):  # noqa: F811
    return rlscape.landscape(cartpole, grid=7)


@pytest.fixture(scope="module")
def hess(cartpole):  # noqa: F811
    return rlscape.hessian(cartpole, top=5, bottom=3, trace_samples=5, density_vectors=1, density_steps=12)


@pytest.fixture(scope="module")
def geom(cartpole):  # noqa: F811
    return rlscape.geometry(cartpole, hessian_every=2)


@pytest.fixture(scope="module")
def stab(spacecraft):  # noqa: F811
    return rlscape.stability(spacecraft)


@pytest.fixture(scope="module")
def rob(spacecraft):  # noqa: F811
    return rlscape.robustness(spacecraft, plants=3, sizes=(0, 10), horizon=200, seed=1)


def check_plane(fig, z, alpha, beta, trajectory, run):
    c = fig.data[0]
    assert c.type == "contour"
    eq(c.x, alpha)
    eq(c.y, beta)
    eq(c.z, np.asarray(z).T)
    # the grid is not symmetric, so the transpose is seen
    assert not np.array_equal(np.asarray(z), np.asarray(z).T)
    t = trace(fig, "trajectory")
    eq(t.x, trajectory[:, 0])
    eq(t.y, trajectory[:, 1])
    s, e = trace(fig, "start"), trace(fig, "end")
    eq(s.x, trajectory[:1, 0]), eq(s.y, trajectory[:1, 1])
    eq(e.x, trajectory[-1:, 0]), eq(e.y, trajectory[-1:, 1])
    assert s.marker.color == START and e.marker.color == END
    assert "α" in fig.layout.xaxis.title.text and "β" in fig.layout.yaxis.title.text
    assert os.fspath(run) in fig.layout.title.text


def test_landscape_shows_and_draws_its_grid(land, cartpole):  # noqa: F811
    assert land.run == os.fspath(cartpole)
    assert len(land.trajectory) >= 2
    fig = land.figure()
    assert isinstance(fig, go.Figure)
    check_plane(fig, land.loss, land.alpha, land.beta, land.trajectory, cartpole)
    assert "Critic loss" in fig.layout.title.text and "PCA" in fig.layout.title.text
    h = land._repr_html_()
    assert "7×7" in h and _g(land.loss_at_reference) in h
    assert _g(land.indices["sharpness"]) in h and _g(np.nanmin(land.loss)) in h
    assert html.escape(os.fspath(cartpole)) in h


def test_gym_surface_shows_and_draws_its_returns(tmp_path):
    gym = pytest.importorskip("gymnasium")
    from stable_baselines3 import TD3
    from rlscape.sb3 import RlscapeCallback

    model = TD3("MlpPolicy", "Pendulum-v1", seed=0, device="cpu", learning_starts=50, policy_kwargs=dict(net_arch=[8]))
    model.learn(150, callback=RlscapeCallback(tmp_path / "run", snapshot_every=50))
    s = rlscape.surface(tmp_path / "run", env=lambda: gym.make("Pendulum-v1"), grid=5, episodes=1,
                        horizon=30, n_envs=5)
    assert s.run == os.fspath(tmp_path / "run")
    fig = s.figure()
    check_plane(fig, s.mean_return, s.alpha, s.beta, np.asarray(s.trajectory), tmp_path / "run")
    assert "return" in fig.data[0].colorbar.title.text
    h = s._repr_html_()
    assert "5×5 points × 1 episodes" in h and _g(s.mean_return[2, 2]) in h
    assert f"{s.env_steps}" in h


def test_hessian_draws_its_spectrum(hess):
    fig = hess.figure()
    p = hess.json["free_parameters"]
    top, bottom = trace(fig, "top"), trace(fig, "bottom")
    eq(top.x, np.arange(1, 6))
    eq(top.y, hess.top)
    # the smallest eigenvalue is rank P of the P free parameters, the next rank P − 1, ...
    eq(bottom.x, [p, p - 1, p - 2])
    eq(bottom.y, hess.bottom)
    assert hess.method == "exact"
    eq(trace(fig, "spectrum").y, hess.spectrum)
    assert len(hess.spectrum) == p
    d = trace(fig, "density")
    eq(d.x, hess.density_lambda)
    eq(d.y, hess.density)
    assert "eigenvalue" in fig.layout.yaxis.title.text and "rank" in fig.layout.xaxis.title.text
    assert hess.run in fig.layout.title.text
    h = hess._repr_html_()
    assert ", ".join(_g(v) for v in hess.top[:3]) in h and _g(hess.trace) in h and str(p) in h


def test_geometry_draws_every_snapshot(geom):
    fig = geom.figure()
    for r, what in enumerate(("dormant", "srank", "drift")):
        for k, net in enumerate(("critic", "actor")):
            t = fig.data[2 * r + k]
            assert t.name == net
            eq(t.x, geom.steps)
            eq(t.y, getattr(geom, f"{net}_{what}"))
    lam = trace(fig, "critic λmax")
    eq(lam.y, geom.curvature[:, 0])
    assert np.isnan(geom.curvature[:, 0]).any() and np.isfinite(geom.curvature[:, 0]).any()
    assert fig.layout.yaxis.title.text == "dormant share"
    assert fig.layout.xaxis4.title.text == "training step"
    h = geom._repr_html_()
    assert f"drift {geom.critic_drift[-1]:.3f}" in h and f"srank {geom.actor_srank[-1]}" in h


def test_stability_draws_the_spectral_radius(stab):
    fig = stab.figure()
    r = trace(fig, "spectral radius")
    eq(r.x, stab.steps)
    eq(r.y, stab.spectral_radius)
    eq(trace(fig, "J̃_H").y, stab.j_tilde_h)
    # the boundary of stability
    assert [(s.y0, s.y1) for s in fig.layout.shapes] == [(1.0, 1.0)]
    assert "spectral radius" in fig.layout.yaxis.title.text
    h = stab._repr_html_()
    assert _g(stab.spectral_radius[-1]) in h and _g(stab.j_tilde_h[-1]) in h


def test_robustness_draws_every_plant(rob):
    fig = rob.figure()
    p = trace(fig, "plant")
    eq(p.x, [0, 0, 0, 10, 10, 10])
    eq(p.y, rob.j_tilde_h.ravel())
    m = trace(fig, "median")
    eq(m.x, rob.sizes)
    eq(m.y, rob.j_tilde_h_median)
    eq(trace(fig, "stabilised").y, 100 * rob.success_rate)
    assert "%" in fig.layout.xaxis.title.text and fig.layout.yaxis.title.text == "J̃_H"
    h = rob._repr_html_()
    assert all(f"J̃_H median {v:.4f}" in h for v in rob.j_tilde_h_median)


def test_run_draws_its_learning_curve(cartpole):  # noqa: F811
    run = rlscape.load_run(cartpole)
    fig = run.figure()
    t = trace(fig, "return")
    assert len(run.episodes["return"]) == 5
    eq(t.x, run.episodes["episode"])
    eq(t.y, run.episodes["return"])
    failed = run.episodes["failed"].astype(bool)
    if failed.any():
        eq(trace(fig, "failed (terminated)").x, run.episodes["episode"][failed])
    assert fig.layout.xaxis.title.text == "episode" and "return" in fig.layout.yaxis.title.text
    assert "adhdp" in fig.layout.title.text and run.dir in fig.layout.title.text
    h = run._repr_html_()
    assert "adhdp" in h and "complete" in h and f"{len(run.step)} (steps" in h
    assert _g(run.episodes["return"][-1]) in h


def test_repr_escapes_what_it_shows(land, cartpole):  # noqa: F811
    odd = "<script>&"
    h = dataclasses.replace(land, run=odd)._repr_html_()
    assert odd not in h and html.escape(odd) in h
    run = rlscape.load_run(cartpole)
    h = dataclasses.replace(run, dir=odd)._repr_html_()
    assert odd not in h and html.escape(odd) in h


def test_without_plotly_figure_says_how_to_get_it(land, hess, geom, stab, rob, cartpole, monkeypatch):  # noqa: F811
    for m in ("plotly", "plotly.graph_objects", "plotly.subplots"):
        monkeypatch.setitem(sys.modules, m, None)
    run = rlscape.load_run(cartpole)
    for r in (land, hess, geom, stab, rob, run):
        with pytest.raises(ImportError, match=r"pip install plotly"):
            r.figure()
        assert r._repr_html_().startswith("<b>")


def test_the_package_needs_no_plotly(cartpole):  # noqa: F811
    """A fresh interpreter where plotly cannot be imported: rlscape imports, its results show,
    and .figure() raises the ImportError that says what to install."""
    code = (
        "import sys; sys.modules['plotly'] = None\n"
        "import rlscape\n"
        f"l = rlscape.landscape({os.fspath(cartpole)!r}, grid=5)\n"
        "assert l._repr_html_()\n"
        "try:\n    l.figure()\nexcept ImportError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True,
                         env=os.environ.copy())
    assert out.stdout.strip() == MISSING
