"""The contact probe: one contact of the run's law driven through one prescribed motion (scripts/probe.py).

Two disks, or a disk and a wall, on a real engine through the seam (rollpack.engines), gravity 0
and local damping 0, so that what the contact does is all there is to see (SI units throughout):

* ``motion=collision``: the two bodies meet head on along x, free. Disk-disk: the approach speed
  is v0, shared so that the centre of mass is at rest (equal and opposite velocities for equal
  disks: disk 1 at +v0*m2/(m1+m2), disk 2 at -v0*m1/(m1+m2)); disk-wall: the disk at v0 toward a
  left wall at x = 0. Both start 10 steps of approach apart. Measured once the contact has ended:
  the restitution e = |v_rel,n after| / |v_rel,n before| and the contact's duration (zero crossings
  of the overlap, interpolated within a step), against the linear spring's half period
  pi*sqrt(m_eff/kn).
* ``motion=slide``: at a fixed overlap, disk 2 is carried round disk 1 (or along a bottom wall) at a
  constant tangential speed, by a tangential displacement `slide` there and back, in `steps` steps
  each way. Both disks are fixed (fix_disk: the engine integrates their positions from the
  velocities set each step, whatever the contact's force), neither turns. Round a disk the centre
  moves on the circle of radius r1 + r2 - overlap, so the overlap stays fixed; the displacement is
  the arc its centre travels.
* ``motion=roll``: disk 1 is turned in place by `theta` and back, in `steps` steps each way, at a
  fixed overlap; the partner does not move. The contact point of disk 1 moves too, so the
  tangential spring loads with it (F_t, by ks*r1*theta until the Coulomb cap): the probe shows it.

Energy booking (probe.csv, probe.json): elastic = 1/2*kn*overlap**2 + 1/2*F_t**2/ks + 1/2*kr*theta_r**2
from the contact's values (rollpack.model's sub-models); dissipated = work put in - (elastic -
elastic at the first sample) - kinetic energy change. In a free collision nothing drives, so the
work is 0 and the kinetic energy is that of the disks (velocities taken at the force's time, the
mean of the leapfrog's half-step velocities either side). In a prescribed motion the drive keeps
the speed whatever the contact does, so the kinetic energy change is booked 0 and the work is the
drive's against the contact: -sum over the disks of the integral of F.dx + M*dtheta (F, M the
contact's force and moment on the disk; trapezoids between steps, exact for a linear spring), and
the elastic energy of the imposed overlap at the first sample is where it starts from. Sliding on
the Coulomb cap is then what the loop dissipates: mu*F_n*|ds| while it slides. The engines' relative
velocity carries YADE's ratcheting factor alpha = (r1 + r2)/(r1 + r2 - overlap) on the centres' motion
(docs/manual/engines/yade-step.md), so a sticking spring stores alpha times the drive's work: the
dissipated energy dips by (alpha - 1)*F_t**2/(2*ks) while it loads and gets it back as it unloads.

Probe-only parameters are declared below (PARAMETERS, rollpack.parameter.Param); the law's and the
engine's (b, mu, kn, ks, areal_density, dt, engine and its options) are the run's, checked by
rollpack.params.validate, with the probe's smallest disk in place of d_min for the stability limit.
"""
from __future__ import annotations

import io
import math
import os
import sys

import numpy as np

from .assembly import STUDY_D_MAX, STUDY_D_MIN
from .parameter import Param, ParameterError

MOTIONS = ("collision", "slide", "roll")
PARTNERS = ("disk", "wall")
#: the study's mean disk: radius (d_min + d_max)/4 [m]
MEAN_RADIUS = (STUDY_D_MIN + STUDY_D_MAX) / 4
#: steps of free approach before a collision's contact forms
APPROACH_STEPS = 10
#: run parameters the probe reads (the law, the time step, the engine and its options)
RUN_PARAMS = ("b", "mu", "kn", "ks", "areal_density", "dt", "engine", "threads", "neighbour_skin",
              "native_rotation", "verlet_dist")


def _positive(name):
    return lambda p: isinstance(p[name], (int, float)) and p[name] > 0


