"""ATI force/torque logs: the DAQ F/T demo CSV and the Net F/T demo CSV.

DAQ F/T demo (e.g. a Nano17 on a DAQ card), as ATI's demo program writes it::

    Skipped 50 samples before saving data - first sample ...      (optional first line)
    "Force X (N)","Force Y (N)","Force Z (N)","Torque X (N-mm)",...,"Frequency = 1000","Averaging Level = 1",
        ...,"F/T Serial Number = FT12345","Time Started = ..."     (one line, wrapped here)
    "0.012","-0.003",...

Every field is double-quoted; the separator is the Windows list separator
(``,``, or ``;`` in many European locales, where the decimal mark may then be
``,``). There is no time column: sample i is at ``t0 + i * averaging /
frequency`` (``t0`` from a "Skipped"/"Paused" first line, else 0).

Net F/T demo::

    Start Time: 1/2/24 9:00 AM
    RDT Sample Rate: 1000
    "PLEASE NOTE: ..."
    Force Units: N
    Counts per Unit Force: 1000000
    Torque Units: Nm
    Counts per Unit Torque: 1000000
    Status (hex), RDT Sequence, F/T Sequence, Fx, Fy, Fz, Tx, Ty, Tz, Time
    "0x0","1","1","12000","-3000",...,"Jan 2, 2024 9:00:01 AM"

The time base is the RDT sequence over the RDT sample rate; a jump in the
sequence is a run of lost packets, counted (``lost``). Values written as
integers are raw counts and are divided by the counts per unit; values with
a decimal point are already in units (newer demo versions divide before
writing). Reading converts once, here, to N and N·m in the sensor frame.

Examples
--------
>>> import numpy as np, tempfile, os
>>> p = write_ati_daq(os.path.join(tempfile.mkdtemp(), "ft.csv"), np.ones((4, 3)), np.zeros((4, 3)), frequency=1000)
>>> log = read_ft(p)
>>> log.rate, log.forces[0].tolist(), float(log.times[-1])
(1000.0, [1.0, 1.0, 1.0], 0.003)
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._atomic import atomic_write_text
from .checks import MAX_FORCE_N, MAX_RATE_HZ, MAX_TORQUE_NM, first_implausible, read_text
from .errors import DataFormatError

__all__ = ["ForceLog", "read_ft", "read_ati_daq", "read_ati_netft", "write_ati_daq", "FORCE_UNITS", "TORQUE_UNITS"]

#: Force units ATI software writes → N.
FORCE_UNITS = {"n": 1.0, "kn": 1e3, "lbf": 4.4482216152605, "lb": 4.4482216152605, "klbf": 4448.2216152605,
               "g": 9.80665e-3, "gf": 9.80665e-3, "kg": 9.80665, "kgf": 9.80665, "mn": 1e-3}
#: Torque units ATI software writes → N·m.
TORQUE_UNITS = {"n-m": 1.0, "nm": 1.0, "n-mm": 1e-3, "nmm": 1e-3, "n-cm": 1e-2, "ncm": 1e-2, "kn-m": 1e3,
                "lbf-in": 0.1129848290276167, "lbf-ft": 1.3558179483314, "lb-in": 0.1129848290276167,
                "kgf-cm": 0.0980665, "kg-cm": 0.0980665, "gf-cm": 9.80665e-5, "mn-m": 1e-3}
_AXES = ("Force X", "Force Y", "Force Z", "Torque X", "Torque Y", "Torque Z")


@dataclass(frozen=True, eq=False)
class ForceLog:
    """A load-cell recording in the sensor frame, SI.

    Attributes
    ----------
    path : Path
    format : ``"ati-daq"`` or ``"ati-netft"``
    times : (N,)
        Seconds on the load cell's own clock (uniform except where packets were lost).
    forces : (N, 3)
        N, sensor frame.
    torques : (N, 3)
        N·m about the sensor origin, sensor frame.
    rate : float
        Effective sample rate, Hz.
    lost : int
        Samples known to be missing (Net F/T RDT sequence gaps).
    nonfinite : int
        Rows with a NaN or ±inf cell, dropped like lost samples (their times
        become a gap that the pipeline fills or cuts); ``info["nonfinite_lines"]``
        lists the first few.
    units : dict
        Units as found in the file.
    info : dict
        Other header fields (serial number, start time, notes).
    first_data_line : int
    """

    path: Path
    format: str
    times: np.ndarray
    forces: np.ndarray
    torques: np.ndarray
    rate: float
    lost: int = 0
    units: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    first_data_line: int = 1
    nonfinite: int = 0

    def __len__(self) -> int:
        return self.times.shape[0]


def _unquote(c: str) -> str:
    c = c.strip()
    if len(c) >= 2 and c[0] == '"' and c[-1] == '"':
        return c[1:-1].replace('""', '"')
    return c


def _split_csv(line: str, sep: str) -> list[str]:
    # Fields may be quoted; a quoted field may contain the separator (the decimal comma).
    out, cur, q = [], [], False
    for ch in line:
        if ch == '"':
            q = not q
            cur.append(ch)
        elif ch == sep and not q:
            out.append(_unquote("".join(cur)))
            cur = []
        else:
            cur.append(ch)
    out.append(_unquote("".join(cur)))
    return out


def _unit_factor(path, line, unit: str, table: dict, kind: str) -> float:
    f = table.get(unit.strip().lower().replace(" ", "").replace("·", "-"))
    if f is None:
        raise DataFormatError(path, line, f"unknown {kind} unit {unit!r} (known: {', '.join(table)})")
    return f


def _parse_numbers(path, rows, first_line, names, decimal_comma):
    """``rows``: list of lists of str → float array; errors name line and column."""
    arr = np.array(rows, dtype=object)
    if decimal_comma:
        arr = np.char.replace(arr.astype(str), ",", ".")
    try:
        return arr.astype(float)
    except ValueError:
        for k, row in enumerate(rows):
            for j, v in enumerate(row):
                try:
                    float(v.replace(",", ".") if decimal_comma else v)
                except ValueError:
                    raise DataFormatError(path, first_line + k, f"column {j + 1} ({names[j]}): {v!r} is not a number") from None
        raise


def _screen_loads(path, loads, first_line, names):
    """``loads (N, 6)`` in N and N·m → mask of finite rows; a finite value beyond any load
    cell's range is an error naming the line and column."""
    finite = np.isfinite(loads).all(axis=1)
    lim = np.array([MAX_FORCE_N] * 3 + [MAX_TORQUE_NM] * 3)
    bad = first_implausible(np.where(np.isfinite(loads), loads, 0.0) / lim, 1.0)
    if bad is not None:
        i, j = bad
        unit = "N" if j < 3 else "N·m"
        raise DataFormatError(path, first_line + i, f"column {names[j]}: {loads[i, j]:.6g} {unit} is beyond any "
                              f"load cell's range (|value| > {lim[j]:g} {unit}): a corrupt cell or a wrong unit")
    if not finite.any():
        raise DataFormatError(path, first_line, "no row has finite forces and torques (every row has a NaN or inf cell)")
    return finite


