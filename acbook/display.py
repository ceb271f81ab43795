"""Show acbook's real source in a chapter, so the code a reader sees is the code CI tests."""

import inspect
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
    where = f"acbook/{path.name}" if path.parent.name == "acbook" else path.name
    name = getattr(obj, "__qualname__", getattr(obj, "__name__", where))
    return Markdown(f"*`{name}` — from `{where}`, line {line}:*\n\n```python\n{src.rstrip()}\n```")