def _below_radius(p):
    smallest = p["r1"] if p["partner"] == "wall" else min(p["r1"], p["r2"])
    return p["overlap"] < smallest


PARAMETERS = (
    Param("motion", "collision", "", "collision (free, head on) | slide (there and back at a fixed overlap) | "
          "roll (disk 1 turned in place and back)", f"must be one of {', '.join(MOTIONS)}",
          lambda p: p["motion"] in MOTIONS),
    Param("partner", "disk", "", "what disk 1 meets: another disk (disk 2) or a wall",
          f"must be one of {', '.join(PARTNERS)}", lambda p: p["partner"] in PARTNERS),
    Param("r1", MEAN_RADIUS, "m", "radius of disk 1 (default: the study's mean disk, (d_min + d_max)/4)",
          "must be > 0", _positive("r1")),
    Param("r2", MEAN_RADIUS, "m", "radius of disk 2", "must be > 0", _positive("r2"), scope="partner=disk"),
    Param("v0", 1.0, "m/s", "approach speed of the collision (|v_rel,n| before it)", "must be > 0 and keep the "
          "largest overlap v0*sqrt(m_eff/kn) below a tenth of the smallest radius", _positive("v0"),
          scope="motion=collision"),
    Param("overlap", 1.0e-6, "m", "the fixed overlap of a slide or a roll", "must be > 0 and below the smallest "
          "radius", lambda p: _positive("overlap")(p) and _below_radius(p), scope="motion=slide, roll"),
    Param("slide", 5.0e-6, "m", "tangential displacement of the slide (there, then back)", "must be > 0",
          _positive("slide"), scope="motion=slide"),
    Param("theta", 1.0e-3, "rad", "angle disk 1 is turned by (there, then back)", "must lie in (0, pi)",
          lambda p: isinstance(p["theta"], (int, float)) and 0 < p["theta"] < math.pi, scope="motion=roll"),
    Param("steps", 2000, "-", "steps each way of a slide or a roll", "must be an integer >= 10",
          lambda p: isinstance(p["steps"], int) and p["steps"] >= 10, scope="motion=slide, roll"),
    Param("out", "runs/probe", "", "folder probe.csv, probe.json and probe.png are written to",
          "must be a folder name", lambda p: isinstance(p["out"], str) and bool(p["out"]), scope="operational"),
)
_DECLARED = {q.name: q for q in PARAMETERS}
#: who reads a parameter only some motions or partners read, from its scope ("motion=slide, roll"):
#: name -> (key, values)
_READERS = {q.name: (key, tuple(v.strip() for v in values.split(",")))
            for q in PARAMETERS if "=" in q.scope for key, values in [q.scope.split("=", 1)]}
#: the CSV's columns, SI units in their names
COLUMNS = ["time_s", "overlap_m", "slide_m", "theta_rad", "fn_N", "ft_N", "mr_Nm", "theta_r_rad",
           "elastic_energy_J", "dissipated_energy_J"]


