"""A DEM packing -> a permeability curve (``labkit simulation permeability``).

For each closure stress: the packing is checked (:func:`~.packing.check_packing`), then

* ``kozeny-carman``: k from the spheres' own porosity and wetted surface (closed form, u_num = 0);
* ``pore-network`` and ``lbm``: the packing is voxelised at the resolution R (voxels across the
  median diameter) and at R / r and R / r^2 (r = :data:`REFINEMENT` = sqrt 2), solved on each,
  and the fine value is written with u_num from the three (:func:`~.study.grid_convergence`).

Before a solve, at the finest resolution: a pack with no connected pore path along x has
k = 0, with a finding; a median throat (:func:`~.voxelise.median_throat_voxels`; for ``lbm`` measured
on the image at R / 2, the study's coarsest, and doubled: the extraction takes ~4 us of CPU a voxel,
as long as ~90 lattice-Boltzmann steps, and the throats scale with the resolution) narrower
than :data:`~.voxelise.MIN_THROAT_VOXELS` voxels gives a finding naming the resolution that
would resolve it (and the controlling throat, :func:`~.voxelise.critical_throat_voxels`). A lattice-Boltzmann solve that stops at its iteration cap gives a finding with its
residual. The curve has permeability, width = top - bottom, conductivity = k w, and their
``*_u`` (u(w) = 0: the platens are given; u(kw) = w u(k)).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from labkit.constants import PSI
from labkit.models.porescale import voxelise as vox
from labkit.models.porescale.packing import OVERLAP_TOLERANCE, check_packing, packings_from_dem
from labkit.models.porescale.registry import get_method, require
from labkit.models.porescale.kozeny_carman import porosity_and_surface
from labkit.models.porescale.registry import SNOW2_SECONDS_PER_VOXEL, predicted_seconds
from labkit.errors import ModelDataError
from labkit.models.porescale import pore_network
from labkit.models.porescale.packing import check_overlap_tolerance

__all__ = ["REFINEMENT", "DEFAULT_RESOLUTION", "MIN_RESOLUTION", "resolution_for", "PackResult", "screen",
           "pack_permeability", "permeability_curve", "check_options", "predicted_pack_seconds"]

REFINEMENT = math.sqrt(2.0)
#: Default voxels across the median sphere diameter of a method with no default of its own
#: (:attr:`~.registry.PorescaleMethod.default_resolution`; the lattice-Boltzmann method's is 20).
DEFAULT_RESOLUTION = 10.0
#: Fewest voxels across the median diameter a solve is asked at (the study's coarsest is R / 2).
MIN_RESOLUTION = 2.0
#: Whether the resolution study's lattice-Boltzmann solves (coarsest first) each start from the flow of the
#: one before (:func:`labkit.models.porescale.lbm.solve`'s ``start``). Off: started so, a solve's <u_x> settles
#: at once while a slower pressure mode of the start is still there, and the convergence test on <u_x> stops
#: it early (the bundled DEM packing at 10000 psi, 14.1 voxels per diameter from the flow at 10: stopped after
#: 200 steps with k 1.1e-4 from its settled value, its estimated error 7e-6).
WARM_START = False

#: What PoreSpy raises on a pore space it cannot split into a network (too few or no pores).
_EXTRACTION_ERRORS = (IndexError, ValueError, KeyError, ZeroDivisionError)


def check_options(method, resolution, boundary, max_voxels, overlap_tolerance=OVERLAP_TOLERANCE):
    """Refuse an option no solve can use, before a file is read: a ModelDataError (or TypeError for a
    wrong Python type) naming the option and the range expected."""
    import numbers


    if not isinstance(method, str):
        raise TypeError(f"method must be a str, not {type(method).__name__}")
    if not isinstance(boundary, str):
        raise TypeError(f"boundary must be a str, not {type(boundary).__name__}")
    if boundary not in vox.BOUNDARIES:
        raise ModelDataError(f"unknown boundary {boundary[:80]!r}", expected=" or ".join(vox.BOUNDARIES))
    if resolution is not None and (isinstance(resolution, bool) or not isinstance(resolution, numbers.Real)):
        raise TypeError(f"resolution must be a number or None (the method's default), not {type(resolution).__name__}")
    if resolution is not None and not (math.isfinite(resolution) and resolution >= MIN_RESOLUTION):
        raise ModelDataError(f"--resolution {resolution:g}", expected=f"a finite number of voxels per diameter, "
                             f">= {MIN_RESOLUTION:g}")
    if isinstance(max_voxels, bool) or not isinstance(max_voxels, numbers.Integral):
        raise TypeError(f"max_voxels must be an int, not {type(max_voxels).__name__}")
    if max_voxels < 1:
        raise ModelDataError(f"--max-voxels {max_voxels:,}", expected="a whole number of voxels >= 1")
    check_overlap_tolerance(overlap_tolerance)


def resolution_for(method: str, resolution=None) -> float:
    """The resolution used: ``resolution`` if given, else the method's default, else :data:`DEFAULT_RESOLUTION`."""
    if resolution is not None:
        return float(resolution)
    default = get_method(method).default_resolution
    return float(default) if default is not None else DEFAULT_RESOLUTION


