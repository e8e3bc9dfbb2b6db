"""End to end in a real browser: Debian chromium (software WebGL) driven by Playwright."""

from __future__ import annotations

import os
import shutil
import socket
import urllib.request

import pytest

from coher_kit.curriculum.loader import load_curriculum
from coher_kit.preview import static
from tests.preview.browser import (
    REPO, PreviewProcess, chromium_missing_reason, free_port, launch, magenta_pixels, new_page,
    non_background_pixels, non_loopback_ipv4, port_is_free, screenshot, view_of, wait_for,
)

MISSING = chromium_missing_reason()
# CI (CI=true) must run them: there a missing browser fails every test instead of skipping it
IN_CI = os.environ.get("CI", "").lower() in ("true", "1")
pytestmark = [pytest.mark.browser] + ([] if IN_CI else [pytest.mark.skipif(MISSING is not None, reason=MISSING or "")])


@pytest.fixture(scope="module", autouse=True)
def _browser_present():
    if MISSING is not None:  # only reached with CI=true (elsewhere the tests are skipped)
        pytest.fail(f"CI=true but the browser tests cannot run: {MISSING}", pytrace=False)


PUSH = REPO / "curricula" / "push.yaml"
DRAWN_PX = 20_000  # the robot and table cover far more than this of the 1280 x 720 view
OBSTACLE_PX = 300  # three 0.2 m walls seen from the default camera


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


def test_preview_in_chromium_stages_obstacles_reload_loopback_and_clean_stop(browser, tmp_path):
    push = tmp_path / "push.yaml"  # a copy, edited below to check live reload in the page
    shutil.copy(PUSH, push)
    preview = PreviewProcess(push, free_port())
    try:
        assert preview.url == f"http://127.0.0.1:{preview.port}"
        page = new_page(browser)
        page.goto(preview.url)
        page.wait_for_selector("canvas")
        first = wait_for(page, lambda im: non_background_pixels(view_of(im)) > DRAWN_PX, 120)
        assert non_background_pixels(view_of(first)) > DRAWN_PX, "the 3D canvas stayed blank"
        assert magenta_pixels(view_of(first)) == 0  # stage 0 has no obstacles

        for _ in range(3):
            page.get_by_role("button", name="next stage").click()
        page.get_by_text("obstacle2: 0.200 x 0.020 x 0.100 m").wait_for()
        last = wait_for(page, lambda im: magenta_pixels(view_of(im)) > OBSTACLE_PX, 120)
        assert magenta_pixels(view_of(last)) > OBSTACLE_PX, "the last stage's obstacles did not appear"

        text = push.read_text()
        push.write_text(text.replace("delta: 0.9", "delta: 9", 1))  # invalid: shown, last scene kept
        page.get_by_text("showing the last valid version").wait_for()
        assert magenta_pixels(view_of(screenshot(page))) > OBSTACLE_PX
        push.write_text(text.replace("name: obstacle2", "name: blocker"))  # valid: redrawn
        page.get_by_text("blocker: 0.200 x 0.020 x 0.100 m").wait_for()
        assert page.get_by_text("showing the last valid version").count() == 0

        ip = non_loopback_ipv4()
        if ip is not None:  # the viewer must not answer on the network
            with pytest.raises(OSError):
                socket.create_connection((ip, preview.port), timeout=3).close()
        with urllib.request.urlopen(preview.url, timeout=10) as r:
            assert r.status == 200
        page.close()
    finally:
        code = preview.stop()
    assert code == 0, preview.output
    assert "coher-kit preview: stopped" in preview.output and "Traceback" not in preview.output
    assert port_is_free(preview.port)


def test_static_html_page_renders_without_a_server(browser, tmp_path):
    out = static.write_html(load_curriculum(PUSH), tmp_path / "push.html")
    page = new_page(browser)
    page.goto(out.as_uri())
    page.wait_for_selector("canvas")
    img = wait_for(page, lambda im: magenta_pixels(im) > OBSTACLE_PX, 120)
    assert non_background_pixels(img) > DRAWN_PX and magenta_pixels(img) > OBSTACLE_PX
    page.close()