def validate(given: dict) -> dict:
    """The probe's parameters (PARAMETERS merged over their defaults) and the run's it reads
    (RUN_PARAMS, through rollpack.params.validate), checked before anything runs; ParameterError
    names the first bad one. Returns them all in one dict."""
    from . import params as run_params
    unknown = sorted(k for k in given if k not in _DECLARED and k not in RUN_PARAMS)
    if unknown:
        raise ParameterError(f"unknown parameter(s) {', '.join(unknown)} for the probe; known: "
                             f"{', '.join(sorted(set(_DECLARED) | set(RUN_PARAMS)))}")
    p = {q.name: q.default for q in PARAMETERS}
    p.update({k: v for k, v in given.items() if k in _DECLARED})
    if isinstance(p["steps"], float) and p["steps"].is_integer():
        p["steps"] = int(p["steps"])
    for name in ("motion", "partner"):  # first: the other rules depend on them
        if not _DECLARED[name].check(p):
            raise ParameterError(f"parameter {name}={p[name]!r} {_DECLARED[name].rule}")
    for name, (key, values) in _READERS.items():
        if name in given and p[key] not in values:
            raise ParameterError(f"parameter {name}={given[name]!r} is not read by {key}={p[key]} (only by "
                                 f"{' and '.join(f'{key}={v}' for v in values)}); leave it out")
    for q in PARAMETERS:
        value = p[q.name]
        if q.unit not in ("", "-") and (isinstance(value, bool) or not isinstance(value, (int, float))
                                        or not math.isfinite(value)):
            raise ParameterError(f"parameter {q.name} must be a finite number [{q.unit}], got {value!r}")
        if not q.check(p):
            raise ParameterError(f"parameter {q.name}={value!r} {q.rule}")
    radii = (p["r1"],) if p["partner"] == "wall" else (p["r1"], p["r2"])
    run = {k: v for k, v in given.items() if k in RUN_PARAMS}
    # the stability limit is that of the probe's smallest disk, not of the study's
    run.update(d_min=2 * min(radii), d_max=2 * max(radii))
    checked = run_params.validate(run)
    if checked["engine"] == "standin":
        raise ParameterError("parameter engine=standin is a caricature with no contact law (its disks relax to a "
                             "target packing, ft = 0, theta_r = 0): there is nothing to probe; use engine=native "
                             "or engine=yade")
    p.update({k: checked[k] for k in RUN_PARAMS})
    if p["motion"] == "collision":
        from .model import disk_mass
        masses = [disk_mass(r, p["areal_density"]) for r in radii]
        m_eff = masses[0] if len(masses) == 1 else masses[0] * masses[1] / (masses[0] + masses[1])
        deepest, bound = p["v0"] * math.sqrt(m_eff / p["kn"]), 0.1 * min(radii)
        if deepest >= bound:
            # far beyond the small overlaps the linear law is meant for: the disks would nearly pass through
            raise ParameterError(f"parameter v0={p['v0']!r} makes the largest overlap v0*sqrt(m_eff/kn) = "
                                 f"{deepest:.3g} m, above a tenth of the smallest radius ({bound:.3g} m); use "
                                 f"v0 < {p['v0'] * bound / deepest:.3g}")
    return p


# ------------------------------------------------------------------ running


class _Recorder:
    """The probe's samples, one per step: the contact's values, the energies and the drive's work."""

    def __init__(self, model, driven: bool):
        self.model, self.driven = model, driven
        self.rows = []
        self.work = 0.0  # the drive's work so far [J]
        self._last = None  # the last sample's forces: (body forces, torques less the rolling moment, M_r, theta_r)

    def sample(self, s, partner_id, before, slide=0.0, theta=0.0, geometric=0.0):
        """One step's sample from snapshot `s` and `before`, the snapshot at the step's start (the
        positions its forces were evaluated at, the time the row is given)."""
        c = s.contacts
        hit = [k for k in range(len(c["id1"])) if {int(c["id1"][k]), int(c["id2"][k])} == {0, partner_id}]
        if hit:
            k = hit[0]
            overlap, fn, ft, mr, theta_r, kr = (float(c[key][k]) for key in
                                                ("overlap", "fn", "ft", "mr", "theta_r", "kr"))
            elastic = self.model.elastic_energy(overlap, ft, kr, theta_r)
        else:
            overlap, fn, ft, mr, theta_r, kr, elastic = geometric, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        b, b0 = s.bodies, before.bodies
        kinetic = 0.0
        if self.driven:
            # the rolling moment is booked on theta_r, the contact's own measure of the relative rotation,
            # the rest of each torque (the tangential force's lever) on the disk's own turn
            rolling = np.zeros(len(b["x"]))
            if hit and c["kind"][k] == "particle":
                rolling[int(c["id1"][k])] += mr
                rolling[int(c["id2"][k])] -= mr
            forces = (np.column_stack([b["fx"], b["fy"]]), np.asarray(b["torque"], float) - rolling, mr, theta_r)
            if self._last is not None:
                f0, t0, m0, r0 = self._last
                f1, t1, m1, r1 = forces
                # a step's forces already count that step's motion (the incremental spring takes the
                # velocity the drive set), so they are paired with the step's own displacement
                dx = np.column_stack([b["x"], b["y"]]) - np.column_stack([b0["x"], b0["y"]])
                da = np.remainder(np.asarray(b["angle"]) - np.asarray(b0["angle"]) + math.pi, 2 * math.pi) - math.pi
                self.work -= float(np.sum(0.5 * (f0 + f1) * dx) + np.sum(0.5 * (t0 + t1) * da)
                                   + 0.5 * (m0 + m1) * (r1 - r0))
            self._last = forces
        else:
            # velocities at the force's time: the mean of the leapfrog's half steps either side
            vx, vy, om = ((np.asarray(b0[key]) + np.asarray(b[key])) / 2 for key in ("vx", "vy", "omega"))
            kinetic = float(np.sum(0.5 * b["mass"] * (vx ** 2 + vy ** 2) + 0.5 * b["inertia"] * om ** 2))
        self.rows.append(dict(time_s=before.time, overlap_m=overlap, slide_m=slide, theta_rad=theta, fn_N=fn,
                              ft_N=ft, mr_Nm=mr, theta_r_rad=theta_r, elastic_energy_J=elastic, _kinetic=kinetic,
                              _work=self.work, _contact=bool(hit)))

    def frame(self):
        import pandas as pd
        df = pd.DataFrame(self.rows)
        e0, k0 = df["elastic_energy_J"].iloc[0], df["_kinetic"].iloc[0]
        df["dissipated_energy_J"] = df["_work"] - (df["elastic_energy_J"] - e0) - (df["_kinetic"] - k0)
        return df


