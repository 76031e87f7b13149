"""The QC check registry and the qc.json layout (schemas/qc.schema.json)."""
import json
import re
import warnings
from importlib import resources

import jsonschema
import numpy as np
import pytest

from labkit import reduction
from labkit.config import RunConfig, load_config
from labkit.errors import LabkitError, ReductionError
from labkit.runfolder.process import process_file
from labkit.reduction.qc.base import CHECKS, CheckResult, register_check
from repo_paths import ROOT

NUMBER = re.compile(r"\d")
COMPARISON = re.compile(r"<=|>=|\s<\s|\s>\s|within|outside")


def small_log(write, *, width_gap_mm=0.0, dp_mbar=0.2, with_pore=True, gap_s=None):
    """Two 3 h holds at 2,000 and 4,000 psi joined by a 100 psi/min ramp, sampled every 30 s."""
    t = np.arange(0, 2 * 3 * 3600 + 1200, 30.0)
    if gap_s:
        t = np.concatenate([t[t < 1800], t[t >= 1800 + gap_s]])
    stress = np.clip(2000.0 + (t - 3 * 3600) * 100 / 60, 2000.0, 4000.0)
    # without a pore pressure the log carries the net stress itself
    head = ["time [s]"] + (["Pc [psi]", "Pp [psi]"] if with_pore else ["Closure Stress [psi]"]) + [
        "wf1 [mm]", "wf2 [mm]", "Q [ml/min]", "dp [mbar]", "T [°C]"]
    lines = ["\t".join(head)]
    for ti, si in zip(t, stress):
        pore = [f"{400.0:.1f}"] if with_pore else []
        pc = si + (400.0 if with_pore else 0.0)
        lines.append("\t".join([f"{ti:.0f}", f"{pc:.1f}"] + pore + ["4.6", f"{4.6 + width_gap_mm:.3f}", "2.6",
                                                                    f"{dp_mbar}", "121.1"]))
    return write("qc.tsv", "\n".join(lines) + "\n")


def run(path, **qc):
    cfg = RunConfig.from_dict({"qc": {"hold_duration": "3 h", "hold_duration_tolerance": "0.2 h", **qc}})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return process_file(path, config=cfg, write=False)[0]


def by_name(result):
    return {c["check"]: c for c in result.qc["checks"]}


SAMPLES = [("synthetic_run.tsv.gz", "synthetic_run.toml", None),
           ("table7_lab_export.txt", "table7_run.toml", None),
           ("table7_other_layout.csv", "table7_run.toml", "column_map_other_layout.json")]


@pytest.fixture(scope="module")
def sample_outputs(tmp_path_factory):
    sample = ROOT / "sample_data"
    out = {}
    for log, cfg, cmap in SAMPLES:
        kw = {"column_map": sample / cmap} if cmap else {}
        _, folder = process_file(sample / log, config=load_config(sample / cfg),
                                 out_dir=tmp_path_factory.mktemp("run"), **kw)
        out[log] = json.loads((folder / "qc.json").read_text())
    return out


