import pytest

from fleetwear.presets import load_preset


@pytest.fixture(scope="session")
def literal():
    return load_preset("dong-cao-2022")


@pytest.fixture(scope="session")
def calibrated():
    return load_preset("dong-cao-2022-calibrated")
