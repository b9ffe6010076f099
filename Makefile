# modbot: the README's two commands are `make demo` and `make test`; each sets up what it needs.
SHELL := /bin/bash
ENV := source devel/setup.bash &&

.PHONY: setup build demo test bench clean

setup:
	@bash scripts/setup.sh

build: setup

demo: setup
	@$(ENV) bash scripts/demo.sh

test: setup
	@$(ENV) .venv/bin/python -m pytest tests

bench: setup
	@$(ENV) for b in bench/*.py; do echo "== $$b"; python "$$b" || exit 1; done

clean:
	rm -rf build devel
