"""The names of the files a study's run writes into its results folder (they are part of the
output format). They live at the base layer so that the study definition (optimisation) can
refuse an optimum whose `<name>.csv` would overwrite one of them, and results.py and reporting
import them from here."""

from __future__ import annotations

from pathlib import PurePath

STUDY_FILE = "study.json"
PARETO_FILE = "fronts.csv"
HISTORY_FILE = "hypervolume.csv"
GUIDELINES_FILE = "guidelines.csv"
SWEEP_PARETO_FILE = "sweep_front.csv"
SWEEP_CHECK_FILE = "sweep_check.csv"
#: The study an `evpt sweep` ran under, beside its sweep_front.csv (for `evpt explore`).
SWEEP_STUDY_FILE = "sweep_study.json"
CONCLUSIONS_FILE = "conclusions.csv"
NO_FEASIBLE_FILE = "no_feasible.json"
REPORT_FILE = "report.md"
#: The interactive page of the results (`evpt explore`).
EXPLORER_FILE = "explorer.html"
COMPARISON_FILE = "comparison.csv"
COMPARISON_GUIDELINES_FILE = "comparison_guidelines.csv"
CHECKPOINT_FOLDER = "checkpoints"

OUTPUT_FILES = (
    STUDY_FILE,
    PARETO_FILE,
    HISTORY_FILE,
    GUIDELINES_FILE,
    SWEEP_PARETO_FILE,
    SWEEP_CHECK_FILE,
    SWEEP_STUDY_FILE,
    CONCLUSIONS_FILE,
    NO_FEASIBLE_FILE,
    REPORT_FILE,
    EXPLORER_FILE,
    COMPARISON_FILE,
    COMPARISON_GUIDELINES_FILE,
    CHECKPOINT_FOLDER,
)
#: Names an `[[optima]]` entry may not take: its table, `<name>.csv`, would be one of these
#: files, or share its name with one (say `study` beside study.json), which reads as one.
RESERVED_NAMES = frozenset(PurePath(name).stem.lower() for name in OUTPUT_FILES)
