"""Lattice-Boltzmann Stokes solve on a voxel image (lbmpy/pystencils: generated C with OpenMP).

Scheme
------
* Lattice D3Q19, incompressible zero-centred equilibrium (He & Luo 1997), density 1.
* Collision: two-relaxation-time (TRT; Ginzburg, Verhaeghe & d'Humieres 2008, Commun.
  Comput. Phys. 3:427). The even rate omega_e = 1/tau sets the viscosity nu = (tau - 1/2)/3
  (lattice units); the odd rate follows from the "magic" product
  Lambda = (1/omega_e - 1/2)(1/omega_o - 1/2) = 3/16, for which the halfway bounce-back wall
  sits midway between a fluid and a solid node whatever the viscosity, so that the permeability
  does not depend on tau (as it does with BGK: Pan, Luo & Miller 2006, Comput. Fluids 35:898).
* Relaxation time: tau sets only how fast the start-up flow settles (the steady TRT solution depends
  on Lambda, not tau: Ginzburg et al. 2008). Two modes are slowest: momentum diffusing across a pore,
  T_v = d_h^2 / (pi^2 nu), and the pore pressure diffusing through the pack over its length L (the gap
  between the platens for ``walls``, the longest period for ``periodic``) with the Darcy diffusivity
  k c_s^2 / (phi nu), T_p = L^2 phi nu / (pi^2 k c_s^2); c_s^2 = 1/3. :func:`relaxation_time` takes
  the tau of :data:`TAUS` (at most :data:`TAU` = 2) that makes max(T_v, T_p) least, with phi the
  image's porosity, the specific surface S from its fluid-solid faces (divided by 3/2, the staircase
  excess of a voxelised surface), d_h = 4 phi / S and k = phi^3 / (5 S^2) (Carman). A single-sphere
  cell, with no pressure redistribution across cells, keeps tau = 2; a dense random pack between
  platens takes tau = 0.6-1, with 2-4 times fewer steps (the bundled DEM packing at 7 voxels per
  diameter: 2,000 steps at tau = 2, 800 at 1, 500 at 0.8, k within 6e-5 of each other). At tau = 0.6
  the pore Reynolds number <u> d_h / (phi nu) of that packing at 10 voxels per diameter is ~6e-3.
* Solid voxels: halfway bounce-back on every fluid-solid link, inside the generated kernel: a
  population f_i pulled from a solid cell x - c_i is f_opp(i)(x) of the pulling cell. With ``walls``
  the ghost layer below and above the image is solid, so the no-slip platens lie exactly at
  z = bottom and z = top.
* Step: one kernel fuses the pull stream, the bounce-back and the collision on an array with one
  ghost layer; before it, the ghost layer of each periodic axis is filled from the opposite face with
  only the 5 populations that cross that face (numpy slice copies). With no wrapped indices and no
  branches the kernel is SIMD-vectorised.
* Precision: the populations are float64 or float32 (:data:`PRECISION`); being zero-centred
  (the deviation from the rest weights) they keep float32's relative precision, and the sums of the
  convergence check and of k are float64.
* Driving: a uniform body force g along x on the fluid (Guo, Zheng & Shi 2002 forcing), the box
  periodic along x (and y; and z for ``periodic``). In the fluid, a body force g is the same as a
  mean pressure gradient dp/dx = -g, so Darcy gives k = nu <u_x> / g, <u_x> the superficial
  velocity (the mean over all voxels, solid ones counting zero), and k dx^2 in metres squared.
  g = :data:`FORCE` = 1e-6 keeps the lattice Reynolds number and Mach number small (Stokes flow).
  The stored populations are post-collision ones, whose first moment is u + g/2, so the fluid
  velocity is sum_i c_i f_i - g/2 (checked: force-driven plane Poiseuille flow then comes out
  parabolic with the walls halfway, the same for tau = 0.8 and 2 in 2-d, +0.35 % in k at 12 voxels
  across in 3-d).
* Convergence: every :data:`CHECK_EVERY` = 50 steps <u_x> is recorded; the residual is the estimated
  remaining relative error of k, |<u>_inf - <u>_t| / |<u>_t|, from the last four records
  (:func:`remaining_error`: the last change times q / (1 - q), q the slower of the last two decay ratios,
  both in (0, 1) and within a factor 2 of each other; infinite while <u> does not decay geometrically, e.g.
  where it turns round after an overshoot). The solve has converged at a residual below
  :data:`TOLERANCE` = 1e-4, or where <u> changes by less than :data:`RESIDUAL_FLOOR` x TOLERANCE over two
  checks in a row (float32's noise). 1e-4 is 600 times below the method's stated error (6 %) and far below the resolution
  study's differences (percents), so the iteration error adds nothing that the study or the stated error
  would show; the settling is geometric (ratio 0.6-0.75 a check on the bundled DEM packing), and a solve run
  on to a residual of 1e-8 moves k by less than 1e-4 (``benchmarks/RESULTS.md``). Past ``max_steps`` the
  solve stops, and the result says it has not converged and gives its residual.
* Staggered mode: a cavity of fluid voxels closed by solid keeps a
  period-2 oscillation that collisions do not damp (they conserve momentum; a one-voxel cavity bounces every
  population back each step, so its x-momentum alternates j, g - j whatever the relaxation). Its amplitude
  depends on the start, and a velocity read at one step carries it (2.5e-4 of k on a random pack of 24 x 24 x 12
  voxels). k is therefore taken from the mean of <u_x> over the last two steps, where the period-2 part
  cancels: the same k to 1e-9 whether the populations start at rest or from another flow.
* Start (``start``): at rest, or from the flow of another solve of the same packing (the resolution
  study's coarser image, :attr:`LBMResult.flow`), resampled trilinearly onto this image by the fraction of
  the box along each axis and set as the equilibrium populations of its velocity and pressure (both scaled
  to this lattice: u = K g / (nu dx^2), drho = 3 P g / dx with K, P the flow's velocity and pressure per
  unit of driving). The steady state, and so k, does not depend on the start (above); the steps do.
* Compilation: -O3 (:data:`OPTIMISATION`), not pystencils' default -Ofast, whose -ffast-math
  would set flush-to-zero in the whole process. Measured on a 64^3 simple
  cubic cell, 1000 steps, on the shared 2-core machine: 1.94 and 2.32 MLUPS with -O3 against
  2.17 and 1.71 with -Ofast, a difference within the run-to-run noise.
* Generated kernels are kept in labkit's cache folder (:func:`labkit.constants.cache_dir`, ``lbm-kernels/``):
  pystencils compiles a kernel's C once and keeps the module, but generating the kernel (lbmpy's
  collision rule, pystencils' code) costs ~3 s of CPU in every process. The kernel pystencils made is
  kept as a pickle keyed by the sha256 of this module's source, the kernel's arguments, the CPU's flags
  and the versions of pystencils, lbmpy and sympy (:func:`_kernel_key`); any change of those makes a new
  key, and a file that cannot be read back as a kernel is made again. ``LABKIT_CACHE_DIR=0`` turns the
  cache off. The cache folder is the user's own: a pickle there is loaded as pystencils loads its
  compiled modules from its own folder.
* Update rate: ``benchmarks/bench_lbm_rate.py`` (the step as it was, with pystencils' built-in
  periodicity and the bounce-back in numpy, against this one, both precisions; results in
  ``benchmarks/RESULTS.md``).

Validity: Stokes flow (Re << 1) in the pore space the voxels resolve; the error against exact
results falls with the voxels across the throats (see ``labkit/data/zick_homsy_1982_table2_sc.csv``
and the registry's stated error).
"""
from __future__ import annotations

