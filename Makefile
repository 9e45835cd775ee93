VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: install demo test test-fast lint bench reliability clean

install: $(STAMP)

$(STAMP): pyproject.toml
	@bash tools/ensure_llvm.sh
	@bash tools/ensure_chromium.sh
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

demo: install
	$(VENV)/bin/polarwater demo

test: install
	$(PY) -m pytest -n 2 --dist loadfile -q

test-fast: install
	$(PY) -m pytest -n 2 --dist loadfile -q -m "not slow"

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	bash tools/typecheck.sh

bench: install
	$(PY) -m polarwater_experiments.bench

reliability: install
	$(PY) tools/reliability_sweep.py

clean:
	rm -rf $(VENV) out
