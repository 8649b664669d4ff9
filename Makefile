PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: run test bench clean

$(BIN)/deepnav: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e ".[test]"
	touch $(BIN)/deepnav

run: $(BIN)/deepnav
	$(BIN)/deepnav paper -o out/paper

test: $(BIN)/deepnav
	$(BIN)/python -m pytest -q -n 2 || [ $$? -eq 5 ]

bench: $(BIN)/deepnav
	$(BIN)/python benchmarks/run_all.py

clean:
	rm -rf $(VENV) out
