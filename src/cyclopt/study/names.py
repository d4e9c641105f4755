"""Names the study gives its cases in out/ (file and folder names), made in one place.

Examples
--------
>>> case_slug("left", "Single curvature, 70 mm")
'left-single-curvature-70-mm'
"""

from __future__ import annotations

import re

__all__ = ["case_slug"]


def case_slug(instrument: str, case: str) -> str:
    """``instrument-case`` in lower case with every run of other characters one ``-``."""
    return f"{instrument}-" + re.sub(r"[^a-z0-9]+", "-", case.lower()).strip("-")
