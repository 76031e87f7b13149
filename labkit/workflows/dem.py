"""An API RP 19D test in silico: ``labkit simulation pack`` and ``labkit simulation conductivity-test``.

:func:`pack` reads a proppant description (:mod:`labkit.models.dem.proppant`), makes the packing
with the DEM engine (:mod:`labkit.models.dem.engine`, LAMMPS): a simple-cubic column, or grains
poured by gravity into a laterally periodic cell, then loads it between two platens to each
closure stress in turn, and writes the packings in labkit's DEM export format:

* ``particles.csv``: one grain a row at each stress (closure stress [psi], x, y, z, radius [mm]);
* ``box.csv``: one row a stress (closure stress [psi], platen bottom, platen top, flow length,
  flow width [mm]); top - bottom is the pack width, embedment included (the platen contact's
  Hertz overlap with the combined modulus of grain and formation);
* ``pack.json``: per stress the platen stresses reached, the kinetic energy at rest and its
  threshold, the steps and the run time; the engine, the seed and the proppant file's sha256.

* ``manifest.json``: each file's sha256, size and ``written_by: pack``, and the proppant file's
  sha256; the folder is written as one unit under its FolderLock (:func:`pack_seeds`).

With several seeds (:func:`pack_seeds`) each seed's files are ``particles_seed<N>.csv``,
``box_seed<N>.csv`` and ``pack_seed<N>.json``. These are the files ``labkit simulation import
--kind dem --box box.csv`` and ``labkit simulation permeability --box box.csv`` read. :func:`conductivity_test` packs, loads and computes the
permeability at each stress (:func:`labkit.workflows.porescale.dem_permeability`), giving a
``labkit-model-curve/1`` file that ``labkit validate RUN --against CURVE`` compares with a lab run;
with several seeds the curve is their mean and its u holds the spread between them
(:func:`combine_seeds`). ``scheduler`` runs the work on a Dask cluster with a local run's result
(:func:`run_seed` says why the loading's order allows it).
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

from labkit.constants import PSI
from labkit.errors import ConfigError
from labkit.models.dem import DEFAULT_MAX_PARTICLES
from labkit.storage import FolderLock
from labkit.storage import refuse_overwrite
from labkit.uncertainty.student_t import t_quantile
from labkit.models.dem import engine
from labkit.models.dem.proppant import draw_diameters, grain_count
from labkit.models.dem.proppant import load_proppant
from labkit.models.porescale.registry import get_method
from labkit.models.porescale.registry import require
from labkit.runfolder.outputs import MANIFEST_NAME, check_out_dir, read_manifest
from labkit.runfolder.outputs import record_files
from labkit.workflows.porescale import DEFAULT_MAX_VOXELS

__all__ = ["DEFAULT_STRESSES_PSI", "DEFAULT_MAX_PARTICLES", "PackOutcome", "SeedRun", "parse_stresses", "parse_seeds",
           "pack", "pack_seeds", "run_seed", "pack_names", "combine_seeds",
           "conductivity_test"]

DEFAULT_STRESSES_PSI = (2000.0, 4000.0, 6000.0, 8000.0, 10000.0)


@dataclass
class PackOutcome:
    """What :func:`pack` made.

    Attributes
    ----------
    particles, box, summary : Path
        The particle export, its box table and ``pack.json``.
    states : list
        One :class:`labkit.models.dem.engine.LoadedState` per stress, in order.
    grains : int
        Number of grains.
    seconds : float
        Wall time of the whole packing [s].
    findings : list of str
        What the caller should be told.
    """

    particles: Path
    box: Path
    summary: Path
    states: list
    grains: int
    seconds: float
    findings: list = field(default_factory=list)


def parse_stresses(text, source="--stresses"):
    """Closure stresses [psi] from ``"2000,4000,6000"``: finite, above 0, strictly increasing.

    >>> parse_stresses("2000, 4000,6000")
    [2000.0, 4000.0, 6000.0]
    >>> parse_stresses("4000,2000")
    Traceback (most recent call last):
    ...
    labkit.errors.ConfigError: --stresses: closure stresses not increasing (found '4000,2000'); expected increasing stresses in psi above 0, e.g. 2000,4000,6000,8000,10000
    """
    expected = "increasing stresses in psi above 0, e.g. 2000,4000,6000,8000,10000"
    values = text if isinstance(text, (list, tuple)) else str(text).split(",")
    try:
        out = [float(v) for v in values]
    except (TypeError, ValueError):
        raise ConfigError("closure stresses are not numbers", file=source, found=str(text)[:60],
                          expected=expected) from None
    if not out or any(not math.isfinite(v) or v <= 0 for v in out):
        raise ConfigError("closure stresses must be finite and above 0", file=source, found=str(text)[:60],
                          expected=expected)
    if any(b <= a for a, b in zip(out, out[1:])):
        raise ConfigError("closure stresses not increasing", file=source, found=str(text)[:60], expected=expected)
    return out


def _grains(prop, seed, max_particles):
    import numpy as np


    n = grain_count(prop)
    if n > max_particles:
        raise ConfigError(f"the packing has {n:,} grains, more than --max-particles {max_particles:,}",
                          file=prop.source, expected="a smaller packing.cell_area or layers/columns, or a larger "
                                                     "--max-particles")
    if prop.arrangement == "simple-cubic":
        return engine.simple_cubic_column(float(prop.sieve[0]) / 2.0, prop.layers, prop.columns)
    rng = np.random.default_rng(seed)
    return engine.insert_grains(draw_diameters(prop, n, rng) / 2.0, prop.cell_side, rng)


@dataclass
class SeedRun:
    """One seed's packing loaded through the first stresses (what a worker returns), SI.

    Attributes
    ----------
    seed : int
    states : list
        :class:`~labkit.models.dem.engine.LoadedState` per stress reached, in order.
    grains : int
        Number of grains.
    length, width_y : float
        The periodic cell [m].
    version : str
        ``LAMMPS <version>``.
    dt : float
        The time step [s].
    """

    seed: int
    states: list
    grains: int
    length: float
    width_y: float
    version: str
    dt: float


def run_seed(prop, stresses, seed=0, *, upto=None, max_particles=DEFAULT_MAX_PARTICLES, tolerance=0.01,
             progress=None) -> SeedRun:
    """Make the packing of ``prop`` (a :class:`~labkit.models.dem.proppant.Proppant`) with ``seed`` and
    load it to ``stresses[:upto]`` [psi] in turn (all where ``upto`` is None); nothing is written.

    The loading is sequential, as in the lab: each stress starts from the packing at rest under the
    one before, so the state at a stress depends on the stresses below it. The engine is
    deterministic (one process, the same inputs in the same order), so a run to ``upto`` = k
    gives the first k states of a run through all the stresses bit for bit; this is what lets a
    Dask worker compute one stress of a conductivity test on its own.
    ``progress(done, total, state)`` is called after each stress.
    """

    stresses = list(stresses)[: len(stresses) if upto is None else int(upto)]
    grains = _grains(prop, seed, max_particles)
    material = engine.Material(prop.e_p, prop.nu_p, prop.density, prop.e_w, prop.nu_w, prop.friction)
    poured = prop.arrangement == "poured"
    loader = engine.Loader(grains, material, gravity=prop.gravity if poured else 0.0, tolerance=tolerance)
    states = []
    try:
        version = f"LAMMPS {loader.lmp.version()}"
        if poured:
            loader.settle()
        for i, s in enumerate(stresses, start=1):
            states.append(loader.load(s * PSI))
            if progress is not None:
                progress(i, len(stresses), states[-1])
    finally:
        loader.close()
    return SeedRun(seed, states, len(grains.radii), grains.length, grains.width_y, version, loader.dt)


#: the files of one seed's packing (``pack --out DIR``); with several seeds each name gets ``_seed<N>``
PACK_FILES = ("particles.csv", "box.csv", "pack.json")
#: the ``written_by`` of the packing files in the folder's manifest
PACK_COMMAND = "pack"


def pack_names(seed=None) -> tuple:
    """The packing's file names: :data:`PACK_FILES`, or with ``_seed<seed>`` before the suffix.

    >>> pack_names(3)
    ('particles_seed3.csv', 'box_seed3.csv', 'pack_seed3.json')
    """
    if seed is None:
        return PACK_FILES
    return tuple(f"{Path(n).stem}_seed{seed}{Path(n).suffix}" for n in PACK_FILES)


def _write_pack(out, names, source, prop, stresses, run, tolerance, seconds, write=None) -> PackOutcome:
    """Write one seed's ``particles.csv``, ``box.csv`` and ``pack.json`` (``names``) into ``out``.

    ``source`` is (the proppant file's name, its sha256); ``write(path, text)`` writes a file
    (default: :func:`labkit.io.atomic_write_text`).
    """

    if write is None:
        from labkit.io import atomic_write_text

        def write(path, text):
            atomic_write_text(path, text, sync=False)

    name, sha = source
    notes = [f"# generated: labkit simulation pack {name} (a DEM packing, not a measurement)",
             f"# software: {run.version}, GRANULAR (pair granular hertz/material, fix wall/gran platens)",
             f"# proppant: {prop.name or name}",
             f"# proppant_sha256: {sha}", f"# arrangement: {prop.arrangement}", f"# seed: {run.seed}",
             f"# formation_modulus: {prop.e_w / 1e6:g} MPa"]
    rows = notes + ["closure stress [psi],x [mm],y [mm],z [mm],radius [mm]"]
    box = notes + ["closure stress [psi],platen bottom [mm],platen top [mm],flow length [mm],flow width [mm]"]
    for s, st in zip(stresses, run.states):
        for (x, y, z), r in zip(st.centres * 1e3, st.radii * 1e3):
            rows.append(f"{s:g},{x:.9g},{y:.9g},{z:.9g},{r:.9g}")
        box.append(f"{s:g},{st.bottom * 1e3:.10g},{st.top * 1e3:.10g},{run.length * 1e3:.10g},"
                   f"{run.width_y * 1e3:.10g}")
    particles, box_path, summary = (out / n for n in names)
    write(particles, "\n".join(rows) + "\n")
    write(box_path, "\n".join(box) + "\n")
    write(summary, json.dumps({
        "labkit_format": "labkit-dem-pack/1", "proppant": name, "proppant_sha256": sha,
        "software": run.version, "seed": run.seed, "arrangement": prop.arrangement, "grains": run.grains,
        "cell_length_m": run.length, "cell_width_m": run.width_y, "time_step_s": run.dt,
        "ke_ratio": engine.KE_RATIO, "tolerance": tolerance, "seconds": seconds,
        "stresses": [{"closure_stress_psi": s, "stress_top_psi": st.stress_top / PSI,
                      "stress_bottom_psi": st.stress_bottom / PSI, "width_m": st.top - st.bottom,
                      "kinetic_energy_J": st.kinetic_energy, "ke_threshold_J": st.ke_threshold,
                      "platen_positions": st.evaluations, "steps": st.steps, "seconds": st.seconds}
                     for s, st in zip(stresses, run.states)],
    }, indent=1) + "\n")
    return PackOutcome(particles, box_path, summary, run.states, run.grains, seconds)


def parse_seeds(seed=0, seeds=None, source="--seeds") -> list:
    """The seeds of a run: ``seeds`` (a count N: seed, seed + 1, ..., seed + N - 1; or a list), else [seed].

    >>> parse_seeds(5, 3)
    [5, 6, 7]
    >>> parse_seeds(0, "2,9")
    [2, 9]
    >>> parse_seeds(0, 0)
    Traceback (most recent call last):
    ...
    labkit.errors.ConfigError: --seeds: no seeds (found '0'); expected a number of seeds from 1 to 1000, or a list of distinct integers such as 0,1,2
    """
    expected = f"a number of seeds from 1 to {MAX_SEEDS}, or a list of distinct integers such as 0,1,2"
    if seeds is None:
        if int(seed) < 0:
            raise ConfigError("a negative seed", file="--seed", found=str(seed), expected="an integer >= 0")
        return [int(seed)]
    if isinstance(seeds, str):
        parts = [p.strip() for p in seeds.split(",")]
        try:
            values = [int(p) for p in parts]
        except ValueError:
            raise ConfigError("seeds are not integers", file=source, found=seeds[:60], expected=expected) from None
        out = [int(seed) + i for i in range(values[0])] if len(values) == 1 and values[0] > 0 else values
        if len(values) == 1 and values[0] <= 0:
            raise ConfigError("no seeds", file=source, found=seeds[:60], expected=expected)
    elif isinstance(seeds, int):
        if seeds <= 0:
            raise ConfigError("no seeds", file=source, found=str(seeds), expected=expected)
        out = [int(seed) + i for i in range(seeds)]
    else:
        out = [int(v) for v in seeds]
    if not out or len(out) > MAX_SEEDS or len(set(out)) != len(out) or any(v < 0 for v in out):
        raise ConfigError("seeds must be distinct integers >= 0, at most " f"{MAX_SEEDS}", file=source,
                          found=str(seeds)[:60], expected=expected)
    return out


#: the largest number of seeds of one run
MAX_SEEDS = 1000


class _Cluster:
    """A Dask distributed client on ``address`` (``with _Cluster(a) as c: c.map(...)``), or None locally."""

    def __init__(self, address):
        self.address, self.client = address, None

    def __enter__(self):
        if not self.address:
            return None
        try:
            from distributed import Client
        except ImportError:
            raise ConfigError("--scheduler needs Dask", file="--scheduler",
                              expected="pip install 'labkit[dask]'") from None
        expected = "the address of a running Dask scheduler, e.g. tcp://127.0.0.1:8786"
        if _refused(self.address):  # Dask's client would retry a refused address until its timeout
            raise ConfigError("cannot reach the Dask scheduler (connection refused: nothing listens there)",
                              file="--scheduler", found=str(self.address), expected=expected)
        try:
            self.client = Client(self.address, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise ConfigError(f"cannot reach the Dask scheduler ({type(exc).__name__}: "
                              f"{' '.join(str(exc).split())[:120]})", file="--scheduler", found=str(self.address),
                              expected=expected) from None
        return self.client

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        return False


#: seconds to wait for the Dask scheduler to answer
SCHEDULER_TIMEOUT = "10s"


def _refused(address) -> bool:
    """True when a ``tcp://host:port`` address refuses a connection (nobody listens: known at once);
    False for any other address or outcome, which Dask's client then tries itself."""
    import socket
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(str(address))
        if parts.scheme != "tcp" or parts.hostname is None or parts.port is None:
            return False
        with socket.create_connection((parts.hostname, parts.port), timeout=2.0):
            return False
    except ConnectionRefusedError:
        return True
    except (OSError, ValueError):
        return False


def _results(client, futures):
    """Yield ``(index, result)`` of Dask futures as they finish (a worker's LabkitError re-raised here)."""
    from distributed import KilledWorker, as_completed
    from distributed.comm import CommClosedError

    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for f in as_completed(futures):
            yield index[f.key], f.result()
    except (KilledWorker, CommClosedError, OSError) as exc:
        from labkit.errors import ModelDataError

        raise ModelDataError(f"the Dask cluster lost a task ({type(exc).__name__}: {' '.join(str(exc).split())[:120]})",
                             file="--scheduler", expected="workers that stay up (memory, time limits), or a local "
                                                          "run without --scheduler") from None


def _prepare_pack_out(out, proppant, seeds):
    """Check ``out`` as a packing folder before any work; returns (folder, names per seed)."""

    if out is None:
        raise ConfigError("no output folder", expected="--out DIR")
    out = check_out_dir(out)
    names = {s: pack_names(None if len(seeds) == 1 else s) for s in seeds}
    refuse_overwrite([proppant], [out], [n for ns in names.values() for n in ns] + [MANIFEST_NAME])
    if (out / "run.json").exists():
        raise ConfigError("the folder holds a processed lab run (run.json)", file=str(out),
                          expected="a new or empty folder, or one 'labkit simulation pack' wrote")
    manifest = read_manifest(out) if (out / MANIFEST_NAME).is_file() else None
    if manifest is not None:
        other = sorted(n for n, e in manifest["files"].items() if e["written_by"] != PACK_COMMAND)
        if other:
            raise ConfigError(f"the folder holds another run ({other[0]}, written by 'labkit "
                              f"{manifest['files'][other[0]]['written_by']}')", file=str(out),
                              expected="a new or empty folder, or one 'labkit simulation pack' wrote")
    ours = manifest is not None or (out / "pack.json").is_file()
    for ns in names.values():
        for name in ns[:2]:
            if (out / name).exists() and not ours:
                raise ConfigError(f"{name} exists and was not written by labkit simulation pack (no pack.json "
                                  "or manifest.json beside it)", file=str(out / name),
                                  expected="a new or empty folder, or one 'pack' wrote")
    return out, names


def _source(proppant):
    return Path(proppant).name, hashlib.sha256(Path(proppant).read_bytes()).hexdigest()


def _write_unit(out, proppant, prop, stresses, runs, names, tolerance, seconds):
    """Write the seeds' packings into ``out`` as one unit: under its FolderLock, the manifest last
    (each file's sha256 and size, written by ``pack``; the proppant file as the input)."""

    source = _source(proppant)
    outcomes = []
    with FolderLock(out, command="labkit simulation pack"):
        before = read_manifest(out) if (out / MANIFEST_NAME).is_file() else None
        for run in runs:
            outcomes.append(_write_pack(out, names[run.seed], source, prop, stresses, run, tolerance,
                                        seconds.get(run.seed, 0.0)))
        written = [n for run in runs for n in names[run.seed]]
        for name, entry in (before or {"files": {}})["files"].items():  # an earlier packing's other seeds
            if entry["written_by"] == PACK_COMMAND and name not in written:
                (out / name).unlink(missing_ok=True)
        record_files(out, written, PACK_COMMAND, {"proppant": {"name": source[0], "path": str(Path(proppant)),
                                                               "sha256": source[1]}}, fresh=True)
    return outcomes


def pack(proppant, stresses=DEFAULT_STRESSES_PSI, out=None, *, seed=0, max_particles=DEFAULT_MAX_PARTICLES,
         tolerance=0.01, progress=None, scheduler=None) -> PackOutcome:
    """Make, load and write the packing of ``proppant`` at each closure stress (module doc).

    Parameters
    ----------
    proppant : str or Path
        The proppant description (``schemas/dem_proppant.schema.json``).
    stresses : sequence of float or str
        Closure stresses [psi], increasing (:func:`parse_stresses`).
    out : str or Path
        The output folder (created; ``particles.csv``, ``box.csv``, ``pack.json``, ``manifest.json``).
    seed : int
        Seeds the grain sizes and their insertion (a poured packing); the same seed gives the same packing.
    max_particles : int
        Largest number of grains; beyond it a ConfigError before anything is allocated.
    tolerance : float
        Largest relative difference of the mean platen stress from the target [-].
    progress : callable, optional
        Called as ``progress(done, total, state)`` after each stress (``state`` a
        :class:`~labkit.models.dem.engine.LoadedState`).
    scheduler : str, optional
        A Dask scheduler's address: the packing is made on a worker of that cluster (:func:`pack_seeds`).

    Returns
    -------
    PackOutcome

    Raises
    ------
    LabkitError
        A bad proppant file or stress list, too many grains, a packing that does not settle, a
        platen that does not reach a stress (naming it), an unusable output folder, an unreachable
        scheduler.
    """
    return pack_seeds(proppant, stresses, out, seeds=[seed], max_particles=max_particles, tolerance=tolerance,
                      progress=progress, scheduler=scheduler)[0]


def pack_seeds(proppant, stresses=DEFAULT_STRESSES_PSI, out=None, *, seeds=(0,), max_particles=DEFAULT_MAX_PARTICLES,
               tolerance=0.01, progress=None, scheduler=None) -> list:
    """:func:`pack` once per seed of ``seeds``; one :class:`PackOutcome` per seed, in order.

    With one seed the files are ``particles.csv``, ``box.csv`` and ``pack.json``; with several,
    ``particles_seed<N>.csv``, ``box_seed<N>.csv`` and ``pack_seed<N>.json`` (:func:`pack_names`).
    The folder is one unit, as ``labkit process`` writes a run folder: its inputs are checked
    before any work (no output replaces the proppant file; a folder holding a lab run or another
    command's files is refused), the files are written under its FolderLock, and
    ``manifest.json`` (each file's sha256 and size, the proppant file's sha256) last.

    ``scheduler`` (a Dask address): each seed is one task on that cluster; a seed's stresses load
    in turn (:func:`run_seed`), so they stay in one task and the files are those of a local run.
    ``progress(done, total, state)`` is called after each stress of each seed (locally), or for
    each stress of a seed when its task finishes (on a cluster).
    """

    t0 = time.perf_counter()
    stresses = parse_stresses(stresses)
    seeds = parse_seeds(0, list(seeds))
    prop = load_proppant(proppant)
    out, names = _prepare_pack_out(out, proppant, seeds)

    if grain_count(prop) > max_particles:  # before a worker is asked
        _grains(prop, seeds[0], max_particles)
    total = len(stresses) * len(seeds)
    runs, seconds, done = {}, {}, 0

    def tick(i, n, state):
        nonlocal done
        done += 1
        if progress is not None:
            progress(done, total, state)

    with _Cluster(scheduler) as client:
        if client is None:
            for s in seeds:
                t1 = time.perf_counter()
                runs[s] = run_seed(prop, stresses, s, max_particles=max_particles, tolerance=tolerance,
                                   progress=tick)
                seconds[s] = time.perf_counter() - t1
        else:
            futures = [client.submit(run_seed, prop, stresses, s, max_particles=max_particles, tolerance=tolerance,
                                     pure=False) for s in seeds]
            for i, run in _results(client, futures):
                runs[seeds[i]] = run
                seconds[seeds[i]] = sum(st.seconds for st in run.states)
                for st in run.states:
                    tick(0, 0, st)
    outcomes = _write_unit(out, proppant, prop, stresses, [runs[s] for s in seeds], names, tolerance, seconds)
    wall = time.perf_counter() - t0
    for o in outcomes:
        o.seconds = wall if len(outcomes) == 1 else o.seconds
    return outcomes


def _stress_task(prop, source, stresses, k, seed, max_particles, tolerance, perm):
    """One stress of a conductivity test on a Dask worker: the packing of ``seed`` loaded through
    ``stresses[:k + 1]`` (:func:`run_seed`), its last state written alone into a temporary folder
    and its permeability computed there (``perm``: the options of
    :func:`labkit.workflows.porescale.dem_permeability`). Returns (state, run without states,
    curve of that stress, findings)."""
    import tempfile

    from labkit.workflows.porescale import dem_permeability

    run = run_seed(prop, stresses, seed, upto=k + 1, max_particles=max_particles, tolerance=tolerance)
    one = SeedRun(run.seed, run.states[k:], run.grains, run.length, run.width_y, run.version, run.dt)
    with tempfile.TemporaryDirectory(prefix="labkit-dem-") as tmp:
        o = _write_pack(Path(tmp), PACK_FILES, source, prop, stresses[k:k + 1], one, tolerance, 0.0)
        curve, findings = dem_permeability(o.particles, box=o.box, **perm)
        curve.load()
    return run.states[k], SeedRun(run.seed, [], run.grains, run.length, run.width_y, run.version, run.dt), \
        curve, findings


def _merge_stresses(parts, particles, box):
    """The curves of single stresses (:func:`_stress_task`) as the curve of the whole packing file."""
    import xarray as xr

    ds = xr.concat(parts, dim="closure_stress", combine_attrs="override")
    details, findings = {}, []
    for part in parts:
        details.update(json.loads(part.attrs.get("details", "{}")))
        findings += json.loads(part.attrs.get("findings", "[]"))
    ds.attrs.update(details=json.dumps(details, default=float), findings=json.dumps(findings, ensure_ascii=False),
                    source=Path(particles).name,
                    source_sha256=hashlib.sha256(Path(particles).read_bytes()).hexdigest(),
                    box_source=Path(box).name, box_sha256=hashlib.sha256(Path(box).read_bytes()).hexdigest())
    return ds


#: the quantities whose spread between seeds is the DEM's u
SEED_QUANTITIES = ("permeability", "width", "conductivity")


def combine_seeds(curves, method, seeds):
    """The curve of several seeds' curves (one a seed, the same stresses): the mean, and its u.

    For each quantity q and stress, with x_i the N seeds' values:

    * value: the mean x̄;
    * u_DEM = s / sqrt(N), s the sample standard deviation (N - 1): the standard deviation of
      the mean, the packing's scatter (Type A, JCGM 100 4.2.3), with N - 1 degrees of freedom;
      0 with one seed (not estimable; the curve's ``u_dem`` attribute says so);
    * u_num: the mean of the seeds' resolution-study u (treated as fully correlated between seeds,
      the same discretisation on every packing);
    * u_method (permeability and conductivity): the method's stated error e
      (:attr:`labkit.models.porescale.registry.PorescaleMethod.stated_error`, the largest
      relative deviation on the verification cases) taken as the half-width of a rectangular
      distribution, u = e |x̄| / sqrt(3) (JCGM 100 4.3.7), infinite degrees of freedom;
    * ``<q>_u`` = sqrt(u_DEM² + u_num² + u_method²), what ``labkit validate`` takes as u_num;
    * U95 = t_0.975(nu_eff) u, nu_eff = u⁴ / (u_DEM⁴ / (N - 1)) by Welch–Satterthwaite (JCGM 100
      G.4.1; infinite where u_DEM = 0, t = z = 1.96), t from
      :func:`labkit.uncertainty.student_t.t_quantile`; written to the ``u95_si`` attribute (JSON, SI units),
      the shares to ``u_budget_si``.

    Parameters
    ----------
    curves : list of xarray.Dataset
        One ``labkit-model-curve/1`` curve a seed.
    method : str
        The permeability method (its stated error).
    seeds : list of int

    Returns
    -------
    xarray.Dataset
    """
    import numpy as np


    n = len(curves)
    base = curves[0].copy(deep=True)
    stress = base["closure_stress"].values
    for c in curves[1:]:
        if c.sizes["closure_stress"] != stress.size or not np.allclose(c["closure_stress"].values, stress):
            raise ConfigError("the seeds' curves have different closure stresses", expected="the same stresses")
    e = float(get_method(method).stated_error)
    budget, u95 = {}, {}
    for q in SEED_QUANTITIES:
        if q not in base:
            continue
        x = np.array([c[q].values for c in curves], dtype=float)
        mean = x.mean(axis=0)
        u_dem = x.std(axis=0, ddof=1) / math.sqrt(n) if n > 1 else np.zeros_like(mean)
        u_num = (np.array([c[f"{q}_u"].values for c in curves], dtype=float).mean(axis=0) if f"{q}_u" in base
                 else np.zeros_like(mean))
        u_method = e * np.abs(mean) / math.sqrt(3.0) if q != "width" else np.zeros_like(mean)
        u = np.sqrt(u_dem**2 + u_num**2 + u_method**2)
        with np.errstate(divide="ignore", invalid="ignore"):
            nu = np.where(u_dem > 0, u**4 / (u_dem**4 / max(n - 1, 1)), np.inf)
        k95 = np.array([t_quantile(0.975, float(v)) for v in nu])
        base[q] = ("closure_stress", mean, dict(base[q].attrs))
        base[f"{q}_u"] = ("closure_stress", u, dict(base[q].attrs))
        budget[q] = {"u_dem": u_dem.tolist(), "u_num": u_num.tolist(), "u_method": u_method.tolist(),
                     "seeds": x.tolist()}
        u95[q] = {"nu_eff": [None if not math.isfinite(v) else float(v) for v in nu], "k": k95.tolist(),
                  "U95": (k95 * u).tolist()}
    base.attrs.update(
        dem_seeds=",".join(str(s) for s in seeds),
        u_dem=(f"standard deviation of the mean of {n} seeds' values (s / sqrt N, N - 1 = {n - 1} degrees of "
               "freedom)" if n > 1 else "0: one seed, the packing's scatter is not estimated (use --seeds 2 or more)"),
        u_method=f"the method's stated error {e:g} (relative) as a rectangular bound: u = {e:g} x / sqrt 3",
        u_combination="<q>_u = sqrt(u_dem^2 + u_num^2 + u_method^2); u_num the mean of the seeds' u_num",
        u_budget_si=json.dumps(budget, default=float), u95_si=json.dumps(u95, default=float))
    return base


def conductivity_test(proppant, *, stresses=DEFAULT_STRESSES_PSI, method="kozeny-carman", out=None, seed=0,
                      max_particles=DEFAULT_MAX_PARTICLES, packing_dir=None, resolution=None, max_voxels=None,
                      study=True, progress=None, permeability_progress=None, seeds=None, scheduler=None):
    """Pack, load and compute the permeability at each stress: a ``labkit-model-curve/1`` curve.

    Parameters
    ----------
    proppant, stresses, seed, max_particles, progress
        As :func:`pack`.
    method : str
        A permeability method of :func:`labkit.workflows.porescale.permeability_methods`.
    out : str or Path, optional
        Write the curve here (``.csv`` or ``.nc``).
    packing_dir : str or Path, optional
        Keep the packing files here (as :func:`pack_seeds` writes them); else they go to a
        temporary folder that is removed.
    resolution, max_voxels, study
        As :func:`labkit.workflows.porescale.dem_permeability` (None: its defaults).
    permeability_progress : callable, optional
        ``progress(done, total, closure_stress)`` of the permeability solves.
    seeds : int, str or list, optional
        Several packings (:func:`parse_seeds`: a count from ``seed`` on, or a list); the curve is
        their mean with the spread between them in its u (:func:`combine_seeds`). None: ``[seed]``.
    scheduler : str, optional
        A Dask scheduler's address: one task a (seed, stress), whose worker loads the seed's packing
        through the stresses up to its own (:func:`run_seed`) and computes that stress's
        permeability; the packing files and the curve are a local run's (the timings differ).

    Returns
    -------
    tuple
        (xarray.Dataset curve, list of findings, PackOutcome of the first seed).
    """
    import tempfile


    require(get_method(method))  # a missing solver is reported before the packing is made
    stresses = parse_stresses(stresses)
    seeds = parse_seeds(seed, seeds)
    prop = load_proppant(proppant)
    if out is not None:
        from labkit.runfolder.outputs import check_out_dir

        if Path(out).resolve() == Path(proppant).resolve():
            raise ConfigError("the curve would replace the proppant file", file=str(out),
                              expected="an output other than the input (--out CURVE.csv)")
        check_out_dir(Path(out).parent)
    if grain_count(prop) > max_particles:
        _grains(prop, seeds[0], max_particles)
    meta = {"generated_by": f"labkit simulation conductivity-test {Path(proppant).name} (DEM packing, LAMMPS)",
            "proppant": prop.name or Path(proppant).name, "formation_modulus": f"{prop.e_w / 1e6:g} MPa",
            "dem_seed": str(seeds[0]), "dem_arrangement": prop.arrangement}
    perm = {"method": method, "resolution": resolution,  # None: the method's own default (resolution_for)
            "max_voxels": DEFAULT_MAX_VOXELS if max_voxels is None else max_voxels, "meta": meta, "study": study}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="labkit-dem-") as tmp:
        folder = Path(packing_dir) if packing_dir is not None else Path(tmp)
        if scheduler:
            outcomes, curves, findings = _distributed_test(proppant, prop, stresses, seeds, folder, max_particles,
                                                           perm, progress, permeability_progress, scheduler)
        else:
            outcomes, curves, findings = _local_test(proppant, stresses, seeds, folder, max_particles, perm, progress,
                                                     permeability_progress)
        software = json.loads(outcomes[0].summary.read_text(encoding="utf-8"))["software"]
    curve = combine_seeds([c.assign_attrs(software=software) for c in curves], method, seeds)
    if len(seeds) == 1:
        findings.append("one seed: the curve's u has no share for the packing's scatter (--seeds 2 or more)")
    if out is not None:
        from labkit.models import simulation
        from labkit.storage import refuse_overwrite

        refuse_overwrite([proppant], [out])
        simulation.write_curve(curve, Path(out))
    first = outcomes[0]
    first.seconds = time.perf_counter() - t0
    return curve, findings, first


