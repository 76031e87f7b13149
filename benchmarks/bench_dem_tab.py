"""Time the dashboard's "Permeability from a DEM packing" tab end to end in headless Chromium.

A Streamlit server started as ``labkit dashboard`` starts it (``app/launch.py``), with a fresh data
folder (``LABKIT_DATA``) and a fresh labkit cache folder (``LABKIT_CACHE_DIR``); pystencils' compiled
LBM kernels stay in pystencils' own cache folder, as on a machine where the tab ran before. The
browser opens the Validation page on the bundled sample run (``/validation?run=sample``, processed
by that first request), opens the tab, keeps the bundled packing (``sample_data/synthetic_dem_*.csv``,
5 closure stresses), chooses the method (default: the lattice-Boltzmann method at its default
resolution, with the resolution study, as the tab starts), and reads the predicted run time the tab
shows before the start. Then:

``measured_s``
    From clicking Compute to the results drawn: the permeability curve's heading and table, the
    heading "This run against the DEM curve" and the table under it (the differences), and the page's
    script run ended (Streamlit marks the app's root element ``notRunning``). It holds the job's start (a worker
    process: its imports, the reading of the packing), the computation, the page's rerun once the job
    ends and the validation of the run against the curve. Target (LBM at the default resolution): 300 s.
``to stress i``
    From the click to the progress bar first reading "i/N closure stresses done" (the page redraws the
    bar every :data:`long_jobs.REFRESH_SECONDS`, so each is late by up to that much).

Both are timed in the page itself (a script the benchmark installs at the click reads the bar and
looks for the results every 250 ms); the benchmark reads those times, and looks for an error on the
page, every ``--poll`` seconds (default 5), so that its own reading costs the computation little CPU.

The page showing an error (an error box on view other than a failed verdict, "✗ ... against ...",
which is a result; an exception; "Traceback"; "internal error") or the results
not drawn within ``--timeout`` ends the run with exit status 1. Developing the script:
``--method kozeny-carman`` (a closed form, computed in the page's process, no prediction shown: ~10 s
from Compute at load 5-7) or ``--resolution 3 --no-study`` (the background job's path: ~50 s at load 6).

    python benchmarks/bench_dem_tab.py [--method lbm] [--resolution R] [--no-study] [--timeout 1200]

Prints the date (UTC), the machine, Chromium's version, the load average before and after, the
predicted time shown (and the estimate's seconds computed here with the same arguments), the measured
time and the 5-minute target.
"""
import argparse
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from datetime import datetime, UTC
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_dashboard as bd  # noqa: E402 - also puts tests/ on sys.path
import dashboard_driver as dd  # noqa: E402
from selenium.common.exceptions import TimeoutException  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support import expected_conditions as EC  # noqa: E402

ROOT = HERE.parent
PARTICLES, BOX = ROOT / "sample_data" / "synthetic_dem_particles.csv", ROOT / "sample_data" / "synthetic_dem_box.csv"
TARGET_S = 300.0
SHOT = Path(tempfile.gettempdir()) / "bench_dem_tab_error.png"
TAB = "//*[@role='tab'][.//*[text()='Permeability from a DEM packing']]"
SAMPLE_BOX = "//label[.//*[contains(text(),'use the bundled synthetic DEM packing')]]"
STUDY_BOX = "//label[.//*[contains(text(),'resolution study')]]"
PREDICTION = "//*[contains(text(),'Predicted run time: about')]"
COMPUTE = ".st-key-dem_compute button"
CURVE_HEADING = "//h3[contains(., 'Permeability curve (')]"
CURVE_TABLE = f"{CURVE_HEADING}/following::*[@data-testid='stDataFrame'][1]"
VALIDATION_HEADING = "//h3[contains(., 'This run against the DEM curve')]"
VALIDATION_TABLE = f"{VALIDATION_HEADING}/following::*[@data-testid='stDataFrame'][1]"
#: what the page shows when something went wrong: st.error's box, st.exception's, a failed job's line
ERROR_CSS = "[data-testid='stAlertContentError'], [data-testid='stException']"
ERROR_WORDS = ("Traceback", "internal error", "The computation failed")
#: a failed validation verdict, drawn in an error box too ("✗ FAIL against ...", "✗ V&V 20 against ..."):
#: a result, not an error of the page
VERDICT = re.compile(r"\s*✗ .* against ")
DONE = re.compile(r"(\d+)/(\d+) closure stresses done")


class PageError(RuntimeError):
    """The page shows an error."""


