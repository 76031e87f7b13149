"""labkit simulation permeability: packing checks, voxel image, Kozeny-Carman, the GCI study, the CLI."""
import math

import numpy as np
import pytest

from labkit.errors import ConfigError, ModelDataError
from labkit.models.porescale import kozeny_carman, registry, study
from labkit.models.porescale import voxelise as vox
from labkit.models.porescale.packing import Packing, check_packing, packings_from_dem, simple_cubic
from labkit.models.porescale.permeability import pack_permeability, screen
from repo_paths import ROOT

SAMPLE = ROOT / "sample_data"
PARTICLES, BOX = SAMPLE / "synthetic_dem_particles.csv", SAMPLE / "synthetic_dem_box.csv"
DARCY = 9.869233e-13  # m^2 per darcy
PSI = 6894.757293168361


def write_pack(path, rows, box=(10.0, 10.0, 0.0, 4.0)):
    """A particle table in mm with its box in the same table."""
    length, width, bottom, top = box
    lines = ["stress [psi],x [mm],y [mm],z [mm],radius [mm],platen bottom [mm],platen top [mm],"
             "flow length [mm],flow width [mm]"]
    lines += [f"1000,{x},{y},{z},{r},{bottom},{top},{length},{width}" for x, y, z, r in rows]
    path.write_text("\n".join(lines) + "\n")
    return path


# --- registry -------------------------------------------------------------------------------------

def test_registry_names_and_unknown_method():
    assert registry.PORESCALE_METHODS == ("kozeny-carman", "pore-network", "lbm")
    for m in registry.METHOD_REGISTRY.values():
        assert m.cost and m.source and 0 < m.stated_error < 2
    with pytest.raises(ConfigError, match="one of kozeny-carman, pore-network, lbm"):
        registry.get_method("cfd")


def test_a_missing_solver_names_the_install_command():
    method = registry.PorescaleMethod("x", True, ("labkit_no_such_package",), "", 0.1, "", "")
    with pytest.raises(ConfigError, match=r'pip install "labkit\[porescale\]"'):
        registry.require(method)


# --- the resolution study -------------------------------------------------------------------------

def test_richardson_recovers_a_known_order_and_limit():
    # f(h) = 3 + 0.5 h^1.5 on a non-constant refinement (h = 1, 1.3, 2): p = 1.5, f_ext = 3
    h = [1.0, 1.3, 2.0]
    s = study.grid_convergence([3 + 0.5 * x**1.5 for x in h], h, formal_order=1.5)
    assert s.monotone and s.asymptotic and s.order == pytest.approx(1.5, rel=1e-6)
    assert s.observed_order == pytest.approx(1.5, rel=1e-6) and s.safety_factor == 1.25 and s.note == ""
    assert s.extrapolated == pytest.approx(3.0, rel=1e-9)
    # GCI = 1.25 |f1 - f2| / (r^p - 1), u_num = GCI / 1.15
    gci = 1.25 * 0.5 * (1.3**1.5 - 1) / (1.3**1.5 - 1)
    assert s.gci == pytest.approx(gci) and s.u_num == pytest.approx(gci / 1.15)


def test_an_observed_order_above_the_formal_one_is_not_credited():
    # the same order-1.5 sequence from a first-order scheme: p = 1 and F_s = 3 (outside the 10 % band)
    h = [1.0, 1.3, 2.0]
    s = study.grid_convergence([3 + 0.5 * x**1.5 for x in h], h)
    assert s.monotone and not s.asymptotic and s.order == 1.0 and s.safety_factor == 3.0
    assert s.gci == pytest.approx(3.0 * 0.5 * (1.3**1.5 - 1) / 0.3) and "observed order 1.5" in s.note
    # a spurious 3.1 (r = sqrt 2) is bounded to 1 too: the GCI grows by (r^3.1 - 1) / (r - 1) x 3 / 1.25
    r = 2**0.5
    f = [1 + 0.1 * x**3.1 for x in (1.0, r, 2.0)]
    s3 = study.grid_convergence(f, [1.0, r, 2.0])
    assert s3.observed_order == pytest.approx(3.1, rel=1e-6) and s3.order == 1.0
    assert s3.gci == pytest.approx(3.0 * abs(f[1] - f[0]) / (r - 1))
    # within the band: F_s = 1.25 with the formal order
    g = [1 + 0.1 * x**1.05 for x in (1.0, r, 2.0)]
    s1 = study.grid_convergence(g, [1.0, r, 2.0])
    assert s1.asymptotic and s1.order == 1.0 and s1.gci == pytest.approx(1.25 * abs(g[1] - g[0]) / (r - 1))


def test_oscillating_solutions_take_the_conservative_branch():
    s = study.grid_convergence([1.00, 1.02, 0.99], [1.0, 1.5, 2.25])
    assert not s.monotone and not s.asymptotic and s.order == 1.0 and "oscillating" in s.note
    assert s.gci == pytest.approx(3.0 * 0.02 / 0.5)


# --- packings -------------------------------------------------------------------------------------

