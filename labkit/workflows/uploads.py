"""A log uploaded to a front end (the dashboard) taken through the catalog: its bytes stored once by
sha256 and read-only, its run configuration checked, the run added to the catalog, processed when
needed and its outputs read back. A catalog run opened by its id the same way.

Every function takes the data folder (``root``: :func:`data_root` by default), the folder whose
catalog ``labkit catalog`` uses.
"""
from __future__ import annotations

import json
from pathlib import Path

from labkit.errors import LabkitError, StorageError
from labkit.config import parse_mapping, RunConfig, with_overrides
from labkit.constants import VISCOSITY_CHOICES
from labkit.storage import data_dir, safe_filename, sha256_of, store_raw
from labkit.io import load_channels, read_layout
from labkit.io.channels import load_column_map
from labkit.runfolder.outputs import load_outputs
from labkit.catalog import Catalog
from labkit.catalog import processing as catalog_processing
from labkit.workflows import run_cache

__all__ = ["viscosity_choices", "data_root", "store_upload", "parse_run_config", "config_fluid", "effective_config", "read_options",
           "catalog_conflict", "ProcessingFailed", "process_upload", "read_layout_of", "processed_catalog_run",
           "raw_path_of", "store_file", "file_sha256", "parse_column_map", "column_map_text", "known_channels", "channel_choices",
           "missing_channels"]


class ProcessingFailed(LabkitError):
    """The catalog recorded a failure for this run (its message names file, line, column)."""


def viscosity_choices() -> list[str]:
    """The viscosity methods a run may be processed with, as ``labkit process --viscosity`` offers them
    (:data:`labkit.constants.VISCOSITY_CHOICES`: ``auto`` first)."""
    return list(VISCOSITY_CHOICES)


def data_root() -> Path:
    """The data folder (:func:`labkit.storage.data_dir`), created when missing."""
    root = data_dir()
    root.mkdir(parents=True, exist_ok=True)
    return root


def store_upload(name: str, data: bytes, *, limit_mb: float, root=None) -> tuple[Path, str]:
    """Store uploaded bytes once (content-addressed, read-only): ``(path, sha256)``; a StorageError for
    more than ``limit_mb`` MB (``LABKIT_MAX_UPLOAD_MB`` in the dashboard)."""
    if len(data) > limit_mb * 1e6:
        raise StorageError(f"{name}: {len(data) / 1e6:.1f} MB is more than the {limit_mb:g} MB limit "
                           "(set LABKIT_MAX_UPLOAD_MB to change it)")
    path, sha, _ = store_raw(root or data_root(), name, data)
    return path, sha


def parse_run_config(data: bytes, name: str | None) -> dict:
    """An uploaded run configuration (TOML or JSON bytes) as its mapping, checked now with its name
    (:class:`labkit.config.RunConfig`): the errors of ``labkit process --config`` on the same file."""
    cfg = parse_mapping(data, name or "configuration", "run configuration")
    RunConfig.from_dict(cfg, source=name or "configuration")
    return cfg


def config_fluid(config_json: str) -> dict:
    """The run configuration's ``[fluid]`` settings: ``viscosity_method``, ``salinity_wt_percent`` and the
    keys the configuration gives itself (``given``)."""
    mapping = json.loads(config_json) if config_json else {}
    cfg = RunConfig.from_dict(mapping, source="configuration")
    return {"viscosity_method": cfg.get("fluid", "viscosity_method", "auto"),
            "salinity_wt_percent": float(cfg.get("fluid", "salinity_wt_percent", 2.0)),
            "given": set(mapping.get("fluid", {}))}


def effective_config(config_json: str, viscosity: str | None, salinity: float | None) -> dict:
    """The run configuration (the user's own part), with the overrides where the user made one.

    ``None`` keeps the configuration's value (:func:`labkit.config.with_overrides`, the rule of
    ``labkit process --viscosity/--salinity``).
    """
    given = {"fluid.viscosity_method": viscosity, "fluid.salinity_wt_percent": None if salinity is None
             else float(salinity)}
    return with_overrides(json.loads(config_json) if config_json else {},
                          {k: v for k, v in given.items() if v is not None})