def page_error(driver):
    """The error the page shows (its text), or None. Only what is on view counts (a tab not selected
    keeps its elements in the page, hidden); a failed verdict is a result."""
    boxes = [b for b in driver.find_elements(By.CSS_SELECTOR, ERROR_CSS) if b.is_displayed()]
    boxes = [b.text for b in boxes if not VERDICT.match(b.text)]
    if boxes:
        return boxes[0] or "an error box"
    body = driver.find_element(By.TAG_NAME, "body").text
    return next((w for w in ERROR_WORDS if w in body), None)


def settled(driver, pause=0.5):
    """The page's script run after an interaction has ended: a pause for the rerun to begin, then idle."""
    time.sleep(pause)
    bd.page_idle(driver)


def set_up(driver, url, method, resolution, study):
    """The Validation page on the sample run, the DEM tab, the bundled packing, ``method`` (its resolution
    box set to ``resolution`` unless None, the study box to ``study`` where the method has one). Returns
    the prediction's text shown, or None where the tab shows none (a closed form)."""
    driver.get(f"{url}/validation?run=sample")
    bd.click(driver, TAB, timeout=240)
    bd.click(driver, SAMPLE_BOX)
    settled(driver)
    dd.choose(driver, "Method", method)
    settled(driver)
    if resolution is not None:
        box = bd.until(driver, EC.presence_of_element_located((By.CSS_SELECTOR, f".st-key-dem_resolution_{method} input")))
        box.send_keys("\b" * 12 + f"{resolution:g}\n")
        settled(driver)
    studies = driver.find_elements(By.XPATH, STUDY_BOX)
    if studies:
        checked = driver.find_element(By.CSS_SELECTOR, ".st-key-dem_study input").is_selected()
        if checked != study:
            studies[0].click()
            settled(driver)
    error = page_error(driver)
    if error:
        raise PageError(error)
    shown = driver.find_elements(By.XPATH, PREDICTION)
    return shown[0].text if shown else None


def missing(driver) -> list[str]:
    """The parts of the results not drawn yet (empty once they all are)."""
    parts = {"the curve's heading": driver.find_elements(By.XPATH, CURVE_HEADING),
             "the curve's table": driver.find_elements(By.XPATH, CURVE_TABLE),
             "the validation's heading": driver.find_elements(By.XPATH, VALIDATION_HEADING),
             "the validation's table": driver.find_elements(By.XPATH, VALIDATION_TABLE),
             "the script run's end": driver.find_element(By.CSS_SELECTOR, "[data-testid='stApp']").get_attribute(
                 "data-test-script-state") == "notRunning"}
    return [name for name, there in parts.items() if not there]


#: installed in the page at the click: every 250 ms, the first time each "i/N closure stresses done" is read
#: and the time all the results are drawn, in ms after the click (the page's own clock); the cheap
#: queries run first, the XPath of the results only once their heading is there
WATCH = """
const CURVE = arguments[0], CURVE_TABLE = arguments[1], VAL = arguments[2], VAL_TABLE = arguments[3];
const DONE = /(\\d+)\\/(\\d+) closure stresses done/;
const one = (q) => document.evaluate(q, document, null, XPathResult.FIRST_ORDERED_NODE_TYPE, null).singleNodeValue;
const s = window.__labkitWatch = {t0: performance.now(), done: {}, total: null, drawn: null};
s.timer = setInterval(() => {
  const now = performance.now() - s.t0;
  for (const bar of document.querySelectorAll("[data-testid='stProgress']")) {
    const m = DONE.exec(bar.textContent);
    if (m) { s.total = +m[2]; if (!(m[1] in s.done)) s.done[m[1]] = now; }
  }
  const app = document.querySelector("[data-testid='stApp']");
  if (app && app.getAttribute("data-test-script-state") === "notRunning" && one(CURVE) && one(VAL)
      && one(CURVE_TABLE) && one(VAL_TABLE)) { s.drawn = now; clearInterval(s.timer); }
}, 250);
"""


def compute(driver, timeout, poll):
    """Click Compute; ``(seconds to the results drawn, {i: seconds to "i/N closure stresses done"}, N)``.

    The times are taken in the page (:data:`WATCH`, every 250 ms); this process reads them, and looks
    for an error on the page, every ``poll`` seconds. Reading the page through WebDriver (its text, whether
    elements are displayed) makes Chromium lay the page out: every 0.5 s that took ~25 % of a core, which
    the computation being timed then lacked."""
    button = bd.until(driver, EC.element_to_be_clickable((By.CSS_SELECTOR, COMPUTE)))
    driver.execute_script(WATCH, CURVE_HEADING, CURVE_TABLE, VALIDATION_HEADING, VALIDATION_TABLE)
    t0 = time.perf_counter()
    button.click()
    while True:
        time.sleep(poll)
        seen = driver.execute_script("const s = window.__labkitWatch; return {done: s.done, total: s.total, drawn: s.drawn};")
        done = {int(i): t / 1000 for i, t in seen["done"].items()}
        if seen["drawn"] is not None:
            return seen["drawn"] / 1000, done, seen["total"]
        error = page_error(driver)
        if error:
            raise PageError(error)
        if time.perf_counter() - t0 > timeout:
            raise PageError(f"{timeout:g} s after Compute, not drawn: {', '.join(missing(driver))}")


