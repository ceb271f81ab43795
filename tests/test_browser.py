"""The built book as a reader's browser sees it: every page in headless Chromium, network blocked.

Each page is served from localhost; any request elsewhere is refused and counted. At 1280 and
390 px wide it asserts: the math is typeset (no raw ``\\(`` or ``\\[`` left in the visible text), no
console errors, every image loads, the page never scrolls sideways, nothing in the main column is
wider than the column or cut off
(code and wide tables scroll inside their own box, keeping indentation and numbers whole, as a
display equation does), and the page's notebook download link serves a notebook. In the light and
the dark theme, at both widths, it asserts what a reader reads: every text run in the article is at
least 4.5:1 against the colour behind it (WCAG AA: its colour and opacity composited over its
ancestors' backgrounds); no numeric table cell is broken over lines; every code block keeps its
lines (``white-space: pre``, no wrapped line restarting at column 0); every figure is shown at a
scale that keeps its tick labels at least 9 CSS px tall (the scale ``book/_ext/acbook_book.py``
derives from acbook.book.plots' tick size and DPI); and no page embeds a picture as a ``data:`` URI
(chapter 11's GIFs are files).

The site: ``$ACBOOK_SITE`` (say ``_build/html`` after ``make book``), else a smoke-profile build made
here. Chromium: Debian's ``chromium``, installed with apt-get when missing (as root); driven by
Playwright (PyPI) over its ``executable_path``. ``ACBOOK_SHOTS=dir`` also saves screenshots of every
page, light and dark, at both widths.
"""

from __future__ import annotations

import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "book/_ext"))
from acbook_book import MIN_TICK_PX, min_plot_scale, tick_px_per_png_px  # noqa: E402

