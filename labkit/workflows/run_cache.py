"""Processed runs kept in labkit's cache folder (:func:`labkit.constants.cache_dir`, ``runs/``), so that a
front end copies a run folder it has processed before instead of processing its log again (the
dashboard uses it for its bundled sample run, in every new data folder).

An entry is named by everything its outputs depend on: the catalog's derived key (the raw file's
sha256, the configuration hash, the processing version and the processing code's fingerprint,
:func:`labkit.catalog.keys.derived_key`), the run's name and its read options. It holds the run folder
as ``labkit process`` wrote it (with its manifest) and ``outcome.json``, the catalog's record of that
processing (:func:`labkit.catalog.processing.process_task`). An entry is used only when its manifest
still checks (every file's size and sha256) and names the same input and configuration; a copy
records where it came from in its own manifest (``copied_from``). The cache never holds, and a copy
never replaces, an input: the raw file stays in the data folder, and the copy goes into a new
``derived/<key>/<attempt>`` folder, renamed into place whole.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from pathlib import Path

from labkit.constants import cache_dir
from labkit.errors import LabkitError
from labkit.runfolder.outputs import check_manifest

__all__ = ["entry_folder", "copy_cached", "keep"]

OUTCOME = "outcome.json"


def entry_folder(run: dict, key: str) -> Path | None:
    """The cache entry of catalog run ``run`` processed under derived ``key``; None when the cache is off."""
    root = cache_dir()
    if root is None:
        return None
    extra = json.dumps([run.get("original_name"), json.loads(run.get("read_options_json") or "{}")], sort_keys=True)
    return root / "runs" / f"{key}-{hashlib.sha256(extra.encode()).hexdigest()[:16]}"


def _valid(entry: Path, run: dict, key: str) -> dict | None:
    """The entry's outcome when the entry belongs to ``run`` and its files check; None otherwise."""
    try:
        outcome = json.loads((entry / OUTCOME).read_text(encoding="utf-8"))
        manifest = check_manifest(entry)
    except (OSError, ValueError, LabkitError):
        return None
    if manifest is None or not outcome.get("ok") or outcome.get("key") != key:
        return None
    inputs = manifest.get("inputs", {})
    if inputs.get("log", {}).get("sha256") != run["raw_sha256"] \
            or inputs.get("config", {}).get("hash") != run.get("config_hash"):
        return None
    return outcome


def copy_cached(root, run: dict, key: str) -> dict | None:
    """Copy the cache entry of ``run`` into ``root/derived/<key>/<attempt>`` (written under ``.tmp-<attempt>``,
    renamed into place whole): the outcome :func:`~labkit.catalog.processing.process_task` would
    return, or None when there is no valid entry (then nothing is written)."""
    entry = entry_folder(run, key)
    if entry is None or not entry.is_dir():
        return None
    outcome = _valid(entry, run, key)
    if outcome is None:
        return None
    root = Path(root)
    attempt = f"{time.time_ns():x}-{os.getpid()}"
    base = root / "derived" / key
    tmp, final = base / f".tmp-{attempt}", base / attempt
    try:
        shutil.copytree(entry, tmp, ignore=shutil.ignore_patterns(OUTCOME))
        manifest_path = tmp / "manifest.json"
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        manifest["inputs"]["log"]["path"] = str(root / run["raw_path"])  # this data folder's raw file
        manifest["copied_from"] = {"folder": str(entry), "at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
        manifest_path.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, final)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        return None
    return dict(outcome, derived_dir=str(final.relative_to(root)))


def keep(root, run: dict, outcome: dict) -> Path | None:
    """Copy the run folder of a successful ``outcome`` into the cache (written under a temporary name,
    renamed into place whole; an entry already there is kept), and remove the entries of the same run
    name and read options under other keys (an earlier configuration or processing code): the cache
    holds one entry a run. The entry, or None when the cache is off or not writable."""
    if not outcome.get("ok"):
        return None
    entry = entry_folder(run, outcome["key"])
    if entry is None:
        return None
    if entry.is_dir():
        return entry
    tmp = entry.with_name(f".tmp-{time.time_ns():x}-{os.getpid()}")
    try:
        shutil.copytree(Path(root) / outcome["derived_dir"], tmp)
        (tmp / OUTCOME).write_text(json.dumps({k: v for k, v in outcome.items() if k != "derived_dir"}, default=str),
                                   encoding="utf-8")
        os.replace(tmp, entry)
    except OSError:  # a read-only cache, or another process kept the same entry first
        shutil.rmtree(tmp, ignore_errors=True)
        return entry if entry.is_dir() else None
    suffix = entry.name.rsplit("-", 1)[1]
    for other in entry.parent.glob(f"*-{suffix}"):
        if other != entry and not other.name.startswith("."):
            shutil.rmtree(other, ignore_errors=True)
    return entry
