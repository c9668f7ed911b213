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


#: The keys of a parameters.json document (`parameters_json`).
DOCUMENT_KEYS = ("parameters", "fitted", "fitted_on", "fit")


def read_parameters(path: str | Path) -> tuple[FleetParameters, str | None]:
    """Fleet parameters from a `parameters.json` that `evpt study validation` wrote, or a
    table of the three alone (values of one's own), and the test car list they were fitted
    on: a list only when the file says they are a fit's (`"fitted": true`), else None.

    Refused, with one line: anything but a JSON object; a key given twice; a document with a
    key it does not have (`DOCUMENT_KEYS`); one that says its values are not a fit's
    (`"fitted": false`, or anything but true); one that says they are a fit's but names no
    test car list or holds a value outside the fit's bounds (`BOUNDS`: a fit never leaves
    them); and every value outside its field's range."""
    path = Path(path)
    label = f"fleet parameters {path.name}"
    raw = read_json(path, "fleet parameters")
    if not isinstance(raw, dict):
        raise invalid(label, raw, f"a JSON object (a table), not {kind_of(raw)}")
    if "parameters" not in raw:  # a table of the three alone: values of one's own
        return _validated(raw, label), None
    unknown = [k for k in raw if k not in DOCUMENT_KEYS]
    if unknown:
        raise invalid(f"{label}: key", unknown[0], f"one of {', '.join(DOCUMENT_KEYS)}")
    parameters = _validated(raw["parameters"], label)
    if "fitted" not in raw:  # values of one's own, as a document
        return parameters, None
    if raw["fitted"] is not True:
        raise invalid(
            f"{label}: fitted",
            raw["fitted"],
            "true (the values of a fit); a file whose values were not fitted is no "
            "--parameters: give the parameters.json of a fit, or a table of your own values",
        )
    fitted_on = raw.get("fitted_on")
    if not isinstance(fitted_on, str) or not fitted_on:
        raise invalid(
            f"{label}: fitted_on", fitted_on, "the test car list the values were fitted on"
        )
    for name, value, low, high in zip(
        FleetParameters.model_fields, parameters.as_array(), *BOUNDS, strict=True
    ):
        if not low <= value <= high:
            raise invalid(
                f"{label}: {name}",
                value,
                f"{low:g} to {high:g}, the bounds of the fit it says it is",
            )
    return parameters, fitted_on


def _validated(values: object, label: str) -> FleetParameters:
    try:
        return FleetParameters.model_validate(values)
    except ValidationError as exc:
        raise validation_error(exc, label, FleetParameters) from None


def parameters_json(
    parameters: FleetParameters, fitted_on: str | None, fit: dict, *, fitted: bool
) -> str:
    """The text of `parameters.json`: the parameters, whether they are a fit's (`fitted`: this
    run's fit, or a file it read that says so), the test car list they were fitted on (None:
    not a fit's) and how this run came by them (`fit`)."""
    if fitted and not fitted_on:
        raise ValueError("fitted parameters need the test car list they were fitted on")
    doc: dict = {"parameters": parameters.model_dump()}
    if fitted:
        doc["fitted"] = True
    doc |= {"fitted_on": fitted_on if fitted else None, "fit": fit}
    return json.dumps(doc, indent=2) + "\n"