def _nonfinite_info(info, finite, first_line):
    bad = np.flatnonzero(~finite)
    if bad.size:
        info["nonfinite_lines"] = [int(first_line + i) for i in bad[:10]]
    return int(bad.size)


def read_ft(path, *, format: str = "auto") -> ForceLog:
    """Read an ATI log, detecting the format (``"auto"``, ``"daq"`` or ``"netft"``)."""
    path = Path(path)
    if format == "auto":
        head = read_text(path, strict=False)[:4096]
        format = "netft" if ("RDT Sequence" in head or "RDT Sample Rate" in head) else "daq"
    if format == "daq":
        return read_ati_daq(path)
    if format == "netft":
        return read_ati_netft(path)
    raise ValueError(f"format must be 'auto', 'daq' or 'netft', got {format!r}")


def _data_rows(lines: list[str], first: int, path) -> list[str]:
    """The data lines from index ``first`` on, trailing blank lines removed; an error
    naming the file and line when there are none (a truncated file)."""
    data = lines[first:]
    while data and not data[-1].strip():
        data.pop()
    if not data:
        raise DataFormatError(path, first + 1, "no data rows after the header (truncated file?)")
    return data


def read_ati_daq(path, *, frequency: float | None = None) -> ForceLog:
    """Read a DAQ F/T demo log.

    Parameters
    ----------
    path : path-like
    frequency : float, optional
        Sample rate, Hz, if the header lacks ``Frequency = ...``.

    Raises
    ------
    DataFormatError
        With the file and line: no column header, a gauge (raw) log, unknown
        units, missing frequency, a truncated file or short row, a non-numeric cell.
    """
    path = Path(path)
    text = read_text(path, strict=False)
    lines = text.splitlines()
    info: dict = {}
    t0 = 0.0
    k = 0
    while k < len(lines) and not lines[k].strip():
        k += 1
    if k < len(lines) and re.match(r"\s*(Skipped|Paused)", lines[k]):
        note = lines[k].strip()
        info["note"] = note
        m = re.match(r"\s*Skipped\s+(\d+)\s+samples", note)
        if m:
            info["skipped_samples"] = int(m.group(1))
        m2 = re.match(r"\s*Paused for\s+([\d.]+)\s+milliseconds", note)
        if m2:
            info["paused_ms"] = float(m2.group(1))
        k += 1
    if k >= len(lines):
        raise DataFormatError(path, k + 1,
                              "no column header: expected \"Force X (N)\",\"Force Y (N)\",... (empty or truncated file)")
    hline = lines[k]
    sep = ";" if hline.count(";") > hline.count(",") else ","
    cols = _split_csv(hline, sep)
    if cols[:6] == ["G0", "G1", "G2", "G3", "G4", "G5"]:
        raise DataFormatError(path, k + 1, "this is a raw strain-gauge log (G0..G5), not forces and torques; "
                              "log forces/torques in the DAQ F/T demo")
    units = {}
    factors = []
    for j, axis in enumerate(_AXES):
        c = cols[j] if j < len(cols) else ""
        m = re.fullmatch(re.escape(axis) + r"\s*\((.*)\)", c.strip())
        if not m:
            raise DataFormatError(path, k + 1, f"column {j + 1} header is {c!r}, expected '{axis} (unit)'; "
                                  "not a DAQ F/T demo log?")
        unit = m.group(1)
        if j < 3:
            factors.append(_unit_factor(path, k + 1, unit, FORCE_UNITS, "force"))
            units["force"] = unit
        else:
            factors.append(_unit_factor(path, k + 1, unit, TORQUE_UNITS, "torque"))
            units["torque"] = unit
    for c in cols[6:]:
        if "=" in c:
            key, val = c.split("=", 1)
            info[key.strip()] = val.strip()
    freq = frequency
    if "Frequency" in info:
        try:
            freq = float(info["Frequency"].replace(",", "."))
        except ValueError:
            raise DataFormatError(path, k + 1, f"Frequency = {info['Frequency']!r} is not a number") from None
    if freq is None:
        raise DataFormatError(path, k + 1, "no 'Frequency = ...' in the header (pass frequency=... to set the rate)")
    if not 0 < freq <= MAX_RATE_HZ:
        raise DataFormatError(path, k + 1, f"Frequency = {freq!r} Hz is not a sample rate (0 < rate ≤ {MAX_RATE_HZ:g})")
    try:
        avg = int(float(info.get("Averaging Level", "1")))
    except (ValueError, OverflowError):
        raise DataFormatError(path, k + 1, f"Averaging Level = {info['Averaging Level']!r} is not a number") from None
    if not 1 <= avg <= 1_000_000:
        raise DataFormatError(path, k + 1, f"Averaging Level = {avg} is not a count of samples (1 to 1000000)")
    rate = freq / max(avg, 1)
    if "skipped_samples" in info:
        t0 = info["skipped_samples"] / rate
    elif "paused_ms" in info:
        t0 = info["paused_ms"] * 1e-3
    first = k + 1
    data = _data_rows(lines, first, path)
    # Fast path: strip quotes, split on the separator; a decimal comma needs the quote-aware split.
    decimal_comma = sep == ";" and "," in data[0]
    rows = []
    for i, line in enumerate(data):
        cells = _split_csv(line, sep) if decimal_comma else line.replace('"', "").split(sep)
        if len(cells) < 6:
            ln = first + i + 1
            if i == len(data) - 1 and not text.endswith(("\n", "\r")):
                raise DataFormatError(path, ln, f"truncated file: last row has {len(cells)} of 6 values")
            raise DataFormatError(path, ln, f"row has {len(cells)} values, expected 6")
        if any(c.strip() for c in cells[6:]):
            raise DataFormatError(path, first + i + 1, f"row has {len(cells)} values, expected 6"
                                  + (" (a decimal comma in a comma-separated file?)" if sep == "," else ""))
        rows.append([c.strip() for c in cells[:6]])
    with np.errstate(invalid="ignore", over="ignore"):
        a = _parse_numbers(path, rows, first + 1, [c for c in cols[:6]], decimal_comma) * np.array(factors)
    n = a.shape[0]
    ok = _screen_loads(path, a, first + 1, cols[:6])
    info["averaging"] = avg
    info["frequency"] = freq
    nonfinite = _nonfinite_info(info, ok, first + 1)
    times = (t0 + np.arange(n) / rate)[ok]
    return ForceLog(path, "ati-daq", times, a[ok, :3].copy(), a[ok, 3:].copy(), rate, 0,
                    units, info, first + 1, nonfinite)


