"""The tests leave no trace: a run of part of the suite (pint's units, Hypothesis' properties, the
readers, the public API, the CLI's catalog) changes neither the repository's tree, ignored files
included, nor the home folder it was started with (conftest.py gives the session a home of its own)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

from repo_paths import ROOT

#: a part of the suite that uses what can leave traces: pint's cache, Hypothesis' database,
#: the default data folder
SUBSET = ["tests/test_units.py", "tests/io/test_io_fast.py", "tests/test_public_api.py",
          "tests/cli/test_newcomer_cli.py"]


def _tree() -> list[str]:
    """``git status`` of the checkout with ignored files (``labkit-data/``, ``.hypothesis/`` would show)."""
    done = subprocess.run(["git", "status", "--porcelain", "--ignored"], cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip("not a git checkout")
    return sorted(done.stdout.splitlines())


@pytest.mark.slow
def test_a_test_session_changes_neither_the_tree_nor_home(tmp_path):
    home, tmp = tmp_path / "home", tmp_path / "tmp"
    home.mkdir()
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("LABKIT_", "XDG_", "HYPOTHESIS_", "PYTEST_"))}
    env.update(HOME=str(home), TMPDIR=str(tmp), PYTHONDONTWRITEBYTECODE="1")
    before = _tree()
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n", "0", "-p", "no:cacheprovider", "-m",
                           "not slow and not e2e and not pg", *SUBSET], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert _tree() == before
    assert sorted(p.relative_to(home).as_posix() for p in home.rglob("*")) == []
    assert [p.name for p in tmp.iterdir() if p.name.startswith("labkit-tests-home-")] == []  # removed at the end
