"""Screenshot a recording in the Rerun web viewer, in headless Chromium, as a user would see it.

    python docs/screenshot.py EPISODE.rrd docs/images/episode.png [--step K] [--wait 15]

Not a test (it needs Chromium): it is how the README's screenshot is made, and how to check
that a layout change reads well in the real viewer rather than assuming so.

Needs Debian's ``chromium`` package and the ``playwright`` Python package (the ``screenshot``
extra; playwright's own browser download is not used). The viewer is ``rerun --web-viewer``
serving the file on two free ports of 127.0.0.1 only; it runs in its own process group, which
is ended as a whole afterwards (the venv's ``rerun`` is a wrapper that starts the real binary: a
leftover binary keeps its ports and the next screenshot silently shows the previous file).
``BROWSER=/bin/true`` keeps it from opening a browser of its own; analytics files go to a
temporary folder.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from urllib.parse import quote

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_FLAGS = ["--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--ignore-gpu-blocklist", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run",
                  "--disable-quic"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rerun_cli() -> str:
    exe = Path(sys.executable).with_name("rerun")
    found = str(exe) if exe.exists() else shutil.which("rerun")
    if not found:
        raise SystemExit("the rerun command line is not installed")
    return found


def wait_for_port(port: int, timeout: float) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise SystemExit(f"the viewer did not open port {port} within {timeout:.0f} s")


def settled(page, png: Path, *, max_wait_s: float, every_s: float = 10.0,
            still: int = 2) -> None:
    """Screenshot until ``still`` + 1 in a row agree below the top bar (whose latency counter
    always ticks) and show more than the empty start page: with a software rasteriser on a busy
    machine the viewer can take minutes to ingest a file, and an early picture shows a
    half-loaded recording."""
    from io import BytesIO

    from PIL import Image, ImageChops

    def body(data: bytes) -> Image.Image:
        image = Image.open(BytesIO(data)).convert("RGB")
        return image.crop((0, 40, image.width, image.height))

    shot_timeout_ms = 180_000  # one frame can take a minute with a software rasteriser on a
    # loaded machine (Playwright's default of 30 s timed out there)
    def empty(data: bytes) -> bool:
        """The welcome page (no recording shown yet): almost every pixel is the background."""
        import numpy as np

        pixels = np.asarray(body(data), dtype=np.int16)
        background = np.median(pixels.reshape(-1, 3), axis=0)
        return float((np.abs(pixels - background).sum(axis=2) > 60).mean()) < 0.03

    previous = page.screenshot(timeout=shot_timeout_ms)
    end = time.monotonic() + max_wait_s
    same = 0  # the viewer ingests a file in bursts: one unchanged pair can be a pause
    while time.monotonic() < end:
        time.sleep(every_s)
        current = page.screenshot(timeout=shot_timeout_ms)
        unchanged = ImageChops.difference(body(previous), body(current)).getbbox() is None
        same = same + 1 if unchanged and not empty(current) else 0
        if same >= still:
            break
        previous = current
    png.write_bytes(current if "current" in locals() else previous)


def screenshot(rrd: Path, png: Path, *, width: int, height: int, wait_s: float,
               max_wait_s: float = 120.0) -> Path:
    from playwright.sync_api import sync_playwright

    web, grpc = free_port(), free_port()
    home = Path(tempfile.mkdtemp(prefix="rerun-home-"))
    env = dict(os.environ, BROWSER="/bin/true", XDG_CONFIG_HOME=str(home / "cfg"),
               XDG_DATA_HOME=str(home / "data"), XDG_CACHE_HOME=str(home / "cache"))
    viewer = subprocess.Popen(
        [rerun_cli(), "--web-viewer", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
         "--port", str(grpc), str(rrd)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        wait_for_port(web, 60)
        wait_for_port(grpc, 60)  # a page opened before the file's server is up stays empty
        url = (f"http://127.0.0.1:{web}/?url="
               + quote(f"rerun+http://127.0.0.1:{grpc}/proxy", safe=""))
        with sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_FLAGS)
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url, timeout=180_000)  # the first load can take a minute on a busy machine
            time.sleep(wait_s)  # the wasm viewer starts, streams the file and lays it out
            png.parent.mkdir(parents=True, exist_ok=True)
            settled(page, png, max_wait_s=max_wait_s)
            browser.close()
    finally:
        try:
            os.killpg(viewer.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        viewer.wait(timeout=10)
        shutil.rmtree(home, ignore_errors=True)
    return png


def shrink(png: Path, max_bytes: int) -> None:
    """Re-encode as a palette PNG (and scale down if needed) so the README image stays small."""
    from PIL import Image

    image = Image.open(png).convert("RGB")
    scale = 1.0
    while True:
        out = image if scale == 1.0 else image.resize(
            (int(image.width * scale), int(image.height * scale)), Image.LANCZOS)
        out.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(png, optimize=True)
        if png.stat().st_size <= max_bytes or scale < 0.5:
            return
        scale *= 0.85


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rrd", type=Path)
    parser.add_argument("png", type=Path)
    parser.add_argument("--width", type=int, default=1600)
    parser.add_argument("--height", type=int, default=1000)
    parser.add_argument("--wait", type=float, default=15.0,
                        help="seconds before the first look (then until the view is still)")
    parser.add_argument("--max-wait", type=float, default=120.0)
    parser.add_argument("--max-kb", type=int, default=450, help="shrink the PNG below this size")
    args = parser.parse_args()
    if not args.rrd.is_file():
        raise SystemExit(f"{args.rrd}: no such recording")
    if not Path(CHROMIUM).exists():
        raise SystemExit(f"{CHROMIUM} not found (Debian package `chromium`)")
    png = screenshot(args.rrd, args.png, width=args.width, height=args.height, wait_s=args.wait,
                     max_wait_s=args.max_wait)
    shrink(png, args.max_kb * 1024)
    print(f"{png}: {png.stat().st_size // 1024} KB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