pytestmark = pytest.mark.slow   # a smoke build of the book and Chromium: `make test-all`
ROOT = Path(__file__).resolve().parents[1]
WIDTHS = {"desktop": 1280, "phone": 390}
MIN_CONTRAST = 4.5
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        if path := shutil.which(name):
            return path
    if os.geteuid() == 0 and shutil.which("apt-get"):
        env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
        subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], check=True, env=env,
                       capture_output=True, timeout=900)
        if path := shutil.which("chromium"):
            return path
    pytest.skip("Chromium is missing and could not be installed (apt-get install chromium needs root)")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    if env := os.environ.get("ACBOOK_SITE"):
        path = Path(env).resolve()
        if not (path / "index.html").is_file():
            pytest.fail(f"ACBOOK_SITE={env}: no index.html there (run `make book` first)")
        return path
    out = tmp_path_factory.mktemp("site")
    stage = out / "src"
    env = {**os.environ, "ACBOOK_LEDGER": str(out / "claims")}
    py = sys.executable
    subprocess.run([py, str(ROOT / "book/_ext/stage.py"), "--profile", "smoke", "--out", str(stage)],
                   check=True, cwd=ROOT, env=env, capture_output=True)
    jb = Path(py).with_name("jupyter-book")
    run = subprocess.run([str(jb), "build", str(stage), "--path-output", str(out), "-W", "--keep-going"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    return out / "_build" / "html"


@pytest.fixture(scope="module")
def server(site):
    handler = functools.partial(_Quiet, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    sync_api = pytest.importorskip("playwright.sync_api")
    exe = _chromium()
    with sync_api.sync_playwright() as p:
        ctx = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")), executable_path=exe, headless=True,
            args=CHROMIUM_FLAGS, viewport={"width": 1280, "height": 900})
        yield ctx
        ctx.close()


def _pages(site: Path) -> list[str]:
    toc = [p.relative_to(site).as_posix() for p in sorted(site.glob("book/*.html"))]
    assert toc, f"no pages under {site}/book"
    return toc


# Runs in the page: what a reader would see wrong.
_AUDIT_JS = r"""
async () => {
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) await MathJax.startup.promise;
  await Promise.race([Promise.all([...document.images].map(i => i.complete ? 0 : new Promise(r => { i.onload = i.onerror = r; }))),
                      new Promise(r => setTimeout(r, 20000))]);
  const main = document.querySelector('main article') || document.querySelector('article');
  const box = main.getBoundingClientRect();
  const scrolls = el => { for (let a = el.parentElement; a && a !== main; a = a.parentElement) {
      const o = getComputedStyle(a).overflowX; if (o === 'auto' || o === 'scroll') return true; } return false; };
  const wide = [];
  for (const el of main.querySelectorAll('*')) {
    const r = el.getBoundingClientRect();
    if (r.width === 0 || r.height === 0 || scrolls(el)) continue;
    const out = x => { const q = x.getBoundingClientRect(); return q.width > 0 && (q.right > box.right + 1 || q.left < box.left - 1); };
    if (out(el) && !(el.parentElement && el.parentElement !== main && out(el.parentElement)))
      wide.push(el.tagName + '.' + el.className + ': ' + (el.textContent || '').trim().slice(0, 60));
  }
  const clips = e => !['auto', 'scroll'].includes(getComputedStyle(e).overflowX);   // a scroll bar is no cut
  const cut = [...main.querySelectorAll('pre, table')].filter(e => e.scrollWidth > e.clientWidth + 1 && clips(e))
      .map(e => e.tagName + ': ' + e.textContent.trim().slice(0, 60));
  const text = main.innerText;
  // Contrast: each text run's colour (with its opacity) over the backgrounds behind it.
  const cv = document.createElement('canvas'); cv.width = cv.height = 1;
  const cx = cv.getContext('2d', {willReadFrequently: true});
  const rgba = c => { cx.clearRect(0, 0, 1, 1); cx.fillStyle = '#000'; cx.fillStyle = c; cx.fillRect(0, 0, 1, 1);
    const d = cx.getImageData(0, 0, 1, 1).data; return [d[0], d[1], d[2], d[3] / 255]; };
  const over = (top, bot) => [0, 1, 2].map(i => top[i] * top[3] + bot[i] * (1 - top[3])).concat([1]);
  const lum = c => { const f = v => { v /= 255; return v <= 0.03928 ? v / 12.92 : Math.pow((v + 0.055) / 1.055, 2.4); };
    return 0.2126 * f(c[0]) + 0.7152 * f(c[1]) + 0.0722 * f(c[2]); };
  const ratio = (a, b) => { const x = lum(a), y = lum(b); return (Math.max(x, y) + 0.05) / (Math.min(x, y) + 0.05); };
  const behind = el => { const layers = [];
    for (let a = el; a; a = a.parentElement) { const s = getComputedStyle(a);
      if (s.backgroundImage !== 'none' && !s.backgroundImage.startsWith('url')) return null;   // a gradient: not judged
      const c = rgba(s.backgroundColor); if (c[3] > 0) layers.push(c); if (c[3] >= 1) break; }
    let bg = rgba(getComputedStyle(document.documentElement).backgroundColor); if (bg[3] < 1) bg = [255, 255, 255, 1];
    for (let i = layers.length - 1; i >= 0; i--) bg = over(layers[i], bg);
    return bg; };
  const opacity = el => { let o = 1; for (let a = el; a; a = a.parentElement) o *= parseFloat(getComputedStyle(a).opacity); return o; };
  const low = []; let runs = 0, lowest = 99; const judged = new Set();
  const tw = document.createTreeWalker(main, NodeFilter.SHOW_TEXT);
  for (let t = tw.nextNode(); t; t = tw.nextNode()) {
    const el = t.parentElement; if (!t.textContent.trim() || judged.has(el)) continue; judged.add(el);
    if (el.closest('mjx-assistive-mml, .visually-hidden, .sr-only, script, style')) continue;
    const r = el.getBoundingClientRect(); if (!r.width || !r.height || getComputedStyle(el).visibility === 'hidden') continue;
    const bg = behind(el); if (!bg) continue;
    const fg = rgba(getComputedStyle(el).color); fg[3] *= opacity(el);
    const k = ratio(over(fg, bg), bg); runs++; lowest = Math.min(lowest, k);
    if (k < MIN_CONTRAST) low.push(k.toFixed(2) + ':1 ' + el.tagName.toLowerCase() + '.' + el.className + ': ' + t.textContent.trim().slice(0, 50));
  }
  // Numeric table cells: a number split over lines (a cell of several numbers may wrap between them).
  const numeric = /^[−\-+~≈]?[\d.,\s×%eE^−+/]+\s?(ms|s|%|k|M|GB|MB|KB|x|×)?$/;
  const token = /[−\-+]?\d[\d.,]*(?:[eE][−\-+]?\d+)?%?/g;
  const split = el => { const w = document.createTreeWalker(el, NodeFilter.SHOW_TEXT), rg = document.createRange();
    for (let t = w.nextNode(); t; t = w.nextNode()) for (const m of t.textContent.matchAll(token)) {
      rg.setStart(t, m.index); rg.setEnd(t, m.index + m[0].length);
      const tops = [...rg.getClientRects()].filter(q => q.width > 0).map(q => q.top + q.height / 2).sort((a, b) => a - b);
      const h = 0.6 * parseFloat(getComputedStyle(el).fontSize);
      if (tops.some((y, i) => i > 0 && y - tops[i - 1] > h)) return m[0]; }
    return null; };
  const cells = [...main.querySelectorAll('td, th')].filter(c => /\d/.test(c.innerText) && numeric.test(c.innerText.trim()));
  const broken = cells.map(c => [c, split(c)]).filter(([, n]) => n).map(([c, n]) => n + ' in ' + c.innerText.trim());
  // Code blocks: white-space pre, and no more screen lines than source lines (nothing wrapped).
  const pres = [...main.querySelectorAll('div.highlight pre')].filter(p => p.getBoundingClientRect().height);
  const rewrapped = pres.filter(p => { const cs = getComputedStyle(p);
    const lh = parseFloat(cs.lineHeight) || 1.2 * parseFloat(cs.fontSize);
    const n = p.textContent.replace(/\n$/, '').split('\n').length;
    const inner = p.clientHeight - parseFloat(cs.paddingTop) - parseFloat(cs.paddingBottom);
    return cs.whiteSpace !== 'pre' || inner > (n + 0.5) * lh; }).map(p => p.textContent.trim().slice(0, 60));
  // Figures: the scale each plot is shown at (CSS px per PNG px).
  const plots = [...main.querySelectorAll('img.acbook-plot')].filter(i => i.naturalWidth && i.getBoundingClientRect().width)
    .map(i => ({src: i.getAttribute('src'), scale: i.getBoundingClientRect().width / i.naturalWidth}));
  return {
    runs, lowest, low: low.slice(0, 10), n_low: low.length,
    numeric_cells: cells.length, broken: broken.slice(0, 10), n_broken: broken.length,
    code_blocks: pres.length, rewrapped: rewrapped.slice(0, 10), n_rewrapped: rewrapped.length, plots,
    embedded: [...document.images].filter(i => (i.getAttribute('src') || '').startsWith('data:')).length,
    raw_math: (text.match(/\\\(|\\\[/g) || []).length,
    formulas: document.querySelectorAll('mjx-container').length,
    broken_images: [...document.images].filter(i => !i.naturalWidth).map(i => i.src),
    images: document.images.length,
    wide: wide.slice(0, 10), n_wide: wide.length, cut: cut.slice(0, 10), n_cut: cut.length,
    page_width: document.documentElement.scrollWidth,
    marks: main.querySelectorAll('.acbook-claim').length,
    panels: main.querySelectorAll('details.acbook-checks').length,
    download: [...document.querySelectorAll('a[href$=".ipynb"]')].map(a => a.getAttribute('href')),
  };
}
"""
_AUDIT = _AUDIT_JS.replace("MIN_CONTRAST", str(MIN_CONTRAST))


def _visit(browser, url, width, dark=False, shot=None):
    page = browser.new_page()
    errors, outside = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))

    def gate(route):
        if route.request.url.startswith(("http://127.0.0.1", "data:", "blob:")):
            return route.continue_()
        outside.append(route.request.url)
        return route.abort()

    page.route("**/*", gate)
    page.set_viewport_size({"width": width, "height": 900})
    page.emulate_media(color_scheme="dark" if dark else "light")
    page.add_init_script(f"localStorage.setItem('mode', '{'dark' if dark else 'light'}');")
    page.goto(url, wait_until="load")
    audit = page.evaluate(_AUDIT)
    if shot:
        page.screenshot(path=str(shot), full_page=False)
    page.close()
    return audit, errors, outside


