"""Study definitions read from TOML: vehicle, topologies, cycles, objectives, constraints,
payload cases, design bounds, algorithm settings, seed and output folder.

`load_study(path)` validates the file and every name in it (topologies, cycles, metrics,
bound variables) before anything runs, so a mistake is one line naming the field. The paper's
study is packaged as `paper.toml` (`load_study("paper")`).
"""

from __future__ import annotations

from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from evpowertrain.errors import EvptError, invalid, unknown_name
from evpowertrain.model.cycles import Cycle, load_cycle
from evpowertrain.model.topology import topology
from evpowertrain.model.vehicle import (
    PACKAGED_VEHICLES,
    Vehicle,
    load_vehicle,
    read_toml,
    validation_error,
)
from evpowertrain.optimisation.design_space import BATTERY_KINDS, DesignSpace, design_space
from evpowertrain.optimisation.objectives import METRICS, Metric, metric
from evpowertrain.outputs import RESERVED_NAMES

#: Packaged studies (data/studies/): name -> TOML file.
PACKAGED_STUDIES: dict[str, str] = {"paper": "paper.toml"}


class _Model(BaseModel):
    # Strict as the vehicle's (model/vehicle.py): no value coerced to the field's type.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


def _as_tuple(value: object) -> object:
    return tuple(value) if isinstance(value, list) else value


#: A [lower, upper] pair: TOML and JSON give a list, which strict mode takes as the tuple.
Bound = Annotated[tuple[float, float], BeforeValidator(_as_tuple)]


class Constraint(_Model):
    """A bound on a metric: `min <= value` and/or `value <= max` (units of the metric)."""

    metric: str
    min: float | None = None
    max: float | None = None

    @field_validator("metric")
    @classmethod
    def _known(cls, name: str) -> str:
        return metric(name).name

    @model_validator(mode="after")
    def _bounded(self) -> Constraint:
        if self.min is None and self.max is None:
            raise ValueError(f"constraint on {self.metric!r} needs min or max (or both)")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"constraint on {self.metric!r}: min {self.min:g} > max {self.max:g}")
        return self

    def describe(self, range_cycle: str) -> str:
        m = METRICS[self.metric]
        name = f"{m.name} ({m.column(range_cycle)})"
        parts = [f"{name} >= {self.min:g}" if self.min is not None else ""]
        parts.append(f"{name} <= {self.max:g}" if self.max is not None else "")
        return " and ".join(p for p in parts if p)


class Case(_Model):
    """A loading case: payload added to the kerb mass (kg)."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_\-]+$")]
    payload_kg: Annotated[float, Field(ge=0, le=5000)] = 0.0


class Algorithm(_Model):
    """NSGA-II settings (pymoo), and how often each run writes its checkpoint: after every
    `checkpoint_every` generations and after the last (1: every generation). A kill loses at
    most that many generations of each run. The default, 10, makes the checkpoints of the
    paper study (8 runs x 150 generations, 9-16 ms a write) 1-2 s instead of 10-19 s, for at
    most 10 generations of each run (a fifteenth of the paper study's optimisation) to do
    again."""

    population: Annotated[int, Field(ge=4, le=100_000)] = 100
    generations: Annotated[int, Field(ge=1, le=100_000)] = 150
    checkpoint_every: Annotated[int, Field(ge=1, le=100_000)] = 10


class Optimum(_Model):
    """A constrained optimum picked from the fronts: minimise one metric (maximise range)
    subject to `constraints`, e.g. Table 6: minimum energy with 0-100 km/h <= 9.9 s."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_\-]+$")]
    minimise: str
    constraints: list[Constraint] = Field(default_factory=list)

    @field_validator("minimise")
    @classmethod
    def _known(cls, name: str) -> str:
        return metric(name).name

    @field_validator("name")
    @classmethod
    def _not_an_output(cls, name: str) -> str:
        if name.lower() in RESERVED_NAMES:
            raise ValueError(
                f"a name that no output file of the run has (its table is {name}.csv): not "
                f"{', '.join(sorted(RESERVED_NAMES))}"
            )
        return name


class Hypervolume(_Model):
    """Normalisation of the objectives for the hypervolume: ideal (0) and nadir (1) per
    objective; the reference point is 1.1 in every normalised objective. Unset: taken from the
    first generation's feasible designs and saved with the checkpoint."""

    ideal: dict[str, float] = Field(default_factory=dict)
    nadir: dict[str, float] = Field(default_factory=dict)


