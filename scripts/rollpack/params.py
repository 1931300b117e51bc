"""The run's parameters: defaults (the study's values), parsing and validation.

Every parameter is SI. A run reads them from the yade-batch table row that
YADE_BATCH names (``TABLE:LINE``, read by rollpack.table: no YADE needed) or from
``name=value`` words on the command line; either way they pass through
:func:`validate` before anything is simulated, and a bad value stops the run with
a message that names it. A table row without an ``out`` column runs in
``runs/<table name>/<row name>`` (:func:`row_name`: the name ``make sweep`` gives
the row), so every row of any table gets its own folder. A parameter that only some
``method`` reads (:data:`METHODS`), or only some ``scenario`` (:data:`SCENARIO_PARAMS`), may not
be set for another one; a scenario may check more (Scenario.check: repose's base length).
"""
from __future__ import annotations

import ast
import math
import os

from . import table as tables

#: study size: 19,186 disks in a 200 mm x 160 mm box
STUDY_N = 19186
STUDY_WIDTH = 0.200
STUDY_HEIGHT = 0.160

DEFAULTS = dict(
    scenario="packing",    # what the run does (rollpack.scenario.SCENARIOS): packing, the study's
                           # | repose (a column collapsed into a heap on a rough base: its angle of repose)
    method="deposition",   # how packing prepares the disks before the oedometric loading: deposition (gravity)
                           # | isotropic (no gravity, servos on all four walls to sigma_iso)
                           # | pluviation (the placement parked, then rained lowest disk first at pluviation_rate)
    b=0.0,                 # rolling friction coefficient: contact diameter a = b*d_min, 0 <= b <= 1
    mu=0.36,               # Coulomb friction coefficient between particles
    n=STUDY_N,             # number of disks
    seed=1,                # seed of the placement (the only random input)
    dt=5e-7,               # time step [s]
    sigma_v=1.0e5,         # vertical stress held by the top wall [N/m]
    sigma_iso=1.0e4,       # method=isotropic: stress every wall is servoed to before gravity is on [N/m]
    pluviation_rate=150.0, # method=pluviation: mass released per second per metre of box width [kg/(m*s)]
                           # (the deposition intensity; 150 raises a packing of nu 0.82 by about 0.076 m/s)
    sigma_confining=1.0e5, # scenario=biaxial: confining stress sigma_3 of the side walls [N/m]
    strain_rate=1.0,       # scenario=biaxial: axial strain rate of the shear [1/s] (inertial number ~1.5e-4)
    axial_strain_max=0.3,  # scenario=biaxial: axial strain [-] at which the shear ends
    damping=0.2,           # local non-viscous damping coefficient (spares gravity)
    gravity=9.81,          # [m/s**2], along -y
    kn=4.0e7,              # normal spring [N/m]
    ks=1.0e7,              # tangential spring [N/m]
    areal_density=2400.0,  # [kg/m**2]
    d_min=0.474e-3,        # smallest diameter [m]
    d_max=1.423e-3,        # largest diameter [m]
    out="runs/default",    # run folder
    checkpoint_interval=300.0,  # wall-clock seconds between checkpoints
    progress_interval=5.0,      # wall-clock seconds between progress lines
    sample_interval=2.0e-3,     # simulated seconds between history samples
    steady_window=0.04,         # trailing window of simulated time for the steady test [s]
    nu_tol=1.0e-3,              # max change of volume fraction over the window
    z_tol=0.02,                 # max change of coordination number over the window
    ke_tol=1.0e-4,              # kinetic energy per disk / (m_mean*g*d_mean) below this
    sigma_tol=0.01,             # top-wall stress within this fraction of sigma_v
    max_phase_time=5.0,         # simulated seconds after which a phase gives up (converged = false)
    servo_speed=0.05,           # fastest speed of the top-wall servo [m/s]
    equilibrium="whole_force",  # how the exported states are made static: whole_force (an equilibrium
                                # phase after deposition and after compression, damping the whole force)
                                # | none (the paper as written: damping spares gravity to the end)
    engine="native",            # native (rollpack's C++ engine) | yade (Debian's YADE) | standin (tests only)
    threads=1,                  # native engine: OpenMP threads (a fixed count always gives the same result)
    neighbour_skin=-0.5,        # native engine: Verlet skin [m] (negative: fraction of the smallest radius)
    native_rotation="angle",    # native engine: angle (the default, faster) | quaternion (YADE's arithmetic, bit for bit)
    verlet_dist=-0.5,           # yade engine: collider Verlet distance (negative: fraction of the smallest radius)
    column_width=-2.0,          # scenario=repose: width of the column the heap collapses from [m]; negative: the width
                                # at which the settled column stands -column_width times as high as it is wide
    base_length=-1.0,           # scenario=repose: length of the rough base the heap spreads on [m]; negative: that
                                # multiple of the shortest base accepted (rollpack.repose.column_geometry)
    tilt_rate=10.0,             # scenario=avalanche: how fast the box tilts [deg/s]
    layer_aspect=4.0,           # scenario=avalanche: box width over the settled layer's height [-]
    avalanche_drop=1.0,         # scenario=avalanche: the tilt ends (the layer has avalanched) when its surface's angle
                                # to the horizontal is this far [deg] below the steepest it stood at
)

