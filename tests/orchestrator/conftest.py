"""Fixtures shared by the error-controlled master's tests: the two-mass test FMUs (built once
per session) and their SSP."""
import pytest

from mass_lib import build_mass_fmus, mass_ssp
from shared_build import shared_build


@pytest.fixture(scope="session")
def mass_fmus(tmp_path_factory):
    return shared_build(tmp_path_factory, "mass_fmus", build_mass_fmus)


@pytest.fixture(scope="session")
def mass_system(mass_fmus, tmp_path_factory):
    """The two masses, displacement-coupled, default parameters."""
    return mass_ssp(tmp_path_factory.mktemp("mass") / "sys", mass_fmus)