import functools
import hashlib
import os
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from labkit.constants import cache_dir

__all__ = ["OPTIMISATION", "TAU", "TAUS", "FORCE", "CHECK_EVERY", "TOLERANCE", "MAX_STEPS", "PRECISION", "PRECISIONS",
           "RESIDUAL_FLOOR", "RATIO_SPREAD", "Flow", "LBMResult", "remaining_error", "solve"]

TAU = 2.0
#: The relaxation times :func:`solve` chooses from (:func:`relaxation_time`), each a kernel of its own.
TAUS = (0.6, 0.8, 1.0, 1.4, 2.0)
FORCE = 1e-6
CHECK_EVERY = 50
TOLERANCE = 1e-4
#: Two changes of <u> in a row below RESIDUAL_FLOOR x tolerance (relative to <u>) also end a solve: at the
#: precision's noise the decay ratio of :func:`remaining_error` is not defined (see the module doc).
RESIDUAL_FLOOR = 0.01
#: Largest ratio of the last two decay ratios that :func:`remaining_error` takes for a geometric tail.
RATIO_SPREAD = 2.0
#: Default iteration cap.
MAX_STEPS = 200_000
#: Floating-point types of the populations, and the default (see the module doc).
PRECISIONS = ("float64", "float32")
PRECISION = "float32"
_Q = 19


