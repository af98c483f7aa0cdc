"""The analysis' human-readable outputs: plots, the finding rules, and report.md."""

from ephem_analysis.report.findings import Finding, finding_baseline, finding_duration, finding_size
from ephem_analysis.report.markdown import read_conditions, write_report
from ephem_analysis.report.plots import write_plots

__all__ = ["Finding", "finding_baseline", "finding_duration", "finding_size", "read_conditions", "write_plots", "write_report"]
