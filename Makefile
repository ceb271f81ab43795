# acbook: `make book` builds the executed book, `make test` runs every test; both set up the
# environment on first use. `make env` does only the set-up.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
NBDIR  := _build/nbval

.PHONY: env test book chapters clean
env: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	@touch $@

# The chapters as notebooks, for nbval (jupytext MyST markdown -> ipynb).
chapters: env
	@rm -rf $(NBDIR) && mkdir -p $(NBDIR)
	@for f in book/*.md; do $(BIN)/jupytext --quiet --to ipynb -o $(NBDIR)/$$(basename $$f .md).ipynb $$f; done

# Unit tests, then every chapter re-executed through nbval: a wrong number anywhere fails.
test: chapters
	$(BIN)/python -m pytest -q tests $(NBDIR) --nbval-lax -p no:cacheprovider

book: env
	$(BIN)/jupyter-book build . -W --keep-going
	@echo "Book: $(CURDIR)/_build/html/index.html"

clean:
	rm -rf _build
