"""Reading and validating a run folder; atomic file writes (through rollpack.io).

A run folder (written by the simulation) holds ``particles.csv``,
``contacts.csv``, ``walls.csv``, ``history.csv`` and ``summary.json``; the
column contract is described in docs/manual/guide/files.md.  Units are SI
throughout (m, kg, s, rad, N; 2-D stresses in N/m).

Every problem with an input is reported as :class:`PostprocError` whose
message names the file and, where relevant, the column or key.
"""

from __future__ import annotations

import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

import numpy as np
import pandas as pd

from .errors import PostprocError

# rollpack's one atomic writer and JSON rule, rollpack.io, which imports only the standard library:
# postproc takes that module alone, never the simulation. The package is in scripts/, and this is
# the one place postproc puts it on sys.path.
_SCRIPTS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts")
if _SCRIPTS not in sys.path:
    sys.path.insert(0, _SCRIPTS)
from rollpack import io as rollpack_io  # noqa: E402

PARTICLES = "particles.csv"
CONTACTS = "contacts.csv"
WALLS = "walls.csv"
HISTORY = "history.csv"
SUMMARY = "summary.json"

#: Every file of a run folder; analysis results are stale if any is newer.
INPUT_FILES = (PARTICLES, CONTACTS, WALLS, HISTORY, SUMMARY)
#: a run's intermediate states, each a folder of the files above (deposited/: after deposition;
#: layer/: an avalanche run's layer before the tilt)
DEPOSITED_DIR = "deposited"
LAYER_DIR = "layer"

# What postproc writes. One run folder: its analysis, figures/ and (a biaxial test) its shear curves.
ANALYSIS = "analysis.json"
FIGURES_DIR = "figures"
SHEAR_CSV = "shear.csv"
#: Bumped whenever the content of analysis.json changes, so that a sweep aggregate recomputes
#: results written by an older postproc.
ANALYSIS_VERSION = 1
# A sweep folder (postproc aggregate, publish)
SUMMARY_CSV = "summary.csv"
GROUPED_CSV = "summary_grouped.csv"
COMPARISON_MD = "comparison.md"
JAKY_CSV = "jaky.csv"
JAKY_FULL_SIZE_CSV = "jaky_full_size.csv"
# the studies across sweeps (postproc size, choices, methods)
SIZE_CSV = "size.csv"
SIZE_FIT_CSV = "size_fit.csv"
SIZE_MD = "size.md"
CHOICES_CSV = "choices.csv"
CHOICES_MD = "choices.md"
SUMMARY_METHODS_CSV = "summary_methods.csv"
RATE_CSV = "rate.csv"

# Only the columns postproc actually uses are required, so that the
# simulation may add columns without breaking the analysis.
_PARTICLE_NUMERIC = ("id", "x", "y", "radius")
_CONTACT_NUMERIC = ("id1", "id2", "fn")
_WALL_NUMERIC = ("position", "fx", "fy")
_HISTORY_NUMERIC = ("time", "volume_fraction", "coordination_number",
                    "sigma_v", "kinetic_energy")
_SUMMARY_POSITIVE = ("width", "height")

CONTACT_KINDS = ("particle", "wall")
WALL_NAMES = ("bottom", "left", "right", "top")


@dataclass
class RunData:
    """Validated content of one run folder.

    ``contacts`` always has a float column ``angle_deg`` in [0, 180) (deg),
    computed from ``nx, ny`` when the file lacks it, and string columns
    ``kind`` and ``wall`` (lower case, ``""`` when empty).
    """

    path: Path
    particles: pd.DataFrame
    contacts: pd.DataFrame
    walls: pd.DataFrame
    history: pd.DataFrame
    summary: dict


# --------------------------------------------------------------------------
# reading
# --------------------------------------------------------------------------

