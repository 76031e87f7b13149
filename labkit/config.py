"""Run configuration: a TOML or JSON file validated against ``schemas/run_config.schema.json``.

Every field has a default in the schema (the schema is the documentation).
Quantities are given as numbers in the field's unit (``x-unit`` in the schema)
or as strings with a unit (``"38.35 mm"``); :class:`RunConfig` holds them in SI.

>>> cfg = RunConfig.from_dict({"cell": {"flow_width": "38.35 mm"}})
>>> round(cfg.si("cell", "flow_width"), 5)
0.03835
"""
from __future__ import annotations

import copy
import hashlib
import json
import re
from functools import lru_cache
from importlib import resources
from pathlib import Path

__all__ = ["ConfigError", "RunConfig", "load_config", "load_mapping", "parse_mapping", "with_overrides",
           "validate_against_schema", "load_schema", "MAX_MAPPING_BYTES"]

#: Configuration, model-configuration and column-map files larger than this are refused unread.
MAX_MAPPING_BYTES = 1_000_000


from labkit.constants import cache_dir  # noqa: E402 - re-exported; pint's cache is there too
from labkit.errors import ConfigError  # noqa: E402 - re-exported


def _read_capped(path: Path, what: str) -> bytes:
    """The bytes of a regular file of at most :data:`MAX_MAPPING_BYTES` (never /dev/zero or a FIFO)."""
    import os
    import stat

    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            raise ConfigError(f"cannot read {what}: {kind}", file=path, expected="a TOML or JSON file")
        if st.st_size > MAX_MAPPING_BYTES:
            raise ConfigError(f"{what} is {st.st_size:,} bytes", file=path,
                              expected=f"at most {MAX_MAPPING_BYTES:,} bytes")
        with open(path, "rb") as fh:
            raw = fh.read(MAX_MAPPING_BYTES + 1)
    except OSError as exc:
        raise ConfigError(f"cannot read {what}: {exc.strerror or exc}", file=path) from None
    if len(raw) > MAX_MAPPING_BYTES:
        raise ConfigError(f"{what} is larger than {MAX_MAPPING_BYTES:,} bytes", file=path)
    return raw


def _toml_position(message: str):
    m = re.search(r"\(at line (\d+), column (\d+)\)", message)
    if not m:
        return None, None, message
    return int(m.group(1)), int(m.group(2)), message[: m.start()].rstrip()


def load_mapping(path, what="configuration", *, default_format="toml") -> dict:
    """Read a TOML or JSON file whose top level is a mapping: the one loader of labkit.

    ``.json`` is read as JSON, ``.toml`` as TOML, anything else as ``default_format``.  A file
    that is missing, not a regular file, over :data:`MAX_MAPPING_BYTES`, not UTF-8, not valid
    TOML/JSON or not a mapping raises :class:`ConfigError` naming the file, and the line and
    column where the parser gives one.  ``what`` names the file in messages.

    >>> load_mapping("missing.toml", "run configuration")
    Traceback (most recent call last):
    ...
    labkit.errors.ConfigError: missing.toml: cannot read run configuration: No such file or directory
    """
    path = Path(path)
    return parse_mapping(_read_capped(path, what), path, what, default_format=default_format)


def parse_mapping(raw: bytes, name, what="configuration", *, default_format="toml") -> dict:
    r"""Parse the bytes of a TOML or JSON document whose top level is a mapping (an upload, a file read).

    Parameters
    ----------
    raw : bytes
        The document, UTF-8 (a byte-order mark is allowed).
    name : str or path-like
        The file name the bytes came from: its suffix chooses the format (``.json`` JSON,
        ``.toml`` TOML, anything else ``default_format``) and it names the file in messages.
    what : str
        What the document is, for messages ("run configuration").

    Raises
    ------
    ConfigError
        More than :data:`MAX_MAPPING_BYTES`, not UTF-8, not valid TOML/JSON (with the line and
        column the parser gives) or not a mapping.

    >>> parse_mapping(b'[fluid]\nsalinity_wt_percent = 3.0\n', "run.toml")
    {'fluid': {'salinity_wt_percent': 3.0}}
    >>> parse_mapping(b'{"fluid": [}', "run.json")
    Traceback (most recent call last):
    ...
    labkit.errors.ConfigError: run.json, line 1, column 12: not valid JSON: Expecting value
    """
    path = Path(name)
    if len(raw) > MAX_MAPPING_BYTES:
        raise ConfigError(f"{what} is {len(raw):,} bytes", file=path, expected=f"at most {MAX_MAPPING_BYTES:,} bytes")
    suffix = path.suffix.lower()
    fmt = "json" if suffix == ".json" else "toml" if suffix == ".toml" else default_format
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} is not UTF-8 text (byte {exc.start})", file=path) from None
    try:
        if fmt == "json":
            data = json.loads(text)
        else:
            import tomllib

            data = tomllib.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"not valid JSON: {exc.msg}", file=path, line=exc.lineno, column=exc.colno) from None
    except ValueError as exc:  # tomllib.TOMLDecodeError; Python 3.11 gives the position in the text only
        line, col, msg = _toml_position(str(exc))
        raise ConfigError(f"not valid TOML: {msg}", file=path, line=line, column=col) from None
    except RecursionError:
        raise ConfigError(f"{what} is nested too deeply", file=path) from None
    if not isinstance(data, dict):
        raise ConfigError(f"{what} must be a table of keys (a JSON object); found a {type(data).__name__}",
                          file=path)
    return data