def test_sample_qc_json_follows_its_schema(sample_outputs):
    schema = json.loads((resources.files("labkit.schemas") / "qc.schema.json").read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    for qc in sample_outputs.values():
        jsonschema.Draft202012Validator(schema).validate(qc)


def test_every_check_has_a_status_and_states_the_measured_value(sample_outputs):
    for log, qc in sample_outputs.items():
        names = [c["check"] for c in qc["checks"]]
        assert names == list(CHECKS), log  # only checks, every registered one, in registry order
        for c in qc["checks"]:
            assert c["status"] in ("pass", "fail", "skipped"), (log, c)
            assert c["detail"].strip(), (log, c)
            if c["status"] != "skipped":
                assert NUMBER.search(c["detail"]) and COMPARISON.search(c["detail"]), (log, c)


def test_holds_and_ramps_have_their_own_keys(sample_outputs):
    qc = sample_outputs["synthetic_run.tsv.gz"]
    assert "ramps" not in {c["check"] for c in qc["checks"]}
    # the generator loads with 100 psi/min ramps between its six holds (sample_data/generate_synthetic_run.py)
    assert len(qc["ramps"]) == 5
    assert all(r["rate_psi_min"] == pytest.approx(100.0, rel=0.01) for r in qc["ramps"])
    assert [h["stage"] for h in qc["holds"]] == [1, 2, 3, 4, 5, 6]
    assert [round(h["closure_stress_psi"], -1) for h in qc["holds"]] == [290, 2000, 4000, 6000, 8000, 10000]
    assert [s for s in qc["segments"] if s["kind"] == "hold"][2]["first_line"] == qc["holds"][2]["first_line"]


def test_detail_states_the_measured_width_disagreement(write):
    res = run(small_log(write, width_gap_mm=0.3))
    c = by_name(res)["width_sensors"]
    assert c["status"] == "fail" and "max |w1 - w2| = 0.300 mm > 0.1 mm" in c["detail"]
    assert c["value"] == pytest.approx(0.3, abs=1e-9)
    ok = by_name(run(small_log(write, width_gap_mm=0.04)))["width_sensors"]
    assert ok["status"] == "pass" and "= 0.040 mm <= 0.1 mm" in ok["detail"]


def test_missing_channel_means_skipped_with_the_reason(write):
    res = run(small_log(write, with_pore=False))
    c = by_name(res)["pore_pressure"]
    assert c["status"] == "skipped" and "no pore pressure channel" in c["detail"]


def test_thresholds_come_from_the_configuration(write):
    path = small_log(write, width_gap_mm=0.05, gap_s=600)
    default = by_name(run(path))
    assert default["time_gaps"]["status"] == "fail"  # 630 s = 21x the 30 s interval > 10x
    assert "= 21.0x the median 30.0 s > 10x" in default["time_gaps"]["detail"]
    relaxed = by_name(run(path, time_gap_factor=25))
    assert relaxed["time_gaps"]["status"] == "pass"
    res = run(path, ramp_rate="150 psi/min")
    assert by_name(res)["ramp_rate"]["status"] == "fail"
    assert any(f["check"] == "ramp_rate" and "expected 150 psi/min" in f["message"] for f in res.qc["findings"])


def test_multirate_thresholds(sample_dir):
    # the sample's fits have R2 0.992 (its noise): a stricter configured R2 fails every test hold
    cfg = load_config(sample_dir / "synthetic_run.toml", overrides={"qc.multirate_min_r2": 0.9999})
    res, _ = process_file(sample_dir / "synthetic_run.tsv.gz", config=cfg, write=False)
    c = by_name(res)["multirate"]
    assert c["status"] == "fail" and "< 0.9999" in c["detail"]
    assert sum(f["check"] == "multirate" for f in res.qc["findings"]) == 5


def test_registered_check_runs_and_is_skipped_without_its_channels(write):
    calls = []

    @register_check("test_probe", needs=("flow_rate",), flag="missing_input")
    def _probe(ctx):
        calls.append(ctx.ds.sizes["time"])
        mask = np.zeros(ctx.ds.sizes["time"], bool)
        mask[0] = True
        return CheckResult("pass", "probe = 1 <= 2", mask=mask, value=1.0)

    register_check("test_needs_nothing_there", needs=("no_such_channel",))(lambda ctx: 1 / 0)
    try:
        res = run(small_log(write))
        c = by_name(res)
        assert calls and c["test_probe"] == {"check": "test_probe", "status": "pass", "detail": "probe = 1 <= 2",
                                              "value": 1.0}
        assert res.records["qc_flags"].values[0] & reduction.FLAGS["missing_input"]
        assert c["test_needs_nothing_there"]["status"] == "skipped"
        assert "no_such_channel" in c["test_needs_nothing_there"]["detail"]
    finally:
        CHECKS.pop("test_probe")
        CHECKS.pop("test_needs_nothing_there")


def test_registry_rejects_unknown_flag_and_status():
    with pytest.raises(ValueError, match="unknown QC flag"):
        register_check("x", flag="no_such_flag")
    with pytest.raises(ValueError, match="status"):
        CheckResult("info", "x")


def test_a_check_reads_the_stage_table_only_when_registered_for_it(write):
    """A check registered with stage_table=True runs after the holds are summarised and sees them; one
    registered without it that reads ctx.stages is refused by name; one of the stage table cannot flag
    records (the flags are final before the stage table is)."""
    seen = []

    @register_check("test_stage_reader", stage_table=True)
    def _reader(ctx):
        seen.append(len(ctx.stages))
        return CheckResult("pass", f"{len(ctx.stages)} stages >= 1", value=float(len(ctx.stages)))

    try:
        res = run(small_log(write))
        assert seen == [len(res.stages)] and by_name(res)["test_stage_reader"]["status"] == "pass"
        assert [c["check"] for c in res.qc["checks"]] == list(CHECKS)  # registry order kept
    finally:
        CHECKS.pop("test_stage_reader")
    register_check("test_early_reader")(lambda ctx: CheckResult("pass", str(len(ctx.stages))))
    try:
        with pytest.raises(RuntimeError, match="stage_table=True"):
            run(small_log(write))
    finally:
        CHECKS.pop("test_early_reader")
    with pytest.raises(ValueError, match="cannot set a per-record flag"):
        register_check("x", stage_table=True, flag="missing_input")


def test_record_and_stage_checks_give_what_run_checks_gives(sample_dir):
    from labkit.reduction.qc.base import record_checks, run_checks, stage_checks

    res, _ = process_file(sample_dir / "multirate_holds.tsv", config=sample_dir / "multirate_holds.toml", write=False)
    ds, segs, cfg = res.records, res.segments, load_config(sample_dir / "multirate_holds.toml")
    whole = run_checks(ds, segs, res.stages, cfg)
    done = record_checks(ds, segs, cfg)
    split = stage_checks(done, res.stages)
    assert json.dumps(whole[:2], default=str) == json.dumps(split[:2], default=str)
    assert np.array_equal(whole[2], split[2]) and np.array_equal(done.flags, res.records["qc_flags"].values)
    assert {c.name for c in CHECKS.values() if c.stage_table} == {"hold_duration", "multirate", "non_darcy",
                                                                   "hold_stabilisation"}


def test_stage_column_provider_adds_a_column(write):
    def provider(hold):
        return {"probe_records": int(np.isfinite(hold.values("permeability")).sum())}

    reduction.register_stage_columns(provider)
    try:
        res = run(small_log(write))
        assert (res.stages["probe_records"] == res.stages["n_valid"]).all()
    finally:
        reduction.STAGE_COLUMN_PROVIDERS.remove(provider)


def test_missing_channel_is_a_reduction_error(write):
    path = write("nowidth.tsv", "time [s]\tPc [psi]\tPp [psi]\tQ [ml/min]\tdp [mbar]\n0\t2400\t400\t2.6\t0.2\n")
    with pytest.raises(ReductionError, match="missing channel") as info:
        process_file(path, write=False)
    assert isinstance(info.value, LabkitError)
