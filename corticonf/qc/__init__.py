"""Quality control: headless surface rendering, per-subject pages and the study summary.

:mod:`~corticonf.qc.render` rasterises surfaces (numpy z-buffer, no display or GPU),
:mod:`~corticonf.qc.figures` makes the PNG figures, :mod:`~corticonf.qc.derivatives` loads what
a subject has, :mod:`~corticonf.qc.subject` and :mod:`~corticonf.qc.summary` write the pages.
"""

from corticonf.qc.subject import subject_report
from corticonf.qc.summary import study_summary, summary_report

__all__ = ["study_summary", "subject_report", "summary_report"]