def read_options(column_map_json: str, decimal: str | None) -> dict:
    """The catalog's read options of a run: its column map (JSON text, or empty) and decimal mark."""
    return {"column_map": json.loads(column_map_json) if column_map_json else None, "decimal": decimal}


def catalog_conflict(sha256: str, config: dict, read: dict, root=None) -> dict | None:
    """The catalog run these bytes (``sha256``) already are, when processing them with ``config`` and the
    read options ``read`` would replace its configuration; None otherwise."""

    read = {k: v for k, v in read.items() if v}
    with Catalog(root or data_root()) as cat:
        existing = cat.runs({"raw_sha256": sha256})
    if not existing:
        return None
    old = existing[0]
    same_cfg = json.loads(old.get("config_json") or "{}") == config
    same_read = json.loads(old.get("read_options_json") or "{}") == read
    return None if same_cfg and same_read else old


def process_upload(raw_path, config: dict, read: dict, *, by=None, progress=None, root=None, cache=False):
    """Add a stored log to the catalog, process it when needed and read its outputs back
    (:func:`labkit.workflows.load_outputs`): ``(ReductionResult, derived folder)``.

    ``by``: who, for the catalog's history (None: the OS user); ``progress(fraction, text)``.
    ``cache``: a run folder processed before from the same bytes, configuration, read options and
    processing code is copied from labkit's cache folder instead of processing the log again, and a
    run processed here is kept there (:mod:`labkit.workflows.run_cache`).
    A :class:`ProcessingFailed` with the catalog's message when the run could not be processed.
    """

    step = progress or (lambda *a: None)
    step(0.1, "adding the run to the catalog")
    with Catalog(root or data_root()) as cat:
        run_id, new = cat.add(raw_path, config=config, meta={"added_via": "dashboard"}, read_options=read, by=by,
                              reason="dashboard upload")
        step(0.25, "reading, reducing and writing the outputs")
        if cache:
            _process_through_cache(cat, run_id)
        run = cat.ensure_processed(run_id)
        folder = cat.root
        if run["status"] != "processed" and new:  # a failed first attempt leaves no catalog run behind
            cat.discard_failed(run_id)
    if run["status"] != "processed":
        raise ProcessingFailed(run["error"] or f"run {run_id} could not be processed")
    step(0.8, "loading the results")
    out = folder / run["derived_dir"]
    result = load_outputs(out)
    result.metadata["run_id"] = run_id
    step(1.0, "done")
    return result, str(out)


def _process_through_cache(cat, run_id: int) -> None:
    """Process catalog run ``run_id`` when it needs it, from the cache where a valid entry is there
    (:func:`labkit.workflows.run_cache.copy_cached`), else as the catalog does; keep what was processed."""
    run = cat.run(run_id)
    if not cat.needs_processing(run)[0]:
        return
    key = catalog_processing.current_key(run)
    outcome = run_cache.copy_cached(cat.root, run, key)
    if outcome is None:
        outcome = catalog_processing.process_task(*catalog_processing.task_args(cat, run, key))
        cat.finish(run, outcome)
        run_cache.keep(cat.root, run, outcome)
    else:
        cat.finish(run, outcome)


def read_layout_of(raw_path, column_map_json: str, decimal: str | None):
    """The detected layout (columns, units, delimiter, ...) of a stored log, from its head only
    (:func:`labkit.io.read_layout`: the time does not grow with the file)."""
    return read_layout(raw_path, **read_options(column_map_json, decimal))


