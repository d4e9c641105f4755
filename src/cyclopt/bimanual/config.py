"""The ``[bimanual]`` table of a study configuration (units in the key names, SI inside).

It lives with the other study tables in :mod:`cyclopt.study.config` (strict, frozen,
validated when the TOML is loaded); this module re-exports it for the bimanual code.

Examples
--------
>>> cfg = BimanualConfig(overtube_radius_mm=2.5)
>>> cfg.options().overtube_radius
0.0025
"""

from __future__ import annotations

from ..study.config import BimanualConfig

__all__ = ["BimanualConfig"]