def voxel_method(method) -> bool:
    """Whether the tab runs ``method`` in the background (a voxel method), not as a closed form."""
    from labkit.workflows.porescale import permeability_methods

    return next(m for m in permeability_methods() if m.name == method).voxels


def estimate_here(method, resolution, study):
    """The tab's estimate computed in this process with the same arguments (seconds, basis), or None."""
    from labkit.workflows import estimates

    if not voxel_method(method):
        return None
    e = estimates.permeability_seconds(str(PARTICLES), box=str(BOX), method=method, resolution=resolution,
                                       study=study)
    return e.seconds, e.basis


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--method", default="lbm", help="the tab's method (its name: lbm, pore-network, kozeny-carman)")
    ap.add_argument("--resolution", type=float, default=None,
                    help="voxels across the median diameter (default: the method's default, the box untouched)")
    ap.add_argument("--no-study", action="store_true", help="untick the resolution study (one solve a stress)")
    ap.add_argument("--timeout", type=float, default=1200.0, help="seconds from Compute to give up [1200]")
    ap.add_argument("--poll", type=float, default=5.0,
                    help="seconds between this process's reads of the page while it runs [5]; the times are taken in the page")
    args = ap.parse_args()
    study = not args.no_study
    load_before, cpu_before = os.getloadavg(), bd.cpu_times()
    start = datetime.now(UTC)
    error = None
    with tempfile.TemporaryDirectory() as tmp, dd.chromium(width=1400, height=1800) as driver:
        env = {"LABKIT_CACHE_DIR": str(Path(tmp) / "cache")}
        with dd.streamlit_server(Path(tmp) / "data", launcher=True, env=env) as url:
            try:
                t0 = time.perf_counter()
                shown = set_up(driver, url, args.method, args.resolution, study)
                setup_s = time.perf_counter() - t0
                here = estimate_here(args.method, args.resolution, study)
                measured, done, total = compute(driver, args.timeout, args.poll)
            except (PageError, TimeoutException) as exc:
                error = str(exc).strip() or type(exc).__name__
                driver.save_screenshot(str(SHOT))
    cpu_after = bd.cpu_times()
    stamp = f"{start:%Y-%m-%d %H:%M}–{datetime.now(UTC):%H:%M} UTC"
    chromium = subprocess.run([dd.CHROMIUM, "--version"], capture_output=True, text=True).stdout.strip()
    res = f"{args.resolution:g}" if args.resolution is not None else "default"
    print(f"{stamp}; {platform.machine()}, {os.cpu_count()} cores; {chromium}; app/launch.py (labkit dashboard); "
          f"load average before {load_before[0]:.2f} / {load_before[1]:.2f} / {load_before[2]:.2f}, "
          f"after {os.getloadavg()[0]:.2f} / {os.getloadavg()[1]:.2f}")
    if cpu_before and cpu_after:
        d = [a - b for a, b in zip(cpu_after, cpu_before)]
        print(f"  CPU during the run: {100 * (sum(d) - d[3] - d[4]) / sum(d):.0f} % busy, "
              f"{100 * d[7] / sum(d):.1f} % stolen by the host")
    voxels = voxel_method(args.method)
    print(f"  DEM tab: bundled packing, method {args.method}, resolution {res}"
          + (f", resolution study {'on' if study else 'off'}" if voxels else " (a closed form)"))
    if error:
        print(f"  ERROR on the page: {error} (screenshot {SHOT})")
        sys.exit(1)
    print(f"  page ready (sample processed, tab set up): {setup_s:.1f} s")
    print(f"  predicted (shown before Compute): {shown or 'none shown'}")
    if here:
        print(f"  predicted (the same estimate computed here): {here[0]:.0f} s ({here[1]})")
    if done:
        print(f"  to each stress done (s after Compute, of {total}): "
              + ", ".join(f"{i}: {t:.0f}" for i, t in sorted(done.items()) if i))
    if args.method == "lbm" and args.resolution is None and study:
        target = f"target {TARGET_S:g} s: {'met' if measured <= TARGET_S else 'not met'}"
    else:
        target = f"the {TARGET_S:g} s target is for lbm at the default resolution with the study"
    print(f"  measured: Compute to the results drawn {measured:.1f} s ({target})")


if __name__ == "__main__":
    main()
