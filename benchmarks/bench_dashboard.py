"""Benchmark the dashboard in headless Chromium against its three speed targets.

Each repeat starts fresh Streamlit servers on 127.0.0.1, each with a fresh data folder, and has a
cache folder of its own, so nothing is carried between repeats.  Within a repeat:

``first_page_s``
    From starting the server (the browser already running) to the Upload page's title drawn.
    Target: 5 s.
``layout_s``
    From choosing sample_data/synthetic_run.tsv.gz in the file picker, once the Upload page has
    finished loading (its script no longer running), to its detected layout (the mapping table)
    drawn.  Target: 1 s.
``layout_at_once_s``
    The same, on a second fresh server, with the file chosen the moment the picker appears, while
    the first script run still imports what the later pages need.  No target: how long a user who
    is quicker than the page waits.
``process_s``
    "Load the bundled sample run" (the same log, with its configuration), then "Process run":
    the first processing in this server, to the success message.
``sample_explorer_s``
    A new session in the same browser (a page load, as a reload or a second tab makes; the
    browser's cache holds the dashboard's scripts from the explorer and its four views opened
    once before): from opening the sample's link ``/explorer?run=sample`` to the explorer drawn
    (its title, the verdict strip, and the view a link opens by default, the stage table).  The
    server processed the sample once, for the first session; this one shares it.  Target: 3 s.
``qc_view_s``, ``stress_view_s``, ``channel_view_s``
    In that session, from clicking the explorer's "QC" tab to its table of checks drawn, from
    clicking "Against closure stress" to both of its figures drawn, then from clicking "Channels
    against time" to every trace of the channel figure drawn.  No target: a view is built only
    when it is opened.
``sample_explorer_cold_s``
    The same link in a second, fresh browser (new profile, empty cache).  No target of its own:
    it adds the download and first compilation of Streamlit's and plotly.js's scripts.
``explorer_after_start_s``
    A third fresh server and data folder: the sample's link opened in the first browser (its cache
    holds the dashboard's scripts) as soon as the server answers, the server's first page: from
    that request to the explorer drawn, the sample opened in it (copied from the repeat's cache
    folder) and every import the server did not make before it served.  Target: 3 s.
``explorer_after_sample_start_s``
    With ``--launcher`` only: the same on a fourth fresh server started as ``labkit dashboard
    --sample`` starts it (``LABKIT_PRELOAD_SAMPLE=1``: its warm-up before serving also opens the
    sample). Target: 3 s.
``explorer_after_start_new_cache_s``
    The same as ``explorer_after_start_s`` with an empty cache folder too: the first start on a
    machine, where the sample is processed, not copied. No target of its own.

Every server of a repeat listens on the same port, as ``labkit dashboard`` does on 8501: the first
browser's cache (which is per origin, so per port) then holds the dashboard's scripts for the later
servers. Each repeat has its own labkit cache folder (``LABKIT_CACHE_DIR``, shared by its servers): the
sample, processed once on the second server ("Process run"), is copied from it into the later
servers' data folders (:mod:`labkit.workflows.run_cache`), as on a machine where the dashboard ran
before; the servers before that one find it empty.

``--launcher`` starts every server as ``labkit dashboard`` does (``app/launch.py``: the pages'
warm-up before the server serves); without it, ``streamlit run app/streamlit_app.py`` (the warm-up
after the first page).

``--start-only`` measures only ``first_page_s``, ``explorer_after_start_s`` and
``explorer_after_sample_start_s`` (:func:`start_repeats`), a few seconds a round.

    python benchmarks/bench_dashboard.py [--repeat 3] [--launcher] [--start-only]

Prints the best, median and worst of each, the date, the machine and its load average.
"""
import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import datetime, UTC
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import dashboard_driver as dd  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support import expected_conditions as EC  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

SAMPLE_BUTTON = "//button[.//p[text()='Load the bundled sample run']]"
TARGETS = {"first_page_s": 5.0, "layout_s": 1.0, "sample_explorer_s": 3.0, "explorer_after_start_s": 3.0,
           "explorer_after_sample_start_s": 3.0}


def until(driver, condition, timeout=180):
    return WebDriverWait(driver, timeout, poll_frequency=0.05).until(condition)


def click(driver, xpath, timeout=180):
    until(driver, EC.element_to_be_clickable((By.XPATH, xpath)), timeout).click()


def explorer_drawn(driver):
    """The explorer's title, its verdict strip with text, and the stage table drawn (the grid's canvas)."""
    until(driver, EC.presence_of_element_located((By.XPATH, "//h1[contains(., 'Run explorer')]")))
    until(driver, lambda d: "QC" in d.find_element(By.CSS_SELECTOR, ".st-key-verdict_qc").text)
    until(driver, EC.presence_of_element_located((By.CSS_SELECTOR, dd.STAGE_TABLE)))


