"""Helpers of the browser tests: Debian chromium through Playwright, the preview in a subprocess.

Run as a script to refresh the README screenshot of the push curriculum's last stage:
    python -m tests.preview.browser docs/preview_push.png
"""

from __future__ import annotations

import io
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
# Software WebGL in headless chromium (ecosystem facts): swiftshader must be allowed explicitly.
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-dev-shm-usage", "--enable-unsafe-swiftshader",
    "--disable-background-networking", "--disable-component-update", "--no-first-run",
]
VIEWPORT = {"width": 1280, "height": 720}
PANEL_LEFT_PX = 930  # viser's control panel starts about here at this width: the 3D view is left of it


def chromium_missing_reason() -> str | None:
    """Why the browser tests cannot run here, or None when they can."""
    if shutil.which("chromium") is None:
        return "Debian chromium is not installed (scripts/setup.sh installs it with apt-get as root)"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "playwright is not installed (pip install -e '.[test]')"
    return None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_is_free(port: int) -> bool:
    """Whether nothing listens on 127.0.0.1:port (connections left in TIME_WAIT do not count)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as any server binds
        try:
            s.bind(("127.0.0.1", port))
            s.listen()
        except OSError:
            return False
    return True


def non_loopback_ipv4() -> str | None:
    """This machine's address on its default route (no packet is sent), None without one."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # TEST-NET-1: only picks the outgoing interface
        except OSError:
            return None
        ip = s.getsockname()[0]
    return None if ip.startswith("127.") else ip


class PreviewProcess:
    """`python -m coher_kit.preview FILE --port P` in a subprocess; `url` is the one it prints."""

    def __init__(self, curriculum: Path, port: int, *extra: str, timeout_s: float = 60.0):
        env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), PYTHONUNBUFFERED="1")
        # Relative to the repository when inside it: the panel shows the path as given, and
        # screenshots committed to docs/ must not carry this machine's directories.
        path = Path(curriculum)
        arg = path.relative_to(REPO) if path.is_absolute() and path.is_relative_to(REPO) else path
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "coher_kit.preview", str(arg), "--port", str(port), *extra],
            cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )
        self.output = ""
        self.url = self._wait_for_url(timeout_s)

    def _wait_for_url(self, timeout_s: float) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self.output += self.proc.stdout.read()
                raise RuntimeError(f"preview exited with {self.proc.returncode}:\n{self.output}")
            ready, _, _ = select.select([self.proc.stdout], [], [], 0.2)
            if ready:
                line = self.proc.stdout.readline()
                self.output += line
                if "http://" in line:
                    return "http://" + line.split("http://", 1)[1].split()[0]
        self.stop()
        raise RuntimeError(f"preview printed no URL in {timeout_s} s:\n{self.output}")

    @property
    def port(self) -> int:
        return int(self.url.rsplit(":", 1)[1])

    def stop(self, timeout_s: float = 20.0) -> int:
        """Ctrl-C (SIGINT) and wait; returns the exit code."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.output += self.proc.stdout.read()
        return self.proc.returncode


SCREENSHOT_TIMEOUT_MS = 180_000
# how long a page action (a click, a selector, a text) may wait: 30 s (Playwright's default) ran
# out twice in one CI run beside two training runs (2026-12-21, the 3D view renders on the CPU)
ACTION_TIMEOUT_MS = 120_000


def launch(playwright):
    return playwright.chromium.launch(executable_path=shutil.which("chromium"), args=CHROMIUM_ARGS, headless=True)


def new_page(browser):
    """A page of the test viewport whose actions wait up to ACTION_TIMEOUT_MS."""
    page = browser.new_page(viewport=VIEWPORT)
    page.set_default_timeout(ACTION_TIMEOUT_MS)
    return page


def screenshot(page) -> np.ndarray:
    """(h, w, 3) uint8 RGB of the page as shown. WebGL runs on the CPU here (SwiftShader): with both
    cores busy (training runs beside the tests) one screenshot took longer than Playwright's 30 s."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot(timeout=SCREENSHOT_TIMEOUT_MS))).convert("RGB"))


def view_of(img: np.ndarray) -> np.ndarray:
    """The 3D view part of a screenshot (left of the control panel)."""
    return img[:, :PANEL_LEFT_PX]


def magenta_pixels(img: np.ndarray) -> int:
    """Pixels of the obstacles' colour (1, 0, 1) under any shading: strong red and blue, little green."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return int(((r > 120) & (b > 120) & (g < 0.45 * np.minimum(r, b))).sum())


def non_background_pixels(img: np.ndarray) -> int:
    """Pixels that differ from the most common colour (the empty background)."""
    flat = img.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    background = colours[np.argmax(counts)]
    return int((np.abs(flat.astype(int) - background).sum(axis=1) > 30).sum())


def wait_for(page, predicate, timeout_s: float, poll_s: float = 0.5):
    """Screenshots until predicate(img) holds; returns that image (the last one on timeout)."""
    deadline = time.monotonic() + timeout_s
    img = screenshot(page)
    while not predicate(img) and time.monotonic() < deadline:
        time.sleep(poll_s)
        img = screenshot(page)
    return img


def dismiss_toasts(page) -> None:
    """Close viser's "software WebGL" notification so it does not cover the view."""
    for button in page.locator(".mantine-Notification-closeButton").all():
        try:
            button.click(timeout=1000)
        except Exception:  # noqa: BLE001 - a toast that went away by itself is fine
            pass


def main(out: Path) -> None:
    from PIL import Image
    from playwright.sync_api import sync_playwright

    reason = chromium_missing_reason()
    if reason:
        raise SystemExit(reason)
    preview = PreviewProcess(REPO / "curricula" / "push.yaml", free_port(), "--stage", "3")
    try:
        with sync_playwright() as p:
            browser = launch(p)
            page = new_page(browser)
            page.goto(preview.url)
            wait_for(page, lambda im: magenta_pixels(view_of(im)) > 500, 60)
            dismiss_toasts(page)
            time.sleep(1.0)
            img = Image.fromarray(screenshot(page))
            browser.close()
    finally:
        preview.stop()
    out.parent.mkdir(parents=True, exist_ok=True)
    img.convert("P", palette=Image.Palette.ADAPTIVE, colors=128).save(out, optimize=True)
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/preview_push.png"))
