# The web page's end-to-end test prerequisites, included from the Makefile (`setup`
# depends on `web-test-deps`).
#
# - Debian's `chromium` (installed only when missing), the browser tests/web_page.rs drives;
# - Debian's `fonts-dejavu-core`, the font `lcsim plot --format png` draws text with
#   (tests/plot.rs checks a PNG's text);
# - pinned Playwright for Python in the same venv as SUMO, driving that system browser
#   (`executable_path`); Playwright's own browser downloads are never used.
# Idempotent: a stamp file makes a second `make setup` take well under a second.

PLAYWRIGHT_VERSION := 1.65.2
PLAYWRIGHT_STAMP := $(VENV)/.lcsim-playwright-$(PLAYWRIGHT_VERSION).stamp
WEB_DEBS := chromium fonts-dejavu-core

.PHONY: web-test-deps web-debs

web-test-deps: web-debs $(PLAYWRIGHT_STAMP)

web-debs:
	@missing=""; \
	for p in $(WEB_DEBS); do \
		dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
		echo "web.mk: installing$$missing (the browser of tests/web_page.rs, the font of PNG figures)"; \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
	fi

# After SUMO's stamp, so the venv exists; bumping Playwright reinstalls only Playwright.
$(PLAYWRIGHT_STAMP): $(VENV_STAMP)
	PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 $(VENV_PY) -m pip install --quiet --disable-pip-version-check \
		playwright==$(PLAYWRIGHT_VERSION)
	$(VENV_PY) -c "import playwright, importlib.metadata as m; print('web.mk: playwright', m.version('playwright'), 'ready')"
	@touch $@
