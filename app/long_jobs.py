"""A session's long jobs: started in the background (:mod:`labkit.workflows.jobs`), followed on the page
with a progress bar that names the closure stresses done, the time taken and the time predicted, and
a Cancel button; cancelled when the session ends.

A session ends for a job when Streamlit has stopped listing the session as active (the browser tab was
closed or lost its connection) for :func:`owner_timeout` seconds (``LABKIT_JOB_OWNER_TIMEOUT``, default
:data:`labkit.workflows.jobs.DEFAULT_TIMEOUT`), when the
session's state is dropped (a finalizer on an object kept in it), or when the server stops (atexit;
and the worker stops itself without the server's heartbeat).
"""
from __future__ import annotations

import os
import weakref

import streamlit as st

from labkit.workflows import jobs

_KEY = "long_jobs"
#: seconds between redraws of a running job's progress bar. A redraw costs the server ~0.13 s of CPU
#: and the browser some more; every second, the two took ~25 % of a core from a two-core computation.
REFRESH_SECONDS = 2.0


def owner_timeout() -> float:
    """Seconds a job outlives its session's connection (``LABKIT_JOB_OWNER_TIMEOUT``, a positive number of
    seconds; default and for any other value :data:`labkit.workflows.jobs.DEFAULT_TIMEOUT`)."""
    try:
        seconds = float(os.environ.get("LABKIT_JOB_OWNER_TIMEOUT", jobs.DEFAULT_TIMEOUT))
    except ValueError:
        return jobs.DEFAULT_TIMEOUT
    return seconds if 0 < seconds < float("inf") else jobs.DEFAULT_TIMEOUT


def duration(seconds: float) -> str:
    """Seconds as people say them: ``"40 s"``, ``"3 min"``, ``"1 h 20 min"``."""
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    return f"{minutes} min" if minutes < 90 else f"{minutes // 60} h {minutes % 60} min"


def _cancel_every(entries: dict) -> None:
    """Cancel the jobs of a session that has ended and remove their files."""
    for entry in list(entries.values()):
        entry["job"].cancel("stopped: the session ended")
        entry["job"].discard()


class _SessionJobs:
    """The session's jobs by name; when the session's state is dropped, the finalizer cancels them."""

    def __init__(self):
        self.entries = {}
        weakref.finalize(self, _cancel_every, self.entries)


def _entries() -> dict:
    if _KEY not in st.session_state:
        st.session_state[_KEY] = _SessionJobs()
    return st.session_state[_KEY].entries


def _owner_alive():
    """Whether this session is still connected (Streamlit's runtime); always True without a runtime
    (AppTest), where the finalizer of :class:`_SessionJobs` stands for it."""
    from streamlit import runtime
    from streamlit.runtime.scriptrunner import get_script_run_ctx

    ctx = get_script_run_ctx()
    session_id = ctx.session_id if ctx is not None else None

    def alive() -> bool:
        if session_id is None or not runtime.exists():
            return True
        return runtime.get_instance().is_active_session(session_id)

    return alive


def start(name: str, kind: str, settings, *, estimate=None, label="", **kwargs):
    """Start a job called ``name`` for ``settings`` (any earlier job of that name is cancelled and removed)."""
    forget(name)
    job = jobs.start(kind, predicted_seconds=None if estimate is None else estimate.seconds,
                     owner_alive=_owner_alive(), timeout=owner_timeout(), label=label, **kwargs)
    job.expected_steps = None if estimate is None else estimate.steps
    _entries()[name] = {"job": job, "settings": settings, "estimate": estimate}
    return job


def get(name: str, settings=None):
    """The job called ``name`` (for ``settings``, if given), or None."""
    entry = _entries().get(name)
    if entry is None or (settings is not None and entry["settings"] != settings):
        return None
    return entry["job"]


def forget(name: str) -> None:
    """Cancel the job called ``name`` if it runs, and remove it and its files."""
    entry = _entries().pop(name, None)
    if entry is not None:
        entry["job"].discard()


def progress_text(job, stress_text=None) -> str:
    """``"2/5 closure stresses done (4,000 psi) · 1 min of about 3 min predicted · about 2 min left at the
    pace so far"`` for the job's progress."""
    p = job.progress()
    if p.total:
        at = f" ({stress_text(p.stress_pa)})" if stress_text is not None and p.stress_pa is not None else ""
        text = f"{p.done}/{p.total} closure stresses done{at}"
    elif getattr(job, "expected_steps", None):
        text = f"0/{job.expected_steps} closure stresses done: reading the input, then the first one"
    else:
        text = "starting: reading the input, then the first closure stress"
    text += f" · {duration(p.elapsed)}"
    if job.predicted_seconds:
        text += f" of about {duration(job.predicted_seconds)} predicted"
    left = remaining_seconds(p)
    if left is not None:
        text += f" · about {duration(left)} left at the pace so far"
    return text


def remaining_seconds(p):
    """Seconds left at the pace of the steps done so far [s]; None before a step is done. From the second
    step on, the first one's start-up (imports, code generation) is left out of the pace."""
    if not p.total or not p.done or p.done >= p.total:
        return None
    times = [s["elapsed"] for s in p.steps]
    pace = (times[-1] - times[0]) / (len(times) - 1) if len(times) > 1 else times[0]
    return pace * (p.total - p.done) - (p.elapsed - times[-1])


def follow(name: str, stress_text=None) -> None:
    """The running job called ``name``: a progress bar redrawn every :data:`REFRESH_SECONDS` and a Cancel button; the
    whole page is run again when the job ends (or is cancelled)."""

    @st.fragment(run_every=REFRESH_SECONDS)
    def panel():
        job = get(name)
        if job is None or not job.running():
            st.rerun()
            return
        p = job.progress()
        st.progress(p.fraction, text=progress_text(job, stress_text))
        if st.button("Cancel", key=f"{name}_cancel", help="stops the computation now; nothing is kept"):
            job.cancel()
            st.rerun()

    panel()


def outcome_note(job, stress_text=None) -> None:
    """A cancelled or failed job in one line (a message, never a traceback)."""
    from page_errors import plain

    p = job.progress()
    done = f"{p.done}/{p.total} closure stresses done" if p.total else "before the first closure stress"
    if job.status() == "cancelled":
        st.info(plain(f"{job.error[:1].upper()}{job.error[1:]} after {duration(p.elapsed)} ({done})."), icon="⏹️")
    else:
        st.error(plain(f"The computation failed after {duration(p.elapsed)} ({done}): {job.error}"), icon="⚠️")
