#!/usr/bin/python3
"""LAMMPS as the oracle for what its granular law shares with rollpack's, on the contact probe's motions
(rollpack.probe, scripts/probe.py); the numbers behind docs/manual/engines/validation.md's section
"LAMMPS as the oracle for the contact law".

    /usr/bin/python3 bench/lammps_probe.py --motion collision|slide|roll [--partner disk|wall] [key=value ...] --out DIR

From the probe's own parameters and starting state it writes a LAMMPS input (dimension 2, atom_style
sphere, masses areal_density*pi*r**2 through density/disc, fix nve/sphere disc so I = m*r**2/2), with
the coefficients that make LAMMPS's law ours for this pair: hooke kn undamped; linear_history kt = ks
undamped with the same mu; rolling sds with k_roll = kr/R_eff**2 (LAMMPS's rolling displacement is
R_eff times the relative rotation and its moment is R_eff times its rolling force, so its moment is
k_roll*R_eff**2*theta_r), no damping, mu_roll 1e30 (no cap); twisting none. A wall is fix wall/gran
with hooke kn and a frictionless tangential model. It runs `lmp -in` in a temporary folder, parses the
per-step dump into probe.csv's columns and compares step for step with the probe on the native
engine; DIR gets lammps.csv, probe.csv and lammps_vs_probe.md.

What differs, by design of either code, and is measured rather than hidden:
* the integrator: LAMMPS's velocity Verlet and the engines' leapfrog give the same positions from the
  same start when the first force is zero (a collision starts apart), so a collision is compared force
  for force as well as by restitution and duration;
* YADE's ratcheting factor alpha = (r1 + r2)/(r1 + r2 - overlap) on the centres' relative velocity,
  which LAMMPS does not have: in a slide rollpack's tangential spring loads alpha times faster;
* the tangential spring's rotation with the normal: first order in YADE (and rollpack), a rotation
  that keeps the magnitude in LAMMPS;
* the step a slide's force is given at: LAMMPS evaluates at the positions the step ends at, the probe
  at the step's start, with the same spring increment: the probe's sample j is LAMMPS's step j + 1;
* the rolling displacement: rollpack's theta_r is the relative rotation of the orientations at the
  step's start, LAMMPS's rolling spring is incremental and holds the step's turn already: the same
  moment, one step apart (sample j is LAMMPS's step j).
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)

import numpy as np  # noqa: E402

from rollpack import probe  # noqa: E402
from rollpack.export import atomic_write_text, write_csv  # noqa: E402
from rollpack.model import disk_mass, rolling_stiffness  # noqa: E402
from rollpack.params import parse_words  # noqa: E402

os.environ.setdefault("OMP_NUM_THREADS", "1")
LMP = "lmp"
COLUMNS = ["time_s", "overlap_m", "fn_N", "ft_N", "mr_Nm", "theta_r_rad"]
QUANTITIES = COLUMNS[1:]
#: no rolling cap: LAMMPS needs a number, any moment of the probe is far below mu_roll*F_n with this
NO_CAP = 1.0e30


def available() -> bool:
    return shutil.which(LMP) is not None


def _fmt(x: float) -> str:
    return repr(float(x))


def _path_expr(step: str, n: int, amplitude: float) -> str:
    """The probe's there-and-back path at LAMMPS step `step` (an expression): the probe's sample j is
    LAMMPS's step j + 1 (step 0 is LAMMPS's setup, which does not update the springs), and a sample's
    spring holds the path's next point, so step m holds path[clamp(m - 1, 0, 2n)]."""
    m = f"(({step})-1)"
    c = f"({m}*({m}>=0)*({m}<={2 * n})+{2 * n}*({m}>{2 * n}))"  # LAMMPS's min/max are reductions
    return f"({_fmt(amplitude)}*({n}-abs({n}-{c}))/{n})"


