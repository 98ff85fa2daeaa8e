# lcsim: the two entry points are `make serve` and `make test` (see README.md).
# Every target installs what it needs and is quick when that is already done.

CARGO ?= cargo

include mk/sumo.mk
include mk/web.mk
include mk/ray.mk

.PHONY: serve test build lint docs-check setup

## Set up the machine-level prerequisites (idempotent).
setup: venv web-test-deps ray-deps
	@true

build: setup
	$(CARGO) build --release

## The main job: the REST/JSON server on http://127.0.0.1:8080 with its SQLite store.
serve: build
	@echo "lcsim: open http://127.0.0.1:8080/ (the web page; the API is under /api)"
	./target/release/lcsim serve --addr 127.0.0.1:8080 --db lcsim.sqlite

lint:
	$(CARGO) fmt --check
	$(CARGO) clippy --all-targets -- -D warnings
	$(CARGO) clippy --no-default-features --all-targets -- -D warnings

## Every test, plus formatting and lints; then the cores again without the SUMO feature
## (no Python needed), as a user without SUMO builds them.
test: setup lint
	$(CARGO) test --all-targets
	$(CARGO) test --no-default-features