def test_every_page_reads_offline(site, server, browser):
    shots = Path(os.environ["ACBOOK_SHOTS"]) if os.environ.get("ACBOOK_SHOTS") else None
    scale = min_plot_scale()
    report, problems = {}, []
    for rel in _pages(site):
        html = (site / rel).read_text(encoding="utf8")
        if "data:image/" in html:
            problems.append(f"{rel}: a picture embedded as a data: URI ({len(html):,} bytes of HTML)")
        for name, width in WIDTHS.items():
            for dark in (False, True):
                theme = "dark" if dark else "light"
                shot = None
                if shots:
                    shots.mkdir(parents=True, exist_ok=True)
                    shot = shots / (Path(rel).stem + f"-{width}-{theme}.png")
                audit, errors, outside = _visit(browser, f"{server}/{rel}", width, dark=dark, shot=shot)
                report[f"{rel}@{width}" + ("-dark" if dark else "")] = audit
                where = f"{rel} at {width} px, {theme}"
                problems += [f"{where}: text below {MIN_CONTRAST}:1: {t}" for t in audit["low"]]
                if dark:
                    continue       # the rest does not depend on the theme
                problems += [f"{where}: console error: {e}" for e in errors]
                problems += [f"{where}: request outside the site: {u}" for u in outside]
                if audit["raw_math"]:
                    problems.append(f"{where}: {audit['raw_math']} raw \\( or \\[ in the visible text")
                problems += [f"{where}: image does not load: {u}" for u in audit["broken_images"]]
                if audit["page_width"] > width:   # a wide figure or table scrolls in its own box, never the page
                    problems.append(f"{where}: the page scrolls sideways ({audit['page_width']} px wide)")
                problems += [f"{where}: wider than the column: {w}" for w in audit["wide"]]
                problems += [f"{where}: cut off: {c}" for c in audit["cut"]]
                problems += [f"{where}: numeric cell broken over lines: {c!r}" for c in audit["broken"]]
                problems += [f"{where}: code block whose lines wrap: {c!r}" for c in audit["rewrapped"]]
                problems += [f"{where}: figure {p['src']} shown at {p['scale']:.2f} of its size: tick labels "
                             f"{p['scale'] * tick_px_per_png_px():.1f} px (< {MIN_TICK_PX})"
                             for p in audit["plots"] if p["scale"] < scale - 0.005]
    figures = sum(p.read_text().count("name: fig-") for p in (ROOT / "book").glob("*.md"))
    shown = sum(a["images"] for k, a in report.items() if k.endswith("@1280"))
    if shown < figures:
        problems.append(f"{shown} images on the pages, but the chapters define {figures} figures")
    if os.environ.get("ACBOOK_BROWSER_REPORT"):
        Path(os.environ["ACBOOK_BROWSER_REPORT"]).write_text(json.dumps(report, indent=1))
    assert not problems, "\n".join(problems[:60]) + f"\n({len(problems)} problems)"


def test_the_audit_sees_what_it_checks(site, server, browser):
    """The checks above judge something: text runs, numeric cells, code blocks and plots are found."""
    audit, _, _ = _visit(browser, f"{server}/book/07_discounting.html", 390, dark=True)
    assert audit["runs"] > 100 and audit["code_blocks"] > 5 and audit["plots"], audit["runs"]
    assert audit["lowest"] >= MIN_CONTRAST


def test_math_is_typeset_on_the_pages_that_have_formulas(site, server, browser):
    audit, _, _ = _visit(browser, f"{server}/book/01_recap.html", 1280)
    assert audit["formulas"] > 5, audit


def test_each_chapter_offers_its_notebook(site, server, browser):
    for rel in _pages(site):
        if rel.endswith(("numbers.html", "intro.html")):
            continue
        audit, _, _ = _visit(browser, f"{server}/{rel}", 1280)
        assert audit["download"], f"{rel}: no .ipynb download link"
        href = audit["download"][0]
        target = (site / rel).parent / href
        nb = json.loads(target.read_text())
        assert nb["nbformat"] == 4 and any(c["cell_type"] == "code" for c in nb["cells"]), target