def lammps_input(p: dict) -> str:
    """The LAMMPS input of the probe of validated parameters `p` (dump: dump.txt, every step)."""
    r1, dt, rho = p["r1"], p["dt"], p["areal_density"]
    disk = p["partner"] == "disk"
    r2 = p["r2"] if disk else r1
    motion = p["motion"]
    span = 20 * (r1 + r2) + (p["slide"] if motion == "slide" else 0.0)
    lines = ["units si", "dimension 2", "boundary f f p", "atom_style sphere", "comm_modify vel yes",
             f"region box block {_fmt(-span)} {_fmt(span)} {_fmt(-span)} {_fmt(span)} "
             f"{_fmt(-r1)} {_fmt(r1)}", "create_box 1 box"]
    if motion == "collision":
        gap = p["v0"] * probe.APPROACH_STEPS * dt
        if disk:
            m1, m2 = disk_mass(r1, rho), disk_mass(r2, rho)
            pos = [(0.0, 0.0), (r1 + r2 + gap, 0.0)]
            vel = [p["v0"] * m2 / (m1 + m2), -p["v0"] * m1 / (m1 + m2)]
        else:
            pos, vel = [(r1 + gap, 0.0)], [-p["v0"]]
    else:
        delta = p["overlap"]
        pos = [(0.0, 0.0), (0.0, r1 + r2 - delta)] if disk else [(0.0, r1 - delta)]
        vel = [0.0] * len(pos)
    radii = [r1, r2][:len(pos)]
    for i, ((x, y), r) in enumerate(zip(pos, radii), start=1):
        lines += [f"create_atoms 1 single {_fmt(x)} {_fmt(y)} 0", f"set atom {i} diameter {_fmt(2 * r)}"]
    lines.append(f"set atom * density/disc {_fmt(rho)}")
    kr = rolling_stiffness(p["kn"], p["b"], r1, r2) if disk else 0.0
    r_eff = r1 * r2 / (r1 + r2)
    lines += ["pair_style granular",
              f"pair_coeff * * hooke {_fmt(p['kn'])} 0 tangential linear_history {_fmt(p['ks'])} 0 "
              f"{_fmt(p['mu'])} rolling sds {_fmt(kr / r_eff ** 2)} 0 {_fmt(NO_CAP)} twisting none "
              "damping velocity",
              f"neighbor {_fmt(0.5 * min(radii))} bin", "neigh_modify every 1 delay 0 check yes",
              f"timestep {_fmt(dt)}"]
    if not disk:  # the probe's walls: frictionless, no moment
        plane = "xplane 0 NULL" if motion == "collision" else "yplane 0 NULL"
        lines.append(f"fix wall all wall/gran granular hooke {_fmt(p['kn'])} 0 tangential linear_nohistory 0 0 "
                     f"{plane}")
    lines += ["dump d all custom 1 dump.txt id x y vx vy fx fy tqz omegaz",
              "dump_modify d format float %.17g sort id"]
    for i, v in enumerate(vel, start=1):
        lines.append(f"set atom {i} vx {_fmt(v)}")
    if motion == "collision":
        masses = [disk_mass(r, rho) for r in radii]
        m_eff = masses[0] * masses[1] / sum(masses) if disk else masses[0]
        # the approach, the contact, and as many steps again after it as the probe samples
        steps = 4 * probe.APPROACH_STEPS + int(math.ceil(math.pi * math.sqrt(m_eff / p["kn"]) / dt))
        lines += ["fix nve all nve/sphere disc", f"run {steps}"]
        return "\n".join(lines) + "\n"
    n = p["steps"]
    if motion == "roll":
        # no integrator: only omega enters LAMMPS's springs, and disk 1 turns in place
        w = p["theta"] / (n * dt)
        lines += ["run 1", f"set atom 1 omega 0 0 {_fmt(w)}", f"run {n}", f"set atom 1 omega 0 0 {_fmt(-w)}",
                  f"run {n}", "set atom 1 omega 0 0 0", "run 1"]
        return "\n".join(lines) + "\n"
    # slide: the probe's chords, step by step, through fix move's prescribed displacement and velocity
    u, u0 = _path_expr("step", n, p["slide"]), _path_expr("step-1", n, p["slide"])
    if disk:
        radius = r1 + r2 - p["overlap"]
        R = _fmt(radius)
        x, y = f"({R}*sin({u}/{R}))", f"({R}*cos({u}/{R})-{R})"
        x0, y0 = f"({R}*sin({u0}/{R}))", f"({R}*cos({u0}/{R})-{R})"
        lines += [f"variable dx equal {x}", f"variable dy equal {y}",
                  f"variable vx equal ({x}-{x0})/{_fmt(dt)}", f"variable vy equal ({y}-{y0})/{_fmt(dt)}",
                  "group mover id 2"]
    else:
        lines += [f"variable dx equal {u}", "variable dy equal 0", f"variable vx equal ({u}-{u0})/{_fmt(dt)}",
                  "variable vy equal 0", "group mover id 1"]
    lines += ["fix mv mover move variable v_dx v_dy NULL v_vx v_vy NULL", f"run {2 * n + 2}"]
    return "\n".join(lines) + "\n"


