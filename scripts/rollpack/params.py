"""The run's parameters: their declarations merged, parsing and validation.

Every parameter is SI and declared once (rollpack.parameter.Param: default, unit, rule, doc): the
common ones below (:data:`COMMON`), those only a scenario reads in its module (Scenario.parameters,
rollpack.scenarios). :func:`parameters` merges them; :data:`DEFAULTS` is their defaults. A run reads
them from the yade-batch table row that YADE_BATCH names (``TABLE:LINE``, read by rollpack.table: no
YADE needed) or from ``name=value`` words on the command line; either way they pass through
:func:`validate` before anything is simulated, and a bad value stops the run with a message that
names it. A table row without an ``out`` column runs in ``runs/<table name>/<row name>``
(:func:`row_name`: the name ``make sweep`` gives the row), so every row of any table gets its own
folder. A parameter only some scenarios read may not be set for another one (it would be silently
ignored), and the scenario checks the rest of what only it knows (Scenario.check).
"""
from __future__ import annotations

import ast
import math
import os
from dataclasses import replace

from . import table as tables
from .assembly import (SIZE_DISTRIBUTIONS, STUDY_D_MAX, STUDY_D_MIN, STUDY_HEIGHT, STUDY_N,  # noqa: F401
                       STUDY_WIDTH, box_size, mean_disk_area)
from .engines import ENGINES  # the names only: no engine is imported
from .parameter import Param, ParameterError
from .scenarios import SCENARIOS

def _positive(name):
    return lambda p: p[name] > 0