class Sweep(_Model):
    """The dense reference search the study checks its fronts against (`evpt sweep`)."""

    topologies: list[str] = Field(default_factory=list)
    points: Annotated[int, Field(ge=2, le=100_000)] | dict[str, Annotated[int, Field(ge=2)]] = 20
    resolution: dict[str, dict[str, Annotated[float, Field(gt=0)]]] = Field(
        default_factory=dict, description="per topology, a step per variable (its unit)"
    )
    cases: list[str] = Field(default_factory=list)

    def resolution_for(self, topo: str) -> dict[str, float] | None:
        """Steps per variable for `topo` (None: `points` for every variable)."""
        name = topology(topo).name
        return next((v for k, v in self.resolution.items() if topology(k).name == name), None)

    def grid_for(
        self, topo: str, points: int | None = None, resolution: dict[str, float] | None = None
    ) -> tuple[int, dict[str, float] | None]:
        """The grid a sweep of `topo` uses: `points` per variable (for the variables without a
        resolution) and `resolution` steps by variable, each as given or else the study's."""
        return (
            self.points_for(topo) if points is None else points,
            self.resolution_for(topo) if resolution is None else resolution,
        )

    def points_for(self, topo: str) -> int:
        """Points per variable for `topo` (one number for all, or one per topology)."""
        if isinstance(self.points, int):
            return self.points
        name = topology(topo).name
        for key, value in self.points.items():
            if topology(key).name == name:
                return value
        raise invalid("sweep.points", self.points, f"a number of points for {name}")


