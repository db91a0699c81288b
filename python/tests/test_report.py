"""`rlscape report` in a real browser (headless Chromium, offline): no console error, every plot
drawn, the movie's slider changes the drawn frame and, in step with it, the data, targets and
weights beside it, and a screenshot that is not blank; `--gif` writes the movie's frames as a
GIF that a reader walks frame by frame. plotly.js comes from npm through the binary itself
(once, into ~/.cache/rlscape/plotly)."""

import json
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
    # a trace (actor weights every 20 steps, states every 10) for the chapter-4 views
    subprocess.run(
        [rlscape_bin(), "train", str(REPO / "configs" / "ch2-adhdp-spacecraft.toml"), "--out", str(run),
         "--set", "adhdp.episodes=8", "--set", "record.reference_episodes=[2, 5]",
         "--set", "record.trace_every=20", "--set", "record.state_every=10", "--no-figures"],
        check=True, capture_output=True,
    )
    out = t / "rep"
    subprocess.run(
        [rlscape_bin(), "report", str(run), "--out", str(out), "--grid", "21", "--gif"],
        check=True, capture_output=True,
    )
    return t, out


def page_state(page, profile):
    """What the page wrote on its <body> once drawn (data-* attributes), loaded in Chromium."""
    dom = subprocess.run(
        [chromium(), *FLAGS, f"--user-data-dir={profile}", "--dump-dom", f"file://{page}"],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout
    body = re.search(r"<body([^>]*)>", dom).group(1)
    attr = {k: v.replace("&quot;", '"') for k, v in re.findall(r'data-(\w+)="([^"]*)"', body)}
    return attr, dom


def test_the_report_renders_offline_and_its_slider_moves(report):
    t, out = report
    size = sum(f.stat().st_size for f in out.iterdir())
    assert size <= 10e6, f"{size} bytes"
    html = (out / "report.html").read_text()
    assert "http://" not in html and "https://" not in html, "no network"
    attr, _ = page_state(f"{out / 'report.html'}#selftest", t / "profile1")
    body = str(attr)
    assert attr.get("done") == "1", body
    assert attr["errors"] == "[]", attr["errors"]
    # critic and actor surfaces, contour, movie, two training curves, time–TD–actor, state–TD,
    # TD per episode, saturation
    assert attr["plots"] == attr["rendered"] == "10", body
    assert attr["slider"] == "changed", body
    # the batch's states, its TD targets and the critic's weights moved with the landscape
    assert attr["aside"] == "changed,changed,changed", body
    assert attr["title"] == "changed", body
    assert attr["frames"] == "3", body  # episode-2, episode-5, final


def test_runs_share_one_colour_scale_unless_asked(report, tmp_path):
    t, _ = report
    # a second, shorter run beside the first: its loss spans other values
    other = tmp_path / "other"
    subprocess.run(
        [rlscape_bin(), "train", str(REPO / "configs" / "ch2-adhdp-spacecraft.toml"), "--out", str(other),
         "--set", "adhdp.episodes=3", "--set", "record.reference_episodes=[2]", "--no-figures"],
        check=True, capture_output=True,
    )
    out = tmp_path / "rep"
    subprocess.run([rlscape_bin(), "report", str(t / "run"), str(other), "--out", str(out), "--grid", "15"],
                   check=True, capture_output=True)
    ranges = {}
    for mode in ["", "?per-run"]:
        attr, _ = page_state(f"{out / 'report.html'}{mode}", tmp_path / f"profile{mode}")
        assert attr["errors"] == "[]", attr["errors"]
        ranges[mode] = json.loads(attr["cranges"])
    shared, own = ranges[""], ranges["?per-run"]
    assert shared[0] == shared[1], shared
    assert own[0] != own[1], own
    # the shared scale spans both runs' own
    assert shared[0][0] == min(own[0][0], own[1][0]) and shared[0][1] == max(own[0][1], own[1][1])


def gif_frames(path):
    """(width, height, frames) of a GIF, walking its blocks as the format (GIF89a) lays them out."""
    b = path.read_bytes()
    assert b[:6] == b"GIF89a", b[:6]
    w, h, flags = struct.unpack("<HHB", b[6:11])
    at = 13 + (3 << ((flags & 7) + 1) if flags & 0x80 else 0)
    frames = 0
    while b[at] != 0x3B:  # the trailer
        if b[at] == 0x21:  # an extension: label, then sub-blocks
            at += 2
        elif b[at] == 0x2C:  # an image: descriptor, local palette, LZW code size, sub-blocks
            frames += 1
            f = b[at + 9]
            at += 10 + (3 << ((f & 7) + 1) if f & 0x80 else 0) + 1
        else:
            raise AssertionError(f"byte {b[at]:#x} at {at}")
        while b[at] != 0:
            at += b[at] + 1
        at += 1
    return w, h, frames


def test_the_gif_holds_the_movie(report):
    _, out = report
    # the three landscapes of the movie, each a 1000 × 750 contour
    assert gif_frames(out / "movie-1.gif") == (1000, 750, 3)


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
    out = tmp_path / "rep"
    subprocess.run([rlscape_bin(), "report", str(run), "--out", str(out), "--grid", "9"], check=True, capture_output=True)
    attr, dom = page_state(out / "report.html", tmp_path / "profile")
    assert attr["done"] == "1" and attr["errors"] == "[]", attr
    assert "<h3>" + str(run).replace("<", "&lt;").replace(">", "&gt;") + " (complete)</h3>" in dom
    # the path's "</script>" did not close the page's script (it is written as "<\/script>")
    assert "x</script><b>y" not in dom


def test_a_run_with_no_landscape_still_gets_its_page(tmp_path):
    """A SAC run that diverges at step 150, before its weights moved: no plane can be built, so
    the page draws what there is and says why for each view it leaves out, without an error."""
    run = tmp_path / "div"
    subprocess.run(
        [rlscape_bin(), "train", str(REPO / "configs" / "ch3-sac-divergent.toml"), "--out", str(run),
         "--set", "sac.total_steps=2000", "--set", "sac.hidden=16", "--set", "sac.snapshot_every=50",
         "--set", "sac.reference_steps=[100, 1500]", "--set", "sac.divergence_threshold=20.0", "--no-figures"],
        check=True, capture_output=True,
    )
    assert json.loads((run / "run.json").read_text())["status"] == "diverged"
    out = tmp_path / "rep"
    subprocess.run([rlscape_bin(), "report", str(run), "--out", str(out), "--grid", "9", "--gif"],
                   check=True, capture_output=True)
    assert not (out / "movie-1.gif").exists(), "no frame, no GIF"
    attr, dom = page_state(out / "report.html", tmp_path / "profile")
    assert attr["done"] == "1" and attr["errors"] == "[]", attr
    assert "no critic surface: the snapshots do not move" in dom
    assert "diverged, at step 150" in dom