def read_dump(path: str) -> dict:
    """{step: array (atoms x [id x y vx vy fx fy tqz omegaz])}, the first record of a step kept (a later
    run's setup writes the step again, from the same state)."""
    out, lines = {}, open(path).read().split("\n")
    i = 0
    while i < len(lines):
        if lines[i].startswith("ITEM: TIMESTEP"):
            step, count = int(lines[i + 1]), int(lines[i + 3])
            rows = np.array([[float(v) for v in lines[i + 9 + k].split()] for k in range(count)])
            out.setdefault(step, rows[np.argsort(rows[:, 0])])
            i += 9 + count
        else:
            i += 1
    return out


def run_lammps(p: dict, keep: str | None = None):
    """LAMMPS on the probe `p`: a DataFrame of probe.csv's columns (COLUMNS) and velocities, one row per
    step (its time the time of the positions the forces were evaluated at)."""
    import pandas as pd
    text = lammps_input(p)
    with tempfile.TemporaryDirectory(prefix="lammps_probe_") as tmp:
        with open(os.path.join(tmp, "in.probe"), "w") as f:
            f.write(text)
        r = subprocess.run([LMP, "-in", "in.probe", "-log", "log.lammps", "-screen", "none"], cwd=tmp,
                           capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            log = open(os.path.join(tmp, "log.lammps")).read()[-2000:] if os.path.exists(
                os.path.join(tmp, "log.lammps")) else ""
            raise RuntimeError(f"lmp failed ({r.returncode}): {r.stderr[-2000:]}{log}")
        if keep:
            os.makedirs(keep, exist_ok=True)
            shutil.copy(os.path.join(tmp, "in.probe"), os.path.join(keep, "in.probe"))
        frames = read_dump(os.path.join(tmp, "dump.txt"))
    r1, dt, disk = p["r1"], p["dt"], p["partner"] == "disk"
    r2 = p["r2"] if disk else r1
    kr = rolling_stiffness(p["kn"], p["b"], r1, r2) if disk else 0.0
    rows = []
    for step in sorted(frames):
        a = frames[step]
        if disk:
            d = a[1, 1:3] - a[0, 1:3]
            L = math.hypot(*d)
            n = d / L
            overlap = r1 + r2 - L
            f2 = a[1, 5:7]
            # the tangential force's lever on disk 1 is the contact point's, r1 - overlap/2: the rest of
            # its torque is the rolling moment
            arm = r1 - 0.5 * overlap
            f1 = a[0, 5:7]
            mr = a[0, 7] - arm * (n[0] * f1[1] - n[1] * f1[0]) if overlap > 0 else 0.0
            v_rel = a[1, 3] - a[0, 3]
        else:
            if p["motion"] == "collision":
                overlap, n = r1 - a[0, 1], np.array([1.0, 0.0])
            else:
                overlap, n = r1 - a[0, 2], np.array([0.0, 1.0])
            f2, mr, v_rel = a[0, 5:7], 0.0, a[0, 3]
        t = np.array([-n[1], n[0]])
        touching = overlap > 0
        rows.append(dict(time_s=step * dt, overlap_m=overlap, fn_N=float(f2 @ n) if touching else 0.0,
                         ft_N=float(f2 @ t) if touching else 0.0, mr_Nm=float(mr),
                         theta_r_rad=float(-mr / kr) if kr else 0.0, v_rel=float(v_rel)))
    return pd.DataFrame(rows), text


def run_probe(p: dict):
    """The probe on its engine: (DataFrame of probe.csv's columns, its measures)."""
    e, df, measures = probe.RUNNERS[p["motion"]](p)
    return df, measures


def collision_measures(df, p) -> dict:
    """Restitution and duration of a LAMMPS collision, measured as the probe measures its own."""
    dt = p["dt"]
    ov, t = df["overlap_m"].to_numpy(), df["time_s"].to_numpy()
    inside = np.flatnonzero(ov > 0)
    i, j = inside[0], inside[-1]
    t_in = t[i - 1] + dt * (-ov[i - 1]) / (ov[i] - ov[i - 1])
    t_out = t[j] + dt * ov[j] / (ov[j] - ov[j + 1])
    v = df["v_rel"].to_numpy()
    return dict(restitution_measured=abs(v[-1]) / abs(v[0]), contact_duration_s=t_out - t_in,
                contact_steps=int(len(inside)), largest_overlap_m=float(ov.max()), largest_fn_N=float(df["fn_N"].max()))


def _rel(a, b, scale):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) / scale if scale > 0 else 0.0


