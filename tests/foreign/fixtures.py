"""Session fixtures for the foreign FMUs, registered for every test by conftest.py."""

from __future__ import annotations

import pytest

from foreign.build import build_drain_tank, build_pump_station, build_thermal_mass


@pytest.fixture(scope="session")
def foreign_fmu_dir(tmp_path_factory):
    # getbasetemp() is shared by the whole session, so every test file reuses one build
    directory = tmp_path_factory.getbasetemp() / "foreign_fmus"
    directory.mkdir(exist_ok=True)
    return directory


@pytest.fixture(scope="session")
def drain_tank_fmu(foreign_fmu_dir):
    return build_drain_tank(foreign_fmu_dir)


@pytest.fixture(scope="session")
def drain_tank_once_fmu(foreign_fmu_dir):
    return build_drain_tank(foreign_fmu_dir, only_once_per_process=True)


@pytest.fixture(scope="session")
def drain_tank_no_step_fmu(foreign_fmu_dir):
    return build_drain_tank(foreign_fmu_dir, leave_out_do_step=True)


@pytest.fixture(scope="session")
def thermal_mass_fmu(foreign_fmu_dir):
    return build_thermal_mass(foreign_fmu_dir)


@pytest.fixture(scope="session")
def pump_station_fmu(foreign_fmu_dir):
    return build_pump_station(foreign_fmu_dir)


@pytest.fixture(scope="session", autouse=True)
def validation_cache(tmp_path_factory):
    """fmpy's validation results go to the session's own cache, not the user's (and reach subprocesses)."""
    import os

    directory = tmp_path_factory.getbasetemp() / "cogmech_cache"
    previous = os.environ.get("COGMECH_CACHE")
    os.environ["COGMECH_CACHE"] = str(directory)
    yield directory / "validation"
    if previous is None:
        os.environ.pop("COGMECH_CACHE", None)
    else:
        os.environ["COGMECH_CACHE"] = previous