#: packing's preparation methods, and the parameters only that method reads: a run of another method that
#: sets one of them to a non-default value is refused (it would be silently ignored)
METHODS = {"deposition": (), "isotropic": ("sigma_iso",), "pluviation": ("pluviation_rate",)}
#: the parameters only some scenarios read: a run of another scenario that sets one of them to a non-default value
#: is refused, as for METHODS (the preparation method, packing's and biaxial's; the biaxial test's stress, rate
#: and strain; repose's column and base)
SCENARIO_PARAMS = {"packing": ("method",),
                   "biaxial": ("method", "sigma_confining", "strain_rate", "axial_strain_max"),
                   "repose": ("column_width", "base_length"),
                   "avalanche": ("tilt_rate", "layer_aspect", "avalanche_drop")}
#: the largest inertial number a biaxial shear may start with: quasi-static below it
INERTIAL_NUMBER_MAX = 1.0e-3
#: parameters that may differ between a run and a rerun or resumption in its folder: where the run is
#: written and how often it reports, and threads (a fixed thread count gives the same result whatever it is)
OPERATIONAL = {"out", "checkpoint_interval", "progress_interval", "threads"}


class ParameterError(ValueError):
    """A parameter is unknown or has an invalid value; the message names it."""


def box_size(n: int) -> tuple[float, float]:
    """Box width and height [m] for n disks: the study's 200 x 160 mm scaled by
    sqrt(n/19186), so the initial filling is the same at every size."""
    s = math.sqrt(n / STUDY_N)
    return STUDY_WIDTH * s, STUDY_HEIGHT * s


def mean_disk_area(d_min: float, d_max: float) -> float:
    """Mean area [m**2] of a disk whose diameter is uniform in [d_min, d_max]:
    pi/4 * E[D**2] = pi*(d_min**2 + d_min*d_max + d_max**2)/12."""
    return math.pi * (d_min ** 2 + d_min * d_max + d_max ** 2) / 12


def rain_time(p: dict) -> float:
    """Expected time [s] method=pluviation takes to release all n disks: their expected mass
    over pluviation_rate times the box width (box_size)."""
    mass = p["n"] * p["areal_density"] * mean_disk_area(p["d_min"], p["d_max"])
    return mass / (p["pluviation_rate"] * box_size(p["n"])[0])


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


_NUMERIC = [k for k, v in DEFAULTS.items() if isinstance(v, (int, float)) and not isinstance(v, bool)]