#: the parameters every scenario reads, in the order the manual lists them
COMMON = (
    Param("scenario", "packing", "", "what the run does: one of rollpack.scenarios.SCENARIOS (packing is the study's)",
          "is not a scenario", lambda p: isinstance(p["scenario"], str) and p["scenario"] in SCENARIOS),
    Param("b", 0.0, "-", "rolling friction coefficient: the contact diameter is b*d_min", "must lie in [0, 1]",
          lambda p: 0 <= p["b"] <= 1),
    Param("mu", 0.36, "-", "Coulomb friction coefficient between particles", "must be >= 0", lambda p: p["mu"] >= 0),
    Param("n", STUDY_N, "-", "number of disks", "must be a positive integer (number of disks)", _positive("n")),
    Param("seed", 1, "-", "seed of the placement, the only random input", "must be >= 0", lambda p: p["seed"] >= 0),
    Param("dt", 5e-7, "s", "time step (refused above the smallest disk's stability limit)", "must be > 0",
          _positive("dt")),
    Param("sigma_v", 1.0e5, "N/m", "vertical stress held by the top wall", "must be > 0", _positive("sigma_v")),
    Param("damping", 0.2, "-", "local non-viscous damping coefficient (spares gravity)", "must lie in [0, 1)",
          lambda p: 0 <= p["damping"] < 1),
    Param("gravity", 9.81, "m/s**2", "gravity, along -y", "must be >= 0", lambda p: p["gravity"] >= 0),
    Param("kn", 4.0e7, "N/m", "normal spring stiffness", "must be > 0", _positive("kn")),
    Param("ks", 1.0e7, "N/m", "tangential spring stiffness", "must be > 0", _positive("ks")),
    Param("areal_density", 2400.0, "kg/m**2", "mass per unit area of a disk", "must be > 0",
          _positive("areal_density")),
    Param("d_min", STUDY_D_MIN, "m", "smallest diameter", "must be > 0", _positive("d_min")),
    Param("d_max", STUDY_D_MAX, "m", "largest diameter", "must be >= d_min", lambda p: p["d_max"] >= p["d_min"]),
    Param("size_distribution", "uniform", "", "how the diameters are drawn: uniform in [d_min, d_max] (the study's) | "
          "bidisperse (d_min and d_max only, a number fraction small_fraction of them d_min)",
          f"must be one of {', '.join(SIZE_DISTRIBUTIONS)}", lambda p: p["size_distribution"] in SIZE_DISTRIBUTIONS),
    Param("small_fraction", 0.5, "-", "number fraction of the disks of diameter d_min (an exact count, "
          "round(small_fraction*n))", "must lie in (0, 1)", lambda p: 0 < p["small_fraction"] < 1,
          scope="size_distribution=bidisperse"),
    Param("out", "runs/default", "", "run folder", scope="operational"),
    Param("checkpoint_interval", 300.0, "s", "wall-clock seconds between checkpoints", "must be > 0",
          _positive("checkpoint_interval"), scope="operational"),
    Param("progress_interval", 5.0, "s", "wall-clock seconds between progress lines", "must be > 0",
          _positive("progress_interval"), scope="operational"),
    Param("sample_interval", 2.0e-3, "s", "simulated time between history samples", "must be > 0",
          _positive("sample_interval")),
    Param("steady_window", 0.04, "s", "trailing window of simulated time for the steady test",
          "must span at least two samples", lambda p: p["steady_window"] >= 2 * p["sample_interval"]),
    Param("nu_tol", 1.0e-3, "-", "largest change of volume fraction over the window", "must be > 0",
          _positive("nu_tol")),
    Param("z_tol", 0.02, "-", "largest change of coordination number over the window", "must be > 0",
          _positive("z_tol")),
    Param("ke_tol", 1.0e-4, "-", "kinetic energy per disk over m_mean*g*d_mean (or the phase's bound) below this",
          "must be > 0", _positive("ke_tol")),
    Param("sigma_tol", 0.01, "-", "a servoed stress counts as on target within this fraction", "must be > 0",
          _positive("sigma_tol")),
    Param("max_phase_time", 5.0, "s", "simulated time after which a phase gives up (converged = false)",
          "must exceed steady_window", lambda p: p["max_phase_time"] > p["steady_window"]),
    Param("servo_speed", 0.05, "m/s", "fastest speed of a wall servo", "must be > 0", _positive("servo_speed")),
    Param("equilibrium", "whole_force", "", "how exported states are made static: whole_force (an equilibrium phase "
          "damping the whole force after each preparing phase) | none (the paper as written: damping spares gravity "
          "to the end)", "must be whole_force or none", lambda p: p["equilibrium"] in ("whole_force", "none")),
    Param("engine", "native", "", "native (rollpack's C++ engine) | yade (Debian's YADE) | standin (tests only)",
          "is not an engine", lambda p: p["engine"] in ENGINES),
    Param("threads", 1, "-", "OpenMP threads (a fixed count always gives the same result)", "must be >= 1",
          lambda p: p["threads"] >= 1, scope="operational; engine=native"),
    Param("neighbour_skin", -0.5, "m", "Verlet skin (negative: fraction of the smallest radius)", "must be nonzero",
          lambda p: p["neighbour_skin"] != 0, scope="engine=native"),
    Param("native_rotation", "angle", "", "angle (the default, faster) | quaternion (YADE's arithmetic, bit for bit)",
          "must be quaternion or angle", lambda p: p["native_rotation"] in ("quaternion", "angle"),
          scope="engine=native"),
    Param("verlet_dist", -0.5, "m", "collider Verlet distance (negative: fraction of the smallest radius)",
          "must be nonzero", lambda p: p["verlet_dist"] != 0, scope="engine=yade"),
)


def _merge() -> dict:
    """Every parameter by name: COMMON, then each scenario's own, in the table's order. A parameter
    several scenarios declare (packing's method) is one declaration, and its scope names them all."""
    out = {q.name: q for q in COMMON}
    readers = {}
    for sc in SCENARIOS.values():
        for q in sc.parameters:
            if q.name in out and q.name not in readers:
                raise RuntimeError(f"scenario {sc.name} declares {q.name}, a common parameter")
            if q.name in readers and readers[q.name][0] is not q:
                raise RuntimeError(f"scenarios {readers[q.name][1][0]} and {sc.name} declare {q.name} apart")
            readers.setdefault(q.name, (q, []))[1].append(sc.name)
            out.setdefault(q.name, q)
    for name, (q, names) in readers.items():
        who = f"scenario={', '.join(names)}"
        out[name] = replace(q, scope=who if q.scope == "common" else f"{who}; {q.scope}")
    return out


