"""book/_ext/acbook_book.py's page rewrites: embedded pictures become files, plots get a min-width
that keeps their tick labels 9 px tall."""

import base64
import math
import struct
import sys
import types
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "book/_ext"))
import acbook_book as ab  # noqa: E402


def _png(width, height=4) -> bytes:
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    raw = b"".join(b"\0" + b"\0\0\0" * width for _ in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def _app(tmp_path):
    out, executed = tmp_path / "html", tmp_path / "jupyter_execute"
    out.mkdir(), executed.mkdir()
    return types.SimpleNamespace(outdir=str(out), env=types.SimpleNamespace(
        mystnb_config=types.SimpleNamespace(output_folder=str(executed))))


def _context(body):
    return {"body": body, "pathto": lambda name, resource=0: "../" + name}


def test_an_embedded_gif_is_written_to_images_and_linked(tmp_path):
    app, gif = _app(tmp_path), b"GIF89a" + bytes(range(40))
    ctx = _context(f'<figure><img src="data:image/gif;base64,{base64.b64encode(gif).decode()}" alt="clip"></figure>')
    ab._images_as_files(app, "book/11_ppo_vs_sac", None, ctx, None)
    assert "data:" not in ctx["body"]
    name = ctx["body"].split('src="../_images/')[1].split('"')[0]
    assert name.endswith(".gif") and (Path(app.outdir) / "_images" / name).read_bytes() == gif


def test_a_plot_gets_the_min_width_of_9px_ticks(tmp_path):
    app = _app(tmp_path)
    name = "ab" * 32 + ".png"
    (Path(app.env.mystnb_config.output_folder) / name).write_bytes(_png(1000))
    ctx = _context(f'<img alt="a plot" src="../_images/{name}" />')
    ab._plots_readable(app, "book/09_ppo", None, ctx, None)
    scale = ab.MIN_TICK_PX / ab.tick_px_per_png_px()
    assert ab.tick_px_per_png_px() == 10 * 110 / 72     # acbook.book.plots: 10 pt ticks at 110 dpi
    assert f'class="acbook-plot" style="min-width: {math.ceil(1000 * scale)}px"' in ctx["body"]
    assert math.ceil(1000 * scale) == 590