#: the rule each checked parameter must meet: (name, test of the merged parameters, what it must be);
#: validate() also checks that numbers are finite, integers whole, the scenario and engine known, dt below the
#: stability limit, out a folder name and the box big enough
RULES = [
    ("b", lambda p: 0 <= p["b"] <= 1, "must lie in [0, 1]"),
    ("mu", lambda p: p["mu"] >= 0, "must be >= 0"),
    ("n", lambda p: p["n"] > 0, "must be a positive integer (number of disks)"),
    ("seed", lambda p: p["seed"] >= 0, "must be >= 0"),
    ("dt", lambda p: p["dt"] > 0, "must be > 0"),
    ("sigma_v", lambda p: p["sigma_v"] > 0, "must be > 0"),
    ("sigma_iso", lambda p: p["sigma_iso"] > 0, "must be > 0"),
    ("pluviation_rate", lambda p: p["pluviation_rate"] > 0, "must be > 0"),
    ("sigma_confining", lambda p: p["sigma_confining"] > 0, "must be > 0"),
    ("strain_rate", lambda p: p["strain_rate"] > 0, "must be > 0"),
    ("axial_strain_max", lambda p: 0 < p["axial_strain_max"] < 0.9, "must lie in (0, 0.9)"),
    ("damping", lambda p: 0 <= p["damping"] < 1, "must lie in [0, 1)"),
    ("gravity", lambda p: p["gravity"] >= 0, "must be >= 0"),
    ("kn", lambda p: p["kn"] > 0, "must be > 0"),
    ("ks", lambda p: p["ks"] > 0, "must be > 0"),
    ("areal_density", lambda p: p["areal_density"] > 0, "must be > 0"),
    ("d_min", lambda p: p["d_min"] > 0, "must be > 0"),
    ("d_max", lambda p: p["d_max"] >= p["d_min"], "must be >= d_min"),
    ("checkpoint_interval", lambda p: p["checkpoint_interval"] > 0, "must be > 0"),
    ("progress_interval", lambda p: p["progress_interval"] > 0, "must be > 0"),
    ("sample_interval", lambda p: p["sample_interval"] > 0, "must be > 0"),
    ("steady_window", lambda p: p["steady_window"] >= 2 * p["sample_interval"], "must span at least two samples"),
    ("nu_tol", lambda p: p["nu_tol"] > 0, "must be > 0"),
    ("z_tol", lambda p: p["z_tol"] > 0, "must be > 0"),
    ("ke_tol", lambda p: p["ke_tol"] > 0, "must be > 0"),
    ("sigma_tol", lambda p: p["sigma_tol"] > 0, "must be > 0"),
    ("max_phase_time", lambda p: p["max_phase_time"] > p["steady_window"], "must exceed steady_window"),
    ("servo_speed", lambda p: p["servo_speed"] > 0, "must be > 0"),
    ("threads", lambda p: p["threads"] >= 1, "must be >= 1"),
    ("neighbour_skin", lambda p: p["neighbour_skin"] != 0, "must be nonzero"),
    ("native_rotation", lambda p: p["native_rotation"] in ("quaternion", "angle"), "must be quaternion or angle"),
    ("equilibrium", lambda p: p["equilibrium"] in ("whole_force", "none"), "must be whole_force or none"),
    ("verlet_dist", lambda p: p["verlet_dist"] != 0, "must be nonzero"),
    ("column_width", lambda p: p["column_width"] != 0, "must be nonzero"),
    ("base_length", lambda p: p["base_length"] != 0, "must be nonzero"),
    ("tilt_rate", lambda p: p["tilt_rate"] > 0, "must be > 0 [deg/s]"),
    ("layer_aspect", lambda p: p["layer_aspect"] > 0, "must be > 0"),
    ("avalanche_drop", lambda p: p["avalanche_drop"] > 0, "must be > 0 [deg]"),
]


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
    from .scenario import SCENARIOS
    if not isinstance(p["scenario"], str) or p["scenario"] not in SCENARIOS:
        raise ParameterError(f"parameter scenario={p['scenario']!r} is not a scenario; choose one of "
                             f"{', '.join(sorted(SCENARIOS))}")
    from .engines import ENGINES
    if p["engine"] not in ENGINES:
        raise ParameterError(f"parameter engine={p['engine']!r} is not an engine; choose one of {', '.join(ENGINES)}")
    for k in ("n", "seed", "threads"):
        v = p[k]
        if isinstance(v, float) and not v.is_integer():
            raise ParameterError(f"parameter {k} must be an integer, got {v!r}")
        p[k] = int(v)
    if not isinstance(p["method"], str) or p["method"] not in METHODS:
        raise ParameterError(f"parameter method={p['method']!r} is not a method; choose one of "
                             f"{', '.join(METHODS)}")
    for name, ok, why in RULES:
        if not ok(p):
            raise ParameterError(f"parameter {name}={p[name]!r} {why}")
    smallest = SCENARIOS[p["scenario"]].smallest
    if p["n"] < smallest.bound(p):
        raise ParameterError(f"parameter n={p['n']} is below the smallest run scenario={p['scenario']} can measure, "
                             f"n >= {smallest.bound(p)}: {smallest.why}")
    unread = [k for sc, keys in SCENARIO_PARAMS.items() if sc != p["scenario"] for k in keys
              if k not in SCENARIO_PARAMS.get(p["scenario"], ()) and p[k] != DEFAULTS[k]]
    if unread:
        readers = " and ".join(f"scenario={s}" for s, ks in SCENARIO_PARAMS.items() if unread[0] in ks)
        raise ParameterError(f"parameter {unread[0]}={p[unread[0]]!r} is not read by scenario={p['scenario']} "
                             f"(only by {readers}); leave it out")
    unread = [k for m, keys in METHODS.items() if m != p["method"] for k in keys
              if k not in METHODS[p["method"]] and p[k] != DEFAULTS[k]]
    if unread:
        raise ParameterError(f"parameter {unread[0]}={p[unread[0]]!r} is not read by method={p['method']} "
                             f"(only by method={next(m for m, ks in METHODS.items() if unread[0] in ks)}); "
                             f"leave it out")
    if p["scenario"] == "biaxial":
        d_mean = 0.5 * (p["d_min"] + p["d_max"])
        inertial = p["strain_rate"] * d_mean * math.sqrt(p["areal_density"] / p["sigma_confining"])
        if inertial > INERTIAL_NUMBER_MAX:
            raise ParameterError(f"parameter strain_rate={p['strain_rate']!r} shears at an inertial number "
                                 f"{inertial:.2g} > {INERTIAL_NUMBER_MAX:g} (strain_rate*d_mean*sqrt(areal_density/"
                                 f"sigma_confining)): not quasi-static; lower it below "
                                 f"{p['strain_rate'] * INERTIAL_NUMBER_MAX / inertial:.3g} 1/s")
        if p["axial_strain_max"] / p["strain_rate"] >= p["max_phase_time"]:
            raise ParameterError(f"parameter strain_rate={p['strain_rate']!r} takes "
                                 f"{p['axial_strain_max'] / p['strain_rate']:.3g} s to reach axial_strain_max="
                                 f"{p['axial_strain_max']!r}, beyond max_phase_time={p['max_phase_time']!r} s; "
                                 f"raise the rate or max_phase_time")
    if p["method"] == "pluviation":
        t_rain = rain_time(p)
        if t_rain >= p["max_phase_time"] - p["steady_window"]:
            raise ParameterError(f"parameter pluviation_rate={p['pluviation_rate']!r} rains the {p['n']} disks in "
                                 f"{t_rain:.3g} s, which leaves the pluviation phase no time to become steady "
                                 f"before max_phase_time={p['max_phase_time']!r} s; raise the rate or max_phase_time")
    limit = stability_limit(p)
    if p["dt"] > limit:
        raise ParameterError(f"parameter dt={p['dt']!r} is above the stability limit {limit:.3g} s of the "
                             f"smallest disk (d_min={p['d_min']}); use dt <= {limit:.3g}")
    if not isinstance(p["out"], str) or not p["out"]:
        raise ParameterError(f"parameter out must be a folder name, got {p['out']!r}")
    # what only the scenario knows of its build (repose: its column and base); by default the box of disks'
    (SCENARIOS[p["scenario"]].check or check_box)(p)
    return p


