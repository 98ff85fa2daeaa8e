"""The browser half of tests/web_page.rs: drives lcsim's page in headless Chromium (the
system's, through pinned Playwright) and prints what the page drew as one JSON line; the
Rust half compares it with the run's trace from the API.

Usage: web_page.py BASE_URL SCREENSHOT_DIR SWEEP_ID LEVELS_SWEEP_ID BEND_RUN_ID BEND_STEP BEND_T
       web_page.py --fleet BASE_URL SCREENSHOT_DIR RUN_ID FLEET_EGO STEP T
       web_page.py --penetration BASE_URL SCREENSHOT_DIR SWEEP_ID
(the second: a run of several egos, its replay and a switch to the fleet ego's record; the
third: a penetration sweep's figure, for two measures and groups of vehicles)
"""

import json
import os
import sys

from playwright.sync_api import sync_playwright

FLEET = len(sys.argv) > 1 and sys.argv[1] == "--fleet"
PENETRATION = len(sys.argv) > 1 and sys.argv[1] == "--penetration"
if FLEET:
    BASE, SHOTS, FLEET_RUN, FLEET_EGO, FLEET_STEP, FLEET_T = sys.argv[2:8]
elif PENETRATION:
    BASE, SHOTS, PENETRATION_SWEEP = sys.argv[2:5]
else:
    BASE, SHOTS, SWEEP, LEVELS, BEND, BEND_STEP, BEND_T = sys.argv[1:8]
CHROMIUM = os.environ.get("LCSIM_CHROMIUM", "/usr/bin/chromium")
# Bounds, not timing assertions: a SUMO run of 20 s takes well under a second.
WAIT_MS = 180_000

# What a plot group says about its data (the page's `frame()`), and every series in it.
SERIES_JS = """(svgId) => {
  const svg = document.getElementById(svgId);
  const plot = svg.querySelector("g.plot");
  if (!plot) return null;
  const d = plot.dataset;
  const series = {};
  for (const g of plot.querySelectorAll("g.series")) {
    const pts = [];
    for (const p of g.querySelectorAll("polyline"))
      for (const xy of p.getAttribute("points").trim().split(/\\s+/)) pts.push(xy.split(",").map(Number));
    series[g.dataset.series] = { n: +g.dataset.n, points: pts };
  }
  const title = svg.querySelector("text.title");
  return {
    title: title ? title.textContent : null,
    box: { x0: +d.x0, x1: +d.x1, y0: +d.y0, y1: +d.y1, left: +d.left, top: +d.top,
           width: +d.width, height: +d.height },
    series,
    vehicles: plot.querySelectorAll("g.vehicles polygon").length,
    ego: plot.querySelectorAll("g.vehicles polygon.ego").length,
    lanes: plot.querySelectorAll("g.road polyline[data-lane]").length,
  };
}"""

# The columns of Fig. 9 side by side: each one's run, rho_e and plots.
LEVELS_JS = """() => [...document.querySelectorAll("#levels-figures .level")].map((c) => ({
  run: c.dataset.run, rho: c.dataset.rho,
  ids: [...c.querySelectorAll("svg")].map((s) => s.id),
}))"""

NO_OVERFLOW_JS = """() => {
  const doc = document.documentElement;
  const form = document.getElementById("launch-form");
  const out = [];
  for (const e of form.querySelectorAll("input, select, button, label"))
    if (e.getBoundingClientRect().right > doc.clientWidth + 0.5) out.push(e.id || e.tagName);
  return { scroll: doc.scrollWidth, client: doc.clientWidth, outside: out };
}"""


def wait_until(page, expression, timeout=WAIT_MS):
    """Wait until `expression` holds in the page. Given as an arrow function, Playwright
    calls it as is; a bare expression would be evaluated by `eval` inside the page, which
    the server's Content-Security-Policy forbids (no 'unsafe-eval')."""
    page.wait_for_function(f"() => ({expression})", timeout=timeout)


