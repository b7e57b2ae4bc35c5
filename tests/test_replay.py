"""erg.replay: the self-contained HTML replay of a run — its data against the log, its
size for a 14 s run, the CLI (`erg simulate --view`, `erg view`) and, where Chromium is
installed, the page in a real headless browser (no console error, the end effector drawn
where the log puts it, at two slider positions)."""

from __future__ import annotations

import base64
import io
import json
import os
import re
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

from erg import replay
from erg.scenarios import load
from erg.sim import DT, simulate

DURATION = 0.6


@pytest.fixture(scope="module")
def run():
    """A short run of a scenario with a person walking in while the arm moves."""
    return simulate(load("human-approach").with_duration(DURATION))


@pytest.fixture(scope="module")
def page(run, tmp_path_factory):
    return replay.write_replay(run, tmp_path_factory.mktemp("replay") / "replay.html")


@pytest.fixture(scope="module")
def empty_page(tmp_path_factory):
    """The replay of a run in an empty scene: no obstacle, no closest pair, no distance."""
    result = simulate(load("reach").with_duration(0.1))
    return replay.write_replay(result, tmp_path_factory.mktemp("replay") / "reach.html")


def embedded(path) -> dict:
    html = path.read_text(encoding="utf-8")
    m = re.search(r'<script type="application/json" id="erg-replay-data">(.*?)</script>', html, re.S)
    assert m is not None
    return json.loads(m.group(1))


def test_page_is_self_contained(page):
    html = page.read_text(encoding="utf-8")
    assert "THREE.WebGLRenderer" in html and "OrbitControls" in html  # the libraries are inline
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.I)
    assert not re.search(r"<link\b", html, re.I)
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html, re.I)
    assert not re.search(r"""\b(import|fetch)\s*\(\s*["'`]https?:""", html)


def test_frames_match_the_log(run, page):
    data, log = embedded(page), run.log
    robot = run.scenario.build_robot()
    tick = np.array(data["tick"])
    # 30 frames per simulated second, and the last tick.
    assert tick[0] == 0 and tick[-1] == log["t"].size - 1
    assert np.allclose(np.diff(tick[:-1]) * DT, 1 / 30, atol=DT)
    assert np.allclose(tick[:-1] * DT, np.arange(tick.size - 1) / 30, atol=DT / 2)
    assert np.allclose(data["t"], log["t"][tick], atol=1e-9)
    for key, col in (("q", "q"), ("q_v", "q_v"), ("ee", "ee_position")):
        assert np.allclose(data[key], log[col][tick], atol=1e-6), key
    names = list(log["class_names"])
    assert data["limiting"] == [names[i] for i in log["limiting"][tick]]
    assert np.allclose(data["delta"], log["delta"][tick], atol=1e-6)
    # The drawn links sit where the kinematics put them at the logged q (and q_v for the ghost).
    k = len(tick) // 2
    for i, link in enumerate(data["links"]):
        pose = np.array(data["poses"][k][i]).reshape(3, 4)
        assert np.allclose(pose, robot.frame_placement(log["q"][tick[k]], link)[:3], atol=1e-4)
        ghost = np.array(data["ghost_poses"][k][i]).reshape(3, 4)
        assert np.allclose(ghost, robot.frame_placement(log["q_v"][tick[k]], link)[:3], atol=1e-4)
    assert {s["name"] for s in data["shapes"]} == set(robot.shape_names)


def test_person_moves_and_the_closest_pair_is_the_logged_distance(run, page):
    """The scene is rebuilt frame by frame: its closest pair is at the distance the run
    logged from its live scene (people included), and the person walks."""
    data, log = embedded(page), run.log
    tick = np.array(data["tick"])
    closest = np.array([c["distance"] for c in data["closest"]])
    assert np.allclose(closest, log["min_obstacle_distance"][tick], atol=1e-6)
    for c in data["closest"]:
        assert np.isclose(np.linalg.norm(np.subtract(c["a"], c["b"])), abs(c["distance"]), atol=1e-3)
    person = [i for i, oid in enumerate(data["moving_ids"])
              if next(o for o in data["obstacles"] if o["id"] == oid)["group"] == "humans"]
    assert person, "the person's shapes are listed as moving"
    first, last = data["moving"][0][person[0]], data["moving"][-1][person[0]]
    key = "center" if "center" in first else "p0"
    assert np.linalg.norm(np.subtract(first[key], last[key])) > 0.01


