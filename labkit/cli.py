"""``labkit`` command line.  Argument parsing only: the library is imported after parsing.

Exit codes: 0 success, 2 bad input (the message names file, line, column and what
was expected), 1 an unexpected internal error (with a short message; set
``LABKIT_DEBUG=1`` for the traceback).
"""
from __future__ import annotations

import argparse
import os
import sys

VISCOSITY_CHOICES = ("auto", "iso-table", "mccain", "reference-grid", "reference")


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="labkit",
        description="Proppant-conductivity lab data (API RP 19D / ISO 13503-5): ingest logs, reduce them to "
                    "permeability and conductivity per stage, check them against the standard, validate them "
                    "against models, keep a catalog of runs and reprocess it, run the dashboard, benchmark.",
        epilog="Run 'labkit COMMAND --help' for each command's options.",
    )
    parser.add_argument("--version", action="store_true", help="print the labkit version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "process",
        help="reduce one log: records.nc, stages.csv, qc.json; prints the stage table",
        description="Read a lab log (comma/semicolon/tab delimited, decimal point or comma, optional .gz, or an "
                    ".xlsx workbook), "
                    "compute net stress, pack width, brine viscosity, Darcy permeability and conductivity per "
                    "record, detect the stress holds, summarise each hold and check the run against "
                    "API RP 19D. Writes records.nc (netCDF4, every channel and derived quantity with units), "
                    "stages.csv (one row per hold) and qc.json (checks and findings) into --out.",
    )
    p.add_argument("log", metavar="LOG", help="the lab export to process (never modified)")
    p.add_argument("--config", metavar="RUN.toml", help="run configuration (TOML or JSON; schema: "
                   "schemas/run_config.schema.json). Defaults: 1.5 in flow width, 5.0 in port spacing, 2 wt %% KCl")
    p.add_argument("--viscosity", choices=VISCOSITY_CHOICES, default=None,
                   help="brine viscosity method (default: the config's, else auto: the fastest method within "
                        "0.05 %% of the IAPWS + Mao-Duan reference over the log's range)")
    p.add_argument("--salinity", type=float, metavar="WT_PERCENT", help="KCl salinity in wt %% (default 2)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: <log name>_processed beside the log)")
    p.add_argument("--skip-bad-rows", action="store_true",
                   help="go on past unparseable rows and report how many and which lines (default: stop at the first)")
    p.add_argument("--column-map", metavar="MAP.json",
                   help="explicit header -> channel map (schema: schemas/column_map.schema.json)")
    p.add_argument("--decimal", choices=(".", ","), help="decimal mark (default: detected)")
    p.add_argument("--sheet", metavar="NAME", help="for an .xlsx workbook: the sheet to read (default: the first)")
    p.add_argument("--compress", action="store_true",
                   help="zlib-compress records.nc (about half the size, ~0.2 s slower on a 90,000-record log)")
    p.add_argument("--quiet", action="store_true", help="do not print the stage table")

    v = sub.add_parser(
        "validate",
        help="compare a processed run with a model: validation.csv and report.html",
        description="Compare the stages of a processed run (a folder written by 'labkit process', or its "
                    "stages.csv) with a model, for permeability, width and conductivity at every stage stress: "
                    "measured, model, absolute difference (measured - model) and relative difference to the "
                    "model in percent. Model stresses that do not match are interpolated (log-linear for "
                    "permeability and conductivity); stresses outside the model's range are left out and "
                    "listed, never extrapolated. Writes validation.csv and a self-contained offline "
                    "report.html. Exit status 0 whether or not the run passes (3 on FAIL with --strict); "
                    "the verdict is printed.",
    )
    v.add_argument("run", metavar="RUN_DIR_OR_STAGES_CSV")
    v.add_argument("--against", required=True, metavar="MODEL",
                   help="analytical (Li et al. 2015 with the run's parameters), thesis-dem (thesis Table 9, "
                        "DEM-FEM-CFD), thesis-lab (Table 8), tds:NAME (a bundled data sheet: "
                        "tds:maxprop-isp-g2-1630, tds:interprop-1630, tds:carboeconoprop-2040/-3050/-4070), "
                        "or PATH to a model curve (CSV or netCDF, schemas/model_curve.schema.json)")
    v.add_argument("--model-config", metavar="MODEL.toml",
                   help="analytical-model parameters (schemas/model_config.schema.json); missing ones come "
                        "from the run's config, the initial width from its lowest-stress stage")
    v.add_argument("--out", metavar="DIR", help="output folder (default: the run folder)")
    v.add_argument("--tolerance", type=float, default=10.0, metavar="PERCENT",
                   help="pass/fail tolerance on |relative difference| (default 10)")
    v.add_argument("--strict", action="store_true",
                   help="exit with status 3 when the verdict is FAIL (for scripts and batch checks)")

    r = sub.add_parser("report", help="the HTML report of a processed run (no model comparison)",
                       description="Write report.html for a processed run: stage figures against stress with "
                                   "the analytical model for context, stage table, QC findings, metadata and "
                                   "input hashes. Self-contained, works offline.")
    r.add_argument("run", metavar="RUN_DIR")
    r.add_argument("--model-config", metavar="MODEL.toml", help="analytical-model parameters for the context curve")
    r.add_argument("--out", metavar="DIR", help="output folder (default: the run folder)")

    data_help = "data folder with the catalog and raw store (default: LABKIT_DATA or ./labkit-data)"
    c = sub.add_parser("catalog", help="the run catalog: add, list, show, export",
                       description="An embedded SQLite catalog of runs beside a content-addressed, read-only raw "
                                   "store in the data folder. Adding the same bytes again is the same run.")
    c.add_argument("--data", metavar="DIR", help=data_help)
    csub = c.add_subparsers(dest="catalog_command", metavar="ACTION")
    ca = csub.add_parser("add", help="add raw logs (stored once, read-only) with their config and metadata")
    ca.add_argument("logs", nargs="+", metavar="LOG")
    ca.add_argument("--config", metavar="RUN.toml", help="run configuration for these logs")
    ca.add_argument("--meta", nargs="*", default=[], metavar="KEY=VALUE",
                    help="metadata: proppant, mesh, concentration, temperature, fluid, core_type, lab, operator, "
                         "notes, or any other key")
    ca.add_argument("--process", action="store_true", help="process the added runs right away")
    ca.add_argument("--data", metavar="DIR", help=data_help, default=argparse.SUPPRESS)
    cl = csub.add_parser("list", help="list runs")
    cl.add_argument("--where", nargs="*", default=[], metavar="KEY=VALUE",
                    help="filters on run fields (status, original_name, ...) or metadata")
    cl.add_argument("--format", choices=("table", "csv", "json"), default="table")
    cl.add_argument("--data", metavar="DIR", help=data_help, default=argparse.SUPPRESS)
    cs = csub.add_parser("show", help="one run: fields, metadata, stages, derived files")
    cs.add_argument("run_id", type=int, metavar="RUN_ID")
    cs.add_argument("--data", metavar="DIR", help=data_help, default=argparse.SUPPRESS)
    ce = csub.add_parser("export", help="stage summaries across runs (CSV or netCDF)")
    ce.add_argument("--where", nargs="*", default=[], metavar="KEY=VALUE")
    ce.add_argument("--out", required=True, metavar="FILE.csv|FILE.nc")
    ce.add_argument("--data", metavar="DIR", help=data_help, default=argparse.SUPPRESS)

    rp = sub.add_parser("reprocess", help="reprocess the runs whose raw file, config or processing version changed",
                        description="Reprocess catalog runs incrementally: only runs that are new, failed, whose "
                                    "raw file, configuration or labkit processing version changed, or whose "
                                    "outputs are missing. Goes on past failing runs (their messages are recorded) "
                                    "and prints 'processed N, skipped M, failed K'.")
    rp.add_argument("--data", metavar="DIR", help=data_help)
    rp.add_argument("--force", action="store_true", help="reprocess every run")
    rp.add_argument("--jobs", type=int, default=1, metavar="N", help="parallel worker processes (default 1)")
    rp.add_argument("--scheduler", metavar="ADDRESS",
                    help="run the tasks on an existing Dask distributed cluster (e.g. tcp://127.0.0.1:8786; "
                         "pip install 'labkit[dask]')")
    rp.add_argument("--where", nargs="*", default=[], metavar="KEY=VALUE", help="only these runs")

    dsh = sub.add_parser("dashboard", help="start the Streamlit dashboard",
                         description="Start the labkit dashboard (streamlit run app/streamlit_app.py) on "
                                     "localhost. Uploaded logs are stored, read-only and content-addressed, "
                                     "under the data folder (LABKIT_DATA or ./labkit-data).")
    dsh.add_argument("--sample", action="store_true", help="open with the bundled sample run already processed")
    dsh.add_argument("--port", type=int, default=8501, help="port (default 8501)")
    dsh.add_argument("--address", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    dsh.add_argument("--data", metavar="DIR", help="data folder (default: LABKIT_DATA or ./labkit-data)")
    dsh.add_argument("--max-upload-mb", type=float, default=200.0, help="largest accepted upload (default 200)")

    b = sub.add_parser("bench", help="benchmarks (run time against error)",
                       description="Benchmarks that print a table and write a CSV.")
    bsub = b.add_subparsers(dest="bench_command", metavar="BENCH")
    bv = bsub.add_parser("viscosity", help="time and error of each viscosity method",
                         description="For each viscosity method: time per 100,000 evaluations on a realistic "
                                     "log, and the maximum and RMS relative error against the reference over "
                                     "20-150 degC x 0.1-35 MPa (the table's own range for iso-table).")
    bv.add_argument("--out", metavar="FILE.csv", default="viscosity_bench.csv", help="CSV to write")
    bv.add_argument("--repeat", type=int, default=5, help="timing repeats; the best is kept (default 5)")
    return parser


def _fail(message: str, code: int = 2) -> int:
    print(f"labkit: error: {message}", file=sys.stderr)
    return code


def _cmd_process(args) -> int:
    import warnings

    from .config import ConfigError, load_config
    from .fluids import FluidRangeError
    from .io import IngestError, IngestWarning
    from .pipeline import format_stage_table, process_file

    try:
        config = load_config(args.config)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", IngestWarning)  # listed in qc.json and printed below
            result, out = process_file(
                args.log, config=config, out_dir=args.out, viscosity_method=args.viscosity,
                salinity=args.salinity, skip_bad_rows=args.skip_bad_rows, column_map=args.column_map,
                decimal=args.decimal, compress=args.compress, sheet=args.sheet,
            )
    except (IngestError, ConfigError, FluidRangeError) as exc:
        return _fail(str(exc))
    meta = result.metadata
    for w in meta.get("warnings", []):
        print(f"labkit: warning: {meta['source']}: {w}", file=sys.stderr)
    skipped = meta.get("skipped_rows", [])
    if skipped:
        lines = ", ".join(str(s["line"]) for s in skipped[:20]) + (" ..." if len(skipped) > 20 else "")
        print(f"labkit: skipped {len(skipped)} bad row(s) at line(s) {lines}", file=sys.stderr)
    if not args.quiet:
        print(f"{meta['source']}: {meta['row_count']} records, viscosity {meta.get('viscosity_method')}")
        print(format_stage_table(result.stages))
        counts = result.qc["counts"]
        print(f"QC: {counts['warning']} warning(s), {counts['info']} note(s); see {out / 'qc.json'}")
        for f in result.qc["findings"]:
            if f["severity"] == "warning":
                print(f"  - {f['message']}")
    print(f"wrote {out / 'records.nc'}, {out / 'stages.csv'}, {out / 'qc.json'}")
    return 0


def _cmd_validate(args) -> int:
    from .config import ConfigError
    from .models.datasets import ModelDataError
    from .pipeline import RunDataError, validate_run

    try:
        comparison, out = validate_run(args.run, args.against, model_config=args.model_config, out_dir=args.out,
                                       tolerance=args.tolerance / 100.0)
    except (RunDataError, ModelDataError, ConfigError) as exc:
        return _fail(str(exc))
    print(f"validation against {comparison.model_name} (tolerance {args.tolerance:g} %):")
    for q, s in comparison.summary.items():
        if s["n"]:
            print(f"  {q:<13} max |rel diff| {s['max_abs_rel_diff_percent']:7.2f} %  RMS "
                  f"{s['rms_rel_diff_percent']:7.2f} %  n={s['n']}  {'pass' if s['pass'] else 'FAIL'}")
        else:
            print(f"  {q:<13} no common stresses")
    for e in comparison.excluded:
        print(f"  left out: {e['quantity']} at {e['closure_stress_psi']:.0f} psi ({e['reason']})")
    print(f"verdict: {'PASS' if comparison.passed else 'FAIL'}")
    print(f"wrote {out / 'validation.csv'}, {out / 'report.html'}")
    return 3 if args.strict and not comparison.passed else 0


def _cmd_report(args) -> int:
    from .config import ConfigError
    from .pipeline import RunDataError, report_run

    try:
        out = report_run(args.run, out_dir=args.out, model_config=args.model_config)
    except (RunDataError, ConfigError) as exc:
        return _fail(str(exc))
    print(f"wrote {out / 'report.html'}")
    return 0


def _pairs(items, what="--meta"):
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{what} takes KEY=VALUE; got {item!r}")
        out[key.strip()] = value.strip()
    return out


def _cmd_catalog(args) -> int:
    import json as _json

    from .catalog import Catalog, CatalogError, reprocess
    from .config import ConfigError

    if args.catalog_command is None:
        return _fail("choose an action: labkit catalog add|list|show|export (see labkit catalog --help)")
    try:
        with Catalog(args.data) as cat:
            if args.catalog_command == "add":
                meta = _pairs(args.meta)
                ids = []
                for log in args.logs:
                    run_id, new = cat.add(log, config=args.config, meta=meta)
                    ids.append(run_id)
                    print(f"{'added' if new else 'already in the catalog:'} run {run_id}: {log}")
            elif args.catalog_command == "list":
                runs = cat.runs(_pairs(args.where, "--where"))
                rows = [{"id": r["id"], "status": r["status"], "name": r["original_name"],
                         "sha256": r["raw_sha256"][:12], "added": r["added_at"],
                         "proppant": r["meta"].get("proppant", ""), "mesh": r["meta"].get("mesh", ""),
                         "error": (r["error"] or "")[:60]} for r in runs]
                if args.format == "json":
                    print(_json.dumps(runs, indent=2, default=str))
                elif args.format == "csv":
                    import csv

                    w = csv.DictWriter(sys.stdout, fieldnames=list(rows[0]) if rows else ["id"])
                    w.writeheader()
                    w.writerows(rows)
                else:
                    _print_table(rows, ["id", "status", "name", "sha256", "added", "proppant", "mesh", "error"])
            elif args.catalog_command == "show":
                r = cat.run(args.run_id)
                for k in ("id", "status", "original_name", "raw_sha256", "raw_path", "added_at", "config_hash",
                          "labkit_version", "processing_version", "derived_key", "derived_dir", "processed_at",
                          "row_count", "viscosity_method", "error"):
                    print(f"{k:<19} {r.get(k)}")
                for k, v in sorted(r["meta"].items()):
                    print(f"meta.{k:<14} {v}")
                print(f"config              {r['config_json']}")
                if r["stages"]:
                    _print_table([{k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in st.items()
                                   if k not in ("row_json", "run_id")} for st in r["stages"]],
                                 ["stage", "kind", "closure_stress_psi", "hold_hours", "width_mm",
                                  "permeability_D", "conductivity_mDft", "n_records"])
            elif args.catalog_command == "export":
                frame = cat.stage_table(_pairs(args.where, "--where"))
                if frame.empty:
                    return _fail("no processed stages match; run 'labkit reprocess' first or relax --where")
                out = args.out
                if out.lower().endswith(".nc"):
                    import xarray as xr

                    from .io import write_netcdf

                    ds = xr.Dataset.from_dataframe(frame.reset_index(drop=True).rename_axis("row"))
                    ds.attrs.update(title="labkit catalog export: stage summaries across runs",
                                    filters=_json.dumps(_pairs(args.where, "--where")))
                    for name in ds.data_vars:
                        if ds[name].dtype == object:
                            ds[name] = ds[name].astype(str)
                    write_netcdf(ds, out)
                else:
                    from .io import write_csv

                    write_csv(frame, out)
                print(f"wrote {out}: {len(frame)} stage rows from {frame['run_id'].nunique()} run(s)")
    except (CatalogError, ConfigError, ValueError) as exc:
        return _fail(str(exc))
    if args.catalog_command == "add" and args.process:
        print(reprocess(args.data).line())
    return 0


def _print_table(rows, cols):
    if not rows:
        print("(none)")
        return
    widths = {c: max(len(c), *(len(str(r.get(c, ""))) for r in rows)) for c in cols}
    print("  ".join(c.ljust(widths[c]) for c in cols))
    for r in rows:
        print("  ".join(str(r.get(c, "")).ljust(widths[c]) for c in cols))


def _cmd_reprocess(args) -> int:
    from .catalog import CatalogError, reprocess

    if args.jobs < 1:
        return _fail("--jobs must be at least 1")
    try:
        where = _pairs(args.where, "--where")
        if args.scheduler:
            try:
                import distributed  # noqa: F401
            except ImportError:
                return _fail("--scheduler needs Dask: pip install 'labkit[dask]'")

        def progress(run, outcome):
            if not outcome["ok"]:
                print(f"  failed run {run['id']} ({run['original_name']}): {outcome['error']}", file=sys.stderr)

        summary = reprocess(args.data, force=args.force, jobs=args.jobs, scheduler=args.scheduler, where=where,
                            progress=progress)
    except (CatalogError, ValueError) as exc:
        return _fail(str(exc))
    print(summary.line())
    return 0


def _cmd_dashboard(args) -> int:
    import subprocess
    from pathlib import Path

    app = Path(__file__).resolve().parents[1] / "app" / "streamlit_app.py"
    if not app.exists():
        return _fail(f"the dashboard is not found at {app}; run labkit from a checkout of the repository "
                     "(pip install -e .)")
    try:
        import streamlit  # noqa: F401
    except ImportError:
        return _fail("the dashboard needs streamlit: pip install streamlit plotly")
    env = dict(os.environ, LABKIT_MAX_UPLOAD_MB=f"{args.max_upload_mb:g}")
    if args.sample:
        env["LABKIT_PRELOAD_SAMPLE"] = "1"
    if args.data:
        env["LABKIT_DATA"] = args.data
    cmd = [sys.executable, "-m", "streamlit", "run", str(app), "--server.port", str(args.port),
           "--server.address", args.address, "--server.headless", "true", "--browser.gatherUsageStats", "false",
           "--server.maxUploadSize", f"{max(1, int(args.max_upload_mb + 0.999))}"]
    print(f"labkit dashboard on http://{args.address}:{args.port}  (Ctrl+C to stop)")
    try:
        return subprocess.call(cmd, env=env)
    except KeyboardInterrupt:
        return 0


def _cmd_bench(args) -> int:
    if args.bench_command != "viscosity":
        return _fail("choose a benchmark: labkit bench viscosity")
    from .bench import viscosity_benchmark

    viscosity_benchmark(args.out, repeat=args.repeat)
    return 0


def main(argv=None) -> int:
    parser = _build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from . import __version__

        print(f"labkit {__version__}")
        return 0
    if args.command is None:
        parser.print_help()
        return 0
    try:
        if args.command == "process":
            return _cmd_process(args)
        if args.command == "bench":
            return _cmd_bench(args)
        if args.command == "catalog":
            return _cmd_catalog(args)
        if args.command == "reprocess":
            return _cmd_reprocess(args)
        if args.command == "dashboard":
            return _cmd_dashboard(args)
        if args.command == "validate":
            return _cmd_validate(args)
        if args.command == "report":
            return _cmd_report(args)
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except Exception as exc:  # last resort: no traceback for users
        if os.environ.get("LABKIT_DEBUG"):
            raise
        return _fail(f"internal error: {type(exc).__name__}: {exc} (set LABKIT_DEBUG=1 for details)", 1)
    return _fail(f"unknown command {args.command!r}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