@dataclass
class PackResult:
    """Permeability of one packing.

    Attributes
    ----------
    permeability, permeability_u : float
        k and its standard numerical uncertainty u_num [m^2].
    findings : list of str
        What the caller should be told (closed pack, coarse throat, no convergence).
    details : dict
        Per resolution: voxels per diameter, k, and (lbm) steps, residual, MLUPS; the study's order.
    """

    permeability: float
    permeability_u: float
    findings: list = field(default_factory=list)
    details: dict = field(default_factory=dict)


def _solve(method, image, details, findings, where, path=None, start=None, keep_flow=False):
    """k of one image [m^2]; with ``keep_flow`` (lbm) also the flow field to start the next solve from."""
    if method.name == "lbm":
        from labkit.models.porescale import lbm

        result = lbm.solve(image, start=start, keep_flow=keep_flow)
        details.update(steps=result.steps, residual=result.residual, mlups=round(result.mlups, 3), tau=result.tau,
                       warm_start=start is not None)
        if keep_flow:
            details["_flow"] = result.flow
        if not result.converged:
            findings.append(f"{where}: the lattice-Boltzmann solve stopped at its cap of {result.steps:,} steps "
                            f"with an estimated remaining error of k of {result.residual:.2e} (converged means < "
                            f"{lbm.TOLERANCE:g}); "
                            "its permeability is not a converged value")
        return result.permeability

    try:
        return pore_network.solve(image)
    except _EXTRACTION_ERRORS as exc:
        raise ModelDataError(f"{where}: no pore network can be extracted from the {'x'.join(map(str, image.solid.shape))} "
                             f"voxel image ({type(exc).__name__} in PoreSpy: too few pores at this resolution "
                             "or in this cell)", file=path, expected="a finer --resolution, a larger cell, or --method lbm") \
            from None


