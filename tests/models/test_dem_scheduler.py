"""``simulation pack`` / ``conductivity-test``: on a Dask cluster, with several seeds, and the pack folder as one unit."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from repo_paths import ROOT

from labkit.errors import ConfigError

PSI = 6894.757293168361
SIMPLE = ROOT / "sample_data" / "dem_simple_cubic.toml"
SMALL_POUR = """
[proppant]
size_distribution = {sieve_um = [1000, 841], weight_percent = [60, 40]}
youngs_modulus = "41306 MPa"
poisson_ratio = 0.25
density = "2.8 g/cm^3"
[platen]
youngs_modulus = "15000 MPa"
poisson_ratio = 0.22
[packing]
areal_loading = "1 lb/ft^2"
cell_area = "9 mm^2"
"""


@pytest.fixture(scope="module")
def engine():
    pytest.importorskip("lammps", reason="the DEM engine needs pip install 'labkit[dem]' (lammps, mpich)")
    from labkit.models.dem import engine

    try:
        engine.load_lammps()
    except ConfigError as exc:
        pytest.skip(str(exc))
    return engine


@pytest.fixture(scope="module")
def cluster():
    """A real Dask LocalCluster (two worker processes), started for these tests and stopped after."""
    distributed = pytest.importorskip("distributed", reason="pip install 'labkit[dask]'")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                                  processes=True) as c:
        assert c.scheduler_address.startswith("tcp://127.0.0.1:")
        yield c.scheduler_address


def _one_line(proc, *words):
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    line = proc.stderr.strip()
    assert "\n" not in line and "Traceback" not in line, line
    for w in words:
        assert w in line, line


# ---------------------------------------------------------------- bad input: one line, exit 2, nothing written
@pytest.mark.parametrize(("args", "words"), [
    (["--seeds", "0"], ["--seeds", "no seeds", "1 to 1000"]),
    (["--seeds", "-2"], ["--seeds", "no seeds"]),
    (["--seeds", "a,b"], ["--seeds", "not integers"]),
    (["--seeds", "1,1"], ["--seeds", "distinct"]),
    (["--seeds", "1001"], ["--seeds", "at most 1000"]),
    (["--seed", "-1"], ["--seed", "negative", ">= 0"]),
    (["--scheduler", "no-port-here"], ["--scheduler", "cannot reach the Dask scheduler", "tcp://"]),
])
@pytest.mark.parametrize("command", ["pack", "conductivity-test"])
def test_bad_seeds_or_scheduler_exit_2(tmp_path, cli, command, args, words):
    out = tmp_path / ("out" if command == "pack" else "curve.csv")
    proc = cli("simulation", command, SIMPLE, *args, "--out", out)
    _one_line(proc, *words)
    assert not out.exists()


def test_an_unreachable_scheduler_exits_2(tmp_path, cli):
    pytest.importorskip("distributed")
    import socket

    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = cli("simulation", "pack", SIMPLE, "--scheduler", f"tcp://127.0.0.1:{port}", "--out", tmp_path / "out")
    _one_line(proc, "--scheduler", "cannot reach the Dask scheduler", f"tcp://127.0.0.1:{port}")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- the seeds' spread in u, by hand
def _curve(k, w, k_u=0.0):
    import xarray as xr

    s = np.array([2000.0, 6000.0]) * PSI
    k, w = np.asarray(k, float), np.asarray(w, float)
    return xr.Dataset({"permeability": ("closure_stress", k), "permeability_u": ("closure_stress", np.full(2, k_u)),
                       "width": ("closure_stress", w), "width_u": ("closure_stress", np.zeros(2)),
                       "conductivity": ("closure_stress", k * w),
                       "conductivity_u": ("closure_stress", np.full(2, k_u) * w)},
                      coords={"closure_stress": s})


def test_combine_seeds_by_hand():
    from labkit.workflows.dem import combine_seeds

    curves = [_curve([1e-10, 4e-10], [5e-3, 4e-3]), _curve([2e-10, 4e-10], [6e-3, 4e-3]),
              _curve([3e-10, 4e-10], [7e-3, 4e-3])]
    out = combine_seeds(curves, "kozeny-carman", [0, 1, 2])
    # width: mean 6 mm, s = 1 mm, u_DEM = 1 mm / sqrt 3 = 0.57735 mm; no method share
    assert out["width"].values[0] == pytest.approx(6e-3)
    assert out["width_u"].values[0] == pytest.approx(1e-3 / math.sqrt(3), rel=1e-12)
    u95 = json.loads(out.attrs["u95_si"])
    # only u_DEM: nu_eff = N - 1 = 2, and t_0.975(2) = 4.303 (Student's t table, e.g. JCGM 100 Table G.2: 4.30)
    assert u95["width"]["nu_eff"][0] == pytest.approx(2.0)
    assert u95["width"]["k"][0] == pytest.approx(4.3027, abs=1e-4)
    assert u95["width"]["U95"][0] == pytest.approx(4.3027 * 1e-3 / math.sqrt(3), rel=1e-4)
    # equal seeds at 6,000 psi: no spread, t = z = 1.96
    assert out["width_u"].values[1] == 0 and u95["width"]["nu_eff"][1] is None
    # permeability: mean 2e-10, u_DEM = 1e-10/sqrt3; Kozeny-Carman's stated error 1.31 as a rectangular bound
    u_dem, u_m = 1e-10 / math.sqrt(3), 1.31 * 2e-10 / math.sqrt(3)
    assert out["permeability"].values[0] == pytest.approx(2e-10)
    assert out["permeability_u"].values[0] == pytest.approx(math.hypot(u_dem, u_m), rel=1e-12)
    nu = (u_dem**2 + u_m**2) ** 2 / (u_dem**4 / 2)  # Welch-Satterthwaite
    assert u95["permeability"]["nu_eff"][0] == pytest.approx(nu, rel=1e-12)
    assert out["permeability_u"].values[1] == pytest.approx(1.31 * 4e-10 / math.sqrt(3), rel=1e-12)
    assert out.attrs["dem_seeds"] == "0,1,2" and "standard deviation of the mean" in out.attrs["u_dem"]


def test_combine_seeds_keeps_the_resolution_study_share():
    from labkit.workflows.dem import combine_seeds

    curves = [_curve([2e-10, 2e-10], [5e-3, 5e-3], k_u=3e-11), _curve([2e-10, 2e-10], [5e-3, 5e-3], k_u=5e-11)]
    out = combine_seeds(curves, "lbm", [0, 1])
    from labkit.models.porescale.registry import get_method

    e = get_method("lbm").stated_error
    assert out["permeability_u"].values[0] == pytest.approx(math.hypot(4e-11, e * 2e-10 / math.sqrt(3)), rel=1e-12)


# ---------------------------------------------------------------- the pack folder as one unit
def test_pack_writes_a_manifest_and_refuses_another_runs_folder(engine, tmp_path, cli):
    from labkit.runfolder.outputs import check_manifest, file_sha256

    out = tmp_path / "pack"
    proc = cli("simulation", "pack", SIMPLE, "--stresses", "2000,6000", "--out", out)
    assert proc.returncode == 0, proc.stderr
    manifest = check_manifest(out)  # every listed file there with its sha256
    assert sorted(manifest["files"]) == ["box.csv", "pack.json", "particles.csv"]
    assert {e["written_by"] for e in manifest["files"].values()} == {"pack"}
    assert manifest["files"]["box.csv"]["sha256"] == file_sha256(out / "box.csv")
    assert manifest["inputs"]["proppant"]["sha256"] == file_sha256(SIMPLE)
    # the same command again rewrites its own folder
    assert cli("simulation", "pack", SIMPLE, "--stresses", "2000,6000", "--out", out).returncode == 0
    # a changed file no longer belongs to the folder
    (out / "box.csv").write_text((out / "box.csv").read_text() + "\n", encoding="utf-8")
    from labkit.errors import RunDataError

    with pytest.raises(RunDataError, match="does not belong"):
        check_manifest(out)
    # a folder holding a processed lab run, or another command's files, is refused before any work
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text("{}", encoding="utf-8")
    _one_line(cli("simulation", "pack", SIMPLE, "--out", run), "processed lab run", str(run))
    other = tmp_path / "other"
    other.mkdir()
    (other / "compare.csv").write_text("x\n", encoding="utf-8")
    (other / "manifest.json").write_text(json.dumps({"format": "labkit-run-folder/1", "inputs": {}, "files": {
        "compare.csv": {"sha256": file_sha256(other / "compare.csv"), "size": 2, "written_by": "compare"}}}),
        encoding="utf-8")
    _one_line(cli("simulation", "pack", SIMPLE, "--out", other), "another run", "compare.csv")
    assert sorted(p.name for p in other.iterdir()) == ["compare.csv", "manifest.json"]


def test_pack_never_replaces_its_input(tmp_path, cli):
    out = tmp_path / "pack"
    out.mkdir()
    proppant = out / "pack.json"  # a JSON proppant file where the packing's summary would go
    import tomllib

    proppant.write_text(json.dumps(tomllib.loads(SIMPLE.read_text(encoding="utf-8"))), encoding="utf-8")
    before = proppant.read_bytes()
    proc = cli("simulation", "pack", proppant, "--out", out)
    _one_line(proc, "is the input")
    assert proppant.read_bytes() == before and sorted(p.name for p in out.iterdir()) == ["pack.json"]


def test_several_seeds_write_one_file_set_each(engine, tmp_path, cli):
    out = tmp_path / "pack"
    proc = cli("simulation", "pack", SIMPLE, "--stresses", "2000", "--seed", "4", "--seeds", "2", "--out", out)
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["box_seed4.csv", "box_seed5.csv", "manifest.json", "pack_seed4.json", "pack_seed5.json",
                     "particles_seed4.csv", "particles_seed5.csv"]
    assert json.loads((out / "pack_seed5.json").read_text())["seed"] == 5
    assert "2 seeds in" in proc.stdout
    # one seed into the same folder: the earlier seeds' files go, the manifest lists what is there
    from labkit.runfolder.outputs import check_manifest

    assert cli("simulation", "pack", SIMPLE, "--stresses", "2000", "--out", out).returncode == 0
    assert sorted(p.name for p in out.iterdir()) == ["box.csv", "manifest.json", "pack.json", "particles.csv"]
    assert sorted(check_manifest(out)["files"]) == ["box.csv", "pack.json", "particles.csv"]


# ---------------------------------------------------------------- on a Dask cluster: the local run's result
def _same_pack_summary(a, b):
    a, b = json.loads(a.read_text()), json.loads(b.read_text())
    for doc in (a, b):
        doc.pop("seconds")
        for st in doc["stresses"]:
            st.pop("seconds")
    assert a == b


@pytest.mark.slow  # a real two-process Dask cluster; the local runs are the inner loop's
def test_conductivity_test_on_a_dask_cluster_equals_the_local_run(engine, cluster, tmp_path):
    """Each (seed, stress) a task: the worker loads through the lower stresses; numbers and files as a local run."""
    from labkit.workflows.dem import conductivity_test

    kw = {"stresses": [2000, 6000, 10000], "method": "kozeny-carman"}
    local, f_local, _ = conductivity_test(SIMPLE, packing_dir=tmp_path / "local", out=tmp_path / "local.csv", **kw)
    dask, f_dask, _ = conductivity_test(SIMPLE, packing_dir=tmp_path / "dask", out=tmp_path / "dask.csv",
                                        scheduler=cluster, **kw)
    assert sorted(local.data_vars) == sorted(dask.data_vars)
    for v in local.data_vars:
        assert np.array_equal(local[v].values, dask[v].values), v
    assert np.array_equal(local["closure_stress"].values, dask["closure_stress"].values)
    assert local.attrs == dask.attrs
    assert f_local == f_dask
    for name in ("particles.csv", "box.csv"):
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes(), name
    _same_pack_summary(tmp_path / "local" / "pack.json", tmp_path / "dask" / "pack.json")
    assert (tmp_path / "local.csv").read_bytes() == (tmp_path / "dask.csv").read_bytes()
    # the curve, its u and their attributes pass the model-curve schema in both forms
    from labkit.models.datasets import load_model_curve
    from labkit.models.simulation import write_curve

    write_curve(dask, tmp_path / "dask.nc")
    for path in (tmp_path / "dask.csv", tmp_path / "dask.nc"):
        back = load_model_curve(path)
        assert np.allclose(back["conductivity_u"].values, dask["conductivity_u"].values, rtol=1e-6)
        assert json.loads(back.attrs["u95_si"])["conductivity"]["k"][0] == pytest.approx(1.959964, abs=1e-6)
    # and the Hertz column is still what it was: the widths fall with the stress
    w = dask["width"].values
    assert w[0] > w[1] > w[2]


@pytest.mark.slow  # a real two-process Dask cluster; the local runs are the inner loop's
def test_pack_command_on_a_dask_cluster_writes_the_local_files(engine, cluster, tmp_path, cli):
    args = ("simulation", "pack", SIMPLE, "--stresses", "2000,10000", "--seeds", "2")
    assert cli(*args, "--out", tmp_path / "local").returncode == 0
    proc = cli(*args, "--scheduler", cluster, "--out", tmp_path / "dask")
    assert proc.returncode == 0, proc.stderr
    assert "4/4: 10,000 psi reached" in proc.stderr
    for name in ("particles_seed0.csv", "box_seed0.csv", "particles_seed1.csv", "box_seed1.csv"):
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "dask" / name).read_bytes(), name


@pytest.mark.slow
def test_poured_seeds_on_a_dask_cluster_equal_the_local_run(engine, cluster, tmp_path):
    """Two poured seeds: pack (a seed a task) and conductivity-test ((seed, stress) a task) as locally."""
    from labkit.workflows.dem import conductivity_test, pack_seeds

    toml = tmp_path / "p.toml"
    toml.write_text(SMALL_POUR, encoding="utf-8")
    a = pack_seeds(toml, [2000, 6000], tmp_path / "a", seeds=[3, 4])
    b = pack_seeds(toml, [2000, 6000], tmp_path / "b", seeds=[3, 4], scheduler=cluster)
    for oa, ob in zip(a, b):
        assert oa.particles.read_bytes() == ob.particles.read_bytes()
        assert oa.box.read_bytes() == ob.box.read_bytes()
        _same_pack_summary(oa.summary, ob.summary)
    assert a[0].particles.read_bytes() != a[1].particles.read_bytes()  # two seeds, two packings
    kw = {"stresses": [2000, 6000], "method": "kozeny-carman", "seeds": [3, 4]}
    local, _, _ = conductivity_test(toml, out=tmp_path / "local.csv", **kw)
    dask, _, _ = conductivity_test(toml, out=tmp_path / "dask.csv", scheduler=cluster, **kw)
    for v in local.data_vars:
        assert np.array_equal(local[v].values, dask[v].values), v
    assert (tmp_path / "local.csv").read_bytes() == (tmp_path / "dask.csv").read_bytes()
    # the spread between the two seeds is in u: u_DEM = |x1 - x2| / 2 for N = 2
    budget = json.loads(local.attrs["u_budget_si"])
    w1, w2 = np.array(budget["width"]["seeds"])
    assert np.allclose(budget["width"]["u_dem"], np.abs(w1 - w2) / 2, rtol=1e-12)
    assert np.all(local["width_u"].values > 0)


@pytest.mark.slow
def test_validate_takes_the_seeds_u_from_the_curve(engine, tmp_path, cli):
    """The curve's <q>_u (seeds' spread and the method's stated error) is validate's u_num at each stress."""
    import csv

    from labkit.config import load_config
    from labkit.models.datasets import load_model_curve
    from labkit.runfolder.process import process_file

    sample = ROOT / "sample_data"
    run = tmp_path / "run"
    process_file(sample / "synthetic_run.tsv.gz", config=load_config(sample / "synthetic_run.toml"), out_dir=run)
    curve = tmp_path / "curve.csv"
    proc = cli("simulation", "conductivity-test", SIMPLE, "--stresses", "1000,2000,4000,6000,8000,10000",
               "--seeds", "2", "--method", "kozeny-carman", "--out", curve)
    assert proc.returncode == 0, proc.stderr
    model = load_model_curve(curve)
    assert "conductivity_u" in model and model.attrs["dem_seeds"] == "0,1"
    proc = cli("validate", run, "--against", curve, "--out", tmp_path / "v")
    assert proc.returncode == 0, proc.stderr + proc.stdout
    rows = [r for r in csv.DictReader((tmp_path / "v" / "validation.csv").open()) if r["quantity"] == "conductivity"]
    assert rows
    from labkit.constants import LAB_COLUMNS

    factor = LAB_COLUMNS["conductivity"].factor
    stresses = model["closure_stress"].values / PSI
    for r in rows:
        s = float(r["closure_stress_psi"])
        i = int(np.argmin(np.abs(stresses - s)))
        if abs(stresses[i] - s) < 1:
            # simple-cubic seeds are one packing: u is the method's share alone, 1.31 kWf / sqrt 3
            expected = 1.31 * model["conductivity"].values[i] / math.sqrt(3) / factor
            assert float(r["u_num"]) == pytest.approx(expected, rel=1e-4)  # validation.csv: 5 significant digits