def read_ati_netft(path, *, values: str = "auto") -> ForceLog:
    """Read a Net F/T demo log.

    Parameters
    ----------
    values : ``"auto"``, ``"counts"`` or ``"units"``
        Whether F/T cells are raw counts (divided by the counts per unit) or
        already in the force/torque units. ``"auto"``: counts if every F/T
        cell is an integer.

    Raises
    ------
    DataFormatError
        With the file and line: missing preamble fields or column header,
        unknown units, non-numeric cells, an RDT sequence going backwards,
        a truncated file.
    """
    path = Path(path)
    text = read_text(path, strict=False)
    lines = text.splitlines()
    pre: dict = {}
    k = 0
    while k < len(lines) and "RDT Sequence" not in lines[k]:
        s = _unquote(lines[k])
        m = re.match(r"\s*([A-Za-z /]+?)\s*[:=,]\s*(.*)$", s)
        if m and not s.startswith("PLEASE"):
            pre[m.group(1).strip()] = m.group(2).strip()
        elif s:
            pre.setdefault("notes", []).append(s)
        k += 1
    if k >= len(lines):
        raise DataFormatError(path, len(lines), "no column header 'Status (hex), RDT Sequence, F/T Sequence, Fx, ...' "
                              "(truncated or not a Net F/T demo log)")
    need = ["RDT Sample Rate", "Force Units", "Torque Units", "Counts per Unit Force", "Counts per Unit Torque"]
    missing = [x for x in need if x not in pre]
    if missing:
        raise DataFormatError(path, k + 1, f"preamble lacks {missing}")
    line_of = {key: i + 1 for i, l in enumerate(lines[:k]) for key in need if _unquote(l).startswith(key)}
    try:
        rate = float(pre["RDT Sample Rate"])
        cpf = float(pre["Counts per Unit Force"])
        cpt = float(pre["Counts per Unit Torque"])
    except ValueError as exc:
        raise DataFormatError(path, line_of.get("RDT Sample Rate"), f"preamble value is not a number ({exc})") from None
    for key, v in (("RDT Sample Rate", rate), ("Counts per Unit Force", cpf), ("Counts per Unit Torque", cpt)):
        if not 0 < v <= (MAX_RATE_HZ if key == "RDT Sample Rate" else 1e12):
            raise DataFormatError(path, line_of.get(key), f"{key} = {v!r} is not a positive finite number")
    ff = _unit_factor(path, line_of["Force Units"], pre["Force Units"], FORCE_UNITS, "force")
    tf = _unit_factor(path, line_of["Torque Units"], pre["Torque Units"], TORQUE_UNITS, "torque")
    cols = [c.strip() for c in _split_csv(lines[k], ",")]
    want = ["RDT Sequence", "Fx", "Fy", "Fz", "Tx", "Ty", "Tz"]
    idx = {}
    for w in want:
        if w not in cols:
            raise DataFormatError(path, k + 1, f"column {w!r} missing; header is {cols}")
        idx[w] = cols.index(w)
    first = k + 1
    data = _data_rows(lines, first, path)
    rows = []
    for i, line in enumerate(data):
        cells = _split_csv(line, ",")
        if len(cells) < len(cols) - (1 if cols[-1] == "Time" else 0):
            ln = first + i + 1
            trunc = "truncated file: " if i == len(data) - 1 and not text.endswith(("\n", "\r")) else ""
            raise DataFormatError(path, ln, f"{trunc}row has {len(cells)} cells, the header has {len(cols)}")
        rows.append([cells[idx[w]].strip() for w in want])
    a = _parse_numbers(path, rows, first + 1, want, False)
    seq = a[:, 0]
    bad = np.flatnonzero(~np.isfinite(seq) | (np.abs(seq) > 2.0**53) | (seq != np.round(seq)))
    if bad.size:
        raise DataFormatError(path, first + bad[0] + 1, f"RDT Sequence {rows[bad[0]][0]!r} is not an integer sample "
                              "number: the sample cannot be placed in time")
    d = np.diff(seq)
    if np.any(d <= 0):
        j = int(np.flatnonzero(d <= 0)[0]) + 1
        raise DataFormatError(path, first + j + 1, f"RDT sequence does not increase ({int(seq[j - 1])} → {int(seq[j])}): "
                              "time going backwards")
    if np.any(d > 60 * rate):
        j = int(np.flatnonzero(d > 60 * rate)[0]) + 1
        raise DataFormatError(path, first + j + 1, f"RDT sequence jumps from {int(seq[j - 1])} to {int(seq[j])} "
                              f"(over a minute of lost packets at {rate:g} Hz): a corrupt sequence cell?")
    lost = int(np.sum(d - 1))
    if values == "auto":
        integral = all("." not in r[j] and "e" not in r[j].lower() for r in rows[:200] for j in range(1, 7))
        values = "counts" if integral else "units"
    if values not in ("counts", "units"):
        raise ValueError(f"values must be 'auto', 'counts' or 'units', got {values!r}")
    scale = np.array([ff / cpf] * 3 + [tf / cpt] * 3) if values == "counts" else np.array([ff] * 3 + [tf] * 3)
    with np.errstate(invalid="ignore", over="ignore"):
        ft = a[:, 1:] * scale
    ok = _screen_loads(path, ft, first + 1, want[1:])
    info = {k_: v for k_, v in pre.items() if k_ not in need}
    info.update({"values": values, "first_rdt_sequence": int(seq[0])})
    nonfinite = _nonfinite_info(info, ok, first + 1)
    return ForceLog(path, "ati-netft", ((seq - seq[0]) / rate)[ok], ft[ok, :3].copy(), ft[ok, 3:].copy(), rate, lost,
                    {"force": pre["Force Units"], "torque": pre["Torque Units"],
                     "counts_per_force": cpf, "counts_per_torque": cpt}, info, first + 1, nonfinite)