def with_overrides(data: dict | None, overrides: dict | None) -> dict:
    """A copy of a configuration mapping with ``{"section.key": value}`` overrides set.

    The one rule for overriding a field (``--viscosity``, the dashboard's boxes): the value
    replaces the field's, whatever the file said; the other fields stay as given (defaults are
    not filled in, so the result is still the user's own part).

    >>> with_overrides({"fluid": {"salinity_wt_percent": 2.0}}, {"fluid.viscosity_method": "mccain"})
    {'fluid': {'salinity_wt_percent': 2.0, 'viscosity_method': 'mccain'}}
    """
    out = copy.deepcopy(data or {})
    for dotted, value in (overrides or {}).items():
        section, key = dotted.split(".", 1)
        out.setdefault(section, {})[key] = value
    return out


@lru_cache(maxsize=8)
def load_schema(name: str) -> dict:
    """A bundled JSON schema (``labkit/schemas/<name>``) as a dict."""
    return json.loads((resources.files("labkit.schemas") / name).read_text(encoding="utf-8"))


def _validated_marker(data, schema_name: str) -> Path | None:
    """The cache file that records that this very ``data`` follows this very schema (or None: no cache).

    The key is the sha256 of labkit's version, the installed jsonschema (its location and the
    modification time of its ``__init__``: a new version is a new key, without the ~40 ms of
    reading package metadata), the schema's text and ``data`` written out with the type of every
    value, so any change to one of them is a new key.
    """
    import importlib.util
    import os

    from labkit.constants import LABKIT_VERSION

    folder = cache_dir()
    if folder is None:
        return None
    spec = importlib.util.find_spec("jsonschema")
    if spec is None or not spec.origin:
        return None
    jsonschema_version = f"{spec.origin}@{os.stat(spec.origin).st_mtime_ns}"
    text = json.dumps(data, sort_keys=True, default=lambda o: f"<{type(o).__name__}>{o!r}")
    typed = json.dumps(_typed(data), sort_keys=True)
    key = hashlib.sha256("\0".join((LABKIT_VERSION, jsonschema_version, schema_name,
                                     (resources.files("labkit.schemas") / schema_name).read_text(encoding="utf-8"),
                                     text, typed)).encode("utf-8")).hexdigest()
    return folder / "valid" / key


