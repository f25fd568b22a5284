"""The HTML report of a run: matplotlib figures embedded in one self-contained page."""

from evoskill.report.page import default_output, write_report

__all__ = ["default_output", "write_report"]
