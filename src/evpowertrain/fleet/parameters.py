"""The fleet-wide parameters of the validation against EPA's tests, and their file,
`parameters.json` (docs/validation.md, "Fleet parameters and the fit")."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from evpowertrain.errors import invalid, kind_of, read_json
from evpowertrain.model.vehicle import validation_error


class FleetParameters(BaseModel):
    """The fleet-wide parameters of the validation (at most three, none per vehicle)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)

    charger_efficiency: float = Field(gt=0.5, le=1.0, description="wall to cells")
    auxiliary_power_w: float = Field(ge=0.0, le=3000.0, description="constant, during the test")
    loss_size_exponent: float = Field(ge=0.2, le=1.5, description="beta of rule 4")

    def as_array(self) -> np.ndarray:
        return np.array([self.charger_efficiency, self.auxiliary_power_w, self.loss_size_exponent])

    @classmethod
    def from_array(cls, x: np.ndarray) -> FleetParameters:
        return cls(
            charger_efficiency=float(x[0]),
            auxiliary_power_w=float(x[1]),
            loss_size_exponent=float(x[2]),
        )


#: Where the fit starts: 0.88 wall to cells, 300 W, beta = 0.75 (losses ~ P^(3/4)).
START = FleetParameters(charger_efficiency=0.88, auxiliary_power_w=300.0, loss_size_exponent=0.75)
#: The fit's bounds, in the order of `FleetParameters.as_array`.
BOUNDS = ((0.6, 0.0, 0.2), (1.0, 2000.0, 1.5))


def read_parameters(path: str | Path) -> tuple[FleetParameters, str | None]:
    """Fleet parameters from a `parameters.json` that `evpt study validation` wrote (or a
    table of the three alone), and the test car list they were fitted on, where it says."""
    path = Path(path)
    label = f"fleet parameters {path.name}"
    raw = read_json(path, "fleet parameters")
    if not isinstance(raw, dict):
        raise invalid(label, raw, f"a JSON object (a table), not {kind_of(raw)}")
    values = raw.get("parameters", raw)
    fitted_on = raw.get("fitted_on")
    try:
        parameters = FleetParameters.model_validate(values)
    except ValidationError as exc:
        raise validation_error(exc, label, FleetParameters) from None
    return parameters, fitted_on if isinstance(fitted_on, str) else None


def parameters_json(parameters: FleetParameters, fitted_on: str | None, fit: dict) -> str:
    """The text of `parameters.json`: the parameters, the test car list they were fitted on
    (None: not known) and how."""
    doc = {"parameters": parameters.model_dump(), "fitted_on": fitted_on, "fit": fit}
    return json.dumps(doc, indent=2) + "\n"