def _typed(value):
    """``value`` with every leaf replaced by its type name (1 and 1.0, True and 1 then differ in the key)."""
    if isinstance(value, dict):
        return {str(k): _typed(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_typed(v) for v in value]
    return type(value).__name__


def validate_against_schema(data, schema_name: str, source="configuration"):
    """Validate ``data``; raise :class:`ConfigError` naming the file and the field path.

    A document found valid is remembered in :func:`cache_dir` (an empty file named by the hash of
    the document, the schema and the versions), so the same configuration is not validated again
    by every run of a batch (importing jsonschema alone costs ~0.05 s a process); a cache that
    cannot be read or written is simply not used.
    """
    try:
        marker = _validated_marker(data, schema_name)
    except (OSError, TypeError, ValueError):
        marker = None
    if marker is not None and marker.is_file():
        return
    _validate(data, schema_name, source)
    if marker is not None:
        try:
            marker.parent.mkdir(parents=True, exist_ok=True)
            marker.touch()
        except OSError:
            return


def _validate(data, schema_name: str, source):
    import jsonschema

    schema = load_schema(schema_name)
    validator = jsonschema.Draft202012Validator(schema)
    errors = sorted(validator.iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        unknown = [u for err in errors for u in _unknown_keys(err)]
        if len(errors) == 1 and len(unknown) == 1:  # one misspelled key: its line and the closest valid key
            path, key, message = unknown[0]
            raise ConfigError(f"does not follow {schema_name}: {message}", file=source,
                              line=_key_line(source, path, key))
        parts = []
        for err in errors[:5]:
            where = ".".join(str(p) for p in err.absolute_path) or "(top level)"
            found = [m + (f" (line {n})" if (n := _key_line(source, path, key)) else "")
                     for path, key, m in _unknown_keys(err)]
            text = _reason(err)
            message = "; ".join(found) if found else (text if len(text) <= 160 else text[:150] + " ... (shortened)")
            parts.append(message if found else f"{where}: {message}")
        more = f" (and {len(errors) - 5} more)" if len(errors) > 5 else ""
        raise ConfigError(f"{source}: does not follow {schema_name}: " + "; ".join(parts) + more)


def _reason(err) -> str:
    """The message of a schema error; for a oneOf/anyOf, the message of the alternative whose type fits
    (``1e+308 is greater than the maximum of 100`` rather than ``is not valid under any of the given schemas``)."""
    if err.validator in ("oneOf", "anyOf") and err.context:
        fitting = [e for e in err.context if e.validator != "type"]
        if fitting:
            inner = ".".join(str(p) for p in fitting[0].relative_path)
            return f"{inner}: {fitting[0].message}" if inner else fitting[0].message
    return err.message


def _unknown_keys(err) -> list:
    """``[(section path, key, message)]`` for an additionalProperties error: each key the schema
    does not know, with the closest valid key (difflib) when there is one."""
    import difflib

    if err.validator != "additionalProperties" or not isinstance(err.instance, dict):
        return []
    allowed = list(err.schema.get("properties", {}))
    path = [str(p) for p in err.absolute_path]
    section = f"[{'.'.join(path)}]" if path else "the top level"
    out = []
    for key in err.instance:
        if key in allowed or any(re.search(p, key) for p in err.schema.get("patternProperties", {})):
            continue
        close = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]}?" if close else ""
        out.append((path, key, f"{section} has no key {key!r}{hint} (its keys: {', '.join(allowed)})"))
    return out


def _key_line(source, path, key):
    """The line of ``key`` in the table ``path`` of the TOML or JSON file ``source`` (None when not found)."""
    try:
        text = Path(source).read_text(encoding="utf-8-sig")
    except (OSError, ValueError, TypeError):
        return None
    if len(text) > MAX_MAPPING_BYTES:
        return None
    if str(source).lower().endswith(".json"):
        pattern = re.compile(rf'^\s*"{re.escape(key)}"\s*:')
        return next((i for i, line in enumerate(text.splitlines(), 1) if pattern.match(line)), None)
    table = ".".join(path)
    current = ""
    header = re.compile(r"^\s*\[\s*([^\]]+?)\s*\]")
    pattern = re.compile(rf"""^\s*(?:["']?){re.escape(key)}(?:["']?)\s*=""")
    for i, line in enumerate(text.splitlines(), 1):
        m = header.match(line)
        if m:
            current = m.group(1).replace('"', "").replace(" ", "")
        elif current == table and pattern.match(line):
            return i
    return None


_SI = {"in": "m", "mm": "m", "kPa": "Pa", "psi": "Pa", "lb/ft**2": "kg/m**2", "g/cm**3": "kg/m**3",
       "MPa": "Pa", "min": "s", "h": "s", "psi/min": "Pa/s", "K": "K",
       "ml/min": "m**3/s"}


