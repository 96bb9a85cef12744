"""index.html in a real browser: headless Chromium through playwright loads the page from
disk, every image decodes (naturalWidth > 0) and the console stays free of errors.

Playwright's own browser download is not needed (and is blocked on some machines): the
test drives the system's Chromium, Debian's ``chromium-headless-shell`` or ``chromium``
package (``.ci/run`` installs it), or the binary named by ``ROTORID_CHROMIUM``. Without
playwright or a browser the test is skipped, saying which is missing and how to install it.
"""

from __future__ import annotations

import os
import shutil

import pytest

_CANDIDATES = ("chromium-headless-shell", "chromium", "chromium-browser")


def find_chromium() -> str | None:
    """Path of a system Chromium: ``ROTORID_CHROMIUM``, else the first candidate on PATH."""
    env = os.environ.get("ROTORID_CHROMIUM")
    if env:
        return env
    for name in _CANDIDATES:
        path = shutil.which(name)
        if path:
            return path
    return None


def test_index_renders_in_headless_chromium(request):
    sync_api = pytest.importorskip(
        "playwright.sync_api",
        reason="playwright is not installed (pip install -e '.[dev]' brings it)")
    exe = find_chromium()
    if exe is None:
        pytest.skip("no headless Chromium on this machine: install Debian's "
                    "chromium-headless-shell (apt-get install -y chromium-headless-shell) or "
                    "chromium, or set ROTORID_CHROMIUM to a Chromium binary")
    _, out, res, _ = request.getfixturevalue("rig_report")  # built only when a browser is
    errors: list[str] = []
    failed: list[str] = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.on("requestfailed", lambda r: failed.append(r.url))
            page.goto(res.index.resolve().as_uri(), wait_until="load")
            images = page.evaluate(
                "() => Array.from(document.images).map(i => "
                "({src: i.getAttribute('src'), complete: i.complete, w: i.naturalWidth}))")
            title = page.title()
            headings = page.eval_on_selector_all("h3", "els => els.map(e => e.textContent)")
        finally:
            browser.close()
    assert errors == [] and failed == []
    assert title == "rotorid report"
    assert len(images) == len(res.figures)
    bad = [i["src"] for i in images if not (i["complete"] and i["w"] > 0)]
    assert bad == [], bad
    assert {i["src"] for i in images} == {f"figures/{p.name}" for p in res.figures}
    assert {"Layout rigA", "Layout rigB", "Layout rigC"} <= set(headings)
