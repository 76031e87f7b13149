"""An upload staged in the session and processed through the catalog (:mod:`labkit.workflows.uploads`,
imported when first needed: the first page does not wait for the workflows), cached by hash and
settings; the layout preview of a stored file."""
from __future__ import annotations

import functools
import json
import threading
from collections import OrderedDict

import streamlit as st

from support import SAMPLE_CONFIG, SAMPLE_LOG, data_root, max_upload_mb


def _work():
    from labkit.workflows import uploads

    return uploads


def config_fluid(config_json: str) -> dict:
    """The run configuration's ``[fluid]`` settings (what the Upload page's boxes start from)."""
    return _work().config_fluid(config_json)


def effective_config(config_json: str, viscosity: str | None, salinity: float | None) -> dict:
    """The run configuration with the Upload page's overrides (:func:`labkit.workflows.uploads.effective_config`)."""
    return _work().effective_config(config_json, viscosity, salinity)


def _stored(name: str, data: bytes, config_bytes: bytes | None, config_name: str | None) -> dict:
    """Store the raw bytes once (content-addressed, read-only); what the session remembers of them."""
    work = _work()
    path, sha = work.store_upload(name, data, limit_mb=max_upload_mb(), root=data_root())
    config_json = ""
    if config_bytes:
        config_json = json.dumps(work.parse_run_config(config_bytes, config_name), sort_keys=True)
    return {"name": name, "sha256": sha, "raw_path": str(path), "config_json": config_json, "config_name": config_name}


def stage_upload(name: str, data: bytes, config_bytes: bytes | None, config_name: str | None):
    """Store the raw bytes once (content-addressed, read-only) and remember them in the session."""
    st.session_state["staged"] = _stored(name, data, config_bytes, config_name)
    st.session_state.pop("column_map_json", None)
    st.session_state.pop("mapping_note", None)


def stage_sample():
    stage_upload(SAMPLE_LOG.name, SAMPLE_LOG.read_bytes(), SAMPLE_CONFIG.read_bytes(), SAMPLE_CONFIG.name)


def sample_stored() -> dict:
    """The bundled sample (with its configuration) stored as :func:`stage_sample` stages it, outside a session."""
    return _stored(SAMPLE_LOG.name, SAMPLE_LOG.read_bytes(), SAMPLE_CONFIG.read_bytes(), SAMPLE_CONFIG.name)


@functools.cache
def sample_sha256() -> str:
    """The sha256 of the bundled sample log: its runs are processed through labkit's cache folder
    (:func:`labkit.workflows.uploads.process_upload`'s ``cache``), so a new data folder copies them."""
    return _work().file_sha256(SAMPLE_LOG)


@st.cache_data(show_spinner=False, max_entries=32)
def preview(raw_path: str, sha256: str, column_map_json: str, decimal: str | None):
    """The detected layout of a stored raw file (:func:`labkit.workflows.uploads.read_layout_of`), cached by
    its hash and the read options."""
    return _work().read_layout_of(raw_path, column_map_json, decimal)


def catalog_conflict(run: dict) -> dict | None:
    """The catalog run these bytes already are, when processing would replace its configuration."""
    work = _work()
    cfg = work.effective_config(run["config_json"], run.get("viscosity"), run.get("salinity"))
    return work.catalog_conflict(run["sha256"], cfg, work.read_options(run["column_map_json"], run.get("decimal")),
                                 root=data_root())


_RESULTS: OrderedDict[tuple, tuple] = OrderedDict()  # process-wide, like st.cache_resource
_RESULTS_LOCK = threading.Lock()


def processed(raw_path: str, sha256: str, name: str, config_json: str, column_map_json: str,
              viscosity: str | None, salinity: float | None, decimal: str | None, _progress=None, _by=None):
    """A run processed through the catalog (so dashboard uploads are catalog runs), cached by hash and settings.

    Returns ``(ReductionResult, derived folder)`` (:func:`labkit.workflows.uploads.process_upload`). The
    cache is a small process-wide LRU keyed by data folder, hash and settings (not ``st.cache_resource``:
    that replays the progress bar's calls on a cache hit, on a page where the bar does not exist).
    """
    key = (str(data_root()), sha256, config_json, column_map_json, viscosity, salinity, decimal)
    with _RESULTS_LOCK:
        if key in _RESULTS:
            _RESULTS.move_to_end(key)
            return _RESULTS[key]
    work = _work()
    value = work.process_upload(raw_path, work.effective_config(config_json, viscosity, salinity),
                                work.read_options(column_map_json, decimal), by=_by, progress=_progress,
                                root=data_root(), cache=sha256 == sample_sha256())
    with _RESULTS_LOCK:
        _RESULTS[key] = value
        while len(_RESULTS) > 8:
            _RESULTS.popitem(last=False)
    return value