def processed_catalog_run(run_id: int, root=None) -> dict:
    """The catalog's row of run ``run_id``; a LabkitError in plain words when it was removed or is not
    processed (the catalog's own error when there is no such run)."""

    with Catalog(root or data_root()) as cat:
        if not cat.runs({"id": int(run_id)}, include_removed=True):  # said without the database's address
            raise LabkitError(f"no such run: there is no run {int(run_id)} in this dashboard's catalog",
                              expected="run=sample, or the id of a processed run (the Catalog page lists them)")
        row = cat.run(int(run_id))
    if row.get("removed_at"):
        raise LabkitError(f"catalog run {row['id']} was removed on {row['removed_at']}",
                          expected=f"a run of the catalog (labkit catalog restore {row['id']} brings it back)")
    if row["status"] != "processed":
        raise LabkitError(f"catalog run {row['id']} is {row['status']}, not processed"
                          + (f": {row['error']}" if row.get("error") else ""))
    return row


def raw_path_of(row: dict) -> str:
    """Where the raw file of a catalog row is stored (its ``raw_path`` is relative to the data folder)."""
    return str(data_dir() / row["raw_path"])


def store_file(name: str, data: bytes, root=None) -> tuple[Path, str]:
    """Bytes a front end was given (a model curve, a packing) stored once under their sha256, read-only,
    under a safe form of ``name``: ``(path, sha256)``."""
    path, sha, _ = store_raw(root or data_root(), safe_filename(name), data)
    return path, sha


def file_sha256(path) -> str:
    """The sha256 of a file's bytes (hex), as the catalog and run.json record inputs."""
    return sha256_of(path)


def parse_column_map(data: bytes, name: str) -> dict:
    """An uploaded column-map file (JSON or TOML bytes, ``schemas/column_map.schema.json``) as the read
    option ``column_map``: the errors of ``labkit process --column-map`` on the same file, naming it."""
    import tempfile

    suffix = ".toml" if str(name).lower().endswith(".toml") else ".json"
    with tempfile.TemporaryDirectory(prefix="labkit-column-map-") as tmp:
        path = Path(tmp) / (Path(str(name)).stem + suffix)
        path.write_bytes(data)
        try:
            return load_column_map(path)
        except LabkitError as exc:  # named by the upload's name, not the temporary copy
            raise type(exc)(str(exc).replace(str(path), str(name))) from None


def column_map_text(column_map: dict) -> str:
    """A column map as the file ``labkit process --column-map`` reads (JSON, headers in the file's order)."""
    return json.dumps({"columns": column_map.get("columns", {}), "ignore": column_map.get("ignore", [])},
                      indent=2, ensure_ascii=False) + "\n"


def known_channels() -> dict:
    """Every channel labkit recognises (``schemas/channels.json``): name -> its ``description``,
    ``default_unit``, ``required`` and ``aliases`` (the header spellings it reads)."""
    return load_channels()


def channel_choices() -> dict:
    """Every channel of ``schemas/channels.json`` -> its choice as a person reads it:
    ``"lvdt_1: raw width-sensor reading, side 1 (needs its zero offset)"``."""
    return {name: f"{name}: {spec['description']}" for name, spec in load_channels().items()}


#: what processing a log needs, as ``labkit process`` derives it (net stress and conductivity)
_TARGETS = ("closure_stress", "conductivity")


def missing_channels(channels) -> list[str]:
    """The channels a log mapped to ``channels`` lacks for ``labkit process``, in words (empty: none).

    Derived channels count as given where their inputs are (net stress from closure and pore
    pressure, the pack width from the width sensors); ``time`` is always needed.
    """
    import re

    from labkit.reduction.steps import plan_steps

    specs = load_channels()
    have = set(channels)
    _, missing = plan_steps(have, _TARGETS)
    if "time" not in have:
        missing.insert(0, "time")
    out = []
    for item in missing:
        names = [n.strip() for n in re.sub(r"\s*\(for [^)]*\)", "", item).split(" or ")]
        if set(names) <= {"width_1", "width_2"}:  # the pack width: a width sensor, either side, or the mean
            said = "the pack width (a width sensor lvdt_1 or lvdt_2, a width width_1 or width_2, or the mean width)"
        else:
            said = " or ".join(f"the {specs[n]['description'].split(',')[0]} ({n})" if n in specs else n
                               for n in names)
        if said not in out:
            out.append(said)
    return out