def _reject_non_finite(data, source, path=""):
    """ConfigError for a NaN or infinite number anywhere (TOML has ``nan`` and ``inf`` literals)."""
    import math

    if isinstance(data, dict):
        for k, v in data.items():
            _reject_non_finite(v, source, f"{path}.{k}" if path else str(k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            _reject_non_finite(v, source, f"{path}[{i}]")
    elif isinstance(data, float) and not math.isfinite(data):
        raise ConfigError(f"{path} = {data!r} is not a finite number", file=source, expected="a finite number")


@lru_cache(maxsize=512, typed=True)
def _read_quantity(value, unit):
    """``(SI value, value in unit)`` of a configuration's quantity (a number in ``unit`` or a string with
    its own unit), read once a process: pint's parse and conversions take ~1 ms a field, and every
    configuration made (each run, override and reprocess) reads the same fields. ``typed``: True
    and 1 are different keys. An unreadable value raises and is not kept."""
    from labkit.units import parse_quantity

    q = parse_quantity(value, default_unit=unit)
    return float(q.to(_SI[unit]).magnitude), float(q.to(unit).magnitude)


def _si_value(section, key, value, field, source):
    """A quantity field in SI, finite and within the schema's bounds (also for strings with units)."""
    from labkit.units import UnitsError, expected_quantity, parse_quantity

    unit = field["x-unit"]
    where = f"{section}.{key}"
    try:
        try:
            si, lab = _read_quantity(value, unit)  # a list or table: TypeError (unhashable)
        except Exception:  # noqa: BLE001 - read again, uncached, for the error that names the field
            q = parse_quantity(value, default_unit=unit, what=where)
            si, lab = float(q.to(_SI[unit]).magnitude), float(q.to(unit).magnitude)
    except UnitsError as exc:
        raise ConfigError(exc.message, file=source, expected=exc.expected or expected_quantity(unit)) from None
    except Exception:  # pint: dimensionality and parse errors of several types
        raise ConfigError(f"{where} = {str(value)[:40]!r} is not {expected_quantity(unit).split(',')[0]}",
                          file=source, expected=expected_quantity(unit)) from None
    low, strict = field.get("exclusiveMinimum"), True
    if low is None:
        low, strict = field.get("minimum"), False
    if low is not None and (lab <= low if strict else lab < low):
        raise ConfigError(f"{where} = {str(value)[:40]!r} must be {'above' if strict else 'at least'} {low:g} {unit}",
                          file=source, expected="a positive length" if unit in ("in", "mm") and strict else None)
    return si


def _defaults(schema: dict) -> dict:
    out = {}
    for section, spec in schema["properties"].items():
        sec = {}
        for key, field in spec.get("properties", {}).items():
            if "default" in field:
                sec[key] = copy.deepcopy(field["default"])
        out[section] = sec
    return out


class RunConfig:
    """Effective configuration (file values over schema defaults), quantities in SI."""

    def __init__(self, data: dict, source: str = "defaults"):
        _reject_non_finite(data, source)  # first: the schema would call -inf "less than the minimum"
        validate_against_schema(data, "run_config.schema.json", source)
        schema = load_schema("run_config.schema.json")
        merged = _defaults(schema)
        for section, values in data.items():
            merged.setdefault(section, {}).update(values)
        self.source = source
        self.data = merged
        self._si: dict[tuple[str, str], float | None] = {}
        for section, spec in schema["properties"].items():
            for key, field in spec.get("properties", {}).items():
                if field.get("x-unit") is not None:
                    value = merged.get(section, {}).get(key)
                    self._si[(section, key)] = None if value is None else _si_value(section, key, value, field, source)

    @classmethod
    def from_dict(cls, data: dict | None = None, source: str = "configuration"):
        """A configuration from a dict of sections (``source`` names it in messages)."""
        return cls(data or {}, source)

    def si(self, section: str, key: str):
        """Value of a quantity field in SI (m, Pa, s, K, Pa/s, kg/m^2, kg/m^3)."""
        return self._si[(section, key)]

    def get(self, section: str, key: str, default=None):
        """The value of ``section.key`` in the configuration (not converted to SI), or ``default``."""
        return self.data.get(section, {}).get(key, default)

    def override(self, section: str, key: str, value):
        """A copy with one field replaced (used for CLI overrides)."""
        return RunConfig(with_overrides(self.data, {f"{section}.{key}": value}), self.source)

    def to_dict(self) -> dict:
        """A deep copy of the configuration's sections."""
        return copy.deepcopy(self.data)

    def hash(self) -> str:
        """sha256 of the effective configuration (canonical JSON)."""
        return hashlib.sha256(json.dumps(self.data, sort_keys=True, default=str).encode()).hexdigest()


def load_config(path=None, overrides: dict | None = None) -> RunConfig:
    """Load a TOML or JSON run configuration; ``None`` gives the defaults."""
    data: dict = {}
    source = "defaults"
    if path is not None:
        source = str(path)
        data = load_mapping(path, "configuration")
    return RunConfig(with_overrides(data, overrides), source)
