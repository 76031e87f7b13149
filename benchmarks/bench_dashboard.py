"""Benchmark the dashboard: upload the full sample log in headless Chromium, time processing and the explorer.

Starts the real Streamlit server on 127.0.0.1, uploads sample_data/synthetic_run.tsv.gz
through the page, presses "Process run", then opens the explorer and waits until the
stage table and every trace of its figure are drawn.  Target (issue 5): the explorer
renders within 3 s.  Each repeat uses a fresh data folder and a fresh server, so
nothing is cached between repeats.

    python benchmarks/bench_dashboard.py [--repeat 3]
"""
import argparse
import os
import platform
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import dashboard_driver as dd  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    log = ROOT / "sample_data" / "synthetic_run.tsv.gz"
    rows = []
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp, dd.streamlit_server(Path(tmp) / "data") as url, \
                dd.chromium() as driver:
            rows.append(dd.upload_and_open_explorer(driver, url, log))
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    print(f"{stamp}; {platform.machine()}, {os.cpu_count()} cores; headless Chromium; {args.repeat} fresh servers")
    for k in ("process_s", "explorer_s"):
        v = sorted(r[k] for r in rows)
        print(f"  {k:<11} best {v[0]:.2f} s  median {v[len(v) // 2]:.2f} s  worst {v[-1]:.2f} s")


if __name__ == "__main__":
    main()
