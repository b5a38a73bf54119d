# The two commands of the README: `make demo` and `make test`. Both set up .venv first.
VENV ?= .venv
PY := $(VENV)/bin/python
DEMO_OUT ?= demo-output

.PHONY: setup demo test wheel bundle
setup: $(VENV)/.clr3d-installed

$(VENV)/.clr3d-installed: pyproject.toml packaging/setup-env.sh
	bash packaging/setup-env.sh $(VENV)

demo: setup
	$(VENV)/bin/clr3d demo --out $(DEMO_OUT) --force

test: setup
	QT_QPA_PLATFORM=offscreen $(PY) -m pytest -q tests

wheel: setup
	bash packaging/check-wheel.sh

bundle: setup
	bash packaging/build-bundle.sh
