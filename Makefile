# Quick start: `make demo` and `make test` on a fresh machine.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench calibrate clean system-deps

$(STAMP): pyproject.toml setup.py viaopt/_kernels.c
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e ".[test,batch]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/viaopt robots
	$(BIN)/viaopt evaluate examples/T1.src --robot kr210
	$(BIN)/viaopt optimize examples/T1.src --robot kr210 --objective energy \
		--out build/T1_energy.src --report build/T1_energy.html
	@echo "optimized program: build/T1_energy.src, report: build/T1_energy.html"

# headless Chromium for the report test (Debian packages; installed when missing and we may)
system-deps:
	@command -v chromium >/dev/null 2>&1 || { \
		if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
			echo "installing chromium (Debian) for the report test"; \
			apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
		else echo "chromium not found and cannot be installed here: the browser test is skipped"; fi; }

test: $(STAMP) system-deps
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/evaluate.py --json

calibrate: $(STAMP)
	$(BIN)/python calibration/structures.py
	$(BIN)/python calibration/structures.py --markdown

clean:
	rm -rf $(VENV) build viaopt/_kernels.*.so
