"""Studies of the paper, each writing tidy tables, a summary and figures to a folder; and the
report extension of each study that has reference values, by study name."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from evpowertrain.optimisation.study import Study
from evpowertrain.reporting.extension import ReportExtension
from evpowertrain.studies import paper

#: Study name -> what its report adds (tests/test_report_extension.py checks every entry).
REPORT_EXTENSIONS: Mapping[str, ReportExtension] = MappingProxyType(
    {paper.STUDY_NAME: paper.REPORT}
)


def report_extension(study: Study) -> ReportExtension | None:
    """The reference values and claims `study`'s report adds, or None for a study of one's own."""
    return REPORT_EXTENSIONS.get(study.name)
