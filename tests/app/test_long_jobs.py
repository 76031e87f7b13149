"""Long jobs on the Validation page's DEM tab: an LBM permeability job on the bundled packing runs in the
background with its predicted run time and a progress bar, Cancel ends its process, and the server is
idle within 10 s; a job whose session ends is cancelled."""
import gc
import os
import re
import sys
import time
from pathlib import Path

import pytest

from labkit.workflows import jobs
from repo_paths import APP, SAMPLE

#: seconds within which a cancelled job's process must be gone and the server idle
IDLE_WITHIN = 10.0
PSI = 6894.757


def bundled_stresses_psi() -> list[float]:
    """The closure stresses of the bundled packing's box file, in its order [psi]."""
    lines = (SAMPLE / "synthetic_dem_box.csv").read_text(encoding="utf-8").splitlines()
    rows = [line for line in lines if line and not line.startswith("#")][1:]
    return [float(row.split(",")[0]) for row in rows]


@pytest.fixture
def page(validation_page):
    """The Validation page with the multi-rate sample as the current run; no job left running after."""
    at = validation_page
    yield at
    for job in jobs.running_jobs():  # a failed assertion leaves nothing running
        job.cancel()


def gone(pid) -> bool:
    """The process has ended (no /proc entry, or a zombie)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


def cpu_seconds() -> float:
    """CPU time of this process (the AppTest's server side) and of its ended children [s]."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def text_of(markdown) -> str:
    """Markdown source as it reads (the app escapes file names)."""
    return re.sub(r"\\(.)", r"\1", markdown)


def dem_tab(at):
    return next(t for t in at.tabs if t.label == "Permeability from a DEM packing")


def progress_text(at) -> str:
    bars = at.get("progress")
    return bars[0].proto.text if bars else ""


def lbm_job(page, resolution=3.0):
    """Choose LBM on the bundled packing at ``resolution`` without the study and press Compute: the job."""
    page.checkbox(key="dem_sample").check().run()
    page.selectbox(key="dem_method").set_value("lbm").run()
    page.number_input(key="dem_resolution_lbm").set_value(resolution).run()
    page.checkbox(key="dem_study").uncheck().run()
    assert not page.exception
    predicted = [c.value for c in page.caption if c.value.startswith("Predicted run time: about ")]
    assert predicted and "5 closure stresses x 1 resolution" in predicted[0], [c.value for c in page.caption]
    page.button(key="dem_compute").click().run()
    assert not page.exception and not dem_tab(page).error, [e.value for e in dem_tab(page).error]
    job = page.session_state["long_jobs"].entries["dem_permeability"]["job"]
    assert job.running() and job.kind == "permeability" and job.predicted_seconds > 0
    return job


def cancel_and_check_idle(page, job):
    page.button(key="dem_permeability_cancel").click().run()
    t0 = time.monotonic()
    while not gone(job.pid) and time.monotonic() - t0 < IDLE_WITHIN:
        time.sleep(0.1)
    assert gone(job.pid), f"the worker {job.pid} still runs {IDLE_WITHIN:g} s after Cancel"
    assert jobs.running_jobs() == []
    before = cpu_seconds()
    time.sleep(1.0)
    assert cpu_seconds() - before < 0.5, "the server still computes after Cancel"
    assert time.monotonic() - t0 < IDLE_WITHIN + 1.5
    assert not page.exception and not page.get("progress")
    assert any(i.value.startswith("Cancelled after ") for i in dem_tab(page).info), [i.value for i in page.info]
    assert job.status() == "cancelled" and page.button(key="dem_compute")  # Compute is offered again


def test_an_lbm_job_shows_its_predicted_time_and_progress_and_cancel_leaves_the_server_idle(page, monkeypatch):
    monkeypatch.setenv("LABKIT_JOB_OWNER_TIMEOUT", "7")  # how long a job outlives its session's connection
    job = lbm_job(page)
    assert job.timeout == 7.0
    text = progress_text(page)
    assert text.startswith(("0/5 closure stresses done: reading the input", "1/5 closure stresses done")), text
    assert " predicted" in text and "of about " in text, text
    assert page.button(key="dem_permeability_cancel").label == "Cancel"
    assert any("Running in the background: the lbm permeability of synthetic_dem_particles.csv at 3 voxels"
               in text_of(c.value) for c in page.caption)
    time.sleep(1.2)
    page.run()  # the page follows the job: the elapsed time moves on
    assert job.running() and progress_text(page) != text, progress_text(page)
    cancel_and_check_idle(page, job)


@pytest.mark.slow
def test_an_lbm_job_reports_each_closure_stress_before_it_is_cancelled(page):
    job = lbm_job(page)
    deadline = time.monotonic() + 600
    while job.progress().done < 1 and job.running() and time.monotonic() < deadline:
        time.sleep(2)
        page.run()
    assert job.running() and job.progress().done >= 1, job.error
    page.run()
    text = progress_text(page)
    stresses = bundled_stresses_psi()
    # the job goes on between the page's run and the reads below: each is checked against its own count
    shown = re.match(r"(\d+)/5 closure stresses done \(([\d,]+) psi\)", text)
    assert shown and 1 <= int(shown.group(1)) < 5, text
    assert float(shown.group(2).replace(",", "")) == stresses[int(shown.group(1)) - 1], text
    p = job.progress()
    assert p.done >= int(shown.group(1)) and p.stress_pa == pytest.approx(stresses[p.done - 1] * PSI, rel=1e-6)
    cancel_and_check_idle(page, job)


def test_a_job_is_cancelled_when_its_session_state_is_dropped(monkeypatch):
    monkeypatch.syspath_prepend(str(APP.parent))
    import long_jobs

    here = Path(__file__).resolve().parent
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(here), os.environ.get("PYTHONPATH")])))
    state = long_jobs._SessionJobs()
    job = jobs.start("test_long_jobs_runner:burn", steps=10_000, seconds=0.1)
    state.entries["a"] = {"job": job, "settings": None, "estimate": None}
    assert job.running()
    del state
    gc.collect()
    assert gone(job.pid) and job.status() == "cancelled" and "session ended" in job.error
    job.discard()