def launch(page, controller):
    before = page.text_content("#live-id")
    page.select_option("#f-scenario", "paper-medium")
    page.select_option("#f-controller", controller)
    page.select_option("#f-world", "sumo")
    page.fill("#f-seed", "0")
    page.click("#launch-button")
    # This run's live view (not the previous run's) says it finished.
    wait_until(page, 
        f"document.getElementById('live-id').textContent !== {json.dumps(before)}"
        " && document.getElementById('live-status').textContent.startsWith('finished')",
        timeout=WAIT_MS,
    )
    status = page.text_content("#live-status")
    run_id = page.text_content("#live-id")
    # The run view opens by itself once the run has succeeded.
    wait_until(page, 
        f"document.getElementById('run').dataset.loaded === {json.dumps(run_id)}", timeout=WAIT_MS)
    return run_id, status


def main():
    out = {}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        console_errors = []
        page.on("console", lambda m: console_errors.append(m.text) if m.type == "error" else None)
        # Every breach of the server's Content-Security-Policy, as the browser reports it.
        page.add_init_script("""
            window.__cspViolations = [];
            document.addEventListener("securitypolicyviolation",
                (e) => window.__cspViolations.push(`${e.violatedDirective} ${e.blockedURI}`));
        """)
        response = page.goto(BASE + "/")
        out["csp"] = response.headers.get("content-security-policy")
        page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
        out["title"] = page.title()
        out["scenarios"] = page.eval_on_selector_all("#f-scenario option", "os => os.map(o => o.value)")
        # Every control of the form has a label.
        out["unlabelled"] = page.evaluate("""() => [...document.querySelectorAll(
            '#launch-form input, #launch-form select')].filter(e => !e.labels || !e.labels.length)
            .map(e => e.id)""")

        # The baseline first, then the paper's controller (so the figures show the latter).
        base_id, base_status = launch(page, "apf-mpc")
        run_id, status = launch(page, "cdt-apf-mpc")
        out.update(run_id=run_id, status=status, base_id=base_id, base_status=base_status)
        out["progress"] = page.eval_on_selector("#live-progress", "e => e.value")

        # The slider at a chosen step: the replay and Fig. 8 show that step.
        page.eval_on_selector("#slider", "e => { e.value = 60; e.dispatchEvent(new Event('input')); }")
        wait_until(page, "document.getElementById('slider-time').textContent === '3.00 s'",
                               timeout=WAIT_MS)
        out["slider_step"] = 60
        for fig in ["fig-replay", "fig-8", "fig-9-time", "fig-9-x", "fig-9-speed", "fig-u",
                    "fig-gaps", "fig-plc"]:
            out[fig] = page.evaluate(SERIES_JS, fig)
        out["run_summary"] = page.text_content("#run-summary")

        # Play advances the slider; pause stops it.
        page.eval_on_selector("#slider", "e => { e.value = 0; e.dispatchEvent(new Event('input')); }")
        page.click("#play")
        wait_until(page, "+document.getElementById('slider').value >= 5", timeout=WAIT_MS)
        page.click("#play")
        out["play_label"] = page.text_content("#play")

        # The replay's planned horizon once playback moved the slider (a step of its own).
        out["play-replay"] = page.evaluate(SERIES_JS, "fig-replay")

        shot = os.path.join(SHOTS, "page-1280x800.png")
        page.screenshot(path=shot, full_page=True)
        out["screenshots"] = [shot]

        # Fig. 10: the two runs compared.
        page.click("#runs-refresh")
        wait_until(page, 
            f"[...document.querySelectorAll('#cmp-b option')].some(o => o.value === {json.dumps(base_id)})",
            timeout=WAIT_MS)
        page.select_option("#cmp-a", run_id)
        page.select_option("#cmp-b", base_id)
        page.click("#compare-form button")
        page.wait_for_selector("#compare-figures:not([hidden]) #fig-10-r g.series", timeout=WAIT_MS)
        out["fig-10-y"] = page.evaluate(SERIES_JS, "fig-10-y")
        out["fig-10-f"] = page.evaluate(SERIES_JS, "fig-10-f")
        out["fig-10-r"] = page.evaluate(SERIES_JS, "fig-10-r")
        shot = os.path.join(SHOTS, "fig10.png")
        page.locator("#compare").screenshot(path=shot)
        out["screenshots"].append(shot)

        # The sweep view: its table, sorted by a column, and the metric's plot.
        page.click("#sweeps-refresh")
        page.click(f"#sweep-list li[data-id='{SWEEP}']")
        page.wait_for_selector("#sweep-table tbody tr", timeout=WAIT_MS)
        page.click("#sweep-table th:text-is('seed')")
        out["sweep_sort"] = page.get_attribute("#sweep-table th:text-is('seed')", "aria-sort")
        out["sweep_seeds"] = page.eval_on_selector_all(
            "#sweep-table tbody tr", "rs => rs.map(r => r.cells[5].textContent)")
        out["fig-sweep"] = page.evaluate(SERIES_JS, "fig-sweep")

        # Fig. 9 side by side: an error without a pick, then the aggressiveness sweep's
        # runs drawn from its view.
        page.evaluate("() => { for (const o of document.getElementById('levels-runs').options) o.selected = false; }")
        page.click("#levels-form button")
        page.wait_for_selector("#levels-error:not([hidden])", timeout=WAIT_MS)
        out["levels_error"] = page.text_content("#levels-error")
        page.click("#sweeps-refresh")
        page.click(f"#sweep-list li[data-id='{LEVELS}']")
        wait_until(page, 
            f"document.getElementById('sweep-id').textContent === {json.dumps(LEVELS)}", timeout=WAIT_MS)
        page.click("#sweep-levels")
        wait_until(page, 
            "document.querySelectorAll('#levels-figures .level').length === 3", timeout=WAIT_MS)
        out["levels_error_after"] = page.is_visible("#levels-error")
        levels = page.evaluate(LEVELS_JS)
        for column in levels:
            for svg_id in column.pop("ids"):
                column[svg_id.rsplit("-", 1)[1]] = page.evaluate(SERIES_JS, svg_id)
        out["levels"] = levels
        shot = os.path.join(SHOTS, "fig9-levels.png")
        page.locator("#levels").screenshot(path=shot)
        out["screenshots"].append(shot)

        # The run on a bend: its road and corridor where the recorded road puts them.
        page.click("#runs-refresh")
        page.click(f"#run-list li[data-id='{BEND}']")
        wait_until(page, 
            f"document.getElementById('run').dataset.loaded === {json.dumps(BEND)}", timeout=WAIT_MS)
        page.eval_on_selector(
            "#slider", f"e => {{ e.value = {int(BEND_STEP)}; e.dispatchEvent(new Event('input')); }}")
        wait_until(page, 
            f"document.getElementById('slider-time').textContent === {json.dumps(BEND_T)}"
            " && document.querySelector('#fig-8 g.corridor') !== null", timeout=WAIT_MS)
        out["bend-fig-8"] = page.evaluate(SERIES_JS, "fig-8")
        out["bend-replay"] = page.evaluate(SERIES_JS, "fig-replay")
        shot = os.path.join(SHOTS, "bend-fig8.png")
        page.locator("#fig-8").screenshot(path=shot)
        out["screenshots"].append(shot)

        # An API error reaches the user: a seed the API refuses.
        page.fill("#f-seed", "-1")
        page.click("#launch-button")
        page.wait_for_selector("#launch-error:not([hidden])", timeout=WAIT_MS)
        out["launch_error"] = page.text_content("#launch-error")
        out["seed_invalid"] = page.get_attribute("#f-seed", "aria-invalid")

        # A narrow window: the form fits, nothing overflows horizontally.
        page.set_viewport_size({"width": 400, "height": 800})
        page.wait_for_timeout(100)
        out["narrow"] = page.evaluate(NO_OVERFLOW_JS)
        shot = os.path.join(SHOTS, "page-400x800.png")
        page.screenshot(path=shot, full_page=False)
        out["screenshots"].append(shot)
        out["page_errors"] = errors
        out["console_errors"] = list(console_errors)
        out["csp_violations"] = page.evaluate("() => window.__cspViolations.slice()")
        # The policy is in force: a script injected inline does not run, and the browser
        # reports it (so an empty list above means the page broke no rule).
        out["inline_script_ran"] = page.evaluate("""() => {
            const s = document.createElement("script");
            s.textContent = "window.__inlineRan = true;";
            document.body.appendChild(s);
            return window.__inlineRan === true;
        }""")
        wait_until(page, "window.__cspViolations.length > 0", timeout=WAIT_MS)
        out["csp_violations_after_inline"] = page.evaluate("() => window.__cspViolations.length")

        # A link to a run (as `lcsim regress` writes for a missed target) fills the form and
        # launches nothing.
        page.goto(BASE + "/#launch?scenario=seed:7&controller=apf-mpc&world=sumo&duration_s=12&lane_rule=free")
        page.reload()
        page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
        out["launch_link"] = page.evaluate("""() => ({
            scenario: document.getElementById("f-scenario").value,
            controller: document.getElementById("f-controller").value,
            world: document.getElementById("f-world").value,
            lane_rule: document.getElementById("f-lane-rule").value,
            duration: document.getElementById("f-duration").value,
            seed: document.getElementById("f-seed").value,
        })""")
        browser.close()
    print(json.dumps(out))


