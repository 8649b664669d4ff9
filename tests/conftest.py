"""Shared fixtures. Real data is read from ../shared/data; tests needing it skip when absent."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def data_path(*parts: str) -> Path:
    """Path into ../shared/data, skipping the test with a clear reason if it is absent."""
    p = DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real test data not available: {p} (expected ../shared/data beside the project)")
    return p


@pytest.fixture(scope="session")
def ballistic():
    from deepnav.trajectory.ballistic import ballistic_truth
    return ballistic_truth()


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)
