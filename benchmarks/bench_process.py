"""Benchmark `labkit process` on the full sample run against a read-only script.

Both run as whole processes, alternately, in the same invocation; the best of
--repeat wall times and the peak resident memory (ru_maxrss of each child) are
reported.  Target (issue 2): labkit <= 1.5x the read-only script.

    python benchmarks/bench_process.py [--repeat 5]
"""
import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from datetime import datetime, UTC
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "sample_data" / "synthetic_run.tsv.gz"
CONFIG = ROOT / "sample_data" / "synthetic_run.toml"


def run_measured(cmd, env=None, cwd=None):
    """Wall time [s], CPU time (user + system of the child) [s] and peak RSS [MiB] of one child process."""
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, cwd=cwd)
    _, status, usage = os.wait4(proc.pid, 0)
    elapsed = time.perf_counter() - t0
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{cmd} failed:\n{err}")
    return elapsed, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024.0  # MiB (Linux reports KiB)


def run(cmd):
    """Wall time [s] and peak RSS [MiB] of one child process."""
    elapsed, _, rss = run_measured(cmd)
    return elapsed, rss


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--viscosity", default="auto")
    args = ap.parse_args()
    out = Path(tempfile.mkdtemp())
    labkit = [sys.executable, "-m", "labkit", "process", str(LOG), "--config", str(CONFIG), "--out", str(out),
              "--viscosity", args.viscosity, "--quiet"]
    baseline = [sys.executable, str(ROOT / "benchmarks" / "read_only_baseline.py"), str(LOG)]
    help_cmd = [sys.executable, "-m", "labkit", "--help"]
    res = {"labkit process": [], "read-only script": [], "labkit --help": []}
    run(baseline)  # warm the page cache
    for _ in range(args.repeat):
        res["read-only script"].append(run(baseline))
        res["labkit process"].append(run(labkit))
        res["labkit --help"].append(run(help_cmd))
    shutil.rmtree(out, ignore_errors=True)
    best = {k: (min(t for t, _ in v), max(m for _, m in v)) for k, v in res.items()}
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(f"{stamp}; {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"best of {args.repeat}; log {LOG.name} ({LOG.stat().st_size / 1e6:.2f} MB gz)")
    for k, (t, m) in best.items():
        print(f"  {k:<18} {t:6.3f} s   peak RSS {m:7.1f} MiB")
    ratio = best["labkit process"][0] / best["read-only script"][0]
    print(f"  ratio labkit/read-only: {ratio:.2f} (target <= 1.5)")


if __name__ == "__main__":
    main()
