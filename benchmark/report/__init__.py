"""Reporting: aggregate run results over seeds and render the paper's tables and the site.

Public API:

* :func:`aggregate` -- per-(task, method, metric) mean, std and bootstrap interval over seeds;
* :func:`render_all` -- LaTeX Tables 1-3 in the paper's layout (ceiling-control tasks, the
  paper's semantics; direct-control tasks in ``*_direct.tex`` beside them), the paper-vs-ours
  comparison (LaTeX, HTML and one line per claim of the paper's orderings) and the static
  HTML site: ``index.html`` (task sections grouped by control) plus one page per task
  (``tasks/<task>.html``) with its figures;
* :func:`latex_escape` -- escape a string for LaTeX (also the templates' filter);
* :class:`FigureRef`, :class:`TaskFigures` -- what a figure callback of :func:`render_all`
  returns (see :func:`benchmark.figures.task_figures`).

Modules: :mod:`~benchmark.report.aggregate` (statistics), :mod:`~benchmark.report.render`
(writing the files), :mod:`~benchmark.report.latex` and :mod:`~benchmark.report.html` (the
views of the paper's tables and of the site; :mod:`~benchmark.report.views` what both
share), :mod:`~benchmark.report.compare` (paper vs reproduced, claim verdicts),
:mod:`~benchmark.report.common` (formatting, escaping, ordering shared by all).
"""

from benchmark.report.aggregate import aggregate
from benchmark.report.render import FigureRef, TaskFigures, latex_escape, render_all

__all__ = ["FigureRef", "TaskFigures", "aggregate", "latex_escape", "render_all"]
