# Two commands do everything on a fresh machine:
#   make demo   set up .venv, install activemirror, run the main job (results under results/demo/)
#   make test   set up .venv, install activemirror with test tools, run the test suite
VENV   := .venv
PY     := $(VENV)/bin/python
PIPQ   := $(PY) -m pip install --quiet --disable-pip-version-check
STAMP  := $(VENV)/.installed

.PHONY: demo test lint bench clean setup

setup: $(STAMP)

$(STAMP): pyproject.toml
	@PYBIN=$$(sh .ci/find-python.sh) || exit 1; \
	 if [ ! -x $(PY) ]; then echo "creating $(VENV) with $$PYBIN"; "$$PYBIN" -m venv $(VENV) || exit 1; fi
	@echo "installing activemirror and its dependencies into $(VENV) (first time: a few minutes)"
	@$(PIPQ) -e '.[dev,dask]' 2>&1 | grep -v '^WARNING: Location' || true
	@$(PY) -c 'import activemirror, activemirror.fem_import' || { echo "error: installation into $(VENV) failed (see pip output above)"; exit 1; }
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/activemirror demo --out results/demo

test: $(STAMP)
	$(VENV)/bin/pytest -q

lint: $(STAMP)
	$(VENV)/bin/ruff check activemirror fem_import exudyn_model control identification studies tests benchmarks
	$(PY) tests/test_layers.py

bench: $(STAMP)
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