def test_dem_sample_reads_as_five_packings_of_400_spheres():
    packings, prov, _, sha = packings_from_dem(PARTICLES, box=BOX)
    assert [round(p.closure_stress / PSI) for p in packings] == [290, 4000, 6000, 8000, 10000]
    assert all(len(p.radii) == 400 for p in packings)
    assert packings[0].width == pytest.approx(4.720e-3) and packings[0].length == pytest.approx(10e-3)
    for p in packings:
        check_packing(p, PARTICLES)  # the bundled sample passes the default checks


def test_overlapping_spheres_are_refused_with_their_lines(tmp_path):
    # radii 1 mm, centres 1.2 mm apart: overlap 0.8 mm = 80 % of the radius
    path = write_pack(tmp_path / "p.csv", [(2.0, 2.0, 2.0, 1.0), (3.2, 2.0, 2.0, 1.0)])
    (p,), *_ = packings_from_dem(path)
    message = r"overlap by more than 20%.*1,000 psi; the worst by 80\.0% \(lines 2 and 3\)"
    with pytest.raises(ModelDataError, match=message):
        check_packing(p, path)
    check_packing(p, path, overlap_tolerance=0.9)


def test_overlap_across_a_periodic_side_is_found(tmp_path):
    # x = 0.3 and x = 9.7 mm in a 10 mm period are 0.6 mm apart through the side
    path = write_pack(tmp_path / "p.csv", [(0.3, 5.0, 2.0, 0.5), (9.7, 5.0, 2.0, 0.5)])
    (p,), *_ = packings_from_dem(path)
    with pytest.raises(ModelDataError, match="overlap"):
        check_packing(p, path)


def test_a_sphere_outside_the_box_is_refused(tmp_path):
    path = write_pack(tmp_path / "p.csv", [(2.0, 2.0, 2.0, 0.5), (10.5, 2.0, 2.0, 0.5)])
    (p,), *_ = packings_from_dem(path)
    with pytest.raises(ModelDataError, match=r"line 3: 1 sphere centre\(s\) outside the box"):
        check_packing(p, path)


# --- voxel image ----------------------------------------------------------------------------------

def test_voxel_image_of_a_simple_cubic_array_has_its_solid_fraction():
    image = vox.voxelise(simple_cubic(0.343), 1.0 / 40, "periodic")
    assert image.solid.shape == (40, 40, 40)
    assert image.solid.mean() == pytest.approx(0.343, abs=0.005)


def test_controlling_throat_of_touching_spheres():
    # touching spheres (a = period/2) on a simple cubic lattice: a sphere moving along x along a
    # cell edge passes 0.5 sqrt2 period from four centres, so d_c = 2 (sqrt2/2 - 1/2) = 0.414 period
    image = vox.voxelise(simple_cubic(math.pi / 6), 1.0 / 48, "periodic")
    assert vox.critical_throat_voxels(image) == pytest.approx((math.sqrt(2) - 1) * 48, abs=1.5)


def test_max_voxels_refuses_before_allocating():
    p = simple_cubic(0.2)
    with pytest.raises(ModelDataError, match="--max-voxels"):
        vox.voxelise(p, 1e-6, "walls", max_voxels=10_000_000)  # 1e18 voxels: never allocated


def test_closed_pack_gives_k_zero_with_a_finding():
    # radius 0.75 of the period: the spheres fuse and close every path along x
    p = Packing(np.array([[0.5, 0.5, 0.5]]), np.array([0.75]), 1.0, 1.0, 0.0, 1.0)
    result = pack_permeability(p, "kozeny-carman", resolution=20, boundary="periodic")
    assert result.permeability == 0.0 and "closed pack" in result.findings[0]


def test_median_throat_of_a_simple_cubic_array():
    pytest.importorskip("porespy")
    # every throat of a simple cubic array is the window between four spheres on a square of side
    # one period: its inscribed circle has the diameter sqrt2 - 2a periods (0.670 at c = 0.216)
    c = 0.216
    a = (3 * c / (4 * math.pi)) ** (1 / 3)
    image = vox.voxelise(simple_cubic(c, cells=2), 1.0 / 20, "periodic")
    assert vox.median_throat_voxels(image) == pytest.approx((math.sqrt(2) - 2 * a) * 20, abs=1.5)


def test_too_coarse_resolution_names_the_one_needed():
    pytest.importorskip("porespy")
    p = simple_cubic(math.pi / 6, cells=2)  # d = period; every throat is 0.414 period across
    image = vox.voxelise(p, vox.voxel_size_for(p, 8), "periodic")
    closed, d_t, findings = screen(p, image, 8)
    assert not closed and d_t < vox.MIN_THROAT_VOXELS
    assert "median throat" in findings[0] and "controlling throat" in findings[0]
    needed = int(findings[0].split("--resolution ")[1].split()[0])
    # the named resolution resolves the throat (0.414 d), and is not more than twice what it needs
    assert needed * 0.414 >= vox.MIN_THROAT_VOXELS and needed <= 2 * vox.MIN_THROAT_VOXELS / 0.414