# The egos drawn in a figure (each polygon's id, role, whether it is the one whose record
# the figures show, and its corners) and their labels.
EGOS_JS = """(svgId) => ({
  polygons: [...document.querySelectorAll(`#${svgId} g.vehicles polygon.ego`)].map((p) => ({
    id: p.dataset.id, role: p.dataset.role || null, selected: p.dataset.selected === "true",
    points: p.getAttribute("points").trim().split(/\\s+/).map((xy) => xy.split(",").map(Number)),
  })),
  labels: [...document.querySelectorAll(`#${svgId} text.ego-label`)].map((t) => ({
    id: t.dataset.id, rho: t.dataset.rho, text: t.textContent,
  })),
})"""


def at_step(page, step, t):
    page.eval_on_selector("#slider", f"e => {{ e.value = {int(step)}; e.dispatchEvent(new Event('input')); }}")
    wait_until(page, f"document.getElementById('slider-time').textContent === {json.dumps(t)}"
               " && document.querySelectorAll('#fig-replay g.vehicles polygon.ego').length > 1")


def drawn(page):
    out = {}
    for fig in ["fig-replay", "fig-8", "fig-9-time", "fig-9-speed"]:
        out[fig] = page.evaluate(SERIES_JS, fig)
        out[fig]["egos"] = page.evaluate(EGOS_JS, fig)
    out["run_summary"] = page.text_content("#run-summary")
    out["ego_options"] = page.eval_on_selector_all("#run-ego option", "os => os.map(o => o.value)")
    out["ego_select_visible"] = page.is_visible("#run-ego")
    return out


