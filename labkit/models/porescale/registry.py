"""The registry of pore-scale permeability methods: name, cost, stated error, packages, source.

``labkit simulation permeability --method``, the benchmark (``benchmarks/bench_porescale.py``)
and the verification tests read this one table.

Stated error (:attr:`PorescaleMethod.stated_error`)
    The largest relative deviation |k - k_exact| / k_exact over the simple cubic arrays of
    Zick & Homsy (1982, Table 2; ``labkit/data/zick_homsy_1982_table2_sc.csv``) at solid
    fractions 0.125-0.45, at the resolution the method states (``verified_at``).
    ``tests/models/test_porescale_verification.py`` measures it. Kozeny-Carman, a model for
    random dense packs, is 4 % high at c = 0.45 and 130 % high at c = 0.125 (stated: 131 %).
    The pore network (3 x 3 x 3 periods, 20 voxels a period) is 3.8 % (c = 0.45) to 21.4 %
    (c = 0.125) low on these arrays; with no exact result for random packs, its stated error also
    covers the seeded random dense pack of ``benchmarks/bench_porescale.py`` (125 equal spheres,
    c = 0.55) against the lattice-Boltzmann k at 10 voxels per diameter (itself within ~5 % of its
    Richardson limit): 45 % low at 6 voxels per diameter, 59 % at 8 and 66.5 % at 10; on the
    1,000-sphere pack against its LBM at 10, 45 / 59 / 65 % and 67.8 % at 200^3 voxels (stated: 68 %).
    The lattice-Boltzmann error on one-sphere SC cells does not fall steadily with the resolution:
    the voxelised porosity moves by up to a percent from one resolution to the next (c = 0.45:
    0.5531 at 20 voxels per diameter, 0.5474 at 30, against 0.55), and k with it.  Measured at
    c = 0.125 / 0.343 / 0.45: -0.4 / -1.3 / -1.8 % at 20 voxels per diameter, -2.5 / -4.4 / -4.0 %
    at 24, -1.3 / -3.8 / -5.2 % at 30, -1.4 to -2.4 % at 40 voxels per period (25-38 per
    diameter); below 20 it is larger (+5.4 / -13.5 / -8.5 % at 10).  The stated 6 % bounds every
    resolution from the default 20 up (``tests/models/test_porescale_verification.py``).
    The sphere-and-throat network does not converge to the LBM as the voxels are refined: SNOW2
    splits the pore space of a dense random pack into more, smaller pores in series.
Cost (:attr:`PorescaleMethod.cost`)
    How the run time grows, in words, with the run time measured here in
    ``benchmarks/bench_porescale.py``. :func:`predicted_seconds` puts a number on it for one solve
    (:data:`LBM_MLUPS`, :data:`LBM_STEPS_PER_SETTLING`, :data:`SNOW2_SECONDS_PER_VOXEL`);
    ``benchmarks/bench_lbm_rate.py --dem`` checks it against the measured time of a whole DEM curve.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from labkit.errors import ConfigError
from labkit.models.porescale import lbm

__all__ = ["PorescaleMethod", "METHOD_REGISTRY", "PORESCALE_METHODS", "INSTALL_HINT", "get_method", "require",
           "LBM_MLUPS", "LBM_STEPS_PER_SETTLING", "LBM_STEPS_OFFSET", "LBM_STEPS_PER_LENGTH2", "SETUP_SECONDS", "SNOW2_SECONDS_PER_VOXEL", "lbm_steps",
           "predicted_seconds"]

INSTALL_HINT = 'pip install "labkit[porescale]"'


@dataclass(frozen=True)
class PorescaleMethod:
    """One permeability method.

    Attributes
    ----------
    name : str
        The ``--method`` value.
    voxels : bool
        Whether it solves on a voxel image (and so has a resolution study and a u_num).
    packages : tuple of str
        Import names of the optional packages it needs (the ``porescale`` extra; PoreSpy for every
        voxel method, whose median-throat screen extracts the throats).
    cost : str
        Run-time scaling, in words.
    stated_error : float
        Largest relative error on the verification cases (see the module doc) [-].
    verified_at : str
        The resolution at which ``stated_error`` holds ("" for a closed form).
    source : str
        The method's reference.
    default_resolution : float or None
        Voxels per median diameter used where no resolution is given (None: the module default of
        :mod:`labkit.models.porescale.permeability`); the stated error holds there.
    """

    name: str
    voxels: bool
    packages: tuple
    cost: str
    stated_error: float
    verified_at: str
    source: str
    default_resolution: float | None = None


#: name -> method, cheapest first
METHOD_REGISTRY = {m.name: m for m in (
    PorescaleMethod("kozeny-carman", False, (), "closed form: microseconds for any pack", 1.31, "",
                    "Carman (1937), Trans. Inst. Chem. Eng. 15:150; k = phi^3 / (5 S_v^2)"),
    PorescaleMethod("pore-network", True, ("porespy", "openpnm"),
                    "seconds to minutes: SNOW2 extraction ~ voxels (200^3: 55 s quiet, 4 min loaded, here), a sparse solve ~ pores", 0.68,
                    "20 voxels per period, 3 x 3 x 3 periods (SC); 6-10 voxels per diameter (random pack)",
                    "PoreSpy SNOW2 (Gostick et al. 2019) + OpenPNM StokesFlow (Gostick et al. 2016)"),
    PorescaleMethod("lbm", True, ("lbmpy", "pystencils", "porespy"),
                    "minutes: voxels x time steps, the steps ~ the slower settling time (pore pressure across the gap, "
                    "momentum across a pore); predicted_seconds", 0.06,
                    "20 voxels per diameter or more (the default 20)",
                    "lbmpy/pystencils (Bauer, Köstler & Rüde 2021, J. Comput. Sci. 49:101269): D3Q19 TRT, "
                    "halfway bounce-back, Guo forcing", 20.0),
)}
PORESCALE_METHODS = tuple(METHOD_REGISTRY)


def get_method(name: str) -> PorescaleMethod:
    """The registry entry of a method.

    Parameters
    ----------
    name : str
        One of :data:`PORESCALE_METHODS`.

    Returns
    -------
    PorescaleMethod

    Raises
    ------
    ConfigError
        An unknown name.
    """
    try:
        return METHOD_REGISTRY[name]
    except (KeyError, TypeError):
        raise ConfigError(f"unknown permeability method {name!r}",
                          expected=f"one of {', '.join(PORESCALE_METHODS)}") from None


def require(method: PorescaleMethod) -> None:
    """Raise a :class:`ConfigError` naming the install command where a method's packages are missing."""
    import importlib.util

    missing = [p for p in method.packages if importlib.util.find_spec(p) is None]
    if missing:
        raise ConfigError(f"--method {method.name} needs {', '.join(missing)}, which is not installed",
                          expected=f"the optional solvers: {INSTALL_HINT}")


