"""The documentation site builds with warnings as errors and reads right in a real browser.

``mkdocs build --strict`` (mkdocs.yml) into a temporary folder, served on 127.0.0.1, opened in
headless Chromium through Selenium and Debian's matching chromedriver: every page of the site
loads, its images decode, every link inside the site reaches a page or file (and an anchor
there), and the API pages hold the docstrings. Links to other sites are not followed (no
network here).

Needs the docs extra (``pip install -e ".[docs]"``, in ``[dev]`` too) and a Chromium with its
driver (Debian: ``apt-get install chromium chromium-driver``; ``$IZBSHADOW_CHROMIUM`` and
``$IZBSHADOW_CHROMEDRIVER`` name others). Without them the tests skip and say why, except where
``IZBSHADOW_REQUIRE_BROWSER=1`` (set by ``.ci/run``), where they fail.

``IZBSHADOW_UPDATE_SCREENSHOT=1`` also writes the home page's screenshot to
docs/images/site_home.png; otherwise it goes to the test's temporary folder.
"""

from __future__ import annotations

import functools
import http.server
import os
import shutil
import subprocess
import sys
import threading
import urllib.error
import urllib.parse
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.slow  # builds the site and drives a browser: about 30 s
REPO = Path(__file__).resolve().parents[1]
SCREENSHOT = REPO / "docs" / "images" / "site_home.png"
BROWSERS = ("chromium", "chromium-browser", "google-chrome", "chrome")


def _unavailable(reason: str) -> None:
    if os.environ.get("IZBSHADOW_REQUIRE_BROWSER") == "1":
        pytest.fail(f"IZBSHADOW_REQUIRE_BROWSER=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """The site, built strictly from the working tree into a temporary folder."""
    try:
        import mkdocs  # noqa: F401
        import mkdocstrings  # noqa: F401
    except ImportError as exc:
        _unavailable(f'no docs site tools ({exc.name}): pip install -e ".[docs]"')
    out = tmp_path_factory.mktemp("site")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    warnings = [line for line in done.stderr.splitlines() if line.startswith(("WARNING", "ERROR"))]
    assert done.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(warnings or [done.stderr])
    return out


@pytest.fixture(scope="module")
def server(site: Path) -> Iterator[str]:
    """The built site over HTTP on the loopback interface; yields its base URL."""

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args: object) -> None:
            """Silent: the handler would log every request to stderr, over the tests' report."""

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=str(site)))
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/"
    finally:
        httpd.shutdown()
        httpd.server_close()


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        _unavailable('no selenium: pip install -e ".[docs]"')
    binary = os.environ.get("IZBSHADOW_CHROMIUM") or next(filter(None, map(shutil.which, BROWSERS)), None)
    driver_path = os.environ.get("IZBSHADOW_CHROMEDRIVER") or shutil.which("chromedriver")
    if not (binary and Path(binary).is_file() and driver_path and Path(driver_path).is_file()):
        _unavailable(
            f"no headless browser: chromium {binary or 'not found'}, chromedriver "
            f"{driver_path or 'not found'} (Debian: apt-get install chromium chromium-driver)"
        )
    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"):
        options.add_argument(flag)
    options.add_argument("--window-size=1280,900")
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    # The driver named outright: Selenium Manager would otherwise try to download one.
    driver = webdriver.Chrome(service=Service(executable_path=driver_path), options=options)
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()


# What each page reports: its title, links and images as the browser resolved them.
PAGE_SCRIPT = """
const abs = (u) => new URL(u, document.baseURI).href;
return {
  title: document.title,
  h1: (document.querySelector("article h1") || {}).textContent || "",
  ids: Array.from(document.querySelectorAll("[id]"), (e) => e.id),
  links: Array.from(document.querySelectorAll("article a[href]"), (a) => a.href),
  nav: Array.from(document.querySelectorAll("nav a[href]"), (a) => a.href),
  images: Array.from(document.querySelectorAll("article img"), (img) => ({
    src: abs(img.getAttribute("src")), complete: img.complete, width: img.naturalWidth,
  })),
};
"""


