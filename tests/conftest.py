import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "sample_data"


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