def screen(packing, image, resolution, throat=True, max_voxels=None, throat_image=None, throat_resolution=None):
    """The checks before a solve: (closed pack?, median throat in voxels, findings).

    The median throat is measured on ``image``, or on ``throat_image`` (the same packing at
    ``throat_resolution`` voxels per diameter) and scaled to ``resolution`` by the ratio of the two
    (the throats scale with the resolution; the bundled DEM packing at 20 voxels per diameter: 8.49
    voxels measured, 8.94 from the image at 10, 8.00 from the one at 14.1).

    A pack with no face-connected pore path along x is closed (k = 0, a finding); otherwise,
    where ``throat``, a median throat narrower than :data:`~.voxelise.MIN_THROAT_VOXELS` voxels
    gives a finding that names the resolution that would put that many voxels across it (the
    throats scale with the resolution), with the controlling throat as detail; where that
    resolution's image would exceed ``max_voxels`` (or the throat is not resolved at all) the
    finding says that the pack cannot be resolved within the limits.
    """
    where = f"{packing.closure_stress / PSI:,.0f} psi"
    if not vox.percolates(~image.solid, image.boundary):
        return True, 0.0, [f"{where}: no connected pore path runs along the flow direction (x) at {resolution:g} "
                           "voxels per diameter: a closed pack, k = 0"]
    if not throat:
        return False, math.nan, []
    measured, scale, note = image, 1.0, ""
    if throat_image is not None:
        measured, scale = throat_image, resolution / throat_resolution
        note = f" (measured at {throat_resolution:.3g} voxels per diameter, times {scale:.3g})"
    try:
        try:
            d_t = vox.median_throat_voxels(measured) * scale
        except _EXTRACTION_ERRORS:
            if measured is image:
                raise
            measured, scale, note = image, 1.0, ""  # too few pores in the coarser image: the image itself
            d_t = vox.median_throat_voxels(image)
    except _EXTRACTION_ERRORS as exc:
        return False, 0.0, [f"{where}: the throats cannot be measured at {resolution:g} voxels per diameter "
                            f"({type(exc).__name__} in PoreSpy's network extraction: too few pores in the "
                            f"{'x'.join(map(str, measured.solid.shape))} image); the solve is not checked for "
                            "resolution"]
    findings = []
    if d_t < vox.MIN_THROAT_VOXELS:
        d_c = vox.critical_throat_voxels(image)
        control = f"the controlling throat, the narrowest on the widest path along x, is {d_c:.1f} voxels"
        needed = resolution * vox.MIN_THROAT_VOXELS / d_t if d_t > 0 else math.inf
        scale = (needed / resolution) ** 3
        budget = max_voxels if max_voxels is not None else vox.DEFAULT_MAX_VOXELS
        if not math.isfinite(needed) or image.solid.size * scale > budget:
            findings.append(f"{where}: the median throat is {d_t:.1f} voxels across at {resolution:g} voxels per "
                            f"diameter{note}, fewer than {vox.MIN_THROAT_VOXELS}, and the pack cannot be resolved within "
                            f"the limits: {vox.MIN_THROAT_VOXELS} voxels across it need an image of "
                            f"{image.solid.size * scale:,.3g} voxels, beyond --max-voxels {budget:,} ({control})")
        else:
            findings.append(f"{where}: the median throat is {d_t:.1f} voxels across at {resolution:g} voxels per "
                            f"diameter{note}, fewer than {vox.MIN_THROAT_VOXELS}: use --resolution {math.ceil(needed)} "
                            f"or more ({control})")
    return False, d_t, findings


def predicted_pack_seconds(packing, method="lbm", *, resolution=None, boundary="walls", study=True) -> float:
    """Predicted wall time of :func:`pack_permeability` on one packing [s], before anything is allocated.

    The screen (one SNOW2 extraction: for ``lbm`` of the image at R / 2, else of the finest) plus the solve
    at each
    resolution of the study, each from the registry's cost model
    (:func:`~.registry.predicted_seconds`); image shapes from :func:`~.voxelise.image_shape`, the porosity
    and surface from the spheres (:func:`~.kozeny_carman.porosity_and_surface`).
    """

    m = get_method(method)
    if not m.voxels:
        return 0.0
    resolution = resolution_for(method, resolution)
    phi, s_v = porosity_and_surface(packing, boundary)  # the spheres' own, [-] and [1/m]
    total = 0.0
    for j in range(3 if study else 1):
        dx = vox.voxel_size_for(packing, resolution / REFINEMENT**j)
        nx, ny, nz = vox.image_shape(packing, dx)
        n = nx * ny * nz
        if j == 0:  # the throat screen's extraction: of the image at R / 2 for lbm (:func:`pack_permeability`)
            shape = vox.image_shape(packing, vox.voxel_size_for(packing, resolution / REFINEMENT**2)) \
                if m.name == "lbm" else (nx, ny, nz)
            total += SNOW2_SECONDS_PER_VOXEL * float(np.prod(shape))
        total += predicted_seconds(m.name, n, shape=(nx, ny, nz), boundary=boundary,
                                   porosity=phi if phi > 0 else None, surface=s_v * dx if phi > 0 else None)
    return total