@pytest.mark.parametrize("value, seconds", [(None, jobs.DEFAULT_TIMEOUT), ("5", 5.0), ("0.5", 0.5),
                                            ("0", jobs.DEFAULT_TIMEOUT), ("-3", jobs.DEFAULT_TIMEOUT),
                                            ("inf", jobs.DEFAULT_TIMEOUT), ("nan", jobs.DEFAULT_TIMEOUT),
                                            ("five", jobs.DEFAULT_TIMEOUT)])
def test_the_owner_timeout_is_read_from_the_environment(value, seconds, monkeypatch):
    monkeypatch.syspath_prepend(str(APP.parent))
    import long_jobs

    if value is None:
        monkeypatch.delenv("LABKIT_JOB_OWNER_TIMEOUT", raising=False)
    else:
        monkeypatch.setenv("LABKIT_JOB_OWNER_TIMEOUT", value)
    assert long_jobs.owner_timeout() == seconds


@pytest.mark.parametrize("seconds, words", [(5, "5 s"), (89, "89 s"), (95, "2 min"), (3 * 60 + 20, "3 min"),
                                             (2 * 3600 + 10 * 60, "2 h 10 min")])
def test_durations_read_as_people_say_them(seconds, words, monkeypatch):
    monkeypatch.syspath_prepend(str(APP.parent))
    sys.modules.pop("long_jobs", None)
    import long_jobs

    assert long_jobs.duration(seconds) == words


def test_generate_a_packing_predicts_its_time_follows_it_and_hands_its_tables_on(page):
    """The simple-cubic column (4 grains, a few seconds with LAMMPS): predicted, generated in the
    background, its files offered, and its permeability computed as from an uploaded table."""
    pytest.importorskip("lammps")
    page.radio(key="dem_source").set_value("generate a packing").run()
    page.selectbox(key="pack_proppant").set_value("dem_simple_cubic.toml").run()
    page.text_input(key="pack_stresses").set_value("2000,4000,6000").run()
    tab = dem_tab(page)
    predicted = [c.value for c in tab.caption if c.value.startswith("Predicted run time: about ")]
    assert predicted and "4 grains, 3 closure stresses" in text_of(predicted[0]), [c.value for c in tab.caption]
    page.button(key="pack_generate").click().run()
    assert not page.exception and not dem_tab(page).error, [e.value for e in dem_tab(page).error]
    job = page.session_state["long_jobs"].entries["dem_pack"]["job"]
    assert job.kind == "pack" and job.wait(120) == "done", job.error
    assert [round(s["stress_pa"] / PSI) for s in job.progress().steps] == [2000, 4000, 6000]
    page.run()
    tab = dem_tab(page)
    assert any(s.value.startswith("Packing made: 4 grains in ") for s in tab.success), [s.value for s in tab.success]
    assert {b.label for b in tab.get("download_button")} >= {"particles.csv", "box.csv", "pack.json"}
    page.selectbox(key="dem_method").set_value("kozeny-carman").run()
    page.button(key="dem_compute").click().run()
    assert not page.exception
    curve = dem_tab(page).dataframe[0].value
    assert len(curve) == 3 and jobs.running_jobs() == []


def test_a_bad_stress_list_is_one_line_before_anything_starts(page):
    page.radio(key="dem_source").set_value("generate a packing").run()
    page.text_input(key="pack_stresses").set_value("4000,2000").run()
    errors = [text_of(e.value) for e in dem_tab(page).error]
    assert errors and "closure stresses not increasing" in errors[0] and "Traceback" not in errors[0], errors
    assert not [b for b in page.button if b.key == "pack_generate"] and jobs.running_jobs() == []


