# Two commands do all the set-up:  `make run` (the main job)  and  `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast docs bench fuzz soak install clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[test,docs]'
	touch $(STAMP)

install: $(STAMP)

## The paper's experiment on defaults: patterns, training, both controllers, linearisation, the miscalibrated hand calibrated from its own logs, report.
run: $(STAMP)
	$(BIN)/cybhand reproduce --out results

## The tests on both cores, a test file per worker (its fixtures built once).
test: $(STAMP)
	$(BIN)/pytest -q -n 2 --dist loadfile

## The documentation site into site/ (open site/index.html); the reference pages are generated from the code.
## The two variables silence notices that MkDocs plugins print about MkDocs' future (not build warnings).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 DISABLE_MKDOCS_2_WARNING=true $(BIN)/mkdocs build --strict --site-dir site

## The tests that take under about 10 s each (those marked slow left out), for a quick run while developing.
test-fast: $(STAMP)
	$(BIN)/pytest -q -n 2 --dist loadfile -m "not slow"

clean:
	rm -rf $(VENV) results bench-results site

## Hostile input files (not part of the tests, a few minutes): 2,000 damaged files per reader; prints the count tried per reader.
fuzz: $(STAMP)
	CYBHAND_FUZZ=long $(BIN)/pytest -q tests/test_hostile_files.py

## Long runs (not part of the tests, about 10 min on 2 cores): every shipped hand held still 10 min on its grasp, and the default hand on its planned one, ideal and realistic; bench-results/soak.json.
soak: $(STAMP)
	$(BIN)/python benchmarks/soak.py --planned --out bench-results

## Benchmarks (not part of the tests, about 8 min): bench-results/bench.json, bench.md, tracking_sweep.json.
bench: $(STAMP)
	$(BIN)/python benchmarks/bench.py --out bench-results
	$(BIN)/python benchmarks/tracking_sweep.py --out bench-results
