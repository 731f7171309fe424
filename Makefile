# Two set-up commands (see README.md):
#   make demo   set up .venv and run the main job on embedded defaults
#   make test   set up .venv and run lint + the whole test suite
PYTHON ?= python3
VENV   := .venv
STAMP  := $(VENV)/.installed

.PHONY: demo test lint venv clean

$(STAMP): pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install -q --upgrade pip
	$(VENV)/bin/python -m pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/twin demo $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check twin tests tools
	$(VENV)/bin/ruff format --check twin tests tools

test: lint
	$(VENV)/bin/python -m pytest $(ARGS); rc=$$?; \
	  if [ $$rc -eq 5 ]; then echo "pytest collected no tests: failing"; exit 1; fi; exit $$rc

clean:
	rm -rf $(VENV) out
