"""Reporting: optimum and guideline tables, figures and the markdown report of a study. Knows
nothing of any particular study; a study adds its reference values through `ReportExtension`."""
