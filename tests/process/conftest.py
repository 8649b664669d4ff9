from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
PSINS_MAT = (DATA / "psins-vehicle" / "insgpseo_tc.mat").resolve()
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "process_psins_vehicle.toml"


@pytest.fixture(scope="session")
def psins_mat():
    if not PSINS_MAT.is_file():
        pytest.skip(f"real data not found: {PSINS_MAT} (../shared/data absent)")
    return PSINS_MAT
