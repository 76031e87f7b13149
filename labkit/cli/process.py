"""``labkit process``: reduce one log."""
from __future__ import annotations

import sys

from labkit.cli._common import VISCOSITY_CHOICES
from labkit.cli._display import add_units_option, terminal_progress, units_of


def add_parsers(sub) -> None:
    """Add the ``process`` command to the subparsers ``sub``."""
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
    p.add_argument("--max-decompressed-mb", type=float, metavar="MB", default=None,
                   help="largest size a .gz log or an .xlsx workbook may expand to, in MB (default: "
                        "LABKIT_MAX_DECOMPRESSED_MB, else 2048); larger input is refused with a clear error")
    p.add_argument("--uncertainty", choices=("linear", "monte-carlo", "off"), default=None,
                   help="per-stage uncertainty of k, width and kWf: linear (GUM, the default), monte-carlo "
                        "(JCGM 101, 1e5 seeded draws) or off; sensor specs from the config's [uncertainty]")
    p.add_argument("--quiet", action="store_true", help="do not print the stage table")
    p.add_argument("--strict", action="store_true",
                   help="exit with status 3 when no stage gets a permeability (the outputs are still written)")
    add_units_option(p)


def _name_likely_cause(exc, ingest_warnings) -> None:
    """Append to a reduction error the ingest warning that most likely explains it (a column that
    looks written with thousands separators), which the error line would otherwise hide."""
    from labkit.errors import IngestError

    causes = [w for w in ingest_warnings if "thousands separator" in w]
    if causes and not isinstance(exc, IngestError):
        cause = causes[0].split(": ", 1)[-1]  # without the log's name, which the error line starts with
        exc.expected = f"{exc.expected}; likely cause: {cause}" if exc.expected else f"likely cause: {cause}"


def _print_result(args, result, out, units) -> None:
    """What ``labkit process`` prints of a processed run: the log's warnings and skipped rows (stderr), the
    stage table and the QC summary (unless ``--quiet``), the files written, the files retired."""
    meta = result.metadata
    for w in meta.get("warnings", []):
        print(f"labkit: warning: {meta['source']}: {w}", file=sys.stderr)
    skipped = meta.get("skipped_rows", [])
    if skipped:
        lines = ", ".join(str(s["line"]) for s in skipped[:20]) + (" ..." if len(skipped) > 20 else "")
        from labkit.present.numbers import plural

        print(f"labkit: skipped {plural(len(skipped), 'bad row')}; line numbers: {lines}", file=sys.stderr)
    if not args.quiet:
        from labkit.present.numbers import plural
        from labkit.present.tables import format_stage_table
        from labkit.present.report import synthetic_note
        from labkit.present.summaries import qc_summary, qc_summary_lines

        note = synthetic_note(meta)
        if note:
            print(f"*** {note} ***")
        print(f"{meta['source']}: {plural(meta['row_count'], 'record')}, viscosity {meta.get('viscosity_method')}")
        print(format_stage_table(result.stages, units))
        print("\n".join(qc_summary_lines(qc_summary(result.qc, result.stages, units), out / "qc.json")))
    print(f"wrote {out / 'records.nc'}, {out / 'stages.csv'}, {out / 'qc.json'}, {out / 'run.json'}, "
          f"{out / 'manifest.json'}")
    retired = meta.get("superseded") or []
    if retired:
        from pathlib import Path

        print(f"labkit: moved the earlier run's {', '.join(Path(p).name for p in retired)} to "
              f"{Path(retired[0]).parent} (they describe the run before this one)", file=sys.stderr)


def run_process(args) -> int:
    """``labkit process``: reduce one log to records.nc, stages.csv and qc.json and print the stage table."""
    from labkit.cli._allocator import tune_for_log

    tune_for_log(args.log)  # first: numpy reads its huge-page switch when it is imported
    from labkit.storage import digest_in_background, forget_early_digest

    begun = digest_in_background(args.log)  # the log's sha256, taken while the reader's libraries are imported
    try:
        return _process(args)
    finally:  # a run that ended before its read leaves no digest behind (main() may run again in this process)
        forget_early_digest(begun)


def _process(args) -> int:
    """:func:`run_process` once the log's digest is begun."""
    import warnings

    if args.max_decompressed_mb is not None and not args.max_decompressed_mb > 0:  # checked before anything is read
        from labkit.errors import IngestError

        raise IngestError("--max-decompressed-mb must be a positive size in MB", found=args.max_decompressed_mb)

    from labkit.config import load_config
    from labkit.errors import LabkitError
    from labkit.io import IngestWarning
    from labkit.runfolder.process import no_permeability_reason, process_file

    units = None if args.quiet else units_of(args)  # the display settings matter only for the table
    config = load_config(args.config)
    if args.uncertainty:
        config = config.override("uncertainty", "method", args.uncertainty)
    from labkit.reduction.uncertainty_columns import thresholds
    from labkit.uncertainty import read_specs

    read_specs(config), thresholds(config)  # a bad [uncertainty] value fails before any reading
    ingest_warnings = []
    with warnings.catch_warnings():
        warnings.simplefilter("always", IngestWarning)  # listed in qc.json and printed below
        show = warnings.showwarning

        def collect(message, category, *rest, **kwargs):  # the others are shown as they come
            if issubclass(category, IngestWarning):
                ingest_warnings.append(str(message))
            else:
                show(message, category, *rest, **kwargs)

        warnings.showwarning = collect
        progress = terminal_progress()
        try:
            result, out = process_file(
                args.log, config=config, out_dir=args.out, viscosity_method=args.viscosity,
                salinity=args.salinity, skip_bad_rows=args.skip_bad_rows, column_map=args.column_map,
                decimal=args.decimal, compress=args.compress, sheet=args.sheet, progress=progress,
                max_decompressed_mb=args.max_decompressed_mb,
            )
        except LabkitError as exc:
            _name_likely_cause(exc, ingest_warnings)
            if getattr(exc, "bad_row", False) and not args.skip_bad_rows:
                exc.expected = f"{exc.expected}; or --skip-bad-rows to go on past bad rows and list them" \
                    if exc.expected else "--skip-bad-rows goes on past bad rows and lists them"
            raise
        finally:  # also on an error or Ctrl+C: no progress line is left behind on the terminal
            if progress is not None:
                progress("done")
    _print_result(args, result, out, units)
    meta = result.metadata
    reason = no_permeability_reason(result)
    if reason is not None:  # printed even with --quiet: the run is not usable as it stands
        print(f"labkit: warning: {meta['source']}: no stage has a permeability: {reason}", file=sys.stderr)
        return 3 if args.strict else 0
    return 0