class Study(_Model):
    """A whole study. Build it with `load_study`."""

    name: str
    description: str = ""
    vehicle: str = Field(
        default="",
        description="a packaged vehicle name, or a vehicle TOML (relative to the study file)",
    )
    vehicle_changes: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="section -> field -> value, applied to the vehicle (Vehicle.with_changes)",
    )
    topologies: Annotated[list[str], Field(min_length=1)]
    objectives: Annotated[list[str], Field(min_length=2, max_length=3)]
    energy_cycle: str = "cadc"
    range_cycle: str = "nedc"
    follow_cycles: list[str] = Field(default_factory=list)
    battery: str = "energy"
    constraints: list[Constraint] = Field(default_factory=list)
    cases: Annotated[list[Case], Field(min_length=1)] = [Case(name="unladen")]
    bounds: dict[str, dict[str, Bound]] = Field(default_factory=dict)
    algorithm: Algorithm = Algorithm()
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 1
    output: str = "results/study"
    optima: list[Optimum] = Field(default_factory=list)
    hypervolume: Hypervolume = Hypervolume()
    sweep: Sweep = Sweep()
    report_reference: str = Field(
        default="",
        description=(
            "a packaged study whose reference values and claims the report adds (a variant of "
            "the paper's study names 'paper'); '' = the one named like this study, if any"
        ),
    )
    base_dir: str = ""

    @field_validator("topologies")
    @classmethod
    def _topologies(cls, names: list[str]) -> list[str]:
        out = [topology(n).name for n in names]
        if len(set(out)) != len(out):
            raise ValueError(f"topologies {names} name a topology twice")
        return out

    @field_validator("objectives")
    @classmethod
    def _objectives(cls, names: list[str]) -> list[str]:
        out = [metric(n).name for n in names]
        if len(set(out)) != len(out):
            raise ValueError(f"objectives {names} name a metric twice")
        return out

    @field_validator("battery")
    @classmethod
    def _battery(cls, kind: str) -> str:
        if kind not in BATTERY_KINDS:
            raise ValueError(f"battery must be one of {BATTERY_KINDS}")
        return kind

    @model_validator(mode="after")
    def _names(self) -> Study:
        cases = [c.name for c in self.cases]
        if len(set(cases)) != len(cases):
            raise ValueError(f"cases {cases} repeat a name")
        optima = [o.name.lower() for o in self.optima]
        if len(set(optima)) != len(optima):
            twice = next(n for i, n in enumerate(optima) if n in optima[:i])
            raise ValueError(f"optima name {twice!r} twice (each writes {twice}.csv)")
        for key in self.bounds:
            if topology(key).name not in self.topologies:
                raise ValueError(
                    f"bounds.{key} names a topology not in topologies {self.topologies}"
                )
        for name in self.sweep.topologies:
            if topology(name).name not in self.topologies:
                raise ValueError(
                    f"sweep.topologies: {name!r} is not in topologies {self.topologies}"
                )
        for key in self.sweep.resolution:
            if topology(key).name not in [topology(t).name for t in self.sweep.topologies]:
                raise ValueError(f"sweep.resolution.{key} names a topology not in sweep.topologies")
        if isinstance(self.sweep.points, dict):
            for name in self.sweep.topologies:
                self.sweep.points_for(name)
        for name in self.sweep.cases:
            if name not in cases:
                raise ValueError(f"sweep.cases: {name!r} is not one of the cases {cases}")
        hv = self.hypervolume
        for section in (hv.ideal, hv.nadir):
            for key in section:
                if metric(key).name not in self.objectives:
                    raise ValueError(
                        f"hypervolume: {key!r} is not one of the objectives {self.objectives}"
                    )
        if hv.ideal or hv.nadir:
            for part, section in (("ideal", hv.ideal), ("nadir", hv.nadir)):
                named = {metric(k).name for k in section}
                if named != set(self.objectives):
                    raise ValueError(
                        f"hypervolume.{part} must give every objective {self.objectives} "
                        f"(it gives {sorted(named)}), or leave both ideal and nadir out"
                    )
            ideal = {metric(k).name: v for k, v in hv.ideal.items()}
            nadir = {metric(k).name: v for k, v in hv.nadir.items()}
            for name in self.objectives:
                if ideal[name] == nadir[name]:
                    raise ValueError(
                        f"hypervolume: ideal and nadir of {name!r} are both {ideal[name]:g}"
                    )
        return self

    # ---- resolved objects (validated by load_study) ----

    @cached_property
    def objective_metrics(self) -> list[Metric]:
        return [METRICS[n] for n in self.objectives]

    @cached_property
    def base_vehicle(self) -> Vehicle:
        """The study's vehicle: packaged by name (none: the default), or a TOML file whose
        relative path starts from the study file's folder (a file there wins over a name)."""
        vehicle = self._named_vehicle()
        if not self.vehicle_changes:
            return vehicle
        try:
            return vehicle.with_changes(**self._resolved_changes())
        except EvptError as exc:
            raise EvptError(f"vehicle_changes: {exc}") from None

    def _named_vehicle(self) -> Vehicle:
        if not self.vehicle:
            return load_vehicle(None)
        path = Path(self.vehicle)
        if not path.is_absolute() and self.base_dir:
            path = Path(self.base_dir) / path
        if path.is_file() or path.suffix.lower() == ".toml":
            return load_vehicle(path)
        if self.vehicle in PACKAGED_VEHICLES:
            return load_vehicle(self.vehicle)
        raise unknown_name("vehicle", self.vehicle, PACKAGED_VEHICLES)

    def _resolved_changes(self) -> dict[str, dict[str, Any]]:
        """`vehicle_changes` with each machine `map_file` that names a file beside the study
        file made absolute (a packaged map name stays as it is)."""
        out = {section: dict(values) for section, values in self.vehicle_changes.items()}
        for section in ("machine", "in_wheel_machine"):
            entry = out.get(section, {}).get("map_file")
            if isinstance(entry, str) and entry and self.base_dir:
                beside = Path(self.base_dir) / entry
                if not Path(entry).is_absolute() and beside.is_file():
                    out[section]["map_file"] = str(beside.resolve())
        return out

    def vehicle_for(self, case: Case) -> Vehicle:
        return self.base_vehicle.with_changes(body={"payload_kg": case.payload_kg})

    @cached_property
    def cycles(self) -> dict[str, Cycle]:
        """'energy', 'range' and each follow cycle by name, loaded once."""
        out = {"energy": self._cycle(self.energy_cycle, "energy_cycle")}
        out["range"] = (
            out["energy"]
            if self.range_cycle == self.energy_cycle
            else self._cycle(self.range_cycle, "range_cycle")
        )
        for name in self.follow_cycles:
            out[name] = self._cycle(name, "follow_cycles")
        return out

    @property
    def follow(self) -> list[Cycle]:
        return [self.cycles[n] for n in self.follow_cycles]

    def _cycle(self, name: str, field: str) -> Cycle:
        path = Path(name)
        if self.base_dir and not path.is_absolute() and (Path(self.base_dir) / path).is_file():
            name = str(Path(self.base_dir) / path)
        try:
            return load_cycle(name)
        except EvptError as exc:
            raise EvptError(f"{field}: {exc}") from None

    def space(self, topo: str) -> DesignSpace:
        name = topology(topo).name
        bounds = next((b for k, b in self.bounds.items() if topology(k).name == name), None)
        return design_space(self.base_vehicle, name, self.battery, bounds, f"bounds.{name}")

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise invalid("case", name, f"one of {[c.name for c in self.cases]}")

    def with_changes(self, **fields) -> Study:
        """A copy with some top-level fields changed, validated again."""
        return study_from_dict({**self.model_dump(), **fields}, self.name)

    def with_algorithm(
        self,
        population: int | None = None,
        generations: int | None = None,
        seed: int | None = None,
    ) -> Study:
        """A copy with the NSGA-II settings given changed (validated again); itself when none
        is given."""
        if population is None and generations is None and seed is None:
            return self
        algorithm = self.algorithm.model_dump()
        if population is not None:
            algorithm["population"] = population
        if generations is not None:
            algorithm["generations"] = generations
        return self.with_changes(algorithm=algorithm, seed=self.seed if seed is None else seed)


