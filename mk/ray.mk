# Ray, the optional distributed engine of `lcsim report|regress --engine ray` (docs/ray.md),
# included from the Makefile (`setup` depends on `ray-deps`).
#
# - pinned Ray in the same venv as SUMO: the driver ray/lcsim_ray.py (embedded in lcsim)
#   runs with that venv's Python, and tests/ray_cluster.rs starts a local two-node cluster
#   with its `ray start`. The core package and its `client` extra (grpcio: what a
#   `ray://HOST:10001` address, Ray Client, needs); no dashboard.
# The local engine, the default, needs none of it. Idempotent: a stamp file makes a second
# `make setup` take well under a second.

RAY_VERSION := 2.60.0
RAY_STAMP := $(VENV)/.lcsim-ray-client-$(RAY_VERSION).stamp

.PHONY: ray-deps

ray-deps: $(RAY_STAMP)

# After SUMO's stamp, so the venv exists; bumping Ray reinstalls only Ray.
$(RAY_STAMP): $(VENV_STAMP)
	$(VENV_PY) -m pip install --quiet --disable-pip-version-check "ray[client]==$(RAY_VERSION)"
	RAY_USAGE_STATS_ENABLED=0 $(VENV)/bin/ray --version
	@touch $@