@dataclass(frozen=True)
class LBMResult:
    """Outcome of one solve.

    Attributes
    ----------
    permeability : float
        k [m^2] (0 where no fluid voxel exists).
    steps : int
        Time steps run.
    residual : float
        Last residual r (see the module doc).
    converged : bool
        r < TOLERANCE before the iteration cap.
    seconds : float
        Wall time of the time loop [s].
    mlups : float
        Million lattice updates per second of the time loop (all voxels counted).
    tau : float
        Relaxation time of the even moments used [time steps].
    history : tuple of float
        The superficial velocity <u_x> [lattice units] at every check, in order.
    flow : Flow or None
        The flow field at the end (``keep_flow``), to start another solve from.
    """

    permeability: float
    steps: int
    residual: float
    converged: bool
    seconds: float
    mlups: float
    tau: float = TAU
    history: tuple = ()
    flow: Flow | None = field(default=None, repr=False, compare=False)


@dataclass(frozen=True)
class Flow:
    """A solve's flow field in units that do not depend on the lattice, to start another solve from.

    Attributes
    ----------
    velocity : numpy.ndarray
        (3, nx, ny, nz) float32: u nu / g dx^2 [m^2], the local velocity per unit of driving (its mean
        along x over the box is the permeability k).
    pressure : numpy.ndarray
        (nx, ny, nz) float32: p / g dx [m], the pressure deviation per unit of driving (p = c_s^2 drho).
    voxel_size : float
        dx of the image it was solved on [m].
    """

    velocity: np.ndarray
    pressure: np.ndarray
    voxel_size: float


#: Optimisation flags of the generated C (g++/clang++): pystencils' default, -Ofast, implies
#: -ffast-math, and a shared object built with it sets flush-to-zero and denormals-are-zero in
#: the MXCSR of the whole process when it is loaded, so that numpy (and everything else) then
#: turns subnormal floats into 0. -O3 keeps IEEE arithmetic.
OPTIMISATION = "3"


def _jit():
    """pystencils' CPU JIT compiler with :data:`OPTIMISATION` and OpenMP, for labkit's kernels only.

    The compiled modules are cached under pystencils' cache directory, keyed by a hash of the
    code and of the full compiler command line, so a module built with -Ofast is never reused.
    """
    from pystencils.jit import CpuJit
    from pystencils.jit.cpu.compiler_info import CompilerInfo

    return CpuJit(compiler_info=CompilerInfo.get_default(optlevel=OPTIMISATION, openmp=True))


#: pystencils' x86 SIMD targets and the CPU flags each needs: the rule of pystencils' own probe
#: (``Target.available_vector_cpu_targets``), which asks py-cpuinfo, ~2 s in a subprocess
_X86_VECTOR_FLAGS = (("X86_SSE", frozenset({"sse", "sse2", "ssse3", "sse4_1", "sse4_2"})),
                     ("X86_AVX", frozenset({"avx", "avx2"})),
                     ("X86_AVX512", frozenset({"avx512f"})),
                     ("X86_AVX512_FP16", frozenset({"avx512_fp16"})))