_PARAMETERS = _merge()
#: every parameter's default, by name
DEFAULTS = {k: q.default for k, q in _PARAMETERS.items()}
#: the parameters only some scenarios read: scenario -> their names
SCENARIO_PARAMS = {sc.name: tuple(q.name for q in sc.parameters) for sc in SCENARIOS.values()}
_NUMERIC = [k for k, v in DEFAULTS.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]
#: parameters that may differ between a run and a rerun or resumption in its folder: where the run is
#: written and how often it reports, and threads (a fixed thread count gives the same result whatever it is)
OPERATIONAL = {k for k, q in _PARAMETERS.items() if "operational" in q.scope}


def parameters() -> list[Param]:
    """Every parameter, common ones first, each with its scope (who reads it)."""
    return list(_PARAMETERS.values())


def stability_limit(p: dict) -> float:
    """Largest stable time step [s] for the smallest disk: min(sqrt(m/kn),
    sqrt(I/kr)). Half the single-spring limit 2*sqrt(m/k), which leaves room for
    the several springs acting on a disk at once."""
    r = 0.5 * p["d_min"]
    m = p["areal_density"] * math.pi * r * r
    limit = math.sqrt(m / p["kn"])
    kr = p["kn"] * (p["b"] * 2 * r) ** 2
    if kr > 0:
        limit = min(limit, math.sqrt(0.5 * m * r * r / kr))
    return limit


def parse_words(words: list[str]) -> dict:
    """``name=value`` words into a dict; values are Python literals or bare strings."""
    out = {}
    for w in words:
        if "=" not in w:
            raise ParameterError(f"argument {w!r} is not of the form name=value")
        k, v = w.split("=", 1)
        k = k.strip()
        try:
            out[k] = ast.literal_eval(v)
        except (ValueError, SyntaxError):
            out[k] = v
    return out


def validate(given: dict) -> dict:
    """Merge `given` over the defaults and check every value; raises
    ParameterError naming the first problem found."""
    unknown = sorted(set(given) - set(DEFAULTS))
    if unknown:
        raise ParameterError(f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(DEFAULTS))}")
    p = dict(DEFAULTS)
    p.update(given)
    for k in _NUMERIC:
        v = p[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"parameter {k} must be a finite number, got {v!r}")
    for name, known in (("scenario", sorted(SCENARIOS)), ("engine", ENGINES)):
        q = _PARAMETERS[name]
        if not q.check(p):
            raise ParameterError(f"parameter {name}={p[name]!r} {q.rule}; choose one of {', '.join(known)}")
    for k in ("n", "seed", "threads"):
        v = p[k]
        if isinstance(v, float) and not v.is_integer():
            raise ParameterError(f"parameter {k} must be an integer, got {v!r}")
        p[k] = int(v)
    for q in _PARAMETERS.values():
        if q.check is not None and not q.check(p):
            raise ParameterError(f"parameter {q.name}={p[q.name]!r} {q.rule}")
    if p["size_distribution"] != "bidisperse" and p["small_fraction"] != DEFAULTS["small_fraction"]:
        raise ParameterError(f"parameter small_fraction={p['small_fraction']!r} is not read by "
                             f"size_distribution={p['size_distribution']} (only by size_distribution=bidisperse); "
                             f"leave it out")
    sc = SCENARIOS[p["scenario"]]
    smallest = sc.smallest.bound(p)
    if p["n"] < smallest:
        raise ParameterError(f"parameter n={p['n']} is below the smallest run scenario={sc.name} can measure, "
                             f"n >= {smallest}: {sc.smallest.why}")
    own = tuple(q.name for q in sc.parameters)
    unread = [k for name, keys in SCENARIO_PARAMS.items() if name != sc.name for k in keys
              if k not in own and p[k] != DEFAULTS[k]]
    if unread:
        readers = " and ".join(f"scenario={s}" for s, ks in SCENARIO_PARAMS.items() if unread[0] in ks)
        raise ParameterError(f"parameter {unread[0]}={p[unread[0]]!r} is not read by scenario={sc.name} "
                             f"(only by {readers}); leave it out")
    limit = stability_limit(p)
    if p["dt"] > limit:
        raise ParameterError(f"parameter dt={p['dt']!r} is above the stability limit {limit:.3g} s of the "
                             f"smallest disk (d_min={p['d_min']}); use dt <= {limit:.3g}")
    if not isinstance(p["out"], str) or not p["out"]:
        raise ParameterError(f"parameter out must be a folder name, got {p['out']!r}")
    sc.check(p)  # what only the scenario knows: its preparation, its geometry, its rates
    return p


