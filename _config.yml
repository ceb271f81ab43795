# Jupyter Book 1.x configuration. Build: `make book` (see README.md): it stages the chapters as
# notebooks at one profile (book/_ext/stage.py) and builds that copy.
title: "acbook: actor-critic methods, executed"
author: the acbook authors
copyright: "2026"
only_build_toc_files: true
exclude_patterns: [".*", "**/.*", .venv, _build, results, tests, specs, docs, benchmarks, README.md, "**.ipynb_checkpoints", book/_ext, book/_static]

execute:
  execute_notebooks: force      # every build re-executes every chapter: no stale outputs
  timeout: 900
  allow_errors: false
  stderr_output: remove-warn    # stray library warnings (e.g. MuJoCo's settotalmass) stay out of the pages

parse:
  myst_enable_extensions: [amsmath, dollarmath, colon_fence, deflist, substitution]

html:
  use_repository_button: false
  use_download_button: true       # each page offers its source: the staged notebook (.ipynb)
  home_page_in_navbar: true

launch_buttons:
  thebe: false

sphinx:
  extra_extensions:
    - sphinx-mathjax-offline        # MathJax 3 served from _static: formulas render without network
    - sphinx_exercise               # {exercise} / {solution}: numbered exercises, solutions folded
  local_extensions:
    acbook_book: book/_ext          # appendix read last, page scripts once, the book's CSS
  config:
    nb_execution_raise_on_error: true
    nb_execution_show_tb: true
    nb_render_markdown_format: myst   # markdown outputs (tables from acbook) are parsed as MyST
    nb_merge_streams: true
    html_show_copyright: false
    suppress_warnings: ["mystnb.unknown_mime_type"]