def fleet_main():
    """A run of several egos: every ego in the replay, labelled; a click on the fleet ego
    shows its record, the select shows the main ego's again."""
    out = {}
    loaded = lambda ego: (f"document.getElementById('run').dataset.loaded === {json.dumps(FLEET_RUN)}"
                          f" && document.getElementById('run').dataset.ego === {json.dumps(ego)}")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        console_errors = []
        page.on("console", lambda m: console_errors.append(m.text) if m.type == "error" else None)
        page.goto(BASE + "/")
        page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
        page.click(f"#run-list li[data-id='{FLEET_RUN}']")
        # The fleet run's own figures (until its view arrives the page still shows the
        # run it had open, with that run's ego).
        wait_until(page, f"document.getElementById('run').dataset.loaded === {json.dumps(FLEET_RUN)}"
                   f" && document.getElementById('run').dataset.ego !== ''")
        out["opened_ego"] = page.get_attribute("#run", "data-ego")
        at_step(page, FLEET_STEP, FLEET_T)
        out["main"] = drawn(page)
        shot = os.path.join(SHOTS, "fleet-replay-main.png")
        page.locator("#fig-replay").screenshot(path=shot)
        out["screenshots"] = [shot]

        # A click on the fleet ego in the replay: the figures are of its record.
        page.click(f"#fig-replay g.vehicles polygon.ego[data-id='{FLEET_EGO}']")
        wait_until(page, loaded(FLEET_EGO))
        at_step(page, FLEET_STEP, FLEET_T)
        out["fleet"] = drawn(page)
        shot = os.path.join(SHOTS, "fleet-replay-fleet-ego.png")
        page.locator("#fig-replay").screenshot(path=shot)
        out["screenshots"].append(shot)
        shot = os.path.join(SHOTS, "fleet-page.png")
        page.screenshot(path=shot, full_page=True)
        out["screenshots"].append(shot)

        # The select brings the main ego's record back.
        page.select_option("#run-ego", out["opened_ego"])
        wait_until(page, loaded(out["opened_ego"]))
        at_step(page, FLEET_STEP, FLEET_T)
        out["back"] = drawn(page)
        out["page_errors"] = errors
        out["console_errors"] = list(console_errors)
        browser.close()
    print(json.dumps(out))


