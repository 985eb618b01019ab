import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def grin_exe():
    exe = pathlib.Path(os.environ.get("GRIN_EXE", ROOT / "build" / "bin" / "grin"))
    if not exe.exists():
        pytest.fail(f"{exe} is missing: run scripts/setup")
    return exe