@pytest.mark.slow
def test_the_named_resolution_resolves_the_median_throat():
    pytest.importorskip("porespy")
    p = simple_cubic(math.pi / 6, cells=2)
    _, _, findings = screen(p, vox.voxelise(p, vox.voxel_size_for(p, 8), "periodic"), 8)
    needed = int(findings[0].split("--resolution ")[1].split()[0])
    # at the named resolution the median throat has the voxels asked for (within one voxel)
    fine = vox.voxelise(p, vox.voxel_size_for(p, needed), "periodic")
    assert vox.median_throat_voxels(fine) >= vox.MIN_THROAT_VOXELS - 1


# --- Kozeny-Carman --------------------------------------------------------------------------------

def test_kozeny_carman_of_equal_spheres_is_the_textbook_form():
    p = simple_cubic(0.4)
    phi = 0.6
    d = 2 * p.radii[0]
    assert kozeny_carman.permeability(p, "periodic") == pytest.approx(phi**3 * d**2 / (180 * (1 - phi) ** 2))


def test_kozeny_carman_of_the_dem_sample_counts_the_platens():
    # 290 psi: no sphere reaches a platen, so S_v = (sum 4 pi r^2 + 2 L b) / (L b w) by hand
    data = np.loadtxt(PARTICLES, delimiter=",", comments="#", skiprows=3)
    r = data[data[:, 0] == 290, 4] * 1e-3
    length = width_y = 10e-3
    w = 4.720e-3
    phi = 1 - np.sum(4 / 3 * np.pi * r**3) / (length * width_y * w)
    s_v = (np.sum(4 * np.pi * r**2) + 2 * length * width_y) / (length * width_y * w)
    packings, *_ = packings_from_dem(PARTICLES, box=BOX)
    assert kozeny_carman.permeability(packings[0]) == pytest.approx(phi**3 / (5 * s_v**2), rel=1e-12)


# --- the command ----------------------------------------------------------------------------------

@pytest.mark.slow
def test_permeability_of_the_dem_sample_end_to_end(cli, tmp_path):
    out = tmp_path / "kc.csv"
    run = cli("simulation", "permeability", str(PARTICLES), "--box", str(BOX), "--method", "kozeny-carman",
              "--resolution", "6", "--out", str(out))
    assert run.returncode == 0, run.stderr
    import pandas as pd

    table = pd.read_csv(out, comment="#")
    assert list(table.columns) == ["closure_stress_psi", "permeability_D", "permeability_D_u", "width_mm",
                                   "width_mm_u", "conductivity_mDft", "conductivity_mDft_u"]
    assert table["width_mm"].tolist() == [4.72, 4.539, 4.341, 4.165, 3.955]
    # conductivity = k w: D x mm -> mD ft
    assert np.allclose(table["conductivity_mDft"], table["permeability_D"] * 1000 * table["width_mm"] / 304.8,
                       rtol=1e-5)
    assert table["permeability_D"].is_monotonic_decreasing  # the pack closes as the stress rises
    folder = tmp_path / "t7"
    assert cli("process", str(SAMPLE / "table7_lab_export.txt"), "--config", str(SAMPLE / "table7_run.toml"),
               "--out", str(folder)).returncode == 0
    check = cli("validate", str(folder), "--against", str(out))
    assert check.returncode == 0, check.stderr
    validation = pd.read_csv(folder / "validation.csv")
    assert {"permeability", "width", "conductivity"} <= set(validation["quantity"])


def test_bad_packings_exit_2_with_one_line(cli, tmp_path):
    bad = write_pack(tmp_path / "p.csv", [(2.0, 2.0, 2.0, 1.0), (3.0, 2.0, 2.0, 1.0)])
    run = cli("simulation", "permeability", str(bad), "--method", "kozeny-carman", "--out", str(tmp_path / "o.csv"))
    assert run.returncode == 2 and "overlap" in run.stderr and "Traceback" not in run.stderr
    run = cli("simulation", "permeability", str(PARTICLES), "--box", str(BOX), "--method", "lbm", "--resolution",
              "10000", "--out", str(tmp_path / "o.csv"))
    assert run.returncode == 2 and "--max-voxels" in run.stderr
    assert not (tmp_path / "o.csv").exists()


def test_the_throat_measured_on_a_coarser_image_is_scaled_to_the_resolution():
    pytest.importorskip("porespy")
    # simple cubic c = 0.216: every window is sqrt2 - 2a periods across, 0.670 periods = 0.905 d
    c = 0.216
    p = simple_cubic(c, cells=2)
    a = (3 * c / (4 * math.pi)) ** (1 / 3)
    fine, coarse = (vox.voxelise(p, vox.voxel_size_for(p, r), "periodic") for r in (20, 10))
    closed, d_t, findings = screen(p, fine, 20, throat_image=coarse, throat_resolution=10)
    assert not closed and not findings
    assert d_t == pytest.approx((math.sqrt(2) - 2 * a) / (2 * a) * 20, abs=2.0)  # 18.1 voxels at 20 per diameter
