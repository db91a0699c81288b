"""`rlscape report` in a real browser (headless Chromium, offline): no console error, every plot
drawn, the movie's slider changes the drawn frame and, in step with it, the data, targets and
weights beside it, and a screenshot that is not blank; `--gif` writes the movie's frames as a
GIF that a reader walks frame by frame; the chapter-4 report's four runs stand side by side on a
1400 px screen; runs of different plants keep their own colour scales. plotly.js comes from npm
through the binary itself (once, into ~/.cache/rlscape/plotly), which says so on one line."""

import json
import math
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
    """Two runs of one plant and one loss: one scale by default, each its own with ?per-run."""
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


# Layout facts of a page as drawn at a given window size, written onto <body> by a script the
# test adds to a copy of the page (so it measures any version of the page the same way): each
# row's cells' [left, right] in page pixels, whether a row scrolls on its own, the page's own
# width, the 2-D legends that overlap their plotting area, the right axes' tick labels, and
# every SVG text of the plots (titles, axis titles).
PROBE = """<script>
window.addEventListener('load', () => setTimeout(() => {
  const b = document.body.dataset;
  const rows = [...document.querySelectorAll('.row')];
  b.probewidth = window.innerWidth;
  b.probepage = document.documentElement.scrollWidth;
  b.probecells = JSON.stringify(rows.map(r => [...r.children].map(c => {
    const q = c.getBoundingClientRect(); return [q.left + window.scrollX, q.right + window.scrollX]; })));
  b.probescroll = JSON.stringify(rows.map(r => r.scrollWidth > r.clientWidth + 1));
  const over = [];
  for (const p of document.querySelectorAll('.js-plotly-plot')) {
    const lg = p.querySelector('.legend'), area = p.querySelector('.nsewdrag');
    if (!lg || !area) continue;
    const a = lg.getBoundingClientRect(), c = area.getBoundingClientRect();
    if (a.left < c.right && a.right > c.left && a.top < c.bottom && a.bottom > c.top) over.push(p.id);
  }
  b.probelegends = JSON.stringify(over);
  b.probey2 = JSON.stringify(Object.fromEntries([...document.querySelectorAll('.js-plotly-plot')].map(p =>
    [p.id, [...p.querySelectorAll('.y2tick text')].map(t => t.textContent)]).filter(([_, t]) => t.length)));
  b.probetexts = JSON.stringify([...document.querySelectorAll('.js-plotly-plot .infolayer text')].map(t => t.textContent));
  b.probedone = '1';
}, 3000));
</script>"""


def probe(out, profile, width=1400, height=1000):
    """The layout facts of `out`/report.html drawn in a window of width × height."""
    page = out / "report-probe.html"
    page.write_text((out / "report.html").read_text().replace("</body>", PROBE + "</body>"))
    dom = subprocess.run(
        [chromium(), *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}",
         "--dump-dom", f"file://{page}"],
        check=True, capture_output=True, text=True, timeout=120,
    ).stdout
    body = re.search(r"<body([^>]*)>", dom).group(1)
    attr = {k: v.replace("&quot;", '"').replace("&amp;", "&") for k, v in re.findall(r'data-(\w+)="([^"]*)"', body)}
    assert attr.get("probedone") == "1", attr
    return attr


def tick_value(t):
    """A plotly tick label as a number ("1.5k", "−200", "2M")."""
    t = t.replace("\u2212", "-").replace(",", "")
    mult = {"k": 1e3, "M": 1e6, "G": 1e9, "m": 1e-3, "µ": 1e-6}
    return float(t[:-1]) * mult[t[-1]] if t and t[-1] in mult else float(t)


def round_steps(ticks):
    """Whether evenly spaced ticks step by 1, 2 or 5 × 10ⁿ and each is a multiple of the step."""
    v = [tick_value(t) for t in ticks]
    if len(v) < 2:
        return True
    d = v[1] - v[0]
    e = 10 ** math.floor(math.log10(d))
    ok = any(abs(d - m * e) <= 1e-9 * d for m in (1, 2, 5))
    return ok and all(abs(x / d - round(x / d)) < 1e-6 for x in v)