def _visit(driver, url: str) -> dict:
    driver.get(url)
    # Images may still be decoding when the load event fires: wait for each.
    driver.execute_async_script(
        "const done = arguments[arguments.length - 1];"
        "Promise.all(Array.from(document.images, (i) => i.decode().catch(() => null))).then(() => done());"
    )
    return driver.execute_script(PAGE_SCRIPT)


def _write_rgb_png(path: Path, pixels: np.ndarray) -> None:
    """uint8 sRGB pixels as they are (write_png would treat them as linear)."""
    from izbshadow.result import encode_png

    path.write_bytes(encode_png(pixels))


def _status(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=30) as response:
            return int(response.status)
    except urllib.error.HTTPError as exc:
        return int(exc.code)


@pytest.fixture(scope="module")
def crawl(server: str, browser) -> dict[str, dict]:
    """Every page reachable from the home page through the site's own links, as loaded."""
    pages: dict[str, dict] = {}
    queue = [server + "index.html"]
    while queue:
        url = queue.pop()
        if url in pages:
            continue
        pages[url] = info = _visit(browser, url)
        info["console"] = [e for e in browser.get_log("browser") if e.get("level") == "SEVERE"]
        for link in info["links"] + info["nav"]:
            target = urllib.parse.urldefrag(link).url
            if target.startswith(server) and target.endswith(".html") and target not in pages:
                queue.append(target)
    return pages