def _read_table(path: Path, numeric: Iterable[str], strings: Iterable[str] = (),
                allow_nan: Iterable[str] = ()) -> pd.DataFrame:
    """Read a CSV, check the required columns and make them numeric/str."""
    if not path.is_file():
        raise PostprocError(f"{path}: file not found")
    try:
        df = pd.read_csv(path, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise PostprocError(f"{path}: file is empty (no header line)") from None
    except (pd.errors.ParserError, UnicodeDecodeError, ValueError) as exc:
        raise PostprocError(f"{path}: cannot parse CSV ({exc})") from None
    df.columns = [str(c).strip() for c in df.columns]
    numeric, strings, allow_nan = list(numeric), list(strings), set(allow_nan)
    missing = [c for c in numeric + strings if c not in df.columns]
    if missing:
        raise PostprocError(
            f"{path}: missing column(s) {', '.join(missing)} "
            f"(found: {', '.join(df.columns) or 'none'})")
    for col in numeric:
        _to_numeric(df, col, path, allow_nan=col in allow_nan)
    for col in strings:
        df[col] = df[col].fillna("").astype(str).str.strip().str.lower()
    return df


def _to_numeric(df: pd.DataFrame, col: str, path: Path, allow_nan: bool) -> None:
    raw = df[col]
    values = pd.to_numeric(raw, errors="coerce")
    bad = values.isna() & raw.notna()
    if not allow_nan:
        bad |= values.isna()
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise PostprocError(
            f"{path}: column {col} has a missing or non-numeric value "
            f"({raw.iloc[row]!r} on data line {row + 1})")
    df[col] = values.astype(float)


def read_summary(path: Path) -> dict:
    """Read ``summary.json``; ``width`` and ``height`` (m) must be > 0."""
    if not path.is_file():
        raise PostprocError(f"{path}: file not found")
    try:
        with open(path, encoding="utf-8") as fh:
            summary = json.load(fh)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PostprocError(f"{path}: invalid JSON ({exc})") from None
    if not isinstance(summary, dict):
        raise PostprocError(f"{path}: expected a JSON object at top level")
    for key in _SUMMARY_POSITIVE:
        if key not in summary:
            raise PostprocError(f"{path}: missing key {key}")
        value = as_float(summary[key])
        if not (math.isfinite(value) and value > 0):
            raise PostprocError(
                f"{path}: key {key} must be a positive number (got {summary[key]!r})")
        summary[key] = value
    return summary


def read_particles(path: Path) -> pd.DataFrame:
    """``particles.csv``: id, x, y (m), radius (m), ... ; ids unique, r > 0."""
    df = _read_table(path, _PARTICLE_NUMERIC)
    if df["id"].duplicated().any():
        dup = df.loc[df["id"].duplicated(), "id"].iloc[0]
        raise PostprocError(f"{path}: column id has duplicate value {dup:g}")
    if (df["radius"] <= 0).any():
        raise PostprocError(f"{path}: column radius must be > 0")
    return df


def read_contacts(path: Path) -> pd.DataFrame:
    """``contacts.csv``; adds ``angle_deg`` in [0, 180) deg when absent."""
    df = _read_table(path, _CONTACT_NUMERIC, strings=("kind",))
    df["wall"] = (df["wall"].fillna("").astype(str).str.strip().str.lower()
                  if "wall" in df.columns else "")
    bad_kind = ~df["kind"].isin(CONTACT_KINDS)
    if bad_kind.any():
        raise PostprocError(
            f"{path}: column kind must be 'particle' or 'wall' "
            f"(got {df.loc[bad_kind, 'kind'].iloc[0]!r})")
    if (df["fn"] < 0).any():
        raise PostprocError(f"{path}: column fn must be >= 0 (compression positive)")
    has_normal = "nx" in df.columns and "ny" in df.columns
    if has_normal:
        _to_numeric(df, "nx", path, allow_nan=True)
        _to_numeric(df, "ny", path, allow_nan=True)
    if "angle_deg" in df.columns:
        _to_numeric(df, "angle_deg", path, allow_nan=has_normal)
        angle = df["angle_deg"].to_numpy(dtype=float)
    elif has_normal:
        angle = np.full(len(df), np.nan)
    else:
        raise PostprocError(f"{path}: missing column angle_deg (or nx and ny)")
    todo = ~np.isfinite(angle)
    if todo.any():
        # A normal and its opposite describe the same contact direction, so
        # the angle is only defined modulo 180 deg.
        angle[todo] = np.degrees(np.arctan2(df["ny"].to_numpy()[todo],
                                            df["nx"].to_numpy()[todo]))
        if not np.isfinite(angle).all():
            raise PostprocError(f"{path}: columns angle_deg/nx/ny give no angle "
                                f"on data line {int(np.flatnonzero(~np.isfinite(angle))[0]) + 1}")
    df["angle_deg"] = np.mod(angle, 180.0)
    # np.mod can return exactly 180.0 for tiny negative inputs.
    df.loc[df["angle_deg"] >= 180.0, "angle_deg"] = 0.0
    return df


def read_walls(path: Path) -> pd.DataFrame:
    """``walls.csv``: name, position (m), fx, fy (N, force on the wall)."""
    df = _read_table(path, _WALL_NUMERIC, strings=("name",))
    unknown = ~df["name"].isin(WALL_NAMES)
    if unknown.any():
        raise PostprocError(f"{path}: column name has unknown wall "
                            f"{df.loc[unknown, 'name'].iloc[0]!r} "
                            f"(expected one of {', '.join(WALL_NAMES)})")
    return df


def read_history(path: Path) -> pd.DataFrame:
    """``history.csv``; NaN allowed in the plotted series, not in time."""
    allow = set(_HISTORY_NUMERIC) - {"time"}
    return _read_table(path, _HISTORY_NUMERIC, strings=("phase",), allow_nan=allow)


def read_run(run_dir: str | os.PathLike) -> RunData:
    """Read and validate every input file of ``run_dir``."""
    run = Path(run_dir)
    if not run.is_dir():
        raise PostprocError(f"{run}: run folder not found")
    summary = read_summary(run / SUMMARY)
    particles = read_particles(run / PARTICLES)
    contacts = read_contacts(run / CONTACTS)
    walls = read_walls(run / WALLS)
    history = read_history(run / HISTORY)
    pc = contacts["kind"] == "particle"
    known = contacts.loc[pc, ["id1", "id2"]].isin(particles["id"].to_numpy())
    if not known.all(axis=None):
        col = "id1" if not known["id1"].all() else "id2"
        value = contacts.loc[pc, col][~known[col]].iloc[0]
        raise PostprocError(f"{run / CONTACTS}: column {col} refers to particle "
                            f"{value:g}, absent from {PARTICLES}")
    if (contacts.loc[pc, "id1"] == contacts.loc[pc, "id2"]).any():
        raise PostprocError(f"{run / CONTACTS}: a particle contact has id1 == id2")
    return RunData(run, particles, contacts, walls, history, summary)


def inputs_mtime(run_dir: str | os.PathLike) -> float:
    """Latest modification time (s since epoch) of the run's input files."""
    run = Path(run_dir)
    times = [(run / name).stat().st_mtime for name in INPUT_FILES
             if (run / name).exists()]
    return max(times) if times else math.inf


def analysis_is_fresh(run_dir: str | os.PathLike, keys: Iterable[str]) -> bool:
    """True if the run's analysis.json is newer than every input, written by this post-processing
    version, and holds every one of ``keys``."""
    path = Path(run_dir) / ANALYSIS
    try:
        if path.stat().st_mtime <= inputs_mtime(run_dir):
            return False
        data = read_json(path)
    except (OSError, PostprocError):
        return False
    return data.get("postproc_version") == ANALYSIS_VERSION and all(k in data for k in keys)


def as_float(value) -> float:
    """``float(value)`` or NaN when it is not a number (None, "", ...)."""
    if isinstance(value, bool):
        return float(value)
    try:
        return float(value)
    except (TypeError, ValueError):
        return math.nan


def as_text(value) -> str:
    """A number as the command line prints it: 4 significant digits, ``nan`` for none."""
    return "nan" if value is None or (isinstance(value, float) and not math.isfinite(value)) else f"{value:.4g}"


# --------------------------------------------------------------------------
# writing
# --------------------------------------------------------------------------

def atomic_write(path: str | os.PathLike, write: Callable, binary: bool = False) -> None:
    """Call ``write(fh)`` on a temporary file in the target folder, then rename
    (rollpack's one atomic writer, :func:`rollpack.io.atomic_write`).

    Readers (e.g. an aggregate running while a run is re-analysed) thus see
    either the old or the new file, never a half-written one.
    """
    rollpack_io.atomic_write(path, write, binary=binary)


#: numpy values to plain Python, NaN and inf to None (rollpack's one JSON rule)
to_jsonable = rollpack_io.to_jsonable


def write_json(path: str | os.PathLike, obj) -> None:
    """Write strict JSON atomically, as every rollpack file: NaN (and inf) written as null."""
    rollpack_io.write_json(path, obj)


def write_text(path: str | os.PathLike, text: str) -> None:
    rollpack_io.atomic_write(path, text)


def write_csv(path: str | os.PathLike, df: pd.DataFrame) -> None:
    atomic_write(path, lambda fh: df.to_csv(fh, index=False))


def read_json(path: str | os.PathLike) -> dict:
    """Read a JSON object written by :func:`write_json`."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except FileNotFoundError:
        raise PostprocError(f"{path}: file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PostprocError(f"{path}: invalid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise PostprocError(f"{path}: expected a JSON object at top level")
    return data