def pack_permeability(packing, method="lbm", *, resolution=None, boundary="walls",
                      max_voxels=vox.DEFAULT_MAX_VOXELS, study=True, path=None) -> PackResult:
    """Permeability along x of one packing (see the module doc).

    Parameters
    ----------
    packing : labkit.models.porescale.packing.Packing
        Checked spheres in their box.
    method : str
        ``kozeny-carman``, ``pore-network`` or ``lbm``.
    resolution : float, optional
        Voxels across the median sphere diameter (the finest of the study); None: the method's
        default (:func:`resolution_for`).
    boundary : str
        ``walls`` or ``periodic``.
    max_voxels : int
        Voxel budget of the finest image; beyond it a ModelDataError before allocation.
    study : bool
        Run the two coarser resolutions for u_num (voxel methods).
    path : str or Path, optional
        The file named in messages.

    Returns
    -------
    PackResult
    """
    check_options(method, resolution, boundary, max_voxels)
    m = get_method(method)
    require(m)
    resolution = resolution_for(method, resolution)
    image = vox.voxelise(packing, vox.voxel_size_for(packing, resolution), boundary, max_voxels, path)
    resolutions = [resolution / REFINEMENT**j for j in range(3 if study else 1)]
    images = {0: image}
    if m.name == "lbm":  # the throats from the image at R / 2 (the study's coarsest, which it solves anyway)
        images[2] = vox.voxelise(packing, vox.voxel_size_for(packing, resolution / REFINEMENT**2), boundary,
                                 max_voxels, path)
    closed, throat, findings = screen(packing, image, resolution, throat=m.voxels, max_voxels=max_voxels,
                                      throat_image=images.get(2), throat_resolution=resolution / REFINEMENT**2)
    if closed:
        return PackResult(0.0, 0.0, findings, {"closed": True})
    if not m.voxels:
        from labkit.models.porescale import kozeny_carman

        phi, s_v = kozeny_carman.porosity_and_surface(packing, boundary)
        if not phi > 0:
            where = f"{packing.closure_stress / PSI:,.0f} psi"
            findings.append(f"{where}: the overlaps remove the pore space for Kozeny-Carman: the spheres' volumes, "
                            f"each overlap counted twice, fill the box (porosity {phi:.3f}), so k = 0 is no "
                            f"Kozeny-Carman value, although {image.porosity:.1%} of the voxel image at "
                            f"{resolution:g} voxels per diameter is pore space; a voxel method (--method lbm) "
                            "resolves the pores left")
        return PackResult(kozeny_carman.permeability(packing, boundary), 0.0, findings,
                          {"porosity": phi, "specific_surface_per_m": s_v})
    where = f"{packing.closure_stress / PSI:,.0f} psi"
    runs = [None] * len(resolutions)
    flow = None  # coarsest first; with WARM_START each solve starts from the flow of the one before
    for j in reversed(range(len(resolutions))):
        res = resolutions[j]
        img = images[j] if j in images else vox.voxelise(packing, vox.voxel_size_for(packing, res), boundary,
                                                         max_voxels, path)
        detail = {"resolution": round(res, 4), "voxels": int(img.solid.size), "porosity": round(img.porosity, 6)}
        detail["permeability_m2"] = _solve(m, img, detail, findings if j == 0 else [], where, path,
                                           start=flow if WARM_START else None, keep_flow=WARM_START and j > 0)
        flow = detail.pop("_flow", None)
        detail["voxel_size_m"] = img.voxel_size
        runs[j] = detail
    k = runs[0]["permeability_m2"]
    details = {"runs": runs, "median_throat_voxels": round(throat, 2)}
    u = 0.0
    if study:
        from labkit.models.porescale.study import grid_convergence

        s = grid_convergence([r["permeability_m2"] for r in runs], [r["voxel_size_m"] for r in runs])
        u = s.u_num
        details.update(order=s.order, extrapolated_m2=s.extrapolated, monotone=s.monotone,
                       observed_order=s.observed_order, safety_factor=s.safety_factor, asymptotic=s.asymptotic)
        if not s.asymptotic:
            findings.append(f"{where}: resolution study {', '.join(f'{r:.3g}' for r in resolutions)} voxels per "
                            f"diameter: {s.note}; u_num = {u / k:.1%} of k" if k else f"{where}: {s.note}")
    return PackResult(k, u, findings, details)