def test_the_time_left_follows_the_pace_of_the_stresses_done(monkeypatch):
    monkeypatch.syspath_prepend(str(APP.parent))
    import long_jobs

    def at(elapsed, *times, total=5):
        steps = [{"done": i + 1, "total": total, "elapsed": t} for i, t in enumerate(times)]
        return jobs.Progress(len(steps), total if steps else 0, None, elapsed, steps)

    assert long_jobs.remaining_seconds(at(12.0)) is None  # nothing done yet
    assert long_jobs.remaining_seconds(at(40.0, 40.0)) == pytest.approx(160.0)  # 4 more at 40 s each
    # the first stress' 30 s of start-up left out: 10 s a stress, 3 more, 4 s into the next
    assert long_jobs.remaining_seconds(at(54.0, 40.0, 50.0)) == pytest.approx(26.0)
    assert long_jobs.remaining_seconds(at(90.0, 40.0, 50.0, 60.0, 70.0, 80.0)) is None  # all done


def small_packing():
    """SYNTHETIC: a 3 x 3 x 2 simple-cubic array of equal spheres in a 3 x 3 mm cell, its height (and the
    spheres with it) shrinking from 2.00 to 1.96 mm over three closure stresses (an open pack at each):
    (particles, box) CSV text."""
    rows = ["closure stress [psi],x [mm],y [mm],z [mm],radius [mm]"]
    box = ["closure stress [psi],platen bottom [mm],platen top [mm],flow length [mm],flow width [mm]"]
    for stress, top in ((2000, 2.0), (4000, 1.98), (6000, 1.96)):
        r = top / 4
        rows += [f"{stress},{0.5 + i},{0.5 + j},{r * (1 + 2 * k):.4f},{0.999 * r:.4f}"
                 for i in range(3) for j in range(3) for k in range(2)]
        box.append(f"{stress},0,{top},3,3")
    return "\n".join(rows) + "\n", "\n".join(box) + "\n"


@pytest.mark.slow
def test_a_finished_lbm_job_shows_its_curve_and_the_validation(page):
    particles, box = small_packing()
    page.file_uploader(key="dem_box").upload("small_box.csv", box.encode())
    page.file_uploader(key="dem_particles").upload("small_particles.csv", particles.encode())
    page.selectbox(key="dem_method").set_value("lbm").run()
    page.number_input(key="dem_resolution_lbm").set_value(4.0).run()
    page.checkbox(key="dem_study").uncheck().run()
    page.button(key="dem_compute").click().run()
    job = page.session_state["long_jobs"].entries["dem_permeability"]["job"]
    assert job.wait(600) == "done", job.error
    page.run()
    assert not page.exception and not page.get("progress")
    curve = dem_tab(page).dataframe[0].value
    assert len(curve) == 3
    k = [float(str(c).split(" ")[0].replace(",", "")) for c in curve.iloc[:, 1]]
    assert all(v > 0 for v in k)
    assert any(b.label == "small_particles_lbm.csv" for b in dem_tab(page).get("download_button"))
    assert not job.folder.exists() and "dem_permeability" not in page.session_state["long_jobs"].entries


def test_a_packing_being_generated_can_be_cancelled(page):
    """The poured 16/30 packing (183 grains, minutes): running with its predicted time, then cancelled: the
    LAMMPS worker is gone within 10 s."""
    pytest.importorskip("lammps")
    page.radio(key="dem_source").set_value("generate a packing").run()
    page.selectbox(key="pack_proppant").set_value("dem_maxprop_1630.toml").run()
    tab = dem_tab(page)
    assert any("183 grains, 5 closure stresses and the settling" in text_of(c.value) for c in tab.caption)
    page.button(key="pack_generate").click().run()
    job = page.session_state["long_jobs"].entries["dem_pack"]["job"]
    assert job.running()
    text = progress_text(page)
    assert text.startswith("0/5 closure stresses done") and " predicted" in text, text
    page.button(key="dem_pack_cancel").click().run()
    assert gone(job.pid) and job.status() == "cancelled" and jobs.running_jobs() == []
    assert any(i.value.startswith("Cancelled after ") for i in dem_tab(page).info)
    assert page.button(key="pack_generate")  # offered again


def test_a_failing_lbm_job_is_one_line_on_the_page(page):
    """400 voxels per diameter is beyond the voxel budget: the job stops before any solve, and the page says
    so in one line naming the budget, no traceback."""
    page.checkbox(key="dem_sample").check().run()
    page.selectbox(key="dem_method").set_value("lbm").run()
    page.number_input(key="dem_resolution_lbm").set_value(400.0).run()
    page.button(key="dem_compute").click().run()
    job = page.session_state["long_jobs"].entries["dem_permeability"]["job"]
    assert job.wait(120) == "failed"
    page.run()
    errors = [text_of(e.value) for e in dem_tab(page).error]
    assert len(errors) == 1 and errors[0].startswith("The computation failed after "), errors
    assert "--max-voxels" in errors[0] and "Traceback" not in errors[0] and "internal error" not in errors[0]
    assert not page.get("progress") and jobs.running_jobs() == []
