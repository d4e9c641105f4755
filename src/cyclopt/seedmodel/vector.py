"""The reference's design vector and its text form ``eaB = [v0; v1; ...];``.

Order (facts file; mm and rad, the reference's base frame, x ∈ [−L_s, 0]):
``e_1..6`` (feeding angles, from +y toward +z), ``a_x`` of tendons 1-6 (1-3 the
front triad, 4-6 the back triad, about the tool reference point), ``B_x`` of
tendons 1-3 (shared) and of 4-6 (shared), ``r_ee_x``, then for a curved tool
``γ_y, γ_z, bend``; then 3 more per extra tendon: ``e_i, a_x,i, B_x,i``.
Straight, n = 6: 15 numbers; curved: 18; + 3(n − 6). :class:`ReferenceDesign`
holds it in SI (m, rad).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .._atomic import atomic_write_text
from ..data.errors import DataFormatError

__all__ = ["ReferenceDesign", "vector_length", "parse_design_vector", "read_design_vector",
           "format_design_vector", "write_design_vector"]

_MM = 1e-3


def vector_length(n_tendons: int, curved: bool) -> int:
    """Number of entries of the design vector: ``15 + 3·curved + 3(n − 6)``."""
    return 15 + (3 if curved else 0) + 3 * (n_tendons - 6)


@dataclass(frozen=True, eq=False)
class ReferenceDesign:
    """A design in the reference's parametrisation, SI units.

    Attributes
    ----------
    e : (n,)
        Feeding-hole angles, rad (also the attachments' angles on the overtube surface).
    a_x : (n,)
        Attachment x in the tool frame, about the tool reference point, m.
    B_x : (n,)
        Feeding-point x in the base frame (x ∈ [−L_s, 0]), m.
    r_ee_x : float
        Tip's tool-frame x, m.
    gamma_y, gamma_z : float
        Bend angles, rad: distal direction ``R_z(γ_z) R_y(γ_y) e_x`` (0 if straight).
    bend : float or None
        Bend point's tool-frame x, m; None for a straight tool.
    """

    e: np.ndarray
    a_x: np.ndarray
    B_x: np.ndarray
    r_ee_x: float
    gamma_y: float = 0.0
    gamma_z: float = 0.0
    bend: float | None = None

    def __post_init__(self):
        for name in ("e", "a_x", "B_x"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if not (self.e.shape == self.a_x.shape == self.B_x.shape) or self.e.ndim != 1 or self.e.size < 6:
            raise ValueError(f"ReferenceDesign: e, a_x, B_x must be (n,) with n ≥ 6, got "
                             f"{self.e.shape}, {self.a_x.shape}, {self.B_x.shape}")
        if self.B_x[0] != self.B_x[1] or self.B_x[0] != self.B_x[2] or self.B_x[3] != self.B_x[4] \
                or self.B_x[3] != self.B_x[5]:
            raise ValueError("ReferenceDesign: B_x is shared within tendons 1-3 and within 4-6")

    @property
    def n_tendons(self) -> int:
        return int(self.e.size)

    @property
    def curved(self) -> bool:
        return self.bend is not None

    def vector(self) -> np.ndarray:
        """The design vector in the reference's units (mm, rad), ``(vector_length,)``."""
        v = list(self.e[:6]) + list(self.a_x[:6] / _MM) + [self.B_x[0] / _MM, self.B_x[3] / _MM,
                                                           self.r_ee_x / _MM]
        if self.curved:
            assert self.bend is not None
            v += [self.gamma_y, self.gamma_z, self.bend / _MM]
        for i in range(6, self.n_tendons):
            v += [self.e[i], self.a_x[i] / _MM, self.B_x[i] / _MM]
        return np.array(v, dtype=float)

    @classmethod
    def from_vector(cls, v, n_tendons: int, curved: bool) -> "ReferenceDesign":
        """Inverse of :meth:`vector`; ``v`` in mm and rad."""
        v = np.asarray(v, dtype=float)
        want = vector_length(n_tendons, curved)
        if v.shape != (want,):
            raise ValueError(f"design vector: expected {want} numbers for {n_tendons} tendons "
                             f"({'curved' if curved else 'straight'} tool), got {v.size}")
        e, a = list(v[0:6]), list(v[6:12] * _MM)
        B = [v[12] * _MM] * 3 + [v[13] * _MM] * 3
        r_ee = v[14] * _MM
        k = 15
        gy = gz = 0.0
        bend = None
        if curved:
            gy, gz, bend = float(v[15]), float(v[16]), float(v[17] * _MM)
            k = 18
        for _ in range(6, n_tendons):
            e.append(v[k])
            a.append(v[k + 1] * _MM)
            B.append(v[k + 2] * _MM)
            k += 3
        return cls(np.array(e), np.array(a), np.array(B), float(r_ee), gy, gz, bend)


_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def parse_design_vector(text: str, n_tendons: int, curved: bool, source: str = "design vector") -> ReferenceDesign:
    """Parse ``eaB = [v0; v1; ...];`` (the reference logs' form; ``;`` or ``,`` or
    whitespace between values, the trailing ``;`` optional).

    Raises
    ------
    DataFormatError
        Naming ``source`` and the line of the bad entry.
    """
    m = re.search(r"eaB\s*=\s*\[(.*?)\]\s*;?", text, flags=re.S)
    if m is None:
        raise DataFormatError(source, None, "no 'eaB = [v0; v1; ...];' found")
    start_line = text[: m.start(1)].count("\n") + 1
    body = m.group(1)
    values: list[float] = []
    offset = 0
    for tok in re.split(r"([;,\s]+)", body):
        if tok and not re.fullmatch(r"[;,\s]+", tok):
            line = start_line + body[:offset].count("\n")
            if not re.fullmatch(_NUMBER, tok):
                raise DataFormatError(source, line, f"eaB entry {len(values) + 1}: {tok!r} is not a number")
            x = float(tok)
            if not math.isfinite(x):
                raise DataFormatError(source, line, f"eaB entry {len(values) + 1}: {tok!r} is not finite")
            values.append(x)
        offset += len(tok)
    want = vector_length(n_tendons, curved)
    if len(values) != want:
        raise DataFormatError(source, start_line, f"eaB has {len(values)} entries; the parameter file's "
                              f"{n_tendons} tendons and {'curved' if curved else 'straight'} tool need {want}")
    return ReferenceDesign.from_vector(values, n_tendons, curved)


def read_design_vector(path: str | os.PathLike, n_tendons: int, curved: bool) -> ReferenceDesign:
    """Read a file holding ``eaB = [...];`` (see :func:`parse_design_vector`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise DataFormatError(path, None, f"cannot read the design vector: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise DataFormatError(path, None, "not a UTF-8 text file") from None
    return parse_design_vector(text, n_tendons, curved, source=str(path))


def format_design_vector(design: ReferenceDesign) -> str:
    """``eaB = [v0; v1; ...];`` with every float written exactly (repr)."""
    return "eaB = [" + "; ".join(repr(float(x)) for x in design.vector()) + "];\n"


def write_design_vector(design: ReferenceDesign, path: str | os.PathLike) -> Path:
    """Write :func:`format_design_vector` atomically."""
    return atomic_write_text(path, format_design_vector(design))