_X86_MACHINES = ("x86_64", "x86", "AMD64", "i386")


def _vector_target(cpu_flags=None):
    """The widest SIMD instruction set pystencils can use on this CPU (None: scalar code).

    On x86 with the flags line of ``/proc/cpuinfo`` (``cpu_flags``, :func:`_cpu_identity`) the
    targets follow from the flags by the rule of :data:`_X86_VECTOR_FLAGS`; elsewhere pystencils
    probes the CPU itself."""
    import platform

    import pystencils as ps

    if cpu_flags is not None and platform.machine() in _X86_MACHINES:
        have = set(cpu_flags.split())
        targets = [getattr(ps.Target, name) for name, needs in _X86_VECTOR_FLAGS if needs <= have]
    else:
        targets = list(ps.Target.available_vector_cpu_targets())
    return max(targets, key=lambda t: t.value) if targets else None


#: the folder, in labkit's cache folder, of the generated kernels (see the module doc)
KERNEL_CACHE = "lbm-kernels"


def _cpu_identity():
    """What sets the SIMD code pystencils generates on this machine, read cheaply: the CPU's flags line
    of ``/proc/cpuinfo``; None where there is none (then :func:`_vector_target` decides)."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as fh:
            for line in fh:
                if line.startswith(("flags", "Features")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def _kernel_key(tau: float, force: float, precision: str, cpu: str) -> str:
    """The cache key of a generated kernel: sha256 of this module's source, the arguments, the CPU
    (:func:`_cpu_identity`, or the SIMD target), the optimisation flags and the versions of the
    libraries that generate it."""
    from importlib.metadata import version

    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(repr((float(tau), float(force), precision, cpu, OPTIMISATION, version("pystencils"), version("lbmpy"),
                   version("sympy"))).encode())
    return h.hexdigest()


def _kernel_file(tau: float, force: float, precision: str, cpu: str):
    """The cache file of a generated kernel, or None without a cache folder."""
    folder = cache_dir()
    if folder is None:
        return None
    return folder / KERNEL_CACHE / f"{_kernel_key(tau, force, precision, cpu)}.pickle"


def _load_kernel(path):
    """``(pystencils Kernel, directions, opposite)`` from ``path``, or None (missing, unreadable, not a kernel)."""
    from pystencils.codegen.kernel import Kernel

    try:
        with open(path, "rb") as fh:
            kept = pickle.load(fh)
    except FileNotFoundError:
        return None
    except Exception:  # noqa: BLE001 - a truncated or foreign file: generated again and replaced
        return None
    if not (isinstance(kept, tuple) and len(kept) == 3 and isinstance(kept[0], Kernel)):
        return None
    return kept[0], np.asarray(kept[1], dtype=int), np.asarray(kept[2], dtype=int)


def _keep_kernel(path, kernel, directions, opposite) -> None:
    """Write the generated kernel to ``path`` (a temporary file renamed into place); a failure (read-only
    folder, full disk) leaves no file and is not an error."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(tmp, "wb") as fh:
            pickle.dump((kernel, directions.tolist(), opposite.tolist()), fh, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except Exception:  # noqa: BLE001 - a kernel that cannot be kept is generated again next time
        try:
            tmp.unlink()
        except OSError:
            pass


@functools.lru_cache(maxsize=16)
def _kernel(tau: float, force: float, precision: str = "float64"):
    """The kernel of :func:`_generate_kernel`, compiled, once per process: from labkit's cache folder
    where it was generated before (see the module doc), else generated and kept there; returns
    (kernel, directions, opposite)."""
    cpu = _cpu_identity()
    vector = _vector_target() if cpu is None else None
    path = _kernel_file(tau, force, precision, cpu if cpu is not None else str(vector))
    kept = _load_kernel(path) if path is not None else None
    if kept is not None:
        kernel, directions, opposite = kept
        return _jit().compile(kernel), directions, opposite
    if cpu is not None:
        vector = _vector_target(cpu)
    kernel, directions, opposite = _generate_kernel(tau, force, precision, vector)
    if path is not None:
        _keep_kernel(path, kernel, directions, opposite)
    return _jit().compile(kernel), directions, opposite


def _generate_kernel(tau: float, force: float, precision: str, vector):
    """The fused stream (pull) + halfway bounce-back + TRT collide kernel on an array with one ghost
    layer, as pystencils generates it (not compiled); returns (kernel, directions, opposite).

    The kernel reads a solid flag s (1 solid, 0 fluid) with the same ghost layer. A population f_i
    pulled from a solid cell x - c_i is replaced by f_opp(i)(x) of the same cell (halfway bounce-back),
    written branch-free as f_i(x - c_i) + s(x - c_i) f_opp(i)(x): the kernel writes 0 to every solid
    cell, so f_i(x - c_i) = 0 there. Without conditions or wrapped indices the kernel is vectorised
    (pystencils' SIMD back end, the widest instruction set of the CPU).
    """
    import pystencils as ps
    import sympy as sp
    from lbmpy import ForceModel, LBMConfig, LBMOptimisation, LBStencil, Method, Stencil, create_lb_update_rule
    from lbmpy.relaxationrates import relaxation_rate_from_magic_number

    stencil = LBStencil(Stencil.D3Q19)
    ctype = {"float64": "double", "float32": "float"}[precision]
    src, dst = ps.fields(f"src({_Q}), dst({_Q}): {ctype}[3D]", layout="fzyx")
    flag = ps.fields(f"s: {ctype}[3D]", layout="fzyx")
    omega = 1.0 / tau
    config = LBMConfig(stencil=stencil, method=Method.TRT,
                       relaxation_rates=[omega, relaxation_rate_from_magic_number(omega, 3.0 / 16.0)],
                       force_model=ForceModel.GUO, force=(force, 0.0, 0.0), compressible=False, zero_centered=True)
    rule = create_lb_update_rule(lbm_config=config,
                                 lbm_optimisation=LBMOptimisation(symbolic_field=src, symbolic_temporary_field=dst))
    directions = [tuple(int(v) for v in d) for d in stencil]
    opposite = [directions.index(tuple(-v for v in d)) for d in directions]
    pulled = {}
    for i, d in enumerate(directions):
        if any(d):
            back = tuple(-v for v in d)
            pulled[src[back](i)] = src[back](i) + flag[back] * src[0, 0, 0](opposite[i])
    rule = rule.new_with_substitutions(pulled)
    fluid = sp.Symbol("fluid_flag")
    rule = ps.AssignmentCollection([ps.Assignment(a.lhs, fluid * a.rhs) for a in rule.main_assignments],
                                   [ps.Assignment(fluid, 1 - flag[0, 0, 0]), *rule.subexpressions])
    kernel_config = ps.CreateKernelConfig(target=vector or ps.Target.CPU, jit=_jit(), ghost_layers=1)
    kernel_config.cpu.openmp.enable = True
    if vector is not None:
        kernel_config.cpu.vectorize.enable = True
        kernel_config.cpu.vectorize.assume_inner_stride_one = True
    kernel = ps.create_kernel(rule, kernel_config)
    return kernel, np.array(directions, dtype=int), np.array(opposite, dtype=int)


def _exchange_plan(directions, periodic_axes):
    """Per periodic axis of the (q, z, y, x) population array: (array axis, populations moving up,
    populations moving down) - only those cross the face, and only they are copied to the ghost layer."""
    plan = []
    for c, axis in ((0, 3), (1, 2), (2, 1)):  # lattice component -> array axis
        if c in periodic_axes:
            plan.append((axis, np.flatnonzero(directions[:, c] == 1), np.flatnonzero(directions[:, c] == -1)))
    return plan


def _exchange(pdfs, plan):
    """Fill the ghost layer from the opposite faces, axis by axis (x, then y and z over the ghost
    columns already filled, so edges come right): the populations a pull from the ghost reads."""
    for axis, up, down in plan:
        view = np.moveaxis(pdfs, axis, 1)
        n = view.shape[1] - 2
        view[up, 0] = view[up, n]
        view[down, n + 1] = view[down, 1]


def _image_transport(solid, boundary):
    """(porosity, specific surface [1/voxel], length L [voxels]) of a (nx, ny, nz) solid image."""
    n = solid.size
    fluid = ~solid
    faces = 0
    for axis in range(3):
        for shift in (1, -1):
            faces += int(np.count_nonzero(fluid & np.roll(solid, shift, axis=axis)))
    if boundary == "walls":  # the platens' faces, below and above
        faces += int(np.count_nonzero(fluid[:, :, 0])) + int(np.count_nonzero(fluid[:, :, -1]))
    length = solid.shape[2] if boundary == "walls" else max(solid.shape)
    return float(np.count_nonzero(fluid)) / n, faces / 1.5 / n, float(length)


def settling_steps(porosity, surface, length, tau):
    """The slower of the two start-up time scales [time steps], max(T_v, T_p) (see the module doc)."""
    nu = (tau - 0.5) / 3.0
    if not (porosity > 0 and surface > 0):
        return length**2 / (np.pi**2 * nu)  # no solid: momentum diffuses over the box
    d_h = 4.0 * porosity / surface
    k = porosity**3 / (5.0 * surface**2)
    return max(d_h**2 / (np.pi**2 * nu), length**2 * porosity * nu / (np.pi**2 * k / 3.0))


def relaxation_time(porosity, surface, length) -> float:
    """The tau of :data:`TAUS` with the fewest settling steps (:func:`settling_steps`; see the module doc).

    Parameters
    ----------
    porosity : float
        Fluid fraction of the image [-].
    surface : float
        Fluid-solid surface per volume [1/voxel].
    length : float
        Length over which the pore pressure spreads [voxels]: the platen gap (``walls``), the longest
        period (``periodic``).
    """
    return min(TAUS, key=lambda t: (settling_steps(porosity, surface, length, t), -t))


def remaining_error(history) -> float:
    """Estimated |<u>_inf - <u>_n| / |<u>_n| from the last four checks' superficial velocities (see the module doc).

    With d_j the change of <u> over check j, the last two decay ratios q_a = d_(n-1) / d_(n-2) and
    q_b = d_n / d_(n-1) must both lie in (0, 1) and within a factor :data:`RATIO_SPREAD` of each other (a
    geometric tail); then, with q the larger, the tail is |d_n| q / (1 - q). Otherwise (fewer than four checks,
    still accelerating, an oscillation, or <u> turning round, where one small change says nothing) infinite.
    0 where <u> has stopped changing.

    >>> round(remaining_error([1.0 - 0.5**n for n in range(1, 6)]), 12)  # 1 - 2^-n: the rest is 2^-5 of 0.97
    0.032258064516
    >>> remaining_error([0.1, 0.2, 0.3, 0.4])  # linear growth: no estimate
    inf
    """
    if len(history) < 4 or history[-1] == 0:
        return float("inf")
    u = np.asarray(history[-4:], dtype=np.float64)
    d = np.diff(u)
    if d[2] == 0 and d[1] == 0:
        return 0.0
    if d[1] == 0 or d[0] == 0:
        return float("inf")
    q_a, q_b = d[1] / d[0], d[2] / d[1]
    if not (0 < q_a < 1 and 0 < q_b < 1 and max(q_a, q_b) <= RATIO_SPREAD * min(q_a, q_b)):
        return float("inf")
    q = max(q_a, q_b)
    return float(abs(d[2]) * q / (1 - q) / abs(u[-1]))


def _resample(values, shape, periodic):
    """Trilinear resampling of a cell-centred (nx, ny, nz) field onto ``shape``, each axis mapped by its
    fraction of the box (the images of one packing at two resolutions span the same box to dx/2);
    ``periodic`` per axis wraps, otherwise the end values continue."""
    out = np.asarray(values, dtype=np.float32)
    for axis, (n_new, wrap) in enumerate(zip(shape, periodic)):
        n_old = out.shape[axis]
        if n_old == n_new:
            continue
        c = (np.arange(n_new) + 0.5) * (n_old / n_new) - 0.5
        lo = np.floor(c).astype(int)
        w = (c - lo).astype(np.float32)
        hi = lo + 1
        if wrap:
            lo, hi = lo % n_old, hi % n_old
        else:
            lo, hi = np.clip(lo, 0, n_old - 1), np.clip(hi, 0, n_old - 1)
        w = w.reshape([-1 if a == axis else 1 for a in range(out.ndim)])
        out = np.take(out, lo, axis=axis) * (1 - w) + np.take(out, hi, axis=axis) * w
    return out


_WEIGHTS = {0: 1.0 / 3.0, 1: 1.0 / 18.0, 2: 1.0 / 36.0}  # D3Q19 weights by |c|^2


def _start_populations(pdfs, flow, image, solid, directions, nu):
    """Fill the interior of ``pdfs`` (q, z, y, x) with the equilibrium of ``flow`` resampled onto ``image``
    (its fluid: not ``solid``)
    (zero-centred incompressible equilibrium, He & Luo 1997:
    f_i - w_i = w_i (drho + 3 c_i.u + 9/2 (c_i.u)^2 - 3/2 u.u)), 0 in the solid."""
    shape = solid.shape
    periodic = (True, True, image.boundary != "walls")
    dx = image.voxel_size
    fluid = (~solid).astype(np.float32)
    u = [_resample(flow.velocity[a], shape, periodic) * np.float32(FORCE / (nu * dx**2)) * fluid for a in range(3)]
    u[0] += np.float32(0.5 * FORCE) * fluid  # the stored populations' first moment is u + g/2
    drho = _resample(flow.pressure, shape, periodic) * np.float32(3.0 * FORCE / dx) * fluid
    usq = u[0] ** 2 + u[1] ** 2 + u[2] ** 2
    inner = pdfs[:, 1:-1, 1:-1, 1:-1]
    for i, c in enumerate(directions):
        cu = c[0] * u[0] + c[1] * u[1] + c[2] * u[2]
        f = np.float32(_WEIGHTS[int(np.dot(c, c))]) * (drho + 3 * cu + 4.5 * cu * cu - 1.5 * usq) * fluid
        inner[i] = f.transpose(2, 1, 0)


def _flow(pdfs, directions, solid, dx, nu):
    """The :class:`Flow` of the populations (q, z, y, x) on an image of ``solid`` and voxel size ``dx``."""
    inner = pdfs[:, 1:-1, 1:-1, 1:-1]
    fluid = ~solid.transpose(2, 1, 0)
    drho = inner.sum(axis=0, dtype=np.float64)
    velocity = np.empty((3, *solid.shape), dtype=np.float32)
    for a in range(3):
        j = np.zeros(inner.shape[1:], dtype=np.float64)
        for i in np.flatnonzero(directions[:, a] != 0):
            j += directions[i, a] * inner[i]
        if a == 0:
            j -= 0.5 * FORCE * fluid
        velocity[a] = (j * fluid * (nu * dx**2 / FORCE)).transpose(2, 1, 0)
    pressure = (drho * fluid * (dx / (3.0 * FORCE))).transpose(2, 1, 0).astype(np.float32)
    return Flow(velocity, pressure, float(dx))


def _solid_flag(solid, walls, dtype):
    """The (z, y, x) solid flag with one ghost layer: the periodic images, and for walls the platens in z."""
    flag = np.pad(solid.transpose(2, 1, 0), 1, mode="wrap")
    if walls:
        flag[0] = flag[-1] = True
    return np.ascontiguousarray(flag, dtype=dtype)


def _converged(history, tolerance):
    """(residual, converged) after a check (see the module doc)."""
    u = history[-1]
    changes = np.abs(np.diff(history[-3:])) / abs(u) if u != 0 else np.full(2, np.inf)
    residual = remaining_error(history)
    return residual, bool(residual < tolerance or np.all(changes < RESIDUAL_FLOOR * tolerance))


def solve(image, *, tau: float | None = None, max_steps: int = MAX_STEPS, tolerance: float = TOLERANCE,
          progress=None, precision: str = PRECISION, start: Flow | None = None, keep_flow: bool = False) -> LBMResult:
    """Permeability along x of a voxel image by the lattice-Boltzmann method (see the module doc).

    Parameters
    ----------
    image : labkit.models.porescale.voxelise.VoxelImage
        Solid voxels, voxel size dx [m] and boundary (``walls`` adds the no-slip platens).
    tau : float, optional
        Relaxation time of the even moments [time steps], tau > 1/2; None: :func:`relaxation_time`
        of the image.
    max_steps : int
        Iteration cap.
    tolerance : float
        Convergence threshold on the residual r.
    progress : callable, optional
        Called as ``progress(steps, residual)`` at every check.
    precision : {"float32", "float64"}
        Floating-point type of the populations (:data:`PRECISION`; the sums of the convergence
        check and of k are in float64 either way).
    start : Flow, optional
        The flow of another solve of the same packing, resampled: the populations start at its equilibrium
        (:func:`_start_populations`), not at rest; k does not depend on the start, the steps do.
    keep_flow : bool
        Return the flow field at the end (:attr:`LBMResult.flow`).

    Returns
    -------
    LBMResult
        k = nu <u_x> / g dx^2 [m^2], with the steps, residual and update rate.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, not {precision!r}")
    solid = image.solid
    if solid.all():
        return LBMResult(0.0, 0, 0.0, True, 0.0, 0.0)
    if tau is None:
        tau = relaxation_time(*_image_transport(solid, image.boundary))
    kernel, directions, _ = _kernel(float(tau), FORCE, precision)
    dtype = np.dtype(precision)
    walls = image.boundary == "walls"
    flag = _solid_flag(solid, walls, dtype)
    plan = _exchange_plan(directions, (0, 1) if walls else (0, 1, 2))
    pdfs = np.zeros((_Q, *(n + 2 for n in solid.shape[::-1])), dtype=dtype)  # (q, z, y, x), one ghost layer
    tmp = np.zeros_like(pdfs)
    nu = (tau - 0.5) / 3.0
    if start is not None:
        _start_populations(pdfs, start, image, solid, directions, nu)
    up, down = np.flatnonzero(directions[:, 0] == 1), np.flatnonzero(directions[:, 0] == -1)
    n_cells = solid.size  # the superficial velocity is the mean over the pack's box, platens excluded
    n_fluid = int(n_cells - np.count_nonzero(solid))
    arguments = {"s": flag.transpose(2, 1, 0)}

    def mean_velocity(p):
        inner = p[:, 1:-1, 1:-1, 1:-1]  # solid cells hold 0
        momentum = float(inner[up].sum(dtype=np.float64)) - float(inner[down].sum(dtype=np.float64))
        return momentum / n_cells - 0.5 * FORCE * n_fluid / n_cells

    steps, residual, converged, history = 0, np.inf, False, []
    t0 = time.perf_counter()
    while steps < max_steps:
        for _ in range(CHECK_EVERY):
            _exchange(pdfs, plan)
            kernel(src=pdfs.transpose(3, 2, 1, 0), dst=tmp.transpose(3, 2, 1, 0), **arguments)
            pdfs, tmp = tmp, pdfs
        steps += CHECK_EVERY
        u = mean_velocity(pdfs)
        history.append(u)
        if len(history) > 2:
            residual, converged = _converged(history, tolerance)
            if progress is not None:
                progress(steps, residual)
            if converged:
                break
    seconds = time.perf_counter() - t0
    # the mean over the last two steps (tmp holds the populations of the step before; see the module doc)
    k = nu * 0.5 * (mean_velocity(pdfs) + mean_velocity(tmp)) / FORCE * image.voxel_size ** 2
    return LBMResult(float(k), steps, float(residual), bool(converged), seconds,
                     n_cells * steps / seconds / 1e6 if seconds > 0 else 0.0, float(tau), tuple(history),
                     _flow(pdfs, directions, solid, image.voxel_size, nu) if keep_flow else None)
