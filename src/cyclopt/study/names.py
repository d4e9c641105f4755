"""Names the study gives its cases in out/ (file and folder names), made in one place.

Examples
--------
>>> case_slug("left", "Single curvature, 70 mm")
'left-single-curvature-70-mm'
>>> case_label("left", "single curvature, 70 mm"), case_label(None, None)
('left/single curvature, 70 mm', 'baseline')
"""

from __future__ import annotations

import re

__all__ = ["case_label", "case_slug"]


def case_slug(instrument: str, case: str) -> str:
    """``instrument-case`` in lower case with every run of other characters one ``-``."""
    return f"{instrument}-" + re.sub(r"[^a-z0-9]+", "-", case.lower()).strip("-")


def case_label(instrument: str | None, case: str | None) -> str:
    """A case's label and key (console, results, the best-known index): ``"instrument/case name"``,
    or ``"baseline"`` (both None)."""
    return "baseline" if instrument is None and case is None else f"{instrument}/{case}"
