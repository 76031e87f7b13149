"""The lattice-Boltzmann step: the relaxation time it chooses and the precision of its populations change
how fast a solve settles, not the permeability it settles to (TRT with the magic Lambda = 3/16)."""
import pytest

from labkit.models.porescale import lbm
from labkit.models.porescale.packing import simple_cubic
from labkit.models.porescale.voxelise import voxelise


def test_a_single_sphere_cell_keeps_the_largest_relaxation_time():
    # one sphere a period: no pressure has to spread across cells, so the viscous mode is the slow one
    image = voxelise(simple_cubic(0.45), 1 / 40, "periodic")
    assert lbm.relaxation_time(*lbm._image_transport(image.solid, image.boundary)) == lbm.TAU


def test_a_dense_pack_between_platens_takes_a_smaller_one():
    # 20 voxels between the platens, porosity 0.45, pores ~4 voxels: the pore pressure's settling time
    # L^2 phi nu / (pi^2 k c_s^2) at tau = 2 is 6x the viscous one, so a smaller tau settles sooner
    phi, surface, length = 0.45, 0.45, 20.0
    assert lbm.relaxation_time(phi, surface, length) < 1.0
    assert lbm.settling_steps(phi, surface, length, 0.8) < lbm.settling_steps(phi, surface, length, 2.0) / 2


def _pack():
    import numpy as np

    from labkit.models.porescale.voxelise import VoxelImage

    rng = np.random.default_rng(7)  # seeded: a random image of overlapping spheres, 24 x 24 x 12 voxels
    x, y, z = np.meshgrid(np.arange(24) + 0.5, np.arange(24) + 0.5, np.arange(12) + 0.5, indexing="ij")
    solid = np.zeros(x.shape, bool)
    for cx, cy, cz in rng.random((30, 3)) * (24, 24, 12):
        dx, dy = (x - cx + 12) % 24 - 12, (y - cy + 12) % 24 - 12
        solid |= dx**2 + dy**2 + (z - cz) ** 2 < 3.0**2
    return VoxelImage(solid, 1.0, "walls")


@pytest.mark.slow
def test_relaxation_time_and_float32_leave_the_permeability():
    pytest.importorskip("lbmpy")
    image = _pack()
    # tau is chosen for the rate at which the flow settles: at the default tolerance both solves stop within
    # a check (50 steps) of each other on this small image; at 1e-6 the slower decay of tau = 2 shows
    # (700 against 400 steps)
    reference = lbm.solve(image, tau=lbm.TAU, precision="float64", tolerance=1e-6)
    chosen = lbm.solve(image, precision="float64", tolerance=1e-6)
    single = lbm.solve(image, precision="float32", tolerance=1e-6)
    assert reference.converged and chosen.converged and single.converged
    assert chosen.tau < lbm.TAU and chosen.steps < reference.steps
    assert chosen.permeability == pytest.approx(reference.permeability, rel=1e-3)
    assert single.permeability == pytest.approx(chosen.permeability, rel=1e-4)


def test_remaining_error_of_a_geometric_tail():
    # <u>_n = 1 - 0.6^n: the rest after n checks is 0.6^n, and each check's change shrinks by 0.6
    history = [1.0 - 0.6**n for n in range(1, 8)]
    assert lbm.remaining_error(history) == pytest.approx(0.6**7 / history[-1], rel=1e-9)
    # too few checks, growth without decay, or an oscillation that does not shrink: no estimate
    assert lbm.remaining_error(history[:3]) == float("inf")
    assert lbm.remaining_error([1.0, 2.0, 3.0, 4.0]) == float("inf")
    assert lbm.remaining_error([1.0, 2.0, 1.0, 2.0]) == float("inf")
    assert lbm.remaining_error([2.0, 2.0, 2.0, 2.0]) == 0.0
    # <u> turning round after an overshoot (the bundled DEM packing at 10000 psi, 14.1 voxels per diameter,
    # checks 2-5 relative to the settled value): the changes shrink 10x and 25x, not geometrically; the next
    # ones change sign, and the value was still 2.2e-4 from the settled one
    assert lbm.remaining_error([1 - 1.0e-2, 1 - 8.0e-4, 1 + 1.8e-4, 1 + 2.2e-4]) == float("inf")


def _start_flow(flow, velocity=1.0, pressure=1.0):
    return lbm.Flow(flow.velocity * velocity, flow.pressure * pressure, flow.voxel_size)


@pytest.mark.slow
def test_the_permeability_does_not_depend_on_the_start():
    # the random pack has one-voxel cavities, whose x-momentum alternates between two values for ever
    # (collisions conserve it, the walls reverse it): read at one step, k moves with the start by
    # ~2.5e-4 (measured); the mean over two steps does not
    pytest.importorskip("lbmpy")
    image = _pack()
    cold = lbm.solve(image, tolerance=1e-5, keep_flow=True)
    at_rest = lbm.solve(image, tolerance=1e-5, start=_start_flow(cold.flow, 0.0, 0.0))
    slower = lbm.solve(image, tolerance=1e-5, start=_start_flow(cold.flow, 0.9, 0.0))
    assert cold.converged and at_rest.converged and slower.converged
    assert at_rest.permeability == pytest.approx(cold.permeability, rel=2e-5)
    assert slower.permeability == pytest.approx(cold.permeability, rel=2e-5)


def _spheres(seed=3, n=40):
    import numpy as np

    from labkit.models.porescale.packing import Packing

    rng = np.random.default_rng(seed)  # seeded: overlapping spheres between platens 0.5 apart, 1 x 1 periodic
    return Packing(rng.random((n, 3)) * (1.0, 1.0, 0.5), np.full(n, 0.12), 1.0, 1.0, 0.0, 0.5)


@pytest.mark.slow
def test_a_solve_started_from_a_coarser_flow_settles_to_the_same_permeability():
    pytest.importorskip("lbmpy")
    packing = _spheres()
    coarse = lbm.solve(voxelise(packing, 1 / 16, "walls"), keep_flow=True)
    fine = voxelise(packing, 1 / 24, "walls")
    cold = lbm.solve(fine, tolerance=1e-7)
    warm = lbm.solve(fine, tolerance=1e-7, start=coarse.flow)
    assert coarse.flow.velocity.shape == (3, 16, 16, 8) and warm.converged and cold.converged
    # k from the flow field: its mean x velocity per unit of driving over the box
    assert float(coarse.flow.velocity[0].mean()) == pytest.approx(coarse.permeability, rel=1e-3)
    assert warm.permeability == pytest.approx(cold.permeability, rel=1e-5)  # 1.1e-6 measured
