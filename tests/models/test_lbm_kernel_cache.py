"""The generated lattice-Boltzmann kernels kept in labkit's cache folder (``lbm-kernels/``): a kept kernel
gives the same solve as one generated anew, other arguments get a file of their own, a damaged file
is generated again, and without a cache folder nothing is written.

The kernel is this process's own (``lbm._kernel``: generated, or read from the session's cache folder,
once a process), handed out by a stand-in for ``lbm._generate_kernel`` that counts its calls."""
import importlib.util
import pickle
import sys

import pytest

from labkit.models.porescale import lbm
from labkit.models.porescale.packing import simple_cubic
from labkit.models.porescale.voxelise import voxelise

#: lbmpy is imported by the tests that need it, not when the tests are collected (~1.8 s a process)
pytestmark = pytest.mark.skipif(importlib.util.find_spec("lbmpy") is None, reason="needs lbmpy (labkit[porescale])")

#: a single-sphere cell keeps the largest relaxation time (test_lbm_kernel.py), so its solves use this kernel
TAU, PRECISION = lbm.TAU, lbm.PRECISION


@pytest.fixture(scope="module")
def made():
    compiled, directions, opposite = lbm._kernel(TAU, lbm.FORCE, PRECISION)
    return compiled.kernel, directions, opposite


@pytest.fixture
def generations(made, monkeypatch):
    """The calls of ``lbm._generate_kernel``, each answered with the module's kernel."""
    calls = []

    def generate(*args):
        calls.append(args)
        return made

    monkeypatch.setattr(lbm, "_generate_kernel", generate)
    lbm._kernel.cache_clear()
    yield calls
    lbm._kernel.cache_clear()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """A cache folder of the test's own: its ``lbm-kernels`` folder."""
    monkeypatch.setenv("LABKIT_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / lbm.KERNEL_CACHE


def _image():
    return voxelise(simple_cubic(0.45), 1 / 12, "periodic")  # one sphere in 12^3 voxels


def test_a_kept_kernel_gives_the_same_solve_as_one_generated_anew(cache, generations):
    generated = lbm.solve(_image())
    assert len(generations) == 1 and generated.tau == TAU
    kept = sorted(cache.glob("*.pickle"))
    assert len(kept) == 1
    lbm._kernel.cache_clear()  # a new process, as far as the kernel goes
    again = lbm.solve(_image())
    assert len(generations) == 1, "generated again instead of read from the cache"
    assert again.permeability == generated.permeability and again.steps == generated.steps
    assert sorted(cache.glob("*.pickle")) == kept and not list(cache.glob(".*"))  # no temporary left


def test_other_arguments_get_a_kernel_of_their_own():
    cpu = lbm._cpu_identity() or "cpu"
    keys = {lbm._kernel_key(tau, lbm.FORCE, precision, cpu) for tau in (0.8, 2.0) for precision in lbm.PRECISIONS}
    assert len(keys) == 4
    assert lbm._kernel_key(0.8, lbm.FORCE, "float32", cpu + " avx512f") not in keys


def test_a_damaged_or_foreign_file_is_generated_again(cache, generations):
    lbm._kernel(TAU, lbm.FORCE, PRECISION)
    (path,) = cache.glob("*.pickle")
    for damage in (b"", b"not a pickle", pickle.dumps({"not": "a kernel"}), pickle.dumps((1, 2, 3))):
        path.write_bytes(damage)
        assert lbm._load_kernel(path) is None
    lbm._kernel.cache_clear()
    kernel, directions, opposite = lbm._kernel(TAU, lbm.FORCE, PRECISION)
    assert len(generations) == 2 and lbm._load_kernel(path) is not None  # made again, and kept again
    assert directions.shape == (19, 3) and sorted(opposite.tolist()) == list(range(19))


def test_no_cache_folder_writes_nothing(tmp_path, monkeypatch, generations):
    import os
    from pathlib import Path

    monkeypatch.setenv("LABKIT_CACHE_DIR", "0")
    monkeypatch.setenv("HOME", str(tmp_path))
    labkit_default = Path(os.environ["XDG_CACHE_HOME"]) / "labkit"  # where the cache would be without the 0
    before = set(labkit_default.rglob("*.pickle"))
    assert lbm._kernel_file(TAU, lbm.FORCE, PRECISION, "cpu") is None
    lbm._kernel(TAU, lbm.FORCE, PRECISION)
    assert len(generations) == 1 and not list(tmp_path.rglob("*"))
    assert set(labkit_default.rglob("*.pickle")) == before


def test_a_cache_folder_that_cannot_be_written_is_not_an_error(cache, generations):
    cache.parent.write_text("a file where the cache folder should be")  # mkdir fails, even for root
    kernel, _, _ = lbm._kernel(TAU, lbm.FORCE, PRECISION)
    assert kernel is not None and len(generations) == 1 and cache.parent.is_file()


#: flags lines of /proc/cpuinfo: this machine's, and CPUs with more and fewer SIMD sets
FLAG_LINES = [
    "fpu sse sse2 ssse3 sse4_1 sse4_2",
    "fpu sse sse2 ssse3 sse4_1 sse4_2 avx",  # AVX without AVX2: SSE only
    "fpu sse sse2 ssse3 sse4_1 sse4_2 avx avx2 fma",
    "fpu sse sse2 ssse3 sse4_1 sse4_2 avx avx2 avx512f avx512bw",
    "fpu sse sse2 ssse3 sse4_1 sse4_2 avx avx2 avx512f avx512_fp16",
    "fpu sse sse2",  # no SIMD set pystencils uses: scalar code
]


@pytest.mark.parametrize("line", FLAG_LINES + [lbm._cpu_identity() or "fpu"])
def test_the_simd_target_read_from_the_flags_is_the_one_pystencils_probe_gives(line, monkeypatch):
    """``_vector_target`` reads the flags line instead of running py-cpuinfo (~2 s in a subprocess, and
    not installed with labkit: without it pystencils' probe finds no SIMD at all): pystencils' own
    probe, handed the same flags, chooses the same instruction set."""
    import types

    import pystencils.codegen.target as targets

    monkeypatch.setattr("platform.machine", lambda: "x86_64")
    # pystencils imports py-cpuinfo's get_cpu_info when it probes: a stand-in answering these flags
    # (py-cpuinfo itself is optional, and absent from a plain install of labkit[porescale])
    monkeypatch.setitem(sys.modules, "cpuinfo", types.SimpleNamespace(get_cpu_info=lambda: {"flags": line.split()}))
    targets._available_vector_targets.cache_clear()
    try:
        probed = targets.Target.available_vector_cpu_targets()
    finally:
        targets._available_vector_targets.cache_clear()
    widest = max(probed, key=lambda t: t.value) if probed else None
    assert lbm._vector_target(line) == widest