def write_ati_daq(path, forces, torques, *, frequency: float = 1000.0, averaging: int = 1, serial: str = "FT00000",
                  time_started: str = "1/1/2024 9:00:00 AM", force_unit: str = "N", torque_unit: str = "N-mm",
                  separator: str = ",", decimal_comma: bool = False, digits: int = 6) -> Path:
    """Write a DAQ F/T demo log (quoted fields, CRLF).

    Parameters
    ----------
    forces, torques : (N, 3)
        N and N·m in the sensor frame; written in ``force_unit`` / ``torque_unit``.
    """
    path = Path(path)
    f = np.asarray(forces, float) / FORCE_UNITS[force_unit.lower()]
    t = np.asarray(torques, float) / TORQUE_UNITS[torque_unit.lower()]
    a = np.column_stack([f, t])
    q = lambda s: f'"{s}"'  # noqa: E731
    head = [q(f"{ax} ({force_unit if j < 3 else torque_unit})") for j, ax in enumerate(_AXES)]
    head += [q(f"Frequency = {frequency:g}"), q(f"Averaging Level = {averaging}"), q(f"F/T Serial Number = {serial}"),
             q(f"Time Started = {time_started}")]
    out = [separator.join(head)]
    fmt = f"{{:.{digits}f}}"
    for row in a:
        cells = [fmt.format(v) for v in row]
        if decimal_comma:
            cells = [c.replace(".", ",") for c in cells]
        out.append(separator.join(q(c) for c in cells))
    atomic_write_text(path, "\r\n".join(out) + "\r\n", newline="")
    return path
