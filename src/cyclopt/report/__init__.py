"""The report: the results schema (results.json), the HTML report and the static figures.

- :mod:`cyclopt.report.schema`: :class:`Results` and its parts, ``load_results``, ``save_results``.
- :func:`write_report`: an offline ``report.html`` (plotly.js inlined, or beside it).
- :func:`write_figures`: static PNG and SVG figures (matplotlib, imported lazily).
- :func:`example_results`: small real results to preview the report.
"""

from .schema import Results, ResultsError, load_results, save_results, validate_results

__all__ = ["Results", "ResultsError", "load_results", "save_results", "validate_results",
           "write_report", "write_figures", "example_results"]


def __getattr__(name):
    # plotly / matplotlib are optional extras: import them only when asked for
    if name == "write_report":
        from .html import write_report

        return write_report
    if name == "write_figures":
        from .figures import write_figures

        return write_figures
    if name == "example_results":
        from .example import example_results

        return example_results
    raise AttributeError(name)
