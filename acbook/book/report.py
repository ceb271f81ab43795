"""`acbook report`: execute a spec's report notebook with papermill. See specs/README.md.

Results are checked first: a damaged seed is refused (naming the file), and stale ones (another
spec hash or learner) are refused unless `allow_stale`, in which case the notebook receives
`allow_stale = True` and marks every figure and table as built from stale results.

Beside the executed notebook goes the same as one HTML page (`to_html`) that reads offline: the
figures are the notebook's PNG outputs, embedded as data URIs, and nbconvert's "lab" template is
used without its script tags (require.js, MathJax and mermaid, which it would fetch from a CDN).
The price: TeX in the notebook's Markdown shows as written, not typeset.

A report is all or nothing: the notebook executes into a staging folder beside `report/`
(`.report.<pid>.<random>.tmp`, with its figures: `report_dir` names it) that is moved into place
only once the notebook and its HTML are written. A report that fails or is stopped leaves the
previous complete `report/` (or none) and removes its staging folder; one killed outright leaves
it, and the next `report` removes it (only those whose process is gone).

A report notebook runs code, so `report` runs only one inside the project root or acbook's own
checkout (after symbolic links): a spec naming another (an absolute path, a `../` path) is refused
unless the caller names that same notebook in ``allow_outside`` (`acbook report --allow-outside-report PATH`).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from acbook.experiments.spec import SpecError, load_spec, resolve
from acbook.experiments.stats import load_runs
from acbook.experiments.store.layout import SEED_GLOB, RunPath
from acbook.experiments.store.staleness import why_stale
from acbook.paths import checkout_root, from_root, repo_root, results_dir


class StaleResults(Exception):
    """Results of another spec hash or learner, refused by `report` without allow_stale."""


class OutsideReport(Exception):
    """A spec's report notebook lies outside the project root and the caller did not name it."""


def check_inside(nb_path: Path, source: str | None, allow_outside: str | Path | None = None) -> None:
    """OutsideReport (one line) unless ``nb_path`` resolves inside the project root or acbook's
    checkout (its book/reports/ serve any project), or is the notebook ``allow_outside`` names."""
    real, root = nb_path.resolve(), repo_root().resolve()
    if any(real.is_relative_to(r) for r in (root, checkout_root()) if r is not None):
        return
    if allow_outside is not None and Path(allow_outside).resolve() == real:
        return
    named = f" (--allow-outside-report names {Path(allow_outside).resolve()})" if allow_outside is not None else ""
    raise OutsideReport(f"{source}: report: {real} is outside the project root {root}{named}; a report runs its "
                        f"code, so acbook runs it only if you pass --allow-outside-report {real}")


def stale_runs(spec_file, profile: str, results: str | Path) -> list[tuple[str, str]]:
    """[(run dir, reason)] of the finished runs under results/<id>/<profile>/ that are stale.
    Verifies every finished seed's checksums on the way (DamagedFile)."""
    runs = load_runs(spec_file.id, profile, results)
    out = []
    for variant, seeds in runs.items():
        for seed, r in sorted(seeds.items()):
            why = why_stale(r["run"], spec_file, profile, variant)
            if why:
                out.append((str(RunPath(spec_file.id, profile, variant, seed, Path(results)).dir), why))
    return out


# nbconvert's lab template (its styles are inlined) less the scripts it would load from a CDN.
_OFFLINE_TEMPLATE = """{%- extends 'lab/index.html.j2' -%}
{%- block html_head_js -%}{%- endblock html_head_js -%}
{%- block html_head_js_mathjax -%}{%- endblock html_head_js_mathjax -%}
{%- block html_head_js_mermaidjs -%}{%- endblock html_head_js_mermaidjs -%}
"""


def to_html(notebook: str | Path) -> Path:
    """Write `notebook` as `<stem>.html` beside it, self-contained (see the module docstring)."""
    import jinja2
    import nbformat
    from nbconvert import HTMLExporter

    notebook = Path(notebook)
    exporter = HTMLExporter(template_name="lab", template_file="acbook-offline.html.j2",
                            extra_loaders=[jinja2.DictLoader({"acbook-offline.html.j2": _OFFLINE_TEMPLATE})],
                            embed_images=True)
    body, _ = exporter.from_notebook_node(nbformat.read(notebook, as_version=4))
    out = notebook.with_suffix(".html")
    out.write_text(body, encoding="utf-8")
    return out


