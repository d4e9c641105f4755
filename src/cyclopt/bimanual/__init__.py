"""Bimanual CYCLOPS designs: both instruments in one scaffold, without collisions.

- :mod:`.design`: :class:`BimanualDesign` (scaffold + one Design per hand) and its JSON;
- :mod:`.sync`: the hands' tracks on one time base;
- :mod:`.collisions`: tendon–tendon, tendon–overtube, overtube–overtube and
  feeding-hole checks, per sample, with violation amounts;
- :mod:`.compat`: are separately optimised designs compatible? (a JSON-ready report);
- :mod:`.problem`: the joint design problem and its optimisation.

See docs/bimanual.md.

Examples
--------
>>> from cyclopt.bimanual import BimanualDesign
>>> from cyclopt import standard_design
>>> BimanualDesign.from_designs({"left": standard_design()}).hands
('left',)
"""

from .collisions import KINDS, CollisionOptions, CollisionResult, check_collisions, check_holes
from .design import DEFAULT_INSTRUMENT_RADIUS, DEFAULT_OVERTUBE_RADIUS, BimanualDesign, load_bimanual, save_bimanual
from .sync import resample_track, synchronise, synchronised_taskspace

__all__ = [
    "DEFAULT_INSTRUMENT_RADIUS",
    "DEFAULT_OVERTUBE_RADIUS",
    "KINDS",
    "BimanualDesign",
    "CollisionOptions",
    "CollisionResult",
    "check_collisions",
    "check_holes",
    "load_bimanual",
    "resample_track",
    "save_bimanual",
    "synchronise",
    "synchronised_taskspace",
]