def _build(p):
    from . import engines
    from .model import ContactModel, Dynamics
    model = ContactModel.study(b=p["b"], mu=p["mu"], kn=p["kn"], ks=p["ks"], areal_density=p["areal_density"])
    dynamics = Dynamics(dt=p["dt"], gravity=0.0, damping=0.0, damp_gravity=False)
    return model, engines.create(p["engine"], model, dynamics, **engines.engine_options(p["engine"], p))


def run_collision(p):
    from .model import disk_mass
    model, e = _build(p)
    r1, dt, v0 = p["r1"], p["dt"], p["v0"]
    gap = v0 * APPROACH_STEPS * dt
    m1 = disk_mass(r1, p["areal_density"])
    if p["partner"] == "disk":
        r2 = p["r2"]
        m2 = disk_mass(r2, p["areal_density"])
        e.add_disks([0.0, r1 + r2 + gap], [0.0, 0.0], [r1, r2])
        e.set_disk(0, vx=v0 * m2 / (m1 + m2))
        e.set_disk(1, vx=-v0 * m1 / (m1 + m2))
        partner, m_eff = 1, m1 * m2 / (m1 + m2)
    else:
        e.add_disks([r1 + gap], [0.0], [r1])
        e.set_disk(0, vx=-v0)
        e.add_wall("left", 0.0)
        partner, m_eff = e.walls["left"], m1
    e.start()

    def gap_of(s):  # the geometric overlap [m] (negative: a gap) at the snapshot's positions
        x, y = s.bodies["x"], s.bodies["y"]
        if p["partner"] == "disk":
            return r1 + p["r2"] - math.hypot(x[1] - x[0], y[1] - y[0])
        return r1 - x[0]

    def v_rel(s):
        vx = s.bodies["vx"]
        return float(vx[1] - vx[0]) if p["partner"] == "disk" else float(vx[0])

    rec = _Recorder(model, driven=False)
    half_period = math.pi * math.sqrt(m_eff / p["kn"])
    limit = 2 * APPROACH_STEPS + int(20 * half_period / dt) + 1000
    before = e.snapshot()
    v_before = v_rel(before)
    overlaps, seen, after = [gap_of(before)], False, 0
    while after < APPROACH_STEPS:
        if e.iter > limit:
            raise RuntimeError(f"the contact has not ended after {e.iter} steps ({limit} expected at most)")
        e.run(1)
        s = e.snapshot()
        rec.sample(s, partner, before, geometric=overlaps[-1])
        seen = seen or rec.rows[-1]["_contact"]
        if seen and not rec.rows[-1]["_contact"] and gap_of(s) < 0:
            after += 1
        overlaps.append(gap_of(s))
        before = s
    v_after = v_rel(before)
    df = rec.frame()
    ov = np.asarray(overlaps[:-1])  # at each sample's time (the start of its step)
    t = df["time_s"].to_numpy()
    inside = np.flatnonzero(ov > 0)
    i, j = inside[0], inside[-1]
    t_in = t[i - 1] + dt * (-ov[i - 1]) / (ov[i] - ov[i - 1])
    t_out = t[j] + dt * ov[j] / (ov[j] - ov[j + 1])
    measures = dict(restitution_measured=abs(v_after) / abs(v_before), restitution_expected=1.0,
                    v_rel_before_m_per_s=v_before, v_rel_after_m_per_s=v_after,
                    contact_duration_s=t_out - t_in, contact_duration_expected_s=half_period,
                    contact_steps=int(np.count_nonzero(df["_contact"])), m_eff_kg=m_eff,
                    largest_overlap_m=float(np.max(ov)), largest_fn_N=float(df["fn_N"].max()),
                    dissipated_energy_J=float(df["dissipated_energy_J"].iloc[-1]),
                    kinetic_energy_before_J=float(df["_kinetic"].iloc[0]))
    return e, df, measures


