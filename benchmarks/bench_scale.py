"""Scale benchmark (issue 14): `labkit process` against a read-only script on 90k, 900k and 9M records.

Generates SYNTHETIC logs of the bundled experiment (sample_data/generate_synthetic_run.py: a
250 degF MaxPROP run, holds at 290 and 2,000-10,000 psi, ~254 h) sampled every ~10 s, ~1 s and
~0.1 s (seeded, in chunks, so a 9M-record file costs bounded memory), in three variants:

* ``tsv``   tab-separated, ``h:mm:ss`` elapsed time (``h:mm:ss.s`` at 0.1 s), decimal point, as the sample;
* ``gz``    the same file gzip-compressed;
* ``semi``  semicolon-separated, decimal comma, ISO-8601 timestamps.

Each file is run ``--repeat`` times (default 3), alternately: the read-only baseline
(``benchmarks/read_only_baseline.py``, same separator and decimal mark) and ``labkit process``.
Wall time and peak RSS (``ru_maxrss`` of the child from ``os.wait4``); the median of the repeats.
Files go in a temporary folder (``--workdir`` to keep and reuse them), never in the repository.

    python benchmarks/bench_scale.py [--sizes 90k,900k,9M] [--variants tsv,gz,semi] [--repeat 3]
    python benchmarks/bench_scale.py --profile --sizes 900k,9M     # in-process time per phase
    python benchmarks/bench_scale.py --sizes 9M --variants tsv --against /tmp/main_tree  # two versions, CPU too
"""
from __future__ import annotations

import argparse
import gzip
import importlib.util
import os
import platform
import shutil
import statistics
import sys
import tempfile
import time
from datetime import datetime, UTC
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_process import run, run_measured  # noqa: E402 - wall time, CPU time, peak RSS of a child process

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "sample_data" / "synthetic_run.toml"
SEED = 1914
SIZES = {"90k": 10.15, "900k": 1.015, "9M": 0.1015}  # mean sampling interval [s]
CHUNK = 500_000
HEADER = ["Elapsed Time [hh:mm:ss]", "Pc [bar]", "Pp [bar]", "Closure Stress [bar]", "LT-321 [mm]",
          "LT-322 [mm]", "wf1 [mm]", "wf2 [mm]", "wfAVG [mm]", "A [cm²]", "Q [ml/min]", "Δp [mbar]",
          "T [°C]", "k [D]"]
NUM_FMT = ["%.2f", "%.2f", "%.2f", "%.3f", "%.3f", "%.3f", "%.3f", "%.4f", "%.5f", "%.3f", "%.4f", "%.2f", "%.1f"]


