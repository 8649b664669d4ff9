PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test lint bench bench-pyins clean

$(BIN)/deepnav: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e ".[test]"
	$(BIN)/deepnav warmup    # numba kernels of `process` compiled into the cache now, not at the first run (~40-60 s)
	touch $(BIN)/deepnav

run: $(BIN)/deepnav
	$(BIN)/deepnav paper -o out/paper

test: $(BIN)/deepnav
	$(BIN)/python -m pytest -q -n 2 || [ $$? -eq 5 ]

# pyflakes + import order ([tool.ruff] in pyproject.toml) on the whole tree
LINT_PATHS := src tests benchmarks examples
lint: $(BIN)/deepnav
	$(BIN)/ruff check $(LINT_PATHS)

bench: $(BIN)/deepnav
	$(BIN)/python benchmarks/run_all.py

# side by side with pyins (PyPI python-ins) in a separate environment, so that the
# project itself does not depend on it
bench-pyins:
	$(PY) -m venv .venv-pyins
	.venv-pyins/bin/pip install -q python-ins
	.venv-pyins/bin/pip install -q -e .
	.venv-pyins/bin/python benchmarks/bench_vs_pyins.py

clean:
	rm -rf $(VENV) .venv-pyins out
	find src -name __pycache__ -type d -prune -exec rm -rf {} +
