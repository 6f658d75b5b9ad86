"""`deixis calibrate web` in a real headless Chromium (Debian's, driven by Playwright): click the
four corners on the live simulated camera, read the 3D corners and warnings, save."""

from __future__ import annotations

import json
import os
import select
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from services.sim import SimConfig
from services.sim.scene import board_corners_camera, intrinsics_for, project
from tests.helpers.net import Net
from tests.helpers.processes import last_json_line, start_deixis, stop_deixis

pytestmark = pytest.mark.integration

CHROMIUM = os.environ.get("DEIXIS_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

REQUIRED = os.environ.get("DEIXIS_REQUIRE_BROWSER") == "1"  # ./run test: no skipping
if not REQUIRED:
    pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.skip(
            f"{CHROMIUM} is not installed (./run test installs it)", allow_module_level=True
        )

from playwright.sync_api import Page, sync_playwright  # noqa: E402

TRUE = board_corners_camera(SimConfig())
CLICKS = project(intrinsics_for(SimConfig(), 640, 480), TRUE)  # marker centres, pixels


def _url(proc: subprocess.Popen[str], timeout: float = 30.0) -> str:
    """The page address the server prints once it listens (it chose a free port)."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([proc.stdout], [], [], 0.5)
        if ready:
            line = proc.stdout.readline()
            if "open http://" in line:
                return line.split("open ", 1)[1].split()[0]
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
    raise AssertionError("the web calibrator never said where it listens")


@pytest.fixture
def cell(net: Net, tmp_path: Path) -> Iterator[dict[str, Any]]:
    """A running camera + pointer, and the web calibrator saving into tmp_path."""
    up = start_deixis(
        "up",
        "--seconds",
        "120",
        "--json",
        "--quiet",
        "--set",
        'services=["camera","pointer"]',
        env=net.env,
    )
    out = tmp_path / "ws.json"
    web = start_deixis("calibrate", "web", "--port", "0", "--out", str(out), env=net.env)
    try:
        yield {"url": _url(web), "out": out, "up": up}
    finally:
        code, _, err = stop_deixis(web)
        assert code == 0, err[-2000:]
        stop_deixis(up)


@pytest.fixture
def page(tmp_path: Path) -> Iterator[Page]:
    assert Path(CHROMIUM).exists(), f"{CHROMIUM} is missing: apt-get install chromium"
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(tmp_path / "chromium-profile"),  # a new, empty user data dir
            executable_path=CHROMIUM,
            headless=True,
            args=CHROMIUM_FLAGS,
            viewport={"width": 1400, "height": 1000},
        )
        try:
            yield ctx.new_page()
        finally:
            ctx.close()


def _open(page: Page, url: str) -> None:
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    # Live: both views show a frame from the camera (the camera takes seconds to start).
    page.wait_for_function(
        "document.getElementById('color-img').dataset.live === '1'"
        " && document.getElementById('depth-img').dataset.live === '1'",
        timeout=60_000,
    )
    assert "lower-left" in page.inner_text("#step")
    assert not errors, errors


def _click(page: Page, image: str, uv: NDArray[np.float64]) -> None:
    """Click the continuous pixel (u, v) (pixel centres at integers) on a displayed view."""
    box = page.locator(image).bounding_box()
    assert box is not None
    x = (float(uv[0]) + 0.5) * box["width"] / 640
    y = (float(uv[1]) + 0.5) * box["height"] / 480
    rows = page.locator("#corners-table tbody tr").count()
    page.locator(image).click(position={"x": x, "y": y})
    page.wait_for_function(
        f"document.querySelectorAll('#corners-table tbody tr').length === {rows + 1}"
        f" && document.querySelectorAll('#corners-table tbody td')[{rows * 7 + 3}].textContent !== '-'"
    )


def test_click_four_corners_see_them_in_3d_and_save(cell: dict[str, Any], page: Page) -> None:
    _open(page, cell["url"])
    # The guide follows the reference order; clicks may land on either view.
    for i, uv in enumerate(CLICKS):
        assert ["lower-left", "upper-left", "upper-right", "lower-right"][i] in page.inner_text(
            "#step"
        )
        _click(page, "#color-img" if i % 2 == 0 else "#depth-img", uv)
    assert "All four corners clicked" in page.inner_text("#step")
    rows = page.locator("#corners-table tbody tr").all_inner_texts()
    shown = np.array([[float(v) for v in r.split("\t")[3:6]] for r in rows])
    assert np.abs(shown - TRUE).max() < 0.01, shown  # 4 decimals shown, a cm of click/depth slack
    assert page.inner_text("#residual").endswith("mm")
    assert page.locator("#warnings li").count() == 0
    assert page.locator("svg#overlay-color circle.pt").count() == 4
    page.click("#save")
    page.wait_for_function("document.getElementById('save-status').textContent.length > 0")
    status = page.inner_text("#save-status")
    assert status.startswith(f"Saved {cell['out']}") and "1 running service(s)" in status, status
    doc = json.loads(Path(cell["out"]).read_text())
    corners = np.array([[c["x"], c["y"], c["z"]] for c in doc["workspace"]["corners"]])
    assert doc["workspace"]["source"] == "web"
    assert np.linalg.norm(corners - TRUE, axis=1).max() < 0.01
    code, out, err = stop_deixis(cell["up"])
    assert code == 0, err[-2000:]
    assert last_json_line(out)["workspace"]["source"] == "web"  # the pointer took it live


def test_a_skewed_corner_is_warned_about_and_undo_fixes_it(
    cell: dict[str, Any], page: Page
) -> None:
    _open(page, cell["url"])
    for uv in CLICKS[:3]:
        _click(page, "#color-img", uv)
    _click(page, "#color-img", CLICKS[3] + np.array([0.0, -60.0]))  # well off the real corner
    warnings = page.locator("#warnings li").all_inner_texts()
    assert any(w.startswith("not rectangular") for w in warnings), warnings
    page.click("#undo")
    page.wait_for_function("document.querySelectorAll('#corners-table tbody tr').length === 3")
    assert "lower-right" in page.inner_text("#step")
    assert page.is_disabled("#save")
    _click(page, "#color-img", CLICKS[3])
    assert page.locator("#warnings li").count() == 0
    assert page.is_enabled("#save")
