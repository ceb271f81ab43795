# acbook: `make book` builds the executed book (at PROFILE=short unless told otherwise),
# `make test` runs the fast tier of the tests, `make test-all` every test, `make chapter CH=05
# PROFILE=short` executes one chapter; all set up the environment on first use. `make env` does only
# the set-up.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
NBDIR  := _build/nbval
PROFILE ?= short
STAGE  := _build/src

.PHONY: env test test-all book chapter chapters browser-test clean
env: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	@touch $@

# The chapters as notebooks, for nbval (jupytext MyST markdown -> ipynb), in one process; each at
# smoke, and the chapters in NBVAL_SHORT also at short (they only read committed results there, so
# the prose asserts guarded by `profile != "smoke"` run in CI too).
NBVAL_SHORT := 11_ppo_vs_sac
chapters: env
	@rm -rf $(NBDIR) && mkdir -p $(NBDIR)
	@$(BIN)/python book/_ext/nbval_notebooks.py --out $(NBDIR) --short $(NBVAL_SHORT)

# Every chapter re-executed through nbval (a wrong number anywhere fails) and the unit tests, spread
# over the cores by pytest-xdist; --dist loadfile keeps each notebook's cells on one worker, in order,
# in one kernel. `make test` leaves out the tests marked slow (pyproject.toml); `make test-all` runs them.
PYTEST := $(BIN)/python -m pytest -q $(NBDIR) tests --nbval-lax -p no:cacheprovider -n auto --dist loadfile --durations=15
test: chapters
	$(PYTEST) -m "not slow"

test-all: chapters
	$(PYTEST)

# The book at one profile: the chapters are staged as notebooks with `profile` injected (each page
# then offers its .ipynb), executed by Jupyter Book; a cell error fails the build. The appendix reads
# the claims the chapters write to _build/claims while they execute.
book: env
	@rm -rf _build/claims
	$(BIN)/python book/_ext/stage.py --profile $(PROFILE) --out $(STAGE)
	$(BIN)/jupyter-book build $(STAGE) --path-output . -W --keep-going
	@echo "Book ($(PROFILE) profile): $(CURDIR)/_build/html/index.html"

# One chapter at one profile, through papermill: `make chapter CH=05 PROFILE=short`.
chapter: env
	@test -n "$(CH)" || { echo "make chapter: say which, e.g. CH=05"; exit 2; }
	@src=$$(LC_ALL=C ls book/$(CH)*.md 2>/dev/null | head -1); \
	test -n "$$src" || { echo "make chapter: no book/$(CH)*.md"; exit 2; }; \
	mkdir -p _build/chapters && name=$$(basename $$src .md) && \
	$(BIN)/jupytext --quiet --to ipynb -o _build/chapters/$$name.ipynb $$src && \
	$(BIN)/papermill --cwd book -k python3 -p profile $(PROFILE) \
	  _build/chapters/$$name.ipynb _build/chapters/$$name-$(PROFILE).ipynb && \
	echo "Executed: _build/chapters/$$name-$(PROFILE).ipynb"

# Every built page in headless Chromium with the network blocked, and one page's downloaded notebook
# opened and run as a reader would (needs `make book` first).
browser-test: env
	ACBOOK_SITE=_build/html $(BIN)/python -m pytest -q tests/test_browser.py tests/test_notebook_download.py -p no:cacheprovider

clean:
	rm -rf _build
