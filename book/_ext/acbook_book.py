"""Sphinx extension for the acbook book: the appendix is read last, page scripts once, the book's CSS.

- "Every number in this book" (``book/numbers``) reads the claims the chapters leave in the ledger
  (see ``acbook.book.check``), so it executes after every other page, whatever Sphinx's order.
- The theme's light/dark mode defaults to "auto" (the reader's system setting) on a first visit.
- sphinx-thebe adds its configuration script twice (``const THEBE_JS_URL`` declared twice is a
  JavaScript error on every page); each script goes on the page once.
- Pictures an HTML output embeds as ``data:`` URIs (chapter 11's rendered GIFs and frame strips)
  are written to ``_images/`` and linked, so the page stays small and the browser loads them as files.
- A figure (a PNG cell output) is shown at least as large as makes its tick labels
  ``MIN_TICK_PX`` CSS pixels tall: its ``min-width`` is set from the PNG's width and the tick size
  and DPI ``acbook.book.plots`` draws at; where that is wider than the column, the figure scrolls
  sideways in its own box (acbook.css) instead of shrinking.
- Each page's ``.ipynb`` download is the executed notebook made readable in Jupyter
  (``notebook_download.py``).
"""

import base64
import hashlib
import inspect
import math
import re
import struct
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import notebook_download  # noqa: E402

MIN_TICK_PX = 9      # the smallest tick label on the page, in CSS px (issue 23)
PLOT_IMG = re.compile(r'<img ([^>]*?)src="((?:\.\./)*_images/([0-9a-f]{64}\.png))"')
DATA_IMG = re.compile(r'src="data:image/(gif|png|jpeg|webp|svg\+xml);base64,([A-Za-z0-9+/=\s]+)"')

LAST = "book/numbers"


def _read_appendix_last(app, env, docnames):
    if LAST in docnames:
        docnames.remove(LAST)
        docnames.append(LAST)


def _scripts_once(app, pagename, templatename, context, doctree):
    seen, unique = set(), []
    for js in context.get("script_files", []):
        key = (str(getattr(js, "filename", js) or ""), getattr(js, "attributes", {}).get("body", ""))
        if key not in seen:
            seen.add(key)
            unique.append(js)
    if "script_files" in context:
        context["script_files"] = unique


def _images_as_files(app, pagename, templatename, context, doctree):
    body = context.get("body")
    if not body or "data:image/" not in body:
        return
    folder = Path(app.outdir) / "_images"

    def to_file(m):
        ext = {"jpeg": "jpg", "svg+xml": "svg"}.get(m.group(1), m.group(1))
        data = base64.b64decode(re.sub(r"\s", "", m.group(2)))
        name = f"embedded-{hashlib.sha256(data).hexdigest()[:20]}.{ext}"
        folder.mkdir(parents=True, exist_ok=True)
        if not (folder / name).is_file():
            (folder / name).write_bytes(data)
        return f'src="{context["pathto"]("_images/" + name, 1)}"'
    context["body"] = DATA_IMG.sub(to_file, body)


def tick_px_per_png_px() -> float:
    """Tick label height in PNG pixels of an acbook figure: the tick font size (points) that
    acbook.book.plots' style sets, at the DPI its Plot renders with."""
    from matplotlib import rcParams
    from matplotlib.font_manager import FontProperties

    import acbook.book.plots as plots   # sets the book's style

    points = FontProperties(size=rcParams["xtick.labelsize"]).get_size_in_points()
    return points * inspect.signature(plots.Plot).parameters["dpi"].default / 72


def min_plot_scale() -> float:
    """The smallest on-page scale (CSS px per PNG px) that keeps tick labels MIN_TICK_PX tall."""
    return MIN_TICK_PX / tick_px_per_png_px()


def _png_width(path: Path) -> int | None:
    with open(path, "rb") as f:
        head = f.read(24)
    if head[:8] != b"\x89PNG\r\n\x1a\n":
        return None
    return struct.unpack(">I", head[16:20])[0]


def _plots_readable(app, pagename, templatename, context, doctree):
    body = context.get("body")
    cfg = getattr(app.env, "mystnb_config", None)
    if not body or cfg is None or "_images/" not in body:
        return
    folder, scale = Path(cfg.output_folder), min_plot_scale()

    def sized(m):
        path = folder / m.group(3)          # myst-nb's output file; Sphinx copies it under that name
        width = _png_width(path) if path.is_file() else None
        if not width:
            return m.group(0)
        return (f'<img {m.group(1)}class="acbook-plot" style="min-width: {math.ceil(width * scale)}px" '
                f'src="{m.group(2)}"')
    context["body"] = PLOT_IMG.sub(sized, body)


def _static(app):
    app.config.html_static_path.append(str(Path(__file__).resolve().parents[1] / "_static"))
    # A first visit has no stored light/dark choice; without a default the theme logs an error.
    app.config.html_context.setdefault("default_mode", "auto")


def setup(app):
    app.connect("env-before-read-docs", _read_appendix_last, priority=900)
    app.connect("html-page-context", _scripts_once, priority=999)
    app.connect("html-page-context", _images_as_files, priority=500)
    app.connect("html-page-context", _plots_readable, priority=501)
    app.connect("builder-inited", _static)
    app.connect("build-finished", notebook_download.write_downloads)
    app.add_css_file("acbook.css")
    return {"parallel_read_safe": False, "parallel_write_safe": True}