def study_names() -> list[str]:
    """Names of the packaged studies."""
    return list(PACKAGED_STUDIES)


def load_study(name_or_path: str | Path) -> Study:
    """A packaged study by name (see `study_names()`), or a study TOML file by path, read
    and validated."""
    text = str(name_or_path)
    if text in PACKAGED_STUDIES:
        ref = resources.files("evpowertrain") / "data" / "studies" / PACKAGED_STUDIES[text]
        with resources.as_file(ref) as p:
            return _read(Path(p), PACKAGED_STUDIES[text])
    path = Path(text)
    if path.suffix.lower() != ".toml" and not path.exists():
        raise unknown_name("study", text, PACKAGED_STUDIES)
    if not path.is_file():
        raise invalid("study file", str(path), f"an existing TOML file or one of {study_names()}")
    return _read(path, path.name)


def packaged_study_text(name: str = "paper") -> str:
    """The TOML text of packaged study `name`."""
    if name not in PACKAGED_STUDIES:
        raise unknown_name("study", name, PACKAGED_STUDIES)
    return (
        resources.files("evpowertrain") / "data" / "studies" / PACKAGED_STUDIES[name]
    ).read_text()


def _read(path: Path, label: str) -> Study:
    return study_from_dict(_extended(_study_file(path, label), label, ()), label)


def _study_file(path: Path, label: str) -> dict:
    """A study TOML file's fields (`read_toml`), `base_dir` its own folder: the one key a
    study has that the tool sets, never the file (a file's `base_dir` would move where its
    relative paths start). study.json, which the tool writes and `study_from_dict` reads,
    keeps the study's `base_dir`, so its paths resolve as the run's did."""
    return read_toml(path, "study", label)  # refuses a base_dir of the file's own


def _extended(data: dict, label: str, seen: tuple[str, ...]) -> dict:
    """A study file's fields, over those of the study it `extends` (a packaged study's name,
    or a study TOML path relative to the file): each top-level key given replaces the base's
    whole (a table too). Relative paths start from the extending file's folder."""
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str) or not base:
        raise invalid(f"{label}: extends", base, "a packaged study name or a study TOML path")
    if base in PACKAGED_STUDIES:
        ref = resources.files("evpowertrain") / "data" / "studies" / PACKAGED_STUDIES[base]
        with resources.as_file(ref) as p:
            parent = _study_file(Path(p), PACKAGED_STUDIES[base])
        key = f"packaged:{base}"
    else:
        path = Path(base)
        if not path.is_absolute() and data.get("base_dir"):
            path = Path(data["base_dir"]) / path
        if not path.is_file():
            raise invalid(
                f"{label}: extends", base, f"one of {study_names()} or an existing study TOML"
            )
        parent = _study_file(path, path.name)
        key = str(path.resolve())
    if key in seen:
        raise invalid(f"{label}: extends", base, "a study that does not extend this one again")
    parent = _extended(parent, base, (*seen, key))
    parent.pop("base_dir", None)
    return {**parent, **data}


def study_from_dict(data: dict, label: str = "study") -> Study:
    """Validate a study given as a dict, then resolve its vehicle, cycles and design spaces
    so that every error shows before a run starts."""
    try:
        study = Study.model_validate(data)
    except ValidationError as exc:
        raise validation_error(exc, label, Study) from None
    except EvptError as exc:
        raise EvptError(f"{label}: {exc}") from None
    try:
        study.base_vehicle  # noqa: B018 - load and validate now
        study.cycles  # noqa: B018
        for topo in study.topologies:
            study.space(topo)
        # The sweep's grids too, before any optimisation (imported here: sweep brings in the
        # optimiser, which `import evpowertrain` leaves until it is used).
        from evpowertrain.optimisation.sweep import grid_axes

        for topo in study.sweep.topologies:
            points, resolution = study.sweep.grid_for(topo)
            try:
                grid_axes(study.space(topo), points, resolution)
            except EvptError as exc:
                raise EvptError(f"sweep ({topology(topo).name}): {exc}") from None
    except EvptError as exc:
        raise EvptError(f"{label}: {exc}") from None
    return study