def test_home_page_loads_with_its_pictures(server: str, browser, crawl, tmp_path) -> None:
    home = crawl[server + "index.html"]
    assert home["title"].startswith("izbshadow")
    assert home["h1"].strip().startswith("izbshadow")
    pictures = [img for img in home["images"] if img["src"].endswith("shadow_crops.png")]
    assert pictures and pictures[0]["complete"] and pictures[0]["width"] > 100, home["images"]
    update = os.environ.get("IZBSHADOW_UPDATE_SCREENSHOT") == "1"
    browser.get(server + "index.html")
    if update:  # the whole page, picture included: the window made as tall as the page (capped)
        height = int(browser.execute_script("return document.documentElement.scrollHeight"))
        browser.set_window_size(1280, min(max(height, 900), 4000))
        _visit(browser, server + "index.html")
    try:
        shot = tmp_path / "home.png"
        assert browser.save_screenshot(str(shot))
    finally:
        browser.set_window_size(1280, 900)
    from izbshadow.image_io import read_png

    pixels = read_png(shot)[..., :3]
    assert pixels.shape[1] == 1280 and pixels.shape[0] >= 700, pixels.shape
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 100  # a rendered page, not a blank one
    if update:
        # Half size for the repository (a third of the bytes), still readable.
        h, w = pixels.shape[0] // 2 * 2, pixels.shape[1]
        half = pixels[:h].reshape(h // 2, 2, w // 2, 2, 3).mean(axis=(1, 3)).round().astype(np.uint8)
        _write_rgb_png(SCREENSHOT, half)


def test_every_page_of_the_nav_is_reached_and_has_a_heading(server: str, crawl) -> None:
    nav = {urllib.parse.urldefrag(u).url for page in crawl.values() for u in page["nav"]}
    nav = {u for u in nav if u.startswith(server) and u.endswith(".html")}
    assert len(nav) >= 20, sorted(nav)  # the docs pages, the API pages, the changelog
    assert nav <= set(crawl)
    for url in nav:
        assert crawl[url]["h1"].strip(), f"{url} has no heading"
        assert not crawl[url]["console"], f"{url}: {crawl[url]['console']}"


def test_every_image_decodes(crawl) -> None:
    images = [(url, img) for url, page in crawl.items() for img in page["images"]]
    assert len(images) >= 15  # figures of the docs pages and the benchmark plots
    broken = [f"{url}: {img['src']}" for url, img in images if not (img["complete"] and img["width"] > 0)]
    assert not broken, "\n".join(broken)


def test_no_broken_links(server: str, crawl) -> None:
    """Every link inside the site reaches a page or file, and its #anchor exists there."""
    broken, checked, outside = [], set(), 0
    for url, page in crawl.items():
        for link in page["links"]:
            target, fragment = urllib.parse.urldefrag(link)
            if not target.startswith(server):
                outside += 1
                continue
            if target in crawl:
                if fragment and urllib.parse.unquote(fragment) not in crawl[target]["ids"]:
                    broken.append(f"{url}: {link} (no such anchor)")
            elif target not in checked:
                checked.add(target)
                if _status(target) != 200:
                    broken.append(f"{url}: {link} (HTTP {_status(target)})")
    assert not broken, "\n".join(broken)
    assert checked, "the copied files (notebooks, plots) are linked and were checked"
    print(f"{len(crawl)} pages, {len(checked)} files checked; {outside} links to other sites not followed")


def test_api_pages_hold_the_docstrings(server: str, crawl) -> None:
    api = crawl[server + "api.html"]
    for name in (
        "izbshadow.ShadowRenderer",
        "izbshadow.Scene",
        "izbshadow.Settings",
        "izbshadow.RenderResult",
    ):
        assert name in api["ids"], f"{name} has no entry on the API page"
    text = urllib.request.urlopen(server + "api.html", timeout=30).read().decode()
    assert "Renders exact hard shadows with an irregular z-buffer" in text  # ShadowRenderer's docstring
    assert "popcount(visibility) / spp" in text  # RenderResult.lit, from the Attributes section
    assert ":class:" not in text and ":meth:" not in text  # reST roles shown as code (griffe_rst_roles)
    reference = crawl[server + "api/reference.html"]
    assert "izbshadow.reference.visibility" in reference["ids"]
    assert "izbshadow.reference.agreement" in reference["ids"]


def _docs_module(name: str):
    sys.path.insert(0, str(REPO / "docs"))
    try:
        return __import__(name)
    finally:
        sys.path.remove(str(REPO / "docs"))


def test_rst_roles_become_code_spans() -> None:
    pytest.importorskip("griffe", reason='no griffe: pip install -e ".[docs]"')
    plain_roles = _docs_module("griffe_rst_roles").plain_roles
    assert plain_roles("raises :class:`~izbshadow.errors.IzbForkError` (see :meth:`release`)") == (
        "raises `IzbForkError` (see `release`)"
    )
    assert plain_roles(":func:`izbshadow.reference.visibility` and :py:attr:`base_colors`") == (
        "`izbshadow.reference.visibility` and `base_colors`"
    )
    assert plain_roles("no roles, ``code`` stays") == "no roles, ``code`` stays"


def test_rst_literal_blocks_become_fenced_code() -> None:
    pytest.importorskip("griffe", reason='no griffe: pip install -e ".[docs]"')
    literal_blocks = _docs_module("griffe_rst_roles").literal_blocks
    text = "Example::\n\n    a = 1\n\n    if a:\n        b = 2\n\nAfter."
    assert literal_blocks(text) == "Example:\n\n```\na = 1\n\nif a:\n    b = 2\n```\n\nAfter."
    assert literal_blocks("Ends with a colon::\nno blank line, so no block") == (
        "Ends with a colon::\nno blank line, so no block"
    )


def test_site_hooks_pending_fixes_are_still_needed(site: Path) -> None:
    """docs/site_hooks.py lets named files' docstring warnings through as INFO until they are
    fixed; an entry whose file no longer warns must be removed from the list."""
    site_hooks = _docs_module("site_hooks")
    seen = set((site / "pending_docstring_fixes.txt").read_text().split())
    stale = set(site_hooks.PENDING_DOCSTRING_FIXES) - seen
    assert not stale, f"remove {sorted(stale)} from PENDING_DOCSTRING_FIXES in docs/site_hooks.py: fixed"
