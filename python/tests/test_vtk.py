"""`rlscape landscape --vtk` read back by VTK's own XML readers (the ones ParaView uses): the
surface is the landscape's grid, point for point, and the path is its trajectory with every
snapshot's data."""

import json
import subprocess

import numpy as np
import pytest
import vtk
from safetensors.numpy import load_file
from vtk.util.numpy_support import vtk_to_numpy

from test_runs import REPO, rlscape_bin


@pytest.fixture(scope="module")
def landscape_dir(tmp_path_factory):
    t = tmp_path_factory.mktemp("vtk")
    run, out = t / "run", t / "land"
    subprocess.run(
        [rlscape_bin(), "train", str(REPO / "configs" / "ch2-adhdp-spacecraft.toml"), "--out", str(run),
         "--set", "adhdp.episodes=6", "--set", "record.reference_episodes=[]", "--no-figures"],
        check=True, capture_output=True,
    )
    subprocess.run(
        [rlscape_bin(), "landscape", str(run), "--out", str(out), "--grid", "9", "--vtk"],
        check=True, capture_output=True,
    )
    return out


def test_the_surface_is_the_landscape_grid(landscape_dir):
    r = vtk.vtkXMLStructuredGridReader()
    r.SetFileName(str(landscape_dir / "landscape.vts"))
    r.Update()
    g = r.GetOutput()
    dims = [0, 0, 0]
    g.GetDimensions(dims)
    assert dims == [9, 9, 1]
    j = json.loads((landscape_dir / "landscape.json").read_text())
    loss = load_file(str(landscape_dir / "landscape.safetensors"))["loss"]  # [α, β]
    pts = vtk_to_numpy(g.GetPoints().GetData())
    vals = vtk_to_numpy(g.GetPointData().GetArray("loss"))
    # VTK's order: the first index (α) fastest
    a, b = np.meshgrid(j["alpha"], j["beta"], indexing="xy")
    np.testing.assert_array_equal(pts[:, 0], a.ravel())
    np.testing.assert_array_equal(pts[:, 1], b.ravel())
    np.testing.assert_array_equal(vals, loss.T.ravel())
    np.testing.assert_array_equal(pts[:, 2], np.where(np.isfinite(vals), vals, 0.0))


def test_the_path_is_the_trajectory_with_its_data(landscape_dir):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(str(landscape_dir / "path.vtp"))
    r.Update()
    p = r.GetOutput()
    j = json.loads((landscape_dir / "landscape.json").read_text())
    n = len(j["trajectory"])
    assert p.GetNumberOfPoints() == n and p.GetNumberOfLines() == 1
    lines = p.GetLines()
    # one cell, through the points in order
    np.testing.assert_array_equal(vtk_to_numpy(lines.GetOffsetsArray()), [0, n])
    np.testing.assert_array_equal(vtk_to_numpy(lines.GetConnectivityArray()), np.arange(n))
    pts = vtk_to_numpy(p.GetPoints().GetData())
    np.testing.assert_array_equal(pts[:, :2], np.array(j["trajectory"]))
    data = p.GetPointData()
    for name, key in [("true_loss", "trajectory_loss"), ("plane_loss", "plane_loss_at_trajectory"),
                      ("off_plane_residual", "trajectory_residual")]:
        np.testing.assert_array_equal(vtk_to_numpy(data.GetArray(name)), np.array(j[key], dtype=float))
    np.testing.assert_array_equal(vtk_to_numpy(data.GetArray("episode")), j["snapshot_episodes"])
    np.testing.assert_array_equal(vtk_to_numpy(data.GetArray("snapshot")), np.arange(n))
