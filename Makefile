# Two commands: `make demo` and `make test`. Each creates .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench clean browser

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[test,service]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/grfsim paper --scale small --device cpu --out out/paper --json out/demo.json

# the dashboard's end-to-end test drives Debian's headless chromium (apt-get; sudo when not root)
browser:
	@command -v chromium >/dev/null && command -v chromedriver >/dev/null || { \
	  S=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$S apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$S apt-get install -y -qq chromium chromium-driver; }

test: $(STAMP) browser
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python bench/step.py --device cpu

clean:
	rm -rf $(VENV) out .pytest_cache