def _experiment():
    spec = importlib.util.spec_from_file_location("gen", ROOT / "sample_data" / "generate_synthetic_run.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    return gen


def _chunk_columns(gen, t, pieces, t_total, rng):
    """The 13 numeric columns (lab units) of the records at times ``t``, as the sample's generator makes them."""
    from labkit import fluids

    n = t.size
    stress, hold_idx, since, hold_end = np.empty(n), np.full(n, -1), np.zeros(n), np.zeros(n)
    for t0, t1, s0, s1, hi in pieces:
        m = (t >= t0) & (t < t1) if t1 < t_total else (t >= t0)
        stress[m] = s0 + (s1 - s0) * (t[m] - t0) / (t1 - t0)
        if hi is not None:
            hold_idx[m], since[m], hold_end[m] = hi, t[m] - t0, t1
    settle = np.where(hold_idx >= 0, np.exp(-since / 7200.0), 0.0)
    width = (gen.w_of_stress(stress) + 0.02 * settle) * 1e-3
    k = gen.k_of_stress(stress) * (1 + 0.01 * settle) * gen.DARCY
    q = np.full(n, 2.6)
    to_end = hold_end - t
    multi = (hold_idx >= 1) & (to_end <= 7200)
    q[multi] = np.array([2.0, 4.0, 6.0, 8.0])[np.clip(((7200 - to_end) // 1800).astype(int), 0, 3)[multi]]
    q = q * (1 + 0.004 * rng.standard_normal(n))
    temp_c = 121.1 + 0.3 * np.sin(2 * np.pi * t / 86400) + 0.12 * rng.standard_normal(n)
    back = 400 + 8 * np.sin(2 * np.pi * t / (37 * 3600)) + 2.5 * rng.standard_normal(n)
    closure = stress + back + 4.0 * rng.standard_normal(n)
    mu, _ = fluids.viscosity_kernel(temp_c + 273.15, back * gen.PSI + 101325.0, 2.0, "reference-grid")
    dp = q * 1e-6 / 60 * mu * gen.PORT_SPACING / (k * width * gen.FLOW_WIDTH)
    dp = dp * (1 + 0.003 * rng.standard_normal(n)) + 0.3 * rng.standard_normal(n)
    w1 = width + 0.008e-3 + 0.004e-3 * rng.standard_normal(n)
    w2 = width - 0.008e-3 + 0.004e-3 * rng.standard_normal(n)
    w1r, w2r = np.round(w1 * 1e3, 3), np.round(w2 * 1e3, 3)
    wavg = (w1r + w2r) / 2
    area = wavg * 1e-3 * gen.FLOW_WIDTH * 1e4
    dp_mbar, q_r = np.round(dp / 100, 4), np.round(q, 3)
    with np.errstate(divide="ignore", invalid="ignore"):
        k_lab = (q_r * 1e-6 / 60) * mu * gen.PORT_SPACING / (area * 1e-4 * dp_mbar * 100) / gen.DARCY
    pc, pp = closure * gen.PSI / 1e5, back * gen.PSI / 1e5
    return [pc, pp, pc - pp, (w1 + gen.OFFSET_1) * 1e3, (w2 + gen.OFFSET_2) * 1e3, w1r, w2r, wavg, area, q_r,
            dp_mbar, temp_c, k_lab]


def _time_text(t, variant, tenths):
    """Elapsed h:mm:ss (tenths of a second at 0.1 s sampling) or ISO timestamps from 2024-03-01T08:00."""
    if variant == "semi":
        start = np.datetime64("2024-03-01T08:00:00", "ms")
        stamps = start + np.round(t * (1000 if tenths else 1)).astype("int64").astype(
            "timedelta64[ms]" if tenths else "timedelta64[s]")
        return np.datetime_as_string(stamps, unit="ms" if tenths else "s").tolist()
    if tenths:
        d = np.round(t * 10).astype(np.int64)
        return [f"{v // 36000}:{(v // 600) % 60:02d}:{(v // 10) % 60:02d}.{v % 10}" for v in d.tolist()]
    s = np.round(t).astype(np.int64)
    return [f"{v // 3600}:{(v // 60) % 60:02d}:{v % 60:02d}" for v in s.tolist()]


def generate(path: Path, size: str, variant: str) -> int:
    """Write the SYNTHETIC log ``path``; returns the number of records."""
    gen = _experiment()
    dt = SIZES[size]
    pieces, t_total = gen.schedule()
    n = int(t_total / dt)
    seeds = np.random.SeedSequence([SEED, int(dt * 10000)]).spawn(n // CHUNK + 2)
    jitter = np.random.default_rng(seeds[0]).uniform(-0.06 * dt, 0.06 * dt, n - 1)
    t = np.cumsum(np.r_[0.0, dt + jitter])
    t = t[t <= t_total]
    sep, comma = (";", True) if variant == "semi" else ("\t", False)
    header = list(HEADER)
    if variant == "semi":
        header[0] = "Timestamp [ISO]"
    fmt = sep.join(NUM_FMT)
    opener = (lambda p: gzip.GzipFile(p, "wb", compresslevel=1, mtime=0)) if variant == "gz" else (lambda p: open(p, "wb"))
    with opener(path) as fh:
        fh.write(("# SYNTHETIC DATA - not a measurement. benchmarks/bench_scale.py (seed "
                  f"{SEED}), the bundled experiment sampled every ~{dt:g} s\r\n# synthetic: true\r\n"
                  + sep.join(header) + "\r\n").encode("utf-8"))
        for i, start in enumerate(range(0, t.size, CHUNK)):
            tc = t[start:start + CHUNK]
            cols = _chunk_columns(gen, tc, pieces, t_total, np.random.default_rng(seeds[i + 1]))
            times = _time_text(tc, variant, dt < 1)
            rows = zip(times, *(c.tolist() for c in cols))
            if comma:
                lines = [f"{r[0]};" + (fmt % r[1:]).replace(".", ",") for r in rows]
            else:
                lines = [f"{r[0]}\t" + fmt % r[1:] for r in rows]
            fh.write(("\r\n".join(lines) + "\r\n").encode("utf-8"))
    return int(t.size)


def _commands(log: Path, variant: str, out: Path, extra, config=CONFIG):
    baseline = [sys.executable, str(ROOT / "benchmarks" / "read_only_baseline.py"), str(log)]
    if variant == "semi":
        baseline += ["--sep", ";", "--decimal", ","]
    labkit = [sys.executable, "-m", "labkit", "process", str(log), "--config", str(config), "--out", str(out),
              "--quiet", *extra]
    return baseline, labkit


def run_cpu(cmd, tree=None):
    """Wall time [s], CPU time (user + system of the child) [s] and peak RSS [MiB] of one child process;
    ``tree``: a labkit source tree put first on ``PYTHONPATH`` (another version of labkit), started
    outside this repository so that the working directory does not shadow it."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    return run_measured(cmd, env=env, cwd=tempfile.gettempdir())


def against(args, work: Path):
    """The read-only script, this tree's labkit and the labkit of ``args.against`` run alternately on
    each log: wall, CPU and peak RSS, medians, each against the read-only script (on a loaded machine the
    CPU ratio moves less than the wall ratio)."""
    other = Path(args.against).resolve()
    sides = {"read-only script": None, "labkit (this tree)": ROOT, f"labkit ({other.name})": other}
    for size in args.sizes:
        for variant in args.variants:
            log = work / f"scale_{size}_{variant}.{'tsv.gz' if variant == 'gz' else 'csv' if variant == 'semi' else 'tsv'}"
            if not log.exists():
                generate(log, size, variant)
            res = {name: [] for name in sides}
            for i in range(args.repeat + 1):  # the first round warms the page cache and is not counted
                for name, tree in sides.items():
                    out = work / f"out_{size}_{variant}_{len(res[name])}"
                    shutil.rmtree(out, ignore_errors=True)
                    cfg = (tree or ROOT) / "sample_data" / "synthetic_run.toml"
                    baseline, labkit = _commands(log, variant, out, args.labkit_args.split(), cfg)
                    r = run_cpu(baseline if tree is None else labkit, None if tree is ROOT else tree)
                    shutil.rmtree(out, ignore_errors=True)
                    if i:
                        res[name].append(r)
            load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
            med = {name: [statistics.median(r[k] for r in v) for k in range(3)] for name, v in res.items()}
            (bw, bc, bm) = med["read-only script"]
            for name, (w, c, m) in med.items():
                print(f"| {size} | {variant} | {name} | {w:.2f} | {w / bw:.2f} | {c:.2f} | {c / bc:.2f} | "
                      f"{m:,.0f} | {m / bm:.2f} | {load} |", flush=True)


def bench(args, work: Path):
    rows = []
    for size in args.sizes:
        for variant in args.variants:
            log = work / f"scale_{size}_{variant}.{'tsv.gz' if variant == 'gz' else 'csv' if variant == 'semi' else 'tsv'}"
            if not log.exists():
                t0 = time.perf_counter()
                n = generate(log, size, variant)
                print(f"generated {log.name}: {n} records, {log.stat().st_size / 1e6:.0f} MB "
                      f"in {time.perf_counter() - t0:.0f} s", flush=True)
            out = work / f"out_{size}_{variant}"
            baseline, labkit = _commands(log, variant, out, args.labkit_args.split())
            run(baseline)  # warm the page cache
            res = {"baseline": [], "labkit": []}
            for _ in range(args.repeat):
                res["baseline"].append(run(baseline))
                # a first processing of the log: replacing the outputs of the repeat before would add the
                # kernel freeing the old records.nc's pages (~1 s for 1.5 GB at 9M records) to labkit's time
                shutil.rmtree(out, ignore_errors=True)
                res["labkit"].append(run(labkit))
            shutil.rmtree(out, ignore_errors=True)
            med = {k: (statistics.median(t for t, _ in v), statistics.median(m for _, m in v)) for k, v in res.items()}
            rows.append((size, variant, med))
            (tb, mb), (tl, ml) = med["baseline"], med["labkit"]
            load = " / ".join(f"{x:.1f}" for x in os.getloadavg())
            print(f"| {size} | {variant} | {tb:.2f} | {tl:.2f} | {tl / tb:.2f} | {mb:,.0f} | {ml:,.0f} | "
                  f"{ml / mb:.2f} | {load} |", flush=True)
    return rows


def _timed(ph, name, fn, *a, **kw):
    w, c = time.perf_counter(), time.process_time()
    out = fn(*a, **kw)
    ph[name] = (time.perf_counter() - w, time.process_time() - c)
    return out


def profile(args, work: Path):
    """In-process wall and CPU time per phase (read, reduction phases, writes) for each size (tsv variant).

    The reduction phases are called as ``labkit.reduction.reduce_run`` calls them.
    """
    import warnings

    from labkit import reduction as R
    from labkit.config import load_config
    from labkit.io import read_log, write_csv, write_netcdf
    from labkit.runfolder.process import summary_executor

    config = load_config(str(CONFIG))
    timings = {}
    for size in args.sizes:
        log = work / f"scale_{size}_tsv.tsv"
        if not log.exists():
            generate(log, size, "tsv")
        ph = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds, meta = _timed(ph, "read_log", read_log, log)
            ds, ctx = _timed(ph, "reduce_records", R.reduce_records, ds, config, ("closure_stress", "conductivity"),
                             source=meta["source"])
            segs = _timed(ph, "detect_stages", R.detect_stages, ds["time"].values, ds["closure_stress"].values,
                          rate_window=config.si("stages", "rate_window"),
                          ramp_rate_threshold=config.si("stages", "ramp_rate_threshold"),
                          min_hold=config.si("stages", "min_hold"))
            executor = summary_executor(ds.sizes["time"])  # a thread pool for large logs, as process_file
            try:
                stages, _ = _timed(ph, "summarise_stages", R.summarise_stages, ds, segs, config, ctx,
                                   executor=executor)
            finally:
                if executor is not None:
                    executor.shutdown()
            _timed(ph, "quality_checks", R.quality_checks, ds, segs, stages, config)
            for compress in (False, True):
                _timed(ph, f"write records.nc{' --compress' if compress else ''}", write_netcdf, ds,
                       work / "profile_records.nc", compress=compress)
            _timed(ph, "write stages.csv", write_csv, stages, work / "profile_stages.csv")
        timings[size] = (int(ds.sizes["time"]), ph)
        print(size, int(ds.sizes["time"]), {k: tuple(round(x, 3) for x in v) for k, v in ph.items()}, flush=True)
        del ds
    sizes = [s for s in args.sizes if s in timings]
    print("| phase | " + " | ".join(f"{s} wall s (CPU s)" for s in sizes) + " | exponent (CPU) |")
    print("|---|" + "---|" * (len(sizes) + 1))
    for phase in timings[sizes[0]][1]:
        vals = [timings[s][1][phase] for s in sizes]
        expo = ""
        if len(sizes) >= 2:
            (n0, p0), (n1, p1) = timings[sizes[-2]], timings[sizes[-1]]
            expo = f"{np.log(max(p1[phase][1], 1e-9) / max(p0[phase][1], 1e-9)) / np.log(n1 / n0):.2f}"
        print(f"| {phase} | " + " | ".join(f"{w:.2f} ({c:.2f})" for w, c in vals) + f" | {expo} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="90k,900k,9M")
    ap.add_argument("--variants", default="tsv,gz,semi")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--workdir", help="keep the generated logs here (default: a temporary folder, removed)")
    ap.add_argument("--labkit-args", default="", help="extra arguments for labkit process, e.g. '--compress'")
    ap.add_argument("--profile", action="store_true", help="time each phase in-process instead")
    ap.add_argument("--against", metavar="TREE",
                    help="also run the labkit of this source tree (e.g. an unpacked `git archive` of another "
                         "commit), alternately; prints wall, CPU and peak RSS of each against the read-only script")
    args = ap.parse_args()
    args.sizes = [s for s in args.sizes.split(",") if s]
    args.variants = [v for v in args.variants.split(",") if v]
    work = Path(args.workdir) if args.workdir else Path(tempfile.mkdtemp(prefix="labkit_scale_"))
    work.mkdir(parents=True, exist_ok=True)
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    print(f"{stamp}; {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
          f"median of {args.repeat}; load average {os.getloadavg()[0]:.1f}")
    try:
        if args.profile:
            profile(args, work)
        elif args.against:
            print("| records | variant | run | wall s | / read-only | CPU s | / read-only | peak MiB | / read-only "
                  "| load 1/5/15 min |")
            print("|---|---|---|---|---|---|---|---|---|---|")
            against(args, work)
        else:
            print("| records | variant | baseline s | labkit s | ratio | baseline MiB | labkit MiB | ratio | load 1/5/15 min |")
            print("|---|---|---|---|---|---|---|---|---|")
            bench(args, work)
    finally:
        if not args.workdir:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