def report(spec_path: str | Path, profile: str = "short", results: str | Path | None = None,
           allow_stale: bool = False, allow_outside: str | Path | None = None) -> tuple[Path, Path]:
    """Execute the spec's report notebook with papermill and write it as HTML too; returns the
    paths of the executed notebook and of the HTML page.

    Parameters injected: `spec` (absolute path), `profile`, `results` (absolute), `report_dir`
    (absolute: where the notebook should save its figures, the staging folder that becomes
    `report/` once the notebook has run) and `allow_stale`. The notebook path
    is relative to the project root; it runs with its own folder as working directory. A notebook
    outside the project root runs only if ``allow_outside`` names it (OutsideReport).
    """
    import jupytext
    import nbformat
    import papermill

    results = Path(results if results is not None else results_dir())
    sf = load_spec(spec_path)
    resolve(sf, profile)  # a bad profile stops here
    if not sf.report:
        raise SpecError([("report", "this spec names no report notebook")], sf.source)
    nb_path = from_root(sf.report)
    check_inside(nb_path, sf.source, allow_outside)
    if not nb_path.is_file():
        raise SpecError([("report", f"no such file: {nb_path} (paths are relative to the project root)")],
                        sf.source)
    runs = results / sf.id / profile
    if not any(runs.glob(f"*/{SEED_GLOB}/run.json")):
        raise SpecError([("profile", f"no results under {runs}/; run `acbook sweep {spec_path} --profile {profile}` first")],
                        sf.source)
    stale = stale_runs(sf, profile, results)
    if stale and not allow_stale:
        lines = "\n".join(f"  {d}: {why}" for d, why in stale[:10]) + (
            f"\n  ... and {len(stale) - 10} more" if len(stale) > 10 else "")
        raise StaleResults(f"{len(stale)} stale result(s) under {runs}/ (their spec or learner changed):\n{lines}\n"
                           f"rerun them (acbook sweep {spec_path} --profile {profile} --force) "
                           "or pass --allow-stale to report them marked as stale")
    final = (runs / "report").resolve()
    clean_staging(final.parent)
    staging = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".report.{os.getpid()}.", suffix=".tmp"))
    try:
        staging.chmod(0o777 & ~_umask())
        nb = jupytext.read(nb_path)
        nb.metadata.setdefault("kernelspec", {"name": "python3", "display_name": "Python 3", "language": "python"})
        source_nb = staging / f"{nb_path.stem}.input.ipynb"
        nbformat.write(nb, source_nb)
        executed = staging / f"{nb_path.stem}.ipynb"
        papermill.execute_notebook(
            str(source_nb), str(executed), kernel_name="python3", progress_bar=False,
            cwd=str(nb_path.resolve().parent), kernel_manager_class=_quiet_kernel_manager(),
            parameters={"spec": str(Path(spec_path).resolve()), "profile": profile,
                        "results": str(results.resolve()), "report_dir": str(staging),
                        "allow_stale": bool(stale)})
        source_nb.unlink()
        html = to_html(executed)
        _move_into_place(staging, final)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return final / executed.name, final / html.name


def _quiet_kernel_manager():
    """jupyter_client's kernel manager, its kernel's own stderr to /dev/null: the kernel's log
    (its TCP warning; on Ctrl-C, the traceback of a reply to a client already gone) is not the
    report's; the cells' output reaches the notebook through the kernel's messages as before."""
    import subprocess

    from jupyter_client import AsyncKernelManager

    class QuietKernelManager(AsyncKernelManager):
        async def _async_launch_kernel(self, kernel_cmd, **kw):
            kw.setdefault("stderr", subprocess.DEVNULL)
            return await super()._async_launch_kernel(kernel_cmd, **kw)

    return QuietKernelManager


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _move_into_place(staging: Path, final: Path) -> None:
    """``staging`` becomes ``final``; the previous ``final`` goes aside first and is then removed
    (a crash between the two renames leaves no report/, and the previous one beside it, which
    `clean_staging` puts back)."""
    old = None
    if final.exists():
        old = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".report.{os.getpid()}.old.", suffix=".tmp"))
        os.replace(final, old / "report")
    os.replace(staging, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_staging(folder: Path) -> list[Path]:
    """Remove the staging folders a killed `report` left in ``folder`` (those whose process is
    gone); a previous report it had moved aside goes back to ``report/`` if none is there."""
    gone = []
    for p in sorted(folder.glob(".report.*.tmp")) if folder.is_dir() else []:
        pid = p.name.split(".")[2]
        if not pid.isdigit() or _alive(int(pid)):
            continue
        previous = p / "report"
        if ".old." in p.name and previous.is_dir() and not (folder / "report").exists():
            os.replace(previous, folder / "report")
        shutil.rmtree(p, ignore_errors=True)
        gone.append(p)
    return gone