def test_empty_scene(empty_page):
    data = embedded(empty_page)
    assert data["obstacles"] == [] and data["moving_ids"] == []
    assert all(c is None for c in data["closest"])
    assert all(d is None for d in data["min_obstacle_distance"])  # inf in the log: null in JSON
    assert all(d is not None for d in data["min_self_distance"])


def test_a_14_s_run_stays_under_10_mb(run, tmp_path):
    """A 14 s log (the short run's states repeated, at 1 kHz) gives 421 frames, < 10 MB."""
    n = int(round(14.0 / DT))
    log = {k: (np.resize(v, (n,) + v.shape[1:]) if k not in ("class_names",) else v) for k, v in run.log.items()}
    log["t"] = np.arange(n) * DT
    scenario = run.scenario.with_duration(14.0)

    class Result:  # what write_replay reads of a SimResult
        pass

    result = Result()
    result.scenario, result.log = scenario, log
    t0 = time.perf_counter()
    path = replay.write_replay(result, tmp_path / "long.html")
    elapsed = time.perf_counter() - t0
    assert len(embedded(path)["t"]) == 421
    assert path.stat().st_size < 10e6
    assert elapsed < 30


def test_bad_input(tmp_path, run):
    with pytest.raises(ValueError, match="no log.npz"):
        replay.write_replay(tmp_path, tmp_path / "r.html")
    np.savez(tmp_path / "log.npz", t=np.zeros(1))
    with pytest.raises(ValueError, match="metrics.json"):
        replay.write_replay(tmp_path / "log.npz", tmp_path / "r.html")
    with pytest.raises(ValueError, match="fps"):
        replay.write_replay(run, tmp_path / "r.html", fps=0.0)


def erg_cli(*args):
    return subprocess.run([sys.executable, "-m", "erg", *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def test_cli_simulate_view_and_view(tmp_path):
    out = tmp_path / "obstacles"
    r = erg_cli("simulate", "obstacles", "--duration", 0.3, "--no-plots", "--view", "--out", out)
    assert r.returncode == 0, r.stderr
    assert "replay.html" in r.stdout
    assert {p.name for p in out.iterdir()} == {"metrics.json", "log.npz", "replay.html"}
    with np.load(out / "log.npz") as log:
        data = embedded(out / "replay.html")
        assert np.allclose(data["q"], log["q"][data["tick"]], atol=1e-6)
    # erg view on the folder and on the log give the same page.
    r = erg_cli("view", out / "log.npz", "--out", tmp_path / "again.html")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "again.html").read_text() == (out / "replay.html").read_text()
    r = erg_cli("view", tmp_path / "nothing-here")
    assert r.returncode == 2 and "no log.npz" in r.stderr


# -- in a real browser -------------------------------------------------------------------------

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
WIDTH, HEIGHT = 900, 650


class Browser:
    """Headless Chromium driven over the DevTools protocol on a pipe (no extra package)."""

    def __init__(self):
        to_browser_r, self._w = os.pipe()
        self._r, from_browser_w = os.pipe()

        def fds():  # the browser reads commands on fd 3 and answers on fd 4
            os.dup2(to_browser_r, 3)
            os.dup2(from_browser_w, 4)

        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--remote-debugging-pipe", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--no-first-run", f"--window-size={WIDTH},{HEIGHT}", "about:blank"],
            pass_fds=(3, 4), preexec_fn=fds,  # kept open after preexec_fn put the pipes there
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_browser_r)
        os.close(from_browser_w)
        self._buf, self._id, self.events = b"", 0, []
        target = self.call("Target.createTarget", url="about:blank")["targetId"]
        self.session = self.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
        for domain in ("Page", "Runtime", "Log"):
            self.call(f"{domain}.enable", session=True)
        self.call("Emulation.setDeviceMetricsOverride", session=True, width=WIDTH, height=HEIGHT,
                  deviceScaleFactor=1, mobile=False)

    def _read(self, timeout=60.0) -> dict:
        deadline = time.monotonic() + timeout
        while b"\0" not in self._buf:
            if time.monotonic() > deadline:
                raise TimeoutError("no answer from chromium")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed the pipe")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method, session=False, **params):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = self.session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]
            self.events.append(reply)

    def wait_event(self, method):
        while not any(e.get("method") == method for e in self.events):
            self.events.append(self._read())

    def evaluate(self, expression):
        result = self.call("Runtime.evaluate", session=True, expression=expression, returnByValue=True)
        assert "exceptionDetails" not in result, result
        return result["result"].get("value")

    def screenshot(self) -> np.ndarray:
        from matplotlib.image import imread

        png = base64.b64decode(self.call("Page.captureScreenshot", session=True, format="png")["data"])
        return imread(io.BytesIO(png), format="png")[..., :3]

    def errors(self) -> list:
        out = []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                out.append(p["exceptionDetails"])
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(p["args"])
            elif m == "Log.entryAdded" and p["entry"]["level"] == "error":
                out.append(p["entry"])
        return out

    def close(self):
        try:
            self.call("Browser.close")
        except (RuntimeError, OSError):
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        os.close(self._w)
        os.close(self._r)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (Debian: apt-get install chromium)")