def differing(recorded: dict, asked: dict) -> list[tuple[str, object, object]]:
    """The parameters on which a run recorded with `recorded` and one asked for with `asked` differ,
    as (name, recorded value, asked value) in name order. Operational parameters (OPERATIONAL) may
    differ, and so may those only another engine than the asked one reads (a YADE run has no
    native_rotation); a parameter missing from `recorded` was added after that run, which ran it as
    its default does."""
    engine = asked.get("engine", DEFAULTS["engine"])
    return [(k, recorded.get(k, DEFAULTS.get(k)), asked.get(k, DEFAULTS.get(k)))
            for k in sorted(set(recorded) | set(asked))
            if k not in OPERATIONAL and not _other_engines(k, engine)
            and recorded.get(k, DEFAULTS.get(k)) != asked.get(k, DEFAULTS.get(k))]


def _other_engines(name: str, engine: str) -> bool:
    """Whether parameter `name` is read only by engines other than `engine` (its scope says which)."""
    q = _PARAMETERS.get(name)
    readers = [part.strip()[len("engine="):] for part in q.scope.split(";")
               if part.strip().startswith("engine=")] if q else []
    return bool(readers) and engine not in readers


def describe_differences(diff: list[tuple[str, object, object]]) -> str:
    """`differing`'s list as text: ``mu=0.36 (asked 0.7), seed=1 (asked 2)``."""
    return ", ".join(f"{k}={was!r} (asked {now!r})" for k, was, now in diff)


def check_output_folder(out: str) -> str:
    """Create the run folder and prove it is writable; returns its absolute path."""
    path = os.path.abspath(out)
    try:
        os.makedirs(path, exist_ok=True)
        probe = os.path.join(path, ".write-test")
        with open(probe, "w") as f:
            f.write("ok")
        os.remove(probe)
    except OSError as e:
        raise ParameterError(f"output folder {out!r} cannot be written: {e.strerror or e}") from None
    return path


#: parameters that name a row's folder, in this order; the others are appended when not default
NAME_KEYS = ("b", "mu", "n", "seed")


def row_name(values: dict) -> str:
    """The folder name of a table row from the parameter values it sets (a missing one is its
    default): ``b=0.05_mu=0.36_n=150_seed=1``, then every other non-default parameter in name
    order (``_dt=1e-06``). The one naming rule of ``make sweep`` and of a table row run by
    yade-batch without an ``out`` column."""
    vals = {k: v for k, v in values.items() if k in DEFAULTS and k != "out"}
    parts = [f"{k}={vals.get(k, DEFAULTS[k])}" for k in NAME_KEYS]
    parts += [f"{k}={vals[k]}" for k in sorted(vals) if k not in NAME_KEYS and vals[k] != DEFAULTS[k]]
    return "_".join(parts).replace("/", "-")


def read(argv: list[str]) -> tuple[dict, str]:
    """The run's parameters from the yade-batch table row named by YADE_BATCH (then
    name=value words on top), or else from name=value words; returns (validated params,
    where they came from). A row without ``out`` runs in runs/<table name>/<row_name>."""
    try:
        found = tables.batch_row()
    except tables.TableError as e:
        raise ParameterError(str(e)) from None
    if found is None:
        return validate(parse_words(argv)), "command line"
    t, row = found
    try:
        t.check_columns(DEFAULTS)
        given = row.values()
    except tables.TableError as e:
        raise ParameterError(str(e)) from None
    given.update(parse_words(argv))
    if "out" not in given:
        name = row_name(given)
        for other in t.rows:
            if other is row or "out" in other.texts:
                continue
            try:
                same = row_name(other.values()) == name
            except tables.TableError:
                continue  # that row's own run will say what is wrong with it
            if same:
                raise ParameterError(f"{t.path}:{row.line} and line {other.line} set the same parameters "
                                     f"({name}) and would share one run folder: give them different seeds "
                                     f"or an out column")
        given["out"] = os.path.join("runs", tables.table_name(t.path), name)
    return validate(given), f"table {t.path}:{row.line} ({row.description})"