#: Update rate of a whole lattice-Boltzmann solve (ghost exchange, the generated kernel, the convergence checks
#: and the set-up, float32, OpenMP on both cores) assumed by :func:`predicted_seconds` [million voxels a second]:
#: 2 x 22.6 MLUPS, the rate per CPU second of a whole solve of the bundled DEM packing at 20 voxels per diameter
#: (3.76 M voxels, 2 threads, ``benchmarks/RESULTS.md``); two threads keep 0.90 of one thread's rate per CPU
#: second (28.3 against 31.3 MLUPS, the kernel and exchange alone), so a quiet 2-core machine gives about twice
#: the rate per CPU second. A machine shared with other work takes longer in proportion to the load.
LBM_MLUPS = 45.0
#: Time steps of a lattice-Boltzmann solve: :data:`LBM_STEPS_PER_SETTLING` per settling time
#: (:func:`labkit.models.porescale.lbm.settling_steps`, the slower start-up mode) plus :data:`LBM_STEPS_OFFSET`,
#: fitted (least squares, weighted by the voxels) to the 15 solves of the bundled synthetic DEM packing's curve at
#: 20 voxels per diameter with its resolution study (20 / 14.1 / 10): 200-500 steps, settling times 80-180,
#: 9.84e9 lattice updates in all; with the convergence test as it is (:func:`labkit.models.porescale.lbm.solve`)
#: 200-500 steps and 1.019e10, against the 1.036e10 these constants predict.
LBM_STEPS_PER_SETTLING = 1.34
LBM_STEPS_OFFSET = 190
#: One-off cost of the first voxel solve in a process [s]: PoreSpy's numba compilation for the throat screen
#: and the generation of each lattice-Boltzmann kernel (~6 s each where labkit's cache folder does not hold it
#: yet, ~1.5 s where it does: :mod:`labkit.models.porescale.lbm`); the upper figure is kept.
SETUP_SECONDS = 15.0
#: Time steps per squared diffusion length where the porosity and surface are not given.
LBM_STEPS_PER_LENGTH2 = 1.6
#: SNOW2 network extraction (PoreSpy) per voxel of the image [s] (200^3 voxels: 55 s on a quiet machine).
SNOW2_SECONDS_PER_VOXEL = 55.0 / 200**3