def _local_test(proppant, stresses, seeds, folder, max_particles, perm, progress, perm_progress):
    """:func:`conductivity_test` in this process: the seeds' packings in turn, then each one's permeability."""
    from labkit.workflows.porescale import dem_permeability

    outcomes = pack_seeds(proppant, stresses, folder, seeds=seeds, max_particles=max_particles, progress=progress)
    curves, findings, total, done = [], [], len(seeds) * len(stresses), 0

    def tick(i, n, stress):
        nonlocal done
        done += 1
        if perm_progress is not None:
            perm_progress(done, total, stress)

    for s, o in zip(seeds, outcomes):
        c, f = dem_permeability(o.particles, box=o.box, progress=tick, **perm)
        curves.append(c.load())
        findings += [f"seed {s}: {x}" if len(seeds) > 1 else x for x in f]
    return outcomes, curves, findings


def _distributed_test(proppant, prop, stresses, seeds, folder, max_particles, perm, progress, perm_progress,
                      scheduler):
    """:func:`conductivity_test`'s tasks on a Dask cluster: one (seed, stress) a task (:func:`_stress_task`)."""
    out, names = _prepare_pack_out(folder, proppant, seeds)
    source = _source(proppant)
    tasks = [(s, k) for s in seeds for k in range(len(stresses))]
    got = {}
    with _Cluster(scheduler) as client:
        futures = [client.submit(_stress_task, prop, source, stresses, k, s, max_particles, 0.01, perm, pure=False)
                   for s, k in tasks]
        for done, (i, result) in enumerate(_results(client, futures), start=1):
            got[tasks[i]] = result
            state = result[0]
            if progress is not None:
                progress(done, len(tasks), state)
            if perm_progress is not None:
                perm_progress(done, len(tasks), state.stress)
    runs, seconds = [], {}
    for s in seeds:
        base = got[(s, 0)][1]
        states = [got[(s, k)][0] for k in range(len(stresses))]
        runs.append(SeedRun(s, states, base.grains, base.length, base.width_y, base.version, base.dt))
        seconds[s] = sum(st.seconds for st in states)
    outcomes = _write_unit(out, proppant, prop, stresses, runs, names, 0.01, seconds)
    curves, findings = [], []
    for s, o in zip(seeds, outcomes):
        curves.append(_merge_stresses([got[(s, k)][2] for k in range(len(stresses))], o.particles, o.box))
        f = [x for k in range(len(stresses)) for x in got[(s, k)][3]]
        findings += [f"seed {s}: {x}" if len(seeds) > 1 else x for x in f]
    return outcomes, curves, findings
