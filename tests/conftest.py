import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data"


@pytest.fixture(autouse=True, scope="session")
def _private_cache_dir(tmp_path_factory):
    """labkit's cache (validated configurations) in a folder of the test session, not the user's home;
    subprocesses (the CLI, the dashboard) inherit it."""
    import os

    os.environ["LABKIT_CACHE_DIR"] = str(tmp_path_factory.mktemp("labkit-cache"))
    yield


@pytest.fixture
def sample_dir():
    return SAMPLE


@pytest.fixture
def write(tmp_path):
    """write(name, text, encoding='utf-8') -> path of a new file in tmp_path."""

    def _write(name, text, encoding="utf-8", raw=None):
        p = tmp_path / name
        if raw is not None:
            p.write_bytes(raw)
        else:
            p.write_bytes(text.encode(encoding))
        return p

    return _write