def compare(p: dict, keep: str | None = None):
    """(comparison, the probe's frame, LAMMPS's frame): the probe (p['engine']) against LAMMPS, each
    sample against the LAMMPS step that holds the same state: the largest difference per quantity,
    absolute and relative to the quantity's largest magnitude, and the motion's named differences
    measured."""
    pr, measures = run_probe(p)
    lm, text = run_lammps(p, keep)
    # Which LAMMPS step a probe sample j is: in a collision both start from the same state at time 0 and
    # the positions coincide step for step, so step j. In a prescribed motion the probe's spring
    # increments take the step's own velocity, as LAMMPS's do, but LAMMPS has evaluated them at the
    # step's end: step j + 1; rollpack's rolling moment though is of the relative rotation at the step's
    # start (the orientations, total form), LAMMPS's rolling spring is incremental and has the step's
    # omega*dt already: its moment is step j's.
    lag = {key: 0 for key in QUANTITIES}
    if p["motion"] != "collision":
        lag.update(overlap_m=1, fn_N=1, ft_N=1)
    n = min(len(pr), len(lm) - max(lag.values()))
    rows_p = pr.iloc[:n]
    diffs = {}
    for key in QUANTITIES:
        a, b = rows_p[key].to_numpy(), lm[key].to_numpy()[lag[key]:lag[key] + n]
        scale = float(max(np.max(np.abs(a)), np.max(np.abs(b))))
        if key in ("mr_Nm", "theta_r_rad") and scale < 1e-14 * p["kn"] * p["r1"] ** 2:
            scale = 0.0  # no moment in either: what is there is the rounding of the lever's torque
        diffs[key] = dict(largest_abs=float(np.max(np.abs(a - b))), scale=scale, largest_rel=_rel(a, b, scale),
                          lammps_step_of_sample=f"j + {lag[key]}")
    out = dict(motion=p["motion"], partner=p["partner"], rows=n, differences=diffs, probe_measures=measures,
               lammps_input=text)
    if p["motion"] == "collision":
        lmm = collision_measures(lm, p)
        out["lammps_measures"] = lmm
        out["restitution"] = dict(probe=measures["restitution_measured"], lammps=lmm["restitution_measured"])
        out["duration_s"] = dict(probe=measures["contact_duration_s"], lammps=lmm["contact_duration_s"],
                                 expected=measures["contact_duration_expected_s"], dt=p["dt"])
    if p["motion"] == "slide" and p["partner"] == "disk":
        # while both stick, F_t grows by ks*alpha (rollpack) and ks (LAMMPS) per displacement of the centres
        cap = p["mu"] * p["kn"] * p["overlap"]
        a, b = rows_p["ft_N"].to_numpy(), lm["ft_N"].to_numpy()[lag["ft_N"]:lag["ft_N"] + n]
        stick = (np.abs(a) < 0.9 * cap) & (np.abs(b) < 0.9 * cap) & (np.abs(b) > 1e-3 * cap)
        stick[p["steps"] + 1:] = False  # the loading branch
        ratio = a[stick] / b[stick]
        alpha = (p["r1"] + p["r2"]) / (p["r1"] + p["r2"] - p["overlap"])
        out["ratcheting"] = dict(alpha=alpha, ratio_min=float(ratio.min()), ratio_max=float(ratio.max()),
                                 largest_dev_from_alpha=float(np.max(np.abs(ratio / alpha - 1))),
                                 # where the probe's unloading reaches -cap, LAMMPS's is short of it by this
                                 largest_ft_difference_expected_N=2 * cap * (alpha - 1) / alpha,
                                 largest_abs_ft_probe_over_cap=float(np.max(np.abs(a))) / cap,
                                 largest_abs_ft_lammps_over_cap=float(np.max(np.abs(b))) / cap)
    return out, pr, lm