def _prescribed(p, motion):
    """Slide or roll: both bodies fixed, the velocities of each step set so that the motion is the one
    prescribed; one sample per step."""
    model, e = _build(p)
    r1, dt, n, delta = p["r1"], p["dt"], p["steps"], p["overlap"]
    disk = p["partner"] == "disk"
    if disk:
        radius = r1 + p["r2"] - delta  # the centres' distance
        e.add_disks([0.0, 0.0], [0.0, radius], [r1, p["r2"]])
        partner = 1
    else:
        e.add_disks([0.0], [r1 - delta], [r1])
        e.add_wall("bottom", 0.0)
        partner = e.walls["bottom"]
    for i in range(2 if disk else 1):
        e.fix_disk(i)
    e.start()
    amplitude = p["slide"] if motion == "slide" else p["theta"]
    path = np.concatenate([np.linspace(0.0, amplitude, n + 1), np.linspace(amplitude, 0.0, n + 1)[1:]])
    rec = _Recorder(model, driven=True)
    # one step at rest first: the contact forms at the imposed overlap, with F_t = 0 and theta_r = 0
    before = e.snapshot()
    e.run(1)
    s = e.snapshot()
    rec.sample(s, partner, before)
    angle0 = float(s.bodies["angle"][0])
    before = s
    for k in range(len(path) - 1):
        if motion == "slide" and disk:
            # along the chord between two points of the circle: the overlap is the same at every step's end
            (x0, y0), (x1, y1) = ((radius * math.sin(u / radius), radius * math.cos(u / radius))
                                  for u in (path[k], path[k + 1]))
            e.set_disk(1, vx=(x1 - x0) / dt, vy=(y1 - y0) / dt)
        elif motion == "slide":
            e.set_disk(0, vx=(path[k + 1] - path[k]) / dt)
        else:
            e.set_disk(0, omega=(path[k + 1] - path[k]) / dt)
        e.run(1)
        s = e.snapshot()
        # the step's tangential spring has taken the step's displacement already; theta_r is measured
        # from the angles at the step's start
        slide = path[k + 1] if motion == "slide" else 0.0
        theta = float(before.bodies["angle"][0]) - angle0 if motion == "roll" else 0.0
        rec.sample(s, partner, before, slide=slide, theta=theta)
        before = s
    # and one at rest at the end: the state back at the start, theta_r included
    e.set_disk(1 if motion == "slide" and disk else 0, vx=0.0, vy=0.0, omega=0.0)
    e.run(1)
    s = e.snapshot()
    theta = float(before.bodies["angle"][0]) - angle0 if motion == "roll" else 0.0
    rec.sample(s, partner, before, slide=0.0, theta=theta)
    return model, e, rec.frame()