def lbm_steps(shape, boundary: str = "walls", *, porosity=None, surface=None) -> int:
    """Predicted time steps of a lattice-Boltzmann solve on an image of ``shape`` (nx, ny, nz).

    With the image's ``porosity`` [-] and fluid-solid ``surface`` per volume [1/voxel]:
    :data:`LBM_STEPS_PER_SETTLING` times the settling time at the relaxation time the solve takes
    (:func:`labkit.models.porescale.lbm.relaxation_time`), plus :data:`LBM_STEPS_OFFSET`. Without them: ``LBM_STEPS_PER_LENGTH2 * L^2``,
    L the gap between the platens (``walls``) or the longest period (``periodic``). At least two
    convergence checks either way, in whole checks.
    """

    nx, ny, nz = (int(n) for n in shape)
    length = nz if boundary == "walls" else max(nx, ny, nz)
    if porosity is not None and surface is not None:
        tau = lbm.relaxation_time(porosity, surface, length)
        steps = LBM_STEPS_PER_SETTLING * lbm.settling_steps(porosity, surface, length, tau) + LBM_STEPS_OFFSET
    else:
        steps = LBM_STEPS_PER_LENGTH2 * length**2
    return int(max(2, math.ceil(steps / lbm.CHECK_EVERY)) * lbm.CHECK_EVERY)


def predicted_seconds(method: str, n_voxels: int, *, shape=None, boundary: str = "walls", porosity=None,
                      surface=None) -> float:
    """Predicted wall time of one permeability solve on a voxel image [s], from the cost model.

    Parameters
    ----------
    method : str
        A registered method (:data:`PORESCALE_METHODS`).
    n_voxels : int
        Voxels of the image.
    shape : tuple of int, optional
        (nx, ny, nz) of the image; None: a cube of ``n_voxels``.
    boundary : str
        ``walls`` or ``periodic`` (sets the lattice-Boltzmann diffusion length).
    porosity, surface : float, optional
        The image's porosity [-] and surface per volume [1/voxel] (:func:`lbm_steps`).

    Returns
    -------
    float
        Seconds of the solve alone: ``lbm`` n_voxels x :func:`lbm_steps` / :data:`LBM_MLUPS`;
        ``pore-network`` one SNOW2 extraction (:data:`SNOW2_SECONDS_PER_VOXEL`); ``kozeny-carman`` 0.
        The screen before a solve is :func:`labkit.models.porescale.permeability.predicted_pack_seconds`'s.
        On a machine shared with other work the wall time grows with the load.
    """
    m = get_method(method)
    n = float(n_voxels)
    if not m.voxels:
        return 0.0
    if m.name == "lbm":
        if shape is None:
            side = round(n ** (1.0 / 3.0))
            shape = (side, side, side)
        return n * lbm_steps(shape, boundary, porosity=porosity, surface=surface) / (LBM_MLUPS * 1e6)
    return SNOW2_SECONDS_PER_VOXEL * n
