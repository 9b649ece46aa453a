import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def ball_dataset(tmp_path_factory):
    """A small valid dataset (4 cameras, 160x120, 3 frames) shared by read-only tests."""
    from helpers import make_ball_dataset

    root = tmp_path_factory.mktemp("data") / "ball"
    make_ball_dataset(root)
    return root