# The penetration figure's intervals: per series, (share, low, high) in data units.
INTERVALS_JS = """() => {
  const out = {};
  for (const g of document.querySelectorAll("#fig-penetration g.plot g.series")) {
    out[g.dataset.series] = [...g.querySelectorAll("line.interval")].map((l) =>
      [+l.dataset.share, +l.dataset.lo, +l.dataset.hi]);
  }
  return out;
}"""


def penetration_main():
    """A penetration sweep: opened from the list, its figure of the default measure, then
    of another measure for the vehicles lcsim drove."""
    out = {"screenshots": []}
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 900})
        errors, console_errors = [], []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: console_errors.append(m.text) if m.type == "error" else None)
        page.goto(BASE + "/")
        page.wait_for_selector("body[data-ready=true]", timeout=WAIT_MS)
        page.click(f"#sweep-list li[data-id='{PENETRATION_SWEEP}']")
        wait_until(page, "!document.getElementById('sweep-penetration').hidden"
                   " && document.querySelector('#fig-penetration g.plot') !== null")
        out["measures"] = page.eval_on_selector_all("#pen-measure option", "os => os.map(o => o.value)")
        for name, measure, group in [("flow", "flow_veh_h", "all"),
                                     ("egos_harsh_braking", "harsh_braking_per_veh_km", "egos_only")]:
            page.select_option("#pen-measure", measure)
            page.select_option("#pen-group", group)
            out[name] = page.evaluate(SERIES_JS, "fig-penetration")
            out[name]["intervals"] = page.evaluate(INTERVALS_JS)
            shot = os.path.join(SHOTS, f"penetration-{name}.png")
            page.locator("#fig-penetration").screenshot(path=shot)
            out["screenshots"].append(shot)
        out["table_columns"] = page.eval_on_selector_all("#sweep-table thead th", "ts => ts.map(t => t.textContent)")
        out["page_errors"] = errors
        out["console_errors"] = list(console_errors)
        browser.close()
    print(json.dumps(out))


if __name__ == "__main__":
    if FLEET:
        fleet_main()
    elif PENETRATION:
        penetration_main()
    else:
        main()
