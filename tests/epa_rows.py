"""Rows of the packaged EPA test car list, for the reader's and the validation's tests."""

from importlib import resources

import pandas as pd

from evpowertrain.fleet.epa import PACKAGED_TEST_CARS


def packaged_rows() -> pd.DataFrame:
    """The packaged CSV, every cell a string as written."""
    folder = resources.files("evpowertrain") / "data" / "epa"
    with resources.as_file(folder / PACKAGED_TEST_CARS) as path:
        return pd.read_csv(path, dtype=str, keep_default_na=False)


def rows(epa: pd.DataFrame, model: str, vehicle_id=None, configuration=None) -> pd.DataFrame:
    """The rows of `epa` of one model (and test vehicle, and configuration), as a copy."""
    pick = epa["Represented Test Veh Model"] == model
    if vehicle_id is not None:
        pick &= epa["Test Vehicle ID"] == vehicle_id
    if configuration is not None:
        pick &= epa["Test Veh Configuration #"] == str(configuration)
    assert pick.any(), (model, vehicle_id, configuration)
    return epa[pick].copy()