def _slope(x, y):
    """Least-squares slope of y against x (NaN with fewer than 3 points)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3 or np.ptp(x) == 0:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


def run_slide(p):
    model, e, df = _prescribed(p, "slide")
    n = p["steps"]
    disk = p["partner"] == "disk"
    mu = model.tangential.mu if disk else 0.0  # wall contacts are frictionless
    fn = float(df["fn_N"].iloc[0])
    cap = mu * fn
    ft, s = df["ft_N"].to_numpy(), df["slide_m"].to_numpy()
    # loading: from the start until the cap is near; unloading: from the reversal until it is near again
    turn = n + 1  # the sample at the far end (sample 0 is the contact at rest)
    near = np.abs(ft) >= 0.95 * cap if cap > 0 else np.zeros(len(ft), bool)
    capped = np.flatnonzero(near[:turn + 1])
    load = np.arange(0, capped[0] if len(capped) else turn + 1)
    opposite = np.flatnonzero(near[turn + 1:] & (np.sign(ft[turn + 1:]) != np.sign(ft[turn])))
    unload = np.arange(turn, turn + 1 + (opposite[0] if len(opposite) else len(ft) - turn - 1))
    # the engine's relative velocity scales the centres' by the ratcheting factor alpha (docs/manual/engines/
    # yade-step.md), so per displacement of the centres the spring's slope is ks*alpha
    alpha = (p["r1"] + p["r2"]) / (p["r1"] + p["r2"] - p["overlap"]) if disk else 1.0
    s_c = cap / (model.tangential.ks * alpha)
    a = p["slide"]
    if cap == 0:
        expected = 0.0
    elif a <= s_c:
        expected = 0.0
    elif a <= 2 * s_c:
        expected = cap * (a - s_c)
    else:
        expected = cap * (2 * a - 3 * s_c)
    measures = dict(largest_abs_ft_N=float(np.max(np.abs(ft))), coulomb_cap_N=cap, fn_N=fn,
                    friction="mu*F_n" if disk else "none: wall contacts are frictionless",
                    tangential_stiffness_loading_N_per_m=_slope(s[load], ft[load]),
                    tangential_stiffness_unloading_N_per_m=_slope(s[unload], ft[unload]),
                    tangential_stiffness_expected_N_per_m=model.tangential.ks * alpha if disk else 0.0,
                    ratcheting_factor=alpha, slide_at_cap_m=s_c,
                    dissipated_energy_J=float(df["dissipated_energy_J"].iloc[-1]),
                    friction_work_expected_J=expected, final_ft_N=float(ft[-1]),
                    overlap_range_m=[float(df["overlap_m"].min()), float(df["overlap_m"].max())])
    return e, df, measures


def run_roll(p):
    model, e, df = _prescribed(p, "roll")
    disk = p["partner"] == "disk"
    kr = model.kr(p["r1"], p["r2"]) if disk else 0.0
    mr, tr = df["mr_Nm"].to_numpy(), df["theta_r_rad"].to_numpy()
    slope = _slope(tr, mr)
    measures = dict(largest_abs_mr_Nm=float(np.max(np.abs(mr))),
                    rolling_stiffness_measured_Nm_per_rad=-slope if math.isfinite(slope) else None,
                    rolling_stiffness_expected_Nm_per_rad=kr,
                    rolling_stiffness_rule="kn*(b*d_min)**2, d_min = 2*min(r1, r2)" if disk
                    else "none: wall contacts carry no moment",
                    rolling_cap_Nm=None, final_theta_r_rad=float(tr[-1]), final_mr_Nm=float(mr[-1]),
                    largest_abs_ft_N=float(np.max(np.abs(df["ft_N"]))),
                    coulomb_cap_N=(model.tangential.mu if disk else 0.0) * float(df["fn_N"].iloc[0]),
                    dissipated_energy_J=float(df["dissipated_energy_J"].iloc[-1]))
    return e, df, measures


RUNNERS = {"collision": run_collision, "slide": run_slide, "roll": run_roll}


# ------------------------------------------------------------------ writing


def figure(df, p) -> bytes:
    """probe.png: the loading loop (force or moment against displacement or angle), the same against
    time, and the energies against time."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    motion = p["motion"]
    x, y, xl, yl = {"collision": ("overlap_m", "fn_N", "overlap [m]", "F_n [N]"),
                    "slide": ("slide_m", "ft_N", "tangential displacement [m]", "F_t [N]"),
                    "roll": ("theta_r_rad", "mr_Nm", "theta_r [rad]", "M_r [N*m]")}[motion]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    ax[0].plot(df[x], df[y], ".-", ms=2, lw=0.8)
    ax[0].set(xlabel=xl, ylabel=yl, title=f"{motion}, partner={p['partner']}: loading loop")
    ax[1].plot(df["time_s"], df[y], lw=0.8)
    ax[1].set(xlabel="time [s]", ylabel=yl, title="against time")
    if motion == "roll":  # the tangential spring the turn drags along, on its own scale
        twin = ax[1].twinx()
        twin.plot(df["time_s"], df["ft_N"], lw=0.8, color="C1")
        twin.set_ylabel("F_t [N]", color="C1")
    ax[2].plot(df["time_s"], df["elastic_energy_J"], lw=0.8, label="elastic")
    ax[2].plot(df["time_s"], df["dissipated_energy_J"], lw=0.8, label="dissipated")
    ax[2].set(xlabel="time [s]", ylabel="energy [J]", title="energies")
    ax[2].legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def run(p: dict) -> dict:
    """Run the probe of validated parameters `p` and write probe.csv, probe.png and then probe.json
    (last: its presence says the others are complete) into p['out']; returns probe.json's content."""
    from .export import atomic_write_bytes, write_csv, write_json
    from .runfolder import provenance
    e, df, measures = RUNNERS[p["motion"]](p)
    out = p["out"]
    write_csv(os.path.join(out, "probe.csv"), df[COLUMNS])
    atomic_write_bytes(os.path.join(out, "probe.png"), figure(df, p))
    report = dict(parameters=p, motion=p["motion"], partner=p["partner"], measures=measures,
                  provenance=provenance(e), samples=len(df),
                  columns=dict(zip(COLUMNS, ["time of the state the contact's values belong to (a step's start)",
                                             "the contact's overlap (before and after a collision: minus the gap)",
                                             "tangential displacement imposed (slide)", "angle disk 1 is turned (roll)",
                                             "normal force on disk 2 (on the disk at a wall)",
                                             "tangential force on disk 2 along t = (-n_y, n_x)",
                                             "rolling moment on disk 1", "relative rotation since contact",
                                             "1/2*kn*overlap**2 + 1/2*F_t**2/ks + 1/2*kr*theta_r**2",
                                             "work put in - (elastic - elastic at the first sample) - kinetic "
                                             "energy change"])),
                  energy_booking=("collision: no drive, work 0, kinetic energy of the disks (velocities at the "
                                  "force's time); slide, roll: the drive keeps the speed, kinetic energy change "
                                  "booked 0, work = -integral of the contact's F.dx + M*dtheta on the disks "
                                  "(trapezoids between steps); a sticking tangential spring stores the ratcheting factor "
                                  "(r1 + r2)/(r1 + r2 - overlap) times the drive's work, so dissipated dips by "
                                  "(factor - 1)*F_t**2/(2*ks) while it loads"))
    write_json(os.path.join(out, "probe.json"), report)
    return report


def main(argv: list[str]) -> int:
    """scripts/probe.py: 0 done, 2 bad input or no engine (nothing written), 1 failure."""
    from .params import check_output_folder, parse_words
    try:
        p = validate(parse_words(argv))
        from .engines import EngineUnavailable, check_available
        try:
            check_available(p["engine"])
        except EngineUnavailable as e:
            raise ParameterError(str(e)) from None
        p["out"] = check_output_folder(p["out"])
    except ParameterError as e:
        print(f"probe: error: {e}", file=sys.stderr, flush=True)
        return 2
    report = run(p)
    m = report["measures"]
    print(f"probe: {p['motion']} partner={p['partner']} engine={p['engine']} -> {p['out']}")
    for k in sorted(m):
        print(f"  {k} = {m[k]}")
    return 0