def test_page_in_headless_chromium(run, page, empty_page):
    """The page loads with no console error; after moving the slider to two frames, the
    screenshot is not blank and the end-effector marker (magenta, drawn on top) is where
    the page's camera projects the log's end-effector position. The page of an empty
    scene loads and plays too."""
    browser = Browser()
    try:
        browser.call("Page.navigate", session=True, url=empty_page.as_uri())
        browser.wait_event("Page.loadEventFired")
        assert browser.evaluate("ergReplay.play(true); document.body.dataset.status") == "ready"
        assert browser.errors() == []
        browser.events.clear()
        browser.call("Page.navigate", session=True, url=page.as_uri())
        browser.wait_event("Page.loadEventFired")
        assert browser.evaluate("document.body.dataset.status") == "ready"
        log = run.log
        n = len(embedded(page)["t"])
        centres = []
        for frame in (0, n - 1):
            tick = browser.evaluate(
                f"var s = document.getElementById('slider'); s.value = '{frame}';"
                "s.dispatchEvent(new Event('input')); ergReplay.data.tick[+document.body.dataset.frame]")
            assert browser.evaluate("+document.body.dataset.frame") == frame
            # The log's end effector through the page's camera, to CSS pixels of the view.
            cam = browser.evaluate(
                "ergReplay.camera.updateMatrixWorld(); [ergReplay.camera.projectionMatrix.elements,"
                " ergReplay.camera.matrixWorldInverse.elements, document.getElementById('view').clientWidth,"
                " document.getElementById('view').clientHeight]")
            proj, view_inv = (np.array(e).reshape(4, 4).T for e in cam[:2])  # three.js: column-major
            clip = proj @ view_inv @ np.append(log["ee_position"][tick], 1.0)
            x, y = clip[:2] / clip[3]
            expected = np.array([(x + 1) / 2 * cam[2], (1 - y) / 2 * cam[3]])
            img = browser.screenshot()
            assert img.shape[:2] == (HEIGHT, WIDTH)
            # Not blank: many colours, not all background.
            assert len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 200
            magenta = (img[..., 0] > 0.85) & (img[..., 1] < 0.3) & (img[..., 2] > 0.85)
            for panel in ("hud", "legend"):  # the legend has a magenta swatch
                left, top, right, bottom = browser.evaluate(
                    f"var r = document.getElementById('{panel}').getBoundingClientRect();"
                    " [r.left, r.top, r.right, r.bottom]")
                magenta[int(top):int(np.ceil(bottom)) + 1, int(left):int(np.ceil(right)) + 1] = False
            assert magenta.sum() > 20, "the end-effector marker is drawn"
            rows, cols = np.nonzero(magenta)
            centre = np.array([cols.mean(), rows.mean()])
            assert np.linalg.norm(centre - expected) < 4.0, (centre, expected)
            centres.append(centre)
        assert np.linalg.norm(centres[0] - centres[1]) > 5.0  # the arm moved on screen
        assert browser.errors() == []
    finally:
        browser.close()
