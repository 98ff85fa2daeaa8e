# SUMO co-simulation prerequisites, included from the Makefile (`setup` depends on `venv`).
#
# - the Debian libraries libsumo links but does not bundle (installed only when missing);
# - .venv with pinned eclipse-sumo (sumo, netconvert, SUMO_HOME data) and libsumo, which
#   pyo3 builds against through .cargo/config.toml (PYO3_PYTHON = .venv/bin/python);
# - pinned schemathesis in the same venv, which tests/schemathesis.rs runs against the real
#   server to check that the OpenAPI document states what the server enforces.
# Idempotent: a stamp file makes a second `make setup` take well under a second.

SUMO_VERSION := 1.28.0
VENV ?= .venv
VENV_PY := $(VENV)/bin/python
VENV_STAMP := $(VENV)/.lcsim-sumo-$(SUMO_VERSION).stamp
SCHEMATHESIS_VERSION := 4.32.5
SCHEMATHESIS_STAMP := $(VENV)/.lcsim-schemathesis-$(SCHEMATHESIS_VERSION).stamp
SUMO_DEBS := libgl1 libx11-6 libxext6 libxrender1
PYTHON3 ?= python3

.PHONY: venv sumo-debs networks

## The venv with SUMO and libsumo (and the system libraries they need).
venv: sumo-debs $(VENV_STAMP) $(SCHEMATHESIS_STAMP)

sumo-debs:
	@missing=""; \
	for p in $(SUMO_DEBS); do \
		dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
		echo "sumo.mk: installing$$missing (needed by libsumo)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	fi

$(VENV_STAMP): mk/sumo.mk
	@$(PYTHON3) -c "import sysconfig, sys; sys.exit(0 if sysconfig.get_config_var('Py_ENABLE_SHARED') else 1)" || \
		{ echo "sumo.mk: $(PYTHON3) has no shared libpython (build it with --enable-shared); pyo3 cannot embed it" >&2; exit 1; }
	$(PYTHON3) -m venv $(VENV)
	$(VENV_PY) -m pip install --quiet --disable-pip-version-check \
		eclipse-sumo==$(SUMO_VERSION) libsumo==$(SUMO_VERSION)
	$(VENV_PY) -c "import libsumo, sumolib; print('sumo.mk: libsumo', libsumo.getVersion()[1], 'ready')"
	@touch $@

# A second stamp, so bumping schemathesis does not reinstall SUMO (and vice versa).
$(SCHEMATHESIS_STAMP): $(VENV_STAMP)
	$(VENV_PY) -m pip install --quiet --disable-pip-version-check \
		schemathesis==$(SCHEMATHESIS_VERSION)
	$(VENV)/bin/schemathesis --version
	@touch $@

## Regenerate sumo_networks/*.net.xml (netconvert) and the Table II route files (from params).
networks: venv
	cd sumo_networks && for c in two_lane three_lane motorway_6km osm_motorway; do ../$(VENV)/bin/netconvert -c $$c.netccfg; done
	LCSIM_BLESS=1 $(CARGO) test --lib sumo::scenario::tests::committed_route_files_match_the_code
