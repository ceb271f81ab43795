"""What a chapter puts on the page besides prose: acbook's real source, and tables, through one path."""

import inspect
import math
import numbers
import re
from pathlib import Path


def show_source(obj):
    """Render the source of a function, class or module as a highlighted code block (chapter helper)."""
    from IPython.display import Markdown

    src = inspect.getsource(obj)
    path = Path(inspect.getsourcefile(obj))
    try:
        line = inspect.getsourcelines(obj)[1]
    except (OSError, TypeError):  # pragma: no cover
        line = 1
    package = Path(__file__).resolve().parents[1]           # acbook/
    where = (f"acbook/{path.resolve().relative_to(package).as_posix()}"
             if path.resolve().is_relative_to(package) else path.name)
    name = getattr(obj, "__qualname__", getattr(obj, "__name__", where))
    return Markdown(f"*`{name}` — from `{where}`, line {line}:*\n\n```python\n{src.rstrip()}\n```")


MINUS = "\u2212"   # the true minus sign; a hyphen-minus "-" reads as a dash in prose


def num(x, spec: str = "") -> str:
    """``x`` formatted with the format ``spec`` (as in ``f"{x:{spec}}"``), with a true minus sign
    (U+2212) for a negative number and its exponent, and no sign on a value that rounds to zero
    ("0.00", not "−0.00"). For prose, tables and captions; math inside ``$...$`` needs none.

    >>> num(-0.5, ".2f")
    '−0.50'
    """
    if hasattr(x, "item") and getattr(x, "ndim", 0) == 0:   # a NumPy or torch scalar
        x = x.item()
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise TypeError(f"num: expected a real number, got {type(x).__name__} {x!r}")
    text = format(x, spec)
    if text.lstrip().startswith("-") and math.isfinite(x) and _rounds_to_zero(text):
        text = text.replace("-", "", 1)
    return text.replace("-", MINUS)


_SIGN = re.compile(r"(?<![\w.\-])-(\d[\d,]*(?:\.\d*)?|\.\d+)")   # a number's sign and its digits
_VERBATIM = re.compile(r"(`[^`]*`|\$[^$]*\$)")      # code and math: left alone


def minus(text: str) -> str:
    """``text`` with each hyphen-minus that is a number's sign ("-0.5", "[-2, 3]") written as a
    true minus, and dropped from a zero ("-0.00"); a hyphen inside a word or between digits ("set-a", "1-2", "1e-4") and anything
    in backticks (code) or dollars (math, which typesets its own minus) stay as they are. For text
    built elsewhere; format a number with :func:`num`."""
    parts = _VERBATIM.split(str(text))
    return "".join(part if i % 2 else _SIGN.sub(_signed, part) for i, part in enumerate(parts))


def _signed(m: re.Match) -> str:
    return m[1] if _rounds_to_zero(m[1]) else MINUS + m[1]


def _rounds_to_zero(text: str) -> bool:
    digits = text.split("e")[0].split("E")[0]
    return not any(ch in "123456789" for ch in digits)


def _cell(x) -> str:
    return minus(str(x)).replace("|", "\\|").replace("\n", " ")


def table(header, rows):
    """A Markdown table (the book parses Markdown outputs as MyST, so it gets the theme's table style).

    ``header`` is a list of column names, ``rows`` a list of rows of already formatted cells; a
    number's sign in a cell is shown as a true minus (:func:`minus`).
    """
    from IPython.display import Markdown

    header = list(header)
    rows = [list(r) for r in rows]
    for i, r in enumerate(rows):
        if len(r) != len(header):
            raise ValueError(f"table: row {i} has {len(r)} cells, the header has {len(header)}")
    lines = [header, ["---"] * len(header), *rows]
    return Markdown("\n".join("| " + " | ".join(map(_cell, r)) + " |" for r in lines))


def every_number(ledgers):
    """The appendix's tables: one per chapter, each check with its expected and computed value."""
    from IPython.display import Markdown

    parts = []
    for led in ledgers:
        name = led.get("title") or ""
        title = name if led["chapter"] == "00" else f"Chapter {led['chapter'].lstrip('0')}" + (f": {name}" if name else "")
        rows = [[c["label"], f"{c['source']} {c['expected']} ± {c['tol']}", c["computed"], c["status"]]
                for c in led["claims"]]
        parts.append(f"## {title}\n\n{len(rows)} checks.\n\n"
                     + table(["check", "expected ± tolerance", "computed", "status"], rows).data)
    return Markdown("\n\n".join(parts))


GRID_WIDTH = 660   # px: a rendered strip's grid at most this wide, within the page's 688 px column