def check_box(p: dict) -> None:
    """Refuse n disks the placement box (box_size) cannot take: random sequential addition of disks
    jams near 55 % filling, so refuse above 50 % before trying."""
    width, height = box_size(p["n"])
    area = p["n"] * mean_disk_area(p["d_min"], p["d_max"])
    if area > 0.5 * width * height:
        raise ParameterError(f"the box ({width:.4g} x {height:.4g} m) cannot take n={p['n']} disks of "
                             f"diameter {p['d_min']}-{p['d_max']} m by random placement "
                             f"(filling {area / (width * height):.0%} > 50 %): reduce d_max or n")


def differing(recorded: dict, asked: dict) -> list[tuple[str, object, object]]:
    """The parameters on which a run recorded with `recorded` and one asked for with `asked` differ,
    as (name, recorded value, asked value) in name order. Operational parameters (OPERATIONAL) may
    differ; a parameter missing from `recorded` was added after that run, which ran it as its
    default does."""
    return [(k, recorded.get(k, DEFAULTS.get(k)), asked.get(k, DEFAULTS.get(k)))
            for k in sorted(set(recorded) | set(asked))
            if k not in OPERATIONAL and recorded.get(k, DEFAULTS.get(k)) != asked.get(k, DEFAULTS.get(k))]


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
