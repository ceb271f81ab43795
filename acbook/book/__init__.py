"""The book's own helpers, used by the chapters and nothing below them: checked numbers
(`check`), what a page shows (`display`, `plots`), the profiles' budgets (`profiles`), run
evidence read by a chapter (`evidence`) and report notebooks (`report`). See book/intro.md."""