def rendering(spec_id: str, profile: str, variant: str = "baseline", seed: int = 0, *, clip: bool = True,
              results=None, width: int | None = None, columns: int = 4):
    """A run's committed pictures (``acbook render``: render/strip.png, and clip.gif when ``clip``)
    with a caption, or a visible note saying why there are none and which command makes them.
    Never raises: a missing, damaged or out-of-date rendering is a note. ``.record`` holds
    render.json (None with a note); ``.grid`` the strip's frames as PNG bytes in rows of
    ``columns`` (:func:`strip_grid`), and ``.ending`` a sentence on where and why the episode ends
    (:func:`episode_ending`). See chapters 9 and 11."""
    import base64
    import html

    from IPython.display import HTML, Markdown

    from acbook.experiments.store.layout import RunPath

    name = RunPath(spec_id, profile, variant, seed, Path()).name
    try:
        from acbook.experiments.store import integrity, read_json
        from acbook.paths import results_dir

        run_dir = RunPath(spec_id, profile, variant, seed, Path(results if results is not None else results_dir())).dir
        folder, make = run_dir / integrity.RENDER_DIR, integrity.render_command(run_dir)
        why = None
        if not (folder / integrity.RENDER_INFO).is_file():
            why = f"no rendering committed for `{name}`; `{make}` makes one"
        elif not (run_dir / "run.json").is_file():
            why = f"the rendering of `{name}` has no run.json beside it; `{make}` makes one"
        else:
            why = integrity.render_damage(run_dir, read_json(run_dir / "run.json"))
        if why:
            out = Markdown(f"*Note: {why.rstrip('.')}.*")
            out.record = out.grid = out.ending = None
            return out
        record = read_json(folder / integrity.RENDER_INFO)
        files = ["strip.png"] + (["clip.gif"] if clip else [])
        style = f' style="max-width:100%;width:{int(width)}px"' if width else ' style="max-width:100%"'
        imgs = [f'<img src="data:image/{f.split(".")[1]};base64,'
                f'{base64.b64encode((folder / f).read_bytes()).decode()}" alt="{html.escape(name)}: {f}"{style}>'
                for f in files]
        ep, fr = record["episode"], record["frames"]
        caption = (f"{html.escape(record.get('env_id') or spec_id)}, {html.escape(name)}: one episode of the "
                   f"deterministic policy, return {ep['return']:.1f} over {ep['steps']} steps; a frame every "
                   f"{fr['every']} steps.")
        out = HTML("<figure>" + "<br>".join(imgs) + f"<figcaption>{caption}</figcaption></figure>")
        out.record = record
        out.grid = strip_grid((folder / "strip.png").read_bytes(), len(fr["strip"]), columns,
                              max_width=GRID_WIDTH)
        out.ending = episode_ending(record)
        return out
    except Exception as e:   # the book never fails on a picture
        out = Markdown(f"*Note: the rendering of `{name}` could not be shown ({type(e).__name__}: {e}).*")
        out.record = out.grid = out.ending = None
        return out


def strip_grid(png: bytes, frames: int, columns: int = 4, gap: int = 4, max_width: int | None = None) -> bytes:
    """The ``frames`` frames of a rendered strip (side by side, ``gap`` grey pixels apart, as
    :func:`acbook.render.write_strip` draws it) laid out again in rows of ``columns``, as PNG bytes:
    large enough on a page to see the body. The same pixels, or, when ``max_width`` is given and
    the grid is wider, the grid scaled down to that width (the page column: no sideways scroll)."""
    import io

    from PIL import Image

    strip = Image.open(io.BytesIO(png)).convert("RGB")
    w = (strip.width - gap * (frames - 1)) // frames
    if frames < 1 or w < 1 or w * frames + gap * (frames - 1) != strip.width:
        raise ValueError(f"strip_grid: a {strip.width}-pixel strip is not {frames} frames {gap} pixels apart")
    cols = max(1, min(columns, frames))
    rows = -(-frames // cols)
    out = Image.new("RGB", (cols * w + gap * (cols - 1), rows * strip.height + gap * (rows - 1)), (128, 128, 128))
    for i in range(frames):
        tile = strip.crop((i * (w + gap), 0, i * (w + gap) + w, strip.height))
        out.paste(tile, ((i % cols) * (w + gap), (i // cols) * (strip.height + gap)))
    if max_width is not None and out.width > max_width:
        out = out.resize((max_width, round(out.height * max_width / out.width)), Image.Resampling.LANCZOS)
    buf = io.BytesIO()
    out.save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def episode_ending(record: dict) -> str:
    """Where a rendered episode (render.json's ``record``) ends and why: at the env's time limit,
    or earlier, when the env's health check ended it (for the MuJoCo walkers, the torso's height
    leaving the healthy range the env's defaults give)."""
    import inspect

    import gymnasium as gym

    steps, env_id = int(record["episode"]["steps"]), record.get("env_id")
    limit = gym.spec(env_id).max_episode_steps if env_id else None
    if limit is not None and steps >= limit:
        return f"The episode runs to the time limit of {limit:,} steps: the walker stays up."
    reason = "the env's health check ended it (terminated)"
    try:
        cls = gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)
        params = inspect.signature(cls.__init__).parameters
        z, angle = params.get("healthy_z_range"), params.get("healthy_angle_range")
        if z is not None:
            lo, hi = z.default
            left = f"the torso's height left its healthy range ({lo:.1f}, {hi:.1f}) m"
            if angle is not None:
                alo, ahi = angle.default
                left = f"the torso's height or angle left its healthy range ({lo:.1f} m up, angle ({alo:.1f}, {ahi:.1f}) rad)"
            reason = f"{left}, which terminates the episode: the walker fell"
    except Exception:   # an env without such a range: the generic reason
        pass
    of = f" of {limit:,}" if limit else ""
    return f"The episode ends after {steps:,}{of} steps: {reason}."