def report(c: dict) -> str:
    lines = [f"# LAMMPS against the probe: motion={c['motion']}, partner={c['partner']}", "",
             f"{c['rows']} samples of the probe, each against the LAMMPS step named (SI units; the relative "
             "difference is to the quantity's largest magnitude).", "",
             "| quantity | largest abs(probe - LAMMPS) | largest magnitude | relative | LAMMPS step of sample j |",
             "|---|---|---|---|---|"]
    for k, d in c["differences"].items():
        lines.append(f"| {k} | {d['largest_abs']:.3e} | {d['scale']:.3e} | {d['largest_rel']:.3e} | "
                     f"{d['lammps_step_of_sample']} |")
    lines.append("")
    for key in ("restitution", "duration_s", "ratcheting"):
        if key in c:
            lines.append(f"* {key}: " + ", ".join(f"{k} = {v:.12g}" if isinstance(v, float) else f"{k} = {v}"
                                                   for k, v in c[key].items()))
    lines += ["", "## LAMMPS input", "", "```", c["lammps_input"].rstrip(), "```", ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--motion", choices=probe.MOTIONS, required=True)
    ap.add_argument("--partner", choices=probe.PARTNERS, default="disk")
    ap.add_argument("--out", required=True, help="folder for lammps_vs_probe.md, lammps.csv, probe.csv, in.probe")
    ap.add_argument("words", nargs="*", help="the probe's parameters, key=value (rollpack.probe)")
    a = ap.parse_args(argv)
    if not available():
        print("lammps_probe: error: lmp (LAMMPS) is not on PATH (apt-get install lammps)", file=sys.stderr)
        return 2
    given = parse_words(a.words)
    given.update(motion=a.motion, partner=a.partner)
    p = probe.validate(given)
    c, pr, lm = compare(p, keep=a.out)
    write_csv(os.path.join(a.out, "probe.csv"), pr[probe.COLUMNS])
    write_csv(os.path.join(a.out, "lammps.csv"), lm)
    atomic_write_text(os.path.join(a.out, "lammps_vs_probe.md"), report(c))
    print(report(c).split("## LAMMPS input")[0])
    return 0


if __name__ == "__main__":
    sys.exit(main())