def traces_drawn(driver, charts, traces):
    """``charts`` plotly figures on the page, ``traces`` traces drawn across them."""
    until(driver, lambda d: len(d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot")) == charts
          and len(d.find_elements(By.CSS_SELECTOR, ".js-plotly-plot .scatterlayer .trace")) >= traces)


def open_views(driver) -> tuple[float, float, float]:
    """Seconds to the "QC" view drawn, to the "Against closure stress" view, then to "Channels against time"."""
    t0 = time.perf_counter()
    dd.open_view(driver, "QC")
    until(driver, EC.presence_of_element_located((By.XPATH, "//*[@data-testid='stTable']//td[contains(., 'Ramp rate')]")))
    qc = time.perf_counter() - t0
    t0 = time.perf_counter()
    dd.open_view(driver, "Against closure stress")
    traces_drawn(driver, 2, 2)
    stress = time.perf_counter() - t0
    t0 = time.perf_counter()
    dd.open_view(driver, "Channels against time")
    traces_drawn(driver, 1, 7)
    return qc, stress, time.perf_counter() - t0


def page_idle(driver):
    """The page's script run has ended (Streamlit marks its root element with the script's state)."""
    until(driver, lambda d: d.find_element(By.CSS_SELECTOR, "[data-testid='stApp']").get_attribute(
        "data-test-script-state") == "notRunning")


def choose_log(driver, log: Path) -> float:
    """Seconds from choosing ``log`` in the picker to its detected layout drawn."""
    picker = until(driver, EC.presence_of_element_located((By.CSS_SELECTOR, dd.LOG_PICKER)))
    t0 = time.perf_counter()
    picker.send_keys(str(log))
    until(driver, EC.presence_of_element_located((By.XPATH, f"//h3[contains(., 'Detected layout of {log.name}')]")))
    until(driver, EC.presence_of_element_located((By.CSS_SELECTOR, "[data-testid='stDataFrame']")))
    return time.perf_counter() - t0


def one_repeat(log: Path, launcher: bool = False) -> dict:
    out = {}
    with tempfile.TemporaryDirectory() as tmp, dd.chromium() as first:
        cache = {"LABKIT_CACHE_DIR": str(Path(tmp) / "cache")}
        port = dd.free_port()  # every server of a repeat on one port: the browser's cache is per origin
        with dd.streamlit_server(Path(tmp) / "quick", launcher=launcher, env=cache, port=port) as url:  # a user quicker than the page
            first.get(url)
            until(first, EC.element_to_be_clickable((By.XPATH, SAMPLE_BUTTON)))
            out["layout_at_once_s"] = choose_log(first, log)
        t0 = time.perf_counter()
        with dd.streamlit_server(Path(tmp) / "data", launcher=launcher, env=cache, port=port) as url:
            first.get(url)
            until(first, EC.presence_of_element_located((By.XPATH, "//h1[contains(., 'Upload a lab run')]")))
            out["first_page_s"] = time.perf_counter() - t0
            until(first, EC.element_to_be_clickable((By.XPATH, SAMPLE_BUTTON)))
            page_idle(first)
            out["layout_s"] = choose_log(first, log)
            click(first, SAMPLE_BUTTON)  # the sample with its configuration, as the link opens it
            until(first, EC.presence_of_element_located((By.XPATH, "//p[contains(., 'from synthetic_run.toml')]")))
            t0 = time.perf_counter()
            click(first, "//button[.//p[text()='Process run']]")
            until(first, EC.presence_of_element_located((By.XPATH, "//*[contains(text(),'Processed ')]")))
            out["process_s"] = time.perf_counter() - t0
            click(first, "//a[.//*[contains(text(),'Open the run explorer')]]")
            explorer_drawn(first)
            open_views(first)  # the browser has now loaded every script the explorer uses
            link = f"{url}/explorer?run=sample"
            t0 = time.perf_counter()
            first.get(link)  # a new session in a browser that has shown the explorer
            explorer_drawn(first)
            out["sample_explorer_s"] = time.perf_counter() - t0
            out["qc_view_s"], out["stress_view_s"], out["channel_view_s"] = open_views(first)
            with dd.chromium() as fresh:
                t0 = time.perf_counter()
                fresh.get(link)
                explorer_drawn(fresh)
                out["sample_explorer_cold_s"] = time.perf_counter() - t0
        with dd.streamlit_server(Path(tmp) / "after_start", launcher=launcher, env=cache, port=port) as url:
            t0 = time.perf_counter()
            first.get(f"{url}/explorer?run=sample")
            explorer_drawn(first)
            out["explorer_after_start_s"] = time.perf_counter() - t0
        if launcher:
            with dd.streamlit_server(Path(tmp) / "after_sample_start", launcher=True,
                                     env={"LABKIT_PRELOAD_SAMPLE": "1", **cache}, port=port) as url:
                t0 = time.perf_counter()
                first.get(f"{url}/explorer?run=sample")
                explorer_drawn(first)
                out["explorer_after_sample_start_s"] = time.perf_counter() - t0
        with dd.streamlit_server(Path(tmp) / "new_cache", launcher=launcher, port=port,
                                 env={"LABKIT_CACHE_DIR": str(Path(tmp) / "new_cache_folder")}) as url:
            t0 = time.perf_counter()
            first.get(f"{url}/explorer?run=sample")
            explorer_drawn(first)
            out["explorer_after_start_new_cache_s"] = time.perf_counter() - t0
    return out


def start_repeats(repeat: int, launcher: bool) -> list[dict]:
    """``--start-only``: only the measures of a server's start, ``repeat`` rounds after one that is not
    counted (it fills the browser's cache for the port and the cache folder with the processed sample,
    which the rounds share). A round: a fresh server for ``first_page_s`` (and ``answering_s``, from
    starting it to its health check answering), one for ``explorer_after_start_s``, and with
    ``launcher`` one started with ``LABKIT_PRELOAD_SAMPLE=1`` for ``explorer_after_sample_start_s``;
    each with a fresh data folder."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp, dd.chromium() as first:
        cache, port = {"LABKIT_CACHE_DIR": str(Path(tmp) / "cache")}, dd.free_port()
        for i in range(repeat + 1):
            out = {}
            t0 = time.perf_counter()
            with dd.streamlit_server(Path(tmp) / f"{i}-first", launcher=launcher, env=cache, port=port) as url:
                out["answering_s"] = time.perf_counter() - t0
                first.get(url)
                until(first, EC.presence_of_element_located((By.XPATH, "//h1[contains(., 'Upload a lab run')]")))
                out["first_page_s"] = time.perf_counter() - t0
            starts = [("explorer_after_start_s", cache)]
            if launcher:
                starts.append(("explorer_after_sample_start_s", {"LABKIT_PRELOAD_SAMPLE": "1", **cache}))
            for name, env in starts:
                with dd.streamlit_server(Path(tmp) / f"{i}-{name}", launcher=launcher, env=env, port=port) as url:
                    t0 = time.perf_counter()
                    first.get(f"{url}/explorer?run=sample")
                    explorer_drawn(first)
                    out[name] = time.perf_counter() - t0
            if i:
                rows.append(out)
    return rows


def cpu_times():
    """The machine's CPU times (user ... steal) from /proc/stat, or None off Linux."""
    try:
        with open("/proc/stat") as f:
            return [int(x) for x in f.readline().split()[1:9]]
    except OSError:
        return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--launcher", action="store_true", help="start the servers as labkit dashboard does (app/launch.py)")
    ap.add_argument("--start-only", action="store_true",
                    help="only the first page and the explorer right after start (start_repeats)")
    args = ap.parse_args()
    log = ROOT / "sample_data" / "synthetic_run.tsv.gz"
    load_before, cpu_before = os.getloadavg(), cpu_times()
    if args.start_only:
        rows = start_repeats(args.repeat, args.launcher)
    else:
        rows = [one_repeat(log, args.launcher) for _ in range(args.repeat)]
    cpu_after = cpu_times()
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    chromium = subprocess.run([dd.CHROMIUM, "--version"], capture_output=True, text=True).stdout.strip()
    how = "app/launch.py (labkit dashboard)" if args.launcher else "streamlit run"
    print(f"{stamp}; {platform.machine()}, {os.cpu_count()} cores; {chromium}; {args.repeat} fresh servers ({how}); "
          f"load average before {load_before[0]:.2f}, after {os.getloadavg()[0]:.2f}")
    if cpu_before and cpu_after:  # busy and stolen (taken by other guests of the host) shares of the run's CPU time
        d = [a - b for a, b in zip(cpu_after, cpu_before)]
        print(f"  CPU during the run: {100 * (sum(d) - d[3] - d[4]) / sum(d):.0f} % busy, "
              f"{100 * d[7] / sum(d):.1f} % stolen by the host")
    for k in ("answering_s", "first_page_s", "layout_s", "layout_at_once_s", "process_s", "sample_explorer_s", "qc_view_s",
              "stress_view_s", "channel_view_s", "sample_explorer_cold_s", "explorer_after_start_s",
              "explorer_after_sample_start_s", "explorer_after_start_new_cache_s"):
        if k not in rows[0]:
            continue
        v = sorted(r[k] for r in rows)
        target = f"  (target {TARGETS[k]:g} s: {'met' if v[len(v) // 2] <= TARGETS[k] else 'not met'})" \
            if k in TARGETS else ""
        print(f"  {k:<33} best {v[0]:.2f} s  median {v[len(v) // 2]:.2f} s  worst {v[-1]:.2f} s{target}")


if __name__ == "__main__":
    main()
