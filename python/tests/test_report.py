"""`rlscape report` in a real browser (headless Chromium, offline): no console error, every plot
drawn, the movie's slider changes the drawn frame, and a screenshot that is not blank."""

import os
import re
import shutil
import struct
import subprocess
import zlib

import pytest

from test_runs import REPO, rlscape_bin


def chromium():
    c = shutil.which("chromium") or shutil.which("chromium-browser")
    if c is None:
        assert os.environ.get("RLSCAPE_REQUIRE_BROWSER") != "1", "RLSCAPE_REQUIRE_BROWSER=1 but no chromium"
        pytest.skip("no chromium (Debian: apt-get install chromium); report test skipped")
    return c


FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--virtual-time-budget=10000"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    t = tmp_path_factory.mktemp("report")
    run = t / "run"
    subprocess.run(
        [rlscape_bin(), "train", str(REPO / "configs" / "ch2-adhdp-spacecraft.toml"), "--out", str(run),
         "--set", "adhdp.episodes=8", "--set", "record.reference_episodes=[2, 5]", "--no-figures"],
        check=True, capture_output=True,
    )
    plotly = subprocess.run([str(REPO / "scripts" / "plotly.sh")], check=True, capture_output=True, text=True)
    out = t / "rep"
    subprocess.run(
        [rlscape_bin(), "report", str(run), "--out", str(out), "--grid", "21"],
        check=True, capture_output=True, env={**os.environ, "RLSCAPE_PLOTLY": plotly.stdout.strip()},
    )
    return t, out


def test_the_report_renders_offline_and_its_slider_moves(report):
    t, out = report
    size = sum(f.stat().st_size for f in out.iterdir())
    assert size <= 10e6, f"{size} bytes"
    html = (out / "report.html").read_text()
    assert "http://" not in html and "https://" not in html, "no network"
    dom = subprocess.run(
        [chromium(), *FLAGS, f"--user-data-dir={t / 'profile1'}", "--dump-dom",
         f"file://{out / 'report.html'}#selftest"],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout
    body = re.search(r"<body([^>]*)>", dom).group(1)
    attr = dict(re.findall(r'data-(\w+)="([^"]*)"', body))
    assert attr.get("done") == "1", body
    assert attr["errors"] == "[]", attr["errors"]
    # the surface, the contour, the movie and the training curve
    assert attr["plots"] == attr["rendered"] == "4", body
    assert attr["slider"] == "changed", body
    assert attr["frames"] == "3", body  # episode-2, episode-5, final


def png_bytes(path):
    """The decompressed scanlines of a PNG (filter bytes included)."""
    b = path.read_bytes()
    assert b[:8] == b"\x89PNG\r\n\x1a\n"
    at, idat = 8, b""
    while at < len(b):
        (n,) = struct.unpack(">I", b[at:at + 4])
        kind = b[at + 4:at + 8]
        if kind == b"IDAT":
            idat += b[at + 8:at + 8 + n]
        at += 12 + n
    return zlib.decompress(idat)


def test_a_screenshot_of_the_report_is_not_blank(report):
    t, out = report
    shot = t / "shot.png"
    subprocess.run(
        [chromium(), *FLAGS, f"--user-data-dir={t / 'profile2'}", "--window-size=1400,2000",
         f"--screenshot={shot}", f"file://{out / 'report.html'}"],
        check=True, capture_output=True, timeout=120,
    )
    data = png_bytes(shot)
    # a blank page is a handful of byte values (white, and the filters' zeros)
    assert len(set(data)) > 50, f"{len(set(data))} distinct byte values"


def test_a_hostile_run_path_stays_text(report, tmp_path):
    t, _ = report
    run = tmp_path / "x</script><b>y" / "run"
    shutil.copytree(t / "run", run)
    plotly = subprocess.run([str(REPO / "scripts" / "plotly.sh")], check=True, capture_output=True, text=True)
    out = tmp_path / "rep"
    subprocess.run(
        [rlscape_bin(), "report", str(run), "--out", str(out), "--grid", "9"],
        check=True, capture_output=True, env={**os.environ, "RLSCAPE_PLOTLY": plotly.stdout.strip()},
    )
    dom = subprocess.run(
        [chromium(), *FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom", f"file://{out / 'report.html'}"],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout
    assert 'data-done="1"' in dom and 'data-errors="[]"' in dom
    assert "<h2>" + str(run).replace("<", "&lt;").replace(">", "&gt;") + "</h2>" in dom
    # the path's "</script>" did not close the page's script (it is written as "<\/script>")
    assert "x</script><b>y" not in dom
