# `make demo`: set up .venv and run the main job on embedded defaults. `make test`: the test suite.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat Makefile pyproject.toml setup.py requirements-render.txt infra/system-deps.sh | cksum | cut -d' ' -f1)
DEMO   := out/demo

.PHONY: demo test test-long setup bench clean

setup: $(STAMP)

# System libraries first (headless GL for the renderer; needs root, skipped with a hint otherwise).
# torch next: the CPU build 2.13.0 where it lies on disk, else whatever torch the index serves;
# then everything else constrained to that torch so that nothing pulls a second (CUDA) build.
# The renderer's two known problems are solved here, visibly: pyrender 0.1.45 pins PyOpenGL 3.1.0
# (no OSMesa support), so it is installed --no-deps after its real requirements with PyOpenGL
# 3.1.10 (requirements-render.txt); its use of np.infty (gone in NumPy 2) is restored by
# dresscode/render/compat.py before pyrender is imported.
# Last, the gallery's 3D viewer (@google/model-viewer, three.js inside) from npm into the venv, where
# dresscode/gallery/viewer.py finds it; without npm the gallery is written without 3D views.
$(STAMP): Makefile pyproject.toml setup.py requirements-render.txt infra/system-deps.sh
	bash infra/system-deps.sh || echo "warning: headless GL libraries missing; rendering will not work"
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0 || $(BIN)/python -m pip install -q torch
	$(BIN)/python -c "import torch; print('torch==' + torch.__version__.split('+')[0])" > $(VENV)/constraints.txt
	$(BIN)/python -m pip install -q -c $(VENV)/constraints.txt -e ".[dev,ray]"
	$(BIN)/python -m pip install -q -c $(VENV)/constraints.txt -r requirements-render.txt
	$(BIN)/python -m pip install -q --no-deps pyrender==0.1.45
	if command -v npm >/dev/null; then \
	  npm install --no-audit --no-fund --prefix $(VENV)/share/dresscode-web @google/model-viewer@4.4.0; \
	else echo "warning: npm missing; the gallery will have no 3D views"; fi
	rm -f $(VENV)/.installed-*; touch $@

demo: $(STAMP)
	$(BIN)/dresscode generate docs/examples/prompts.txt --out $(DEMO) --workers 2

test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup --timeout 900

test-long: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --timeout 1800 -m long

bench: $(STAMP)
	$(BIN)/python -m benchmarks.bench_ingest
	$(BIN)/python -m benchmarks.bench_tokenize

clean:
	rm -rf $(VENV) out .pytest_cache
