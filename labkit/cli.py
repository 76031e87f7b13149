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
                    "permeability and conductivity per stage, check them against the standard, benchmark.",
        epilog="Run 'labkit COMMAND --help' for each command's options.",
    )
    parser.add_argument("--version", action="store_true", help="print the labkit version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "process",
        help="reduce one log: records.nc, stages.csv, qc.json; prints the stage table",
        description="Read a lab log (comma/semicolon/tab delimited, decimal point or comma, optional .gz), "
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
    p.add_argument("--quiet", action="store_true", help="do not print the stage table")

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
                decimal=args.decimal,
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
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    except Exception as exc:  # last resort: no traceback for users
        if os.environ.get("LABKIT_DEBUG"):
            raise
        return _fail(f"internal error: {type(exc).__name__}: {exc} (set LABKIT_DEBUG=1 for details)", 1)
    return _fail(f"unknown command {args.command!r}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
