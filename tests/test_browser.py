"""``mpcgraph view FILE --web`` checked in a real browser (issue 22): Debian's headless Chromium,
driven by selenium through Debian's chromedriver, opens the address the command prints and sees
the recording drawn.

What a person would see, checked from the page: the viewer fetched the recording from the gRPC
server that ``rerun --serve-web`` starts beside the page, the console holds no error of the viewer
(only the failed requests to hosts outside this machine, which has no internet: fonts, the version
check, telemetry, the examples list), and the World view of a screenshot shows the map: the
workspace frame in its marker colour and, inside it, many pixels that differ from the background.

Chromium draws with WebGL2 on SwiftShader (software), which the viewer accepts with a "software
rasterizer" warning.  CI installs ``chromium`` and ``chromium-driver`` (``.ci/run``); without them
the test is skipped with the reason, elsewhere only.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path
from urllib.parse import urlsplit

import numpy as np
import pytest

from mpcgraph_lib import recording

CHROMIUM, CHROMEDRIVER = shutil.which("chromium"), shutil.which("chromedriver")
#: the workspace frame of the test recording: a colour nothing else on the page has
MARKER = (255, 0, 200)
WINDOW = (960, 640)
#: how long the page may take to show the recording, polled each second.  Measured on this
#: project's 2 shared cores under load: the viewer runs and fetches the recording after ~10 s, but
#: its first frame with the data takes SwiftShader another 10-35 s (compiling the shaders); later
#: frames take under a second.  A pass ends as soon as the map is seen.
DEADLINE_S = 75.0
LOCAL_HOSTS = {"127.0.0.1", "localhost"}

pytestmark = pytest.mark.skipif(
    not (CHROMIUM and CHROMEDRIVER) and not os.environ.get("CI"),
    reason="Debian's chromium and chromium-driver are not installed (CI installs them: .ci/run)",
)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _port_taken(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def _write_map_recording(path: Path) -> Path:
    """A small recording with the mpcgraph blueprint: a framed workspace, an obstacle, three graph
    rectangles, a hull moving over 20 steps and one time series."""
    import rerun as rr

    rec = rr.RecordingStream(application_id="mpcgraph", recording_id="browser-test")
    rec.save(str(path), default_blueprint=recording.blueprint())
    frame = [[0, 0], [10, 0], [10, 6], [0, 6], [0, 0]]
    rec.log("world/obstacles", rr.LineStrips2D([frame], colors=MARKER, radii=0.12), static=True)
    rec.log(
        "world/obstacles/island",
        rr.LineStrips2D([[[3, 2], [5, 2], [5, 4], [3, 4], [3, 2]]], colors=[110, 110, 110], radii=0.08),
        static=True,
    )
    rec.log(
        "world/graph/rects",
        rr.Boxes2D(mins=[[0.5, 0.5], [5.5, 0.5], [0.5, 4.2]], sizes=[[2, 5], [4, 5], [9, 1.5]], colors=[70, 130, 220]),
        static=True,
    )
    rec.log("description", rr.TextDocument("# browser test", media_type=rr.MediaType.MARKDOWN), static=True)
    for k in range(20):
        rec.set_time("step", sequence=k)
        rec.set_time("sim_time", duration=0.1 * k)
        x = 1 + 0.4 * k
        rec.log("world/usv", rr.LineStrips2D([[[x, 1], [x + 0.5, 1.2], [x, 1.4], [x, 1]]], colors=[20, 120, 20]))
        rec.log("plots/solver/solve_ms", rr.Scalars(float(np.sin(k))))
    rec.flush()
    rec.disconnect()
    return path


@pytest.fixture
def served(tmp_path):
    """``mpcgraph view FILE --web --port P`` in its own process group; yields the URL it prints."""
    grpc = 9876  # rerun --serve-web's gRPC server: its default port, which `mpcgraph view` keeps
    if _port_taken(grpc):
        pytest.fail(f"port {grpc} (rerun's gRPC server) is taken on 127.0.0.1: stop what listens there")
    rrd = _write_map_recording(tmp_path / "map.rrd")
    port = _free_port()
    log = (tmp_path / "view.log").open("w")
    proc = subprocess.Popen(
        [str(Path(sys.executable).parent / "mpcgraph"), "view", str(rrd), "--web", "--port", str(port)],
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    try:
        t_end = time.monotonic() + 20.0
        while proc.poll() is None and not (_port_taken(port) and _port_taken(grpc)) and time.monotonic() < t_end:
            time.sleep(0.2)
        text = (tmp_path / "view.log").read_text()  # a handle of its own: the log's offset is shared
        found = re.search(r"open (http://\S+)", text)
        assert proc.poll() is None and found and _port_taken(port), f"mpcgraph view did not start serving:\n{text}"
        yield found.group(1), grpc
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        log.close()


@pytest.fixture
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--no-sandbox",  # CI runs as root
        "--disable-dev-shm-usage",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--ignore-gpu-blocklist",
        "--enable-webgl",
        f"--window-size={WINDOW[0]},{WINDOW[1]}",
        "--no-first-run",
        "--disable-extensions",
    ):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(options=opts, service=Service(CHROMEDRIVER))
    try:
        yield driver
    finally:
        driver.quit()


def _png_rgb(png: bytes) -> np.ndarray:
    import io

    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def _map_region(img: np.ndarray) -> tuple[int, np.ndarray | None]:
    """Marker pixels of the screenshot, and the inside of the frame they draw (None: no frame)."""
    hit = np.all(np.abs(img - np.array(MARKER)) <= 40, axis=-1)
    n = int(hit.sum())
    if n < 200:
        return n, None
    ys, xs = np.nonzero(hit)
    y0, y1, x0, x1 = ys.min(), ys.max(), xs.min(), xs.max()
    if y1 - y0 < 60 or x1 - x0 < 100:
        return n, None
    pad = 8  # inside the frame's line
    return n, img[y0 + pad : y1 - pad, x0 + pad : x1 - pad]


def _network(perf: list[dict]) -> tuple[dict[str, str], dict[str, int], set[str]]:
    """Request URLs by id, response status by URL, and the URLs of failed requests."""
    urls, status, failed = {}, {}, set()
    for entry in perf:
        msg = json.loads(entry["message"])["message"]
        p = msg.get("params", {})
        if msg["method"] == "Network.requestWillBeSent":
            urls[p["requestId"]] = p["request"]["url"]
        elif msg["method"] == "Network.responseReceived":
            status[p["response"]["url"]] = p["response"]["status"]
        elif msg["method"] == "Network.loadingFailed" and p["requestId"] in urls:
            failed.add(urls[p["requestId"]])
    return urls, status, failed


def test_web_viewer_shows_the_recording_in_chromium(served, browser, tmp_path):
    url, grpc = served
    assert urlsplit(url).hostname == "127.0.0.1"
    t0 = time.monotonic()
    browser.get(url)
    perf: list[dict] = []
    console: list[dict] = []
    img, region, n_marker = None, None, 0
    t_end = time.monotonic() + DEADLINE_S
    while time.monotonic() < t_end:  # poll until the map is drawn (or give up at the deadline)
        time.sleep(1.0)
        perf += browser.get_log("performance")
        console += browser.get_log("browser")
        img = _png_rgb(browser.get_screenshot_as_png())
        n_marker, region = _map_region(img)
        if region is not None:
            break
    shot = tmp_path / "web_viewer.png"
    browser.save_screenshot(str(shot))
    time.sleep(1.0)
    perf += browser.get_log("performance")
    console += browser.get_log("browser")
    print(f"screenshot: {shot} ({time.monotonic() - t0:.1f} s after opening the page)")

    urls, status, failed = _network(perf)
    requested = set(urls.values())
    # the page, the viewer and its wasm came from the page's server; the data from the gRPC server
    page = f"http://127.0.0.1:{urlsplit(url).port}/"
    for asset in ("re_viewer.js", "re_viewer_bg.wasm"):
        assert status.get(page + asset) == 200, (asset, status)
    fetched = [u for u in requested if urlsplit(u).hostname in LOCAL_HOSTS and urlsplit(u).port == grpc]
    assert fetched, f"the recording was never requested from 127.0.0.1:{grpc}: {sorted(requested)}"
    local_failed = [u for u in failed if urlsplit(u).hostname in LOCAL_HOSTS]
    assert not local_failed, local_failed

    # console errors: only requests to hosts outside this (offline) machine, and the viewer's
    # "Failed to fetch" for each of them
    external = [m for m in console if m["level"] == "SEVERE" and "Failed to load resource" in m["message"]]
    assert all(urlsplit(m["message"].split()[0]).hostname not in LOCAL_HOSTS for m in external), external
    failed_fetch = [m for m in console if m["level"] == "SEVERE" and "TypeError: Failed to fetch" in m["message"]]
    others = [m for m in console if m["level"] == "SEVERE" and m not in external and m not in failed_fetch]
    assert not others, others
    assert len(failed_fetch) <= len(external), (failed_fetch, external)
    assert not [m for m in console if "Rerun has crashed" in m["message"] or "panicked" in m["message"]]

    # the screenshot: the workspace frame is drawn, and inside it the map is not blank
    assert region is not None, f"no map frame on the screenshot ({n_marker} marker pixels): {shot}"
    colours = Counter(map(tuple, region.reshape(-1, 3)))
    background = np.array(colours.most_common(1)[0][0])
    differ = int(np.any(np.abs(region - background) > 24, axis=-1).sum())
    print(f"map region {region.shape[1]}x{region.shape[0]} px, background {background.tolist()}, {differ} px differ")
    assert differ >= 0.01 * region.shape[0] * region.shape[1], (differ, region.shape)