def permeability_curve(path, *, box=None, method="lbm", resolution=None, boundary="walls",
                       max_voxels=vox.DEFAULT_MAX_VOXELS, overlap_tolerance=OVERLAP_TOLERANCE, column_map=None,
                       meta=None, study=True, progress=None, max_particles=None):
    """A DEM particle export -> (``labkit-model-curve/1`` Dataset, findings).

    Parameters
    ----------
    path : str or Path
        The particle table (as for ``labkit simulation import --kind dem``).
    box : str or Path, optional
        Its box table.
    method, resolution, boundary, max_voxels, study
        As :func:`pack_permeability`.
    overlap_tolerance : float
        Largest sphere overlap, a fraction of the smaller radius.
    column_map : str, Path or dict, optional
        Explicit header -> channel map.
    meta : dict, optional
        Extra provenance attributes.
    progress : callable, optional
        Called as ``progress(done, total, closure_stress)`` after each stress.
    max_particles : int, optional
        Largest particle table, in rows (default
        :data:`labkit.models.porescale.packing.DEFAULT_MAX_PARTICLES`).

    Returns
    -------
    tuple
        (xarray.Dataset, list of findings). A stress whose permeability is 0 always has a finding.
    """
    import json

    from labkit.models.simtable import curve


    check_options(method, resolution, boundary, max_voxels, overlap_tolerance)
    m = get_method(method)
    require(m)
    resolution = resolution_for(method, resolution)
    packings, prov, units, sha = packings_from_dem(path, box=box, column_map=column_map, max_particles=max_particles)
    for p in packings:  # the budget is checked for every stress before any other work
        vox.check_budget(p, vox.voxel_size_for(p, resolution), boundary, max_voxels, path)
    for p in packings:
        check_packing(p, path, overlap_tolerance)
    results, findings = [], []
    for i, p in enumerate(packings):
        r = pack_permeability(p, method, resolution=resolution, boundary=boundary, max_voxels=max_voxels,
                              study=study, path=path)
        where = f"{p.closure_stress / PSI:,.0f} psi"
        if not (math.isfinite(r.permeability) and r.permeability >= 0 and math.isfinite(r.permeability_u)):
            raise ModelDataError(f"{where}: the {m.name} solve gave the permeability {r.permeability!r} m2 "
                                 f"(u {r.permeability_u!r} m2), not a finite value >= 0", file=path,
                                 expected="a packing whose pore space the method resolves (a finer --resolution, "
                                          "or another --method)")
        if r.permeability == 0 and not r.findings:
            r.findings.append(f"{where}: the {m.name} solve gave k = 0: the pore space is closed")
        results.append(r)
        findings += r.findings
        if progress is not None:
            progress(i + 1, len(packings), p.closure_stress)
    k = np.array([r.permeability for r in results])
    ku = np.array([r.permeability_u for r in results])
    w = np.array([p.width for p in packings])
    values = {"permeability": k, "permeability_u": ku, "width": w, "width_u": np.zeros_like(w),
              "conductivity": k * w, "conductivity_u": ku * w}
    attrs = {"method": f"{m.name} permeability computed by labkit ({m.source})", "software": "labkit",
             "boundary": boundary, "resolution_voxels_per_diameter": f"{resolution:g}",
             "u_num": "resolution study: Richardson extrapolation and Roache's GCI (3 resolutions, r = sqrt 2)"
             if m.voxels and study else "0 (closed form)" if not m.voxels else "not computed (no study)",
             "stated_error": f"{m.stated_error:g}", "findings": json.dumps(findings, ensure_ascii=False),
             "details": json.dumps({f"{p.closure_stress:g}": r.details for p, r in zip(packings, results)},
                                   default=float)}
    attrs = {**prov, **attrs, **(meta or {})}
    lines = [int(p.lines[0]) if p.lines.size else 0 for p in packings]
    ds = curve(np.array([p.closure_stress for p in packings]), values, path, sha, units, attrs, lines)
    return ds, findings
