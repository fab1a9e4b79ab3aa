# asvsim: every target creates .venv and installs the project on first use.
PY_SYS ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-slow bench mutate lint format clean clean-cache

$(STAMP): pyproject.toml
	test -x $(PY) || $(PY_SYS) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,io]'
	touch $(STAMP)

demo: $(STAMP)
	MPLBACKEND=Agg $(PY) -m asvsim demo --out out

# two workers (the machine's two cores), one test file per worker so module fixtures are built once
test: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -n 2 --dist loadfile

test-slow: $(STAMP)
	MPLBACKEND=Agg $(PY) -m pytest -m slow

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

# mutation testing of the physics and calibration tests (docs/testing.md); MUTATE_ARGS e.g. --sample 40
mutate: $(STAMP)
	@for t in guidance vessel sources calibration; do nice -n 10 $(PY) tools/mutate.py $$t $(MUTATE_ARGS) || exit 1; done

lint: $(STAMP)
	$(VENV)/bin/ruff check asvsim tests benchmarks
	$(VENV)/bin/ruff format --check asvsim tests benchmarks

format: $(STAMP)
	$(VENV)/bin/ruff format asvsim tests benchmarks
	$(VENV)/bin/ruff check --fix asvsim tests benchmarks

clean-cache:
	find asvsim -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-cache
	rm -rf $(VENV) out build *.egg-info .pytest_cache