def ordinal(n):
    return f"{n}" + ("th" if n % 100 in (11, 12, 13) else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th"))


@pytest.fixture(scope="module")
def chapter4(tmp_path_factory):
    """`reproduce chapter4` with one seed a variant: its report holds the chapter's four runs."""
    t = tmp_path_factory.mktemp("ch4")
    subprocess.run([rlscape_bin(), "reproduce", "chapter4", "--seeds", "1", "--out", str(t / "ch4")],
                   check=True, capture_output=True)
    return t, t / "ch4" / "report"


def test_the_chapter4_report_fits_four_runs_on_a_1400_px_screen(chapter4):
    t, out = chapter4
    size = sum(f.stat().st_size for f in out.iterdir())
    assert size <= 10e6, f"{size} bytes"
    attr, _ = page_state(out / "report.html", t / "profile0")
    assert attr["done"] == "1" and attr["errors"] == "[]", attr
    assert int(attr["plots"]) >= 4 * 9 and attr["plots"] == attr["rendered"], attr
    facts = probe(out, t / "profile1")
    assert facts["probewidth"] == "1400", facts["probewidth"]
    cells = json.loads(facts["probecells"])
    assert cells and all(len(r) == 4 for r in cells), cells
    # every run's column within the screen, in every row, so the first and the fourth runs are
    # on screen together; no row scrolls on its own and the page does not scroll sideways
    outside = [(k, c) for k, r in enumerate(cells) for c in r if c[0] < 0 or c[1] > 1400]
    assert outside == [], outside
    assert json.loads(facts["probescroll"]) == [False] * len(cells), facts["probescroll"]
    assert int(facts["probepage"]) <= 1400, facts["probepage"]
    # a legend stands beside the data, not over it
    assert json.loads(facts["probelegends"]) == [], facts["probelegends"]
    # the steps axis (beside each return plot, e0…e3) ticks round numbers of its own, as every
    # second axis does (not 0.32k, 5.01k, 9.7k)
    y2 = json.loads(facts["probey2"])
    assert [f"e{k}" in y2 for k in range(4)] == [True] * 4, y2
    assert [p for p, t in y2.items() if not round_steps(t)] == [], y2
    # ordinals read as English ("every 3rd", not "every 3th")
    texts = json.loads(facts["probetexts"])
    bad = [x for x in texts for n, suffix in re.findall(r"\b(\d+)(st|nd|rd|th)\b", x) if ordinal(int(n)) != n + suffix]
    assert bad == [], bad
    assert any("every 3rd" in x for x in texts), [x for x in texts if "every" in x]
    # what a reader sees at 1400 × 1000: the four runs' surfaces side by side
    shot = t / "shot.png"
    subprocess.run(
        [chromium(), *FLAGS, f"--user-data-dir={t / 'profile-shot'}", "--window-size=1400,1000",
         f"--screenshot={shot}", f"file://{out / 'report.html'}"],
        check=True, capture_output=True, timeout=120,
    )
    assert len(set(png_bytes(shot))) > 50, shot


def test_runs_of_different_plants_keep_their_own_scale(report, tmp_path):
    """A cart-pole run beside a spacecraft run: their losses span other decades, so each keeps
    its own colour scale by default (one shared scale would leave one of them a single colour)."""
    t, _ = report
    cp = tmp_path / "cp"
    subprocess.run(
        # 20 short episodes (180 steps): the critic's weights have moved by then
        [rlscape_bin(), "train", str(REPO / "configs" / "ch2-adhdp-cartpole.toml"), "--out", str(cp),
         "--set", "adhdp.episodes=20", "--set", "record.reference_episodes=[10]", "--no-figures"],
        check=True, capture_output=True,
    )
    out = tmp_path / "rep"
    subprocess.run([rlscape_bin(), "report", str(t / "run"), str(cp), "--out", str(out), "--grid", "9"],
                   check=True, capture_output=True)
    attr, _ = page_state(out / "report.html", tmp_path / "profile")
    assert attr["errors"] == "[]", attr["errors"]
    shared = json.loads(attr["cranges"])
    own = json.loads(page_state(f"{out / 'report.html'}?per-run", tmp_path / "profile2")[0]["cranges"])
    assert None not in shared and shared == own and shared[0] != shared[1], (shared, own)


def test_the_command_says_once_that_it_fetches_plotly(report, tmp_path):
    """An empty plotly cache: the command fetches plotly.js (here from a stand-in npm that packs
    a stub) and says so on one line of stderr; the next report takes the cached copy silently."""
    t, _ = report
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    npm = bin_dir / "npm"
    npm.write_text("#!/bin/sh\n# npm pack NAME@VERSION --silent: NAME-VERSION.tgz in the working directory\n"
                   "mkdir -p package && echo '/* stub */' > package/plotly.min.js\n"
                   "tar czf \"$(echo \"$2\" | tr @ -).tgz\" package && rm -r package\n")
    npm.chmod(0o755)
    env = {k: v for k, v in os.environ.items() if k != "RLSCAPE_PLOTLY"}
    env.update(PATH=f"{bin_dir}:{env['PATH']}", RLSCAPE_PLOTLY_DIR=str(tmp_path / "cache"))
    said = []
    for k in range(2):
        p = subprocess.run([rlscape_bin(), "report", str(t / "run"), "--out", str(tmp_path / f"rep{k}"), "--grid", "5"],
                           check=True, capture_output=True, text=True, env=env)
        said.append([line for line in p.stderr.splitlines() if "plotly.js" in line])
    assert said[0] == [f"report: fetching plotly.js (plotly.js-dist-min@4.3.1, from npm) into {tmp_path / 'cache'} (once)"], said
    assert said[1] == [], said
    assert (tmp_path / "rep1" / "plotly.min.js").read_text() == "/* stub */\n"


# The sweep's page (issue 34): `rlscape report SWEEP_DIR`, and every `reproduce chapterN`.

def tree_size(d):
    """Every file under `d`, in bytes."""
    return sum(f.stat().st_size for f in d.rglob("*") if f.is_file())


def check_sweep_page(out, profile):
    """The sweep page in `out` drawn in Chromium: no console error, every plot drawn, a link on
    every point, each to a run page that is there; with #selftest, a click on a point opens that
    run's page, drawn in turn. Returns the page's body attributes."""
    attr, _ = page_state(out / "sweep.html", profile)
    assert attr.get("done") == "1", attr
    assert attr["errors"] == "[]", attr["errors"]
    # the outcomes, and at least J̃_H's strip
    assert int(attr["plots"]) >= 2 and attr["plots"] == attr["rendered"], attr
    links = json.loads(attr["links"])
    assert links, attr
    missing = [link for link in links if not (out / link).is_file()]
    assert missing == [], missing
    run, dom = page_state(f"{out / 'sweep.html'}#selftest", f"{profile}-click")
    assert run.get("done") == "1" and run["errors"] == "[]", run
    assert "← the sweep" in dom and f"<h3>{links[0].split('/')[-1][:-5]} (" in dom, dom[:2000]
    assert int(run["plots"]) >= 5 and run["plots"] == run["rendered"], run
    return attr


def screenshot_not_blank(page, profile, shot):
    subprocess.run(
        [chromium(), *FLAGS, f"--user-data-dir={profile}", "--window-size=1400,1000",
         f"--screenshot={shot}", f"file://{page}"],
        check=True, capture_output=True, timeout=120,
    )
    assert len(set(png_bytes(shot))) > 50, shot


def test_the_chapter4_sweep_page_links_every_run_to_its_page(chapter4):
    """`reproduce chapter4` writes the sweep's page beside its report: one plotly.js for both,
    every run's page under runs/, the whole directory within 10 MB, offline."""
    t, out = chapter4
    assert tree_size(out) <= 10e6, f"{tree_size(out)} bytes"
    html = (out / "sweep.html").read_text()
    assert "http://" not in html and "https://" not in html, "no network"
    assert sorted(p.name for p in (out / "runs").iterdir()) == sorted(
        f"{c}.seed0.html" for c in ["ch4-adhdp-basic", "ch4-adhdp-target", "ch4-adhdp-stabilizers-tps",
                                    "ch4-adhdp-stabilizers"])
    attr = check_sweep_page(out, t / "profile-sweep")
    # one run a variant: too few for an ROC (its panels say so instead)
    assert attr["rocs"] == "0", attr
    screenshot_not_blank(out / "sweep.html", t / "profile-sweep-shot", t / "sweep.png")


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    """16 cart-pole runs of 100 episodes, 8 balancing and 8 failing: enough of each for the
    ROC curves (5 a group)."""
    t = tmp_path_factory.mktemp("sweep")
    plan = t / "plan.toml"
    plan.write_text(
        f'configs = ["{REPO / "configs" / "ch2-adhdp-cartpole.toml"}"]\n'
        'seeds = { start = 0, end = 8 }\n'
        'sets = ["adhdp.episodes=100", "record.reference_episodes=[5]"]\n'
        '[[factors]]\nname = "clr"\n'
        'levels = ["adhdp.critic_lr=0.3", ["adhdp.critic_lr=0.2", "adhdp.actor_lr=0.05"]]\n'
        '[[landscapes]]\ngrid = 7\n')
    subprocess.run([rlscape_bin(), "sweep", str(plan), "--out", str(t / "s")], check=True, capture_output=True)
    p = subprocess.run([rlscape_bin(), "report", str(t / "s")], check=True, capture_output=True, text=True)
    assert p.stdout.strip().splitlines()[-1] == str(t / "s" / "report" / "sweep.html"), p.stdout
    assert "report: run 16 of 16, ch2-adhdp-cartpole.clr1.seed7" in p.stderr, p.stderr
    return t, t / "s" / "report"


def test_a_sweep_page_draws_its_roc_curves_and_opens_a_run(small_sweep):
    t, out = small_sweep
    outcomes = [r["outcome"] for r in json.loads((t / "s" / "sweep.json").read_text())["runs"]]
    assert outcomes.count("balanced") >= 5 and outcomes.count("failed") >= 5, outcomes
    attr = check_sweep_page(out, t / "profile")
    # an ROC panel drawn for each index that 5 failed and 5 successful runs have
    assert int(attr["rocs"]) >= 1, attr
    screenshot_not_blank(out / "sweep.html", t / "profile-shot", t / "sweep.png")
