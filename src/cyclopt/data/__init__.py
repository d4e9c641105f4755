"""Task-space data: recordings (Motive, ATI), processing, the TaskSpace, synthesis.

See ``docs/data.md``. The embedded default task-space is
:func:`cyclopt.data.synth.default_taskspace` (imported lazily: it pulls in scipy).
"""

from .checks import TaskSpaceError, check_taskspace
from .errors import DataFormatError
from .reduce import coverage_error, reduce_taskspace
from .taskspace import TaskSpace, Track, load_taskspace, read_taskspace, read_taskspace_csv, save_taskspace, write_taskspace_csv

__all__ = [
    "DataFormatError",
    "TaskSpace",
    "TaskSpaceError",
    "Track",
    "check_taskspace",
    "coverage_error",
    "default_taskspace",
    "ingest",
    "load_taskspace",
    "read_taskspace",
    "read_taskspace_csv",
    "reduce_taskspace",
    "save_taskspace",
    "write_taskspace_csv",
]


def __getattr__(name):
    if name == "default_taskspace":
        from .synth import default_taskspace

        return default_taskspace
    if name == "ingest":
        from .pipeline import ingest

        return ingest
    raise AttributeError(name)
