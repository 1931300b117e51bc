"""The energy budget of a packing run, phase by phase: where its kinetic energy comes from.

    /usr/bin/python3 scripts/energy_budget.py b=0 mu=0 n=500 seed=7 dt=1e-6 out=runs/budget [--samples-only]

Runs the packing protocol itself (rollpack.protocol: the same phases, steady tests and
exports, any engine) with its engine wrapped so that every step is taken on its own, and
books, step by step from the engine's own states, the work of every force on the disks:

* the leapfrog's kinetic energy change is exactly the sum of the forces' works when a
  force's work over step n is F_n . (v_{n-1/2} + v_{n+1/2})/2 * dt (and likewise for
  torques), the velocities being the half-step ones the engine stores, so
  ``kinetic - kinetic_0 = contact_work + gravity_work + damping_work`` holds to roundoff
  (its residual, ``bookkeeping_error``, checks the books);
* ``damping_work`` is local damping's: m*(dv/dt - F/m - g) per component, the part of the
  velocity change that neither the contacts nor gravity explain;
* ``contact_loss = -(contact_work + elastic - elastic_0) + wall_work``: what the contacts take out
  of the disks beyond what their springs store, less the work the walls' motion puts in
  (``wall_work``, -F_wall . dx_wall). Friction makes it positive; with mu = 0 and b = 0 it is
  only the integrator's error, so a contact law or integrator that pumped energy would show
  here as a negative, growing loss;
* ``total = kinetic + elastic + potential`` (potential m*g*y) can only fall unless the walls'
  work feeds it.

At every history sample it also splits the kinetic energy among kinds of disks: the
``top`` layer (the highest disk of each column two largest diameters wide and the disks
touching it from below), disks touching a side wall, rattlers (fewer than 2 particle
contacts), and the ``bulk``. Writes ``<out>/energy_budget.csv`` (SI units: J, s) and prints
each phase's balance. Stepping one step at a time costs a Python call per step: use it on a
few hundred to a few thousand disks. ``--samples-only`` books the energies at the history
samples alone, without the works (YADE's per-step snapshot costs a hundred of its steps).
"""
from __future__ import annotations

import os
import shutil
import sys

import numpy as np
import pandas as pd

from . import protocol
from .params import check_output_folder, parse_words, validate
from .runfolder import OtherParameters, RunFolder

CLASSES = ("top", "side_wall", "rattler", "bulk")


def body_state(eng) -> dict:
    """Velocities, spins, contact forces and torques, masses and inertias of the disks after the
    last step. The native engine's raw arrays avoid the snapshot's orientation conversion, a
    Python loop over the disks that would cost more than the step itself."""
    raw = getattr(eng, "_e", None)
    b = raw.bodies() if raw is not None and hasattr(raw, "bodies") else eng.snapshot(contacts=False).bodies
    return {k: np.asarray(b[k], float) for k in ("y", "vx", "vy", "omega", "fx", "fy", "torque", "mass", "inertia")}


def wall_state(eng, n: int) -> dict:
    """name -> (position [m], force the disks exert along the wall's normal [N]); n disks."""
    raw = getattr(eng, "_e", None)
    if raw is not None and hasattr(raw, "walls"):
        w = raw.walls()
        return {name: (float(w["position"][wid - n]), float(w["fy" if name in ("bottom", "top") else "fx"][wid - n]))
                for name, wid in eng.walls.items()}
    return {name: (w["position"], w["fy" if name in ("bottom", "top") else "fx"])
            for name, w in eng.snapshot(contacts=False).walls.items()}


class BudgetEngine:
    """An engine that steps one step at a time and books the work of every force (module
    docstring). Everything else is the wrapped engine's. The damping's work is what the
    velocity change leaves unexplained by the contacts and gravity, so it holds for either
    damping rule; gravity [m/s**2] is the run's, fixed."""

    def __init__(self, inner, gravity: float, dt: float, step_by_step: bool = True):
        self._inner, self._g, self._dt, self.step_by_step = inner, gravity, dt, step_by_step
        nan = float("nan")
        self.work = dict(contact=0.0, gravity=0.0, damping=0.0, walls=0.0) if step_by_step else \
            dict(contact=nan, gravity=nan, damping=nan, walls=nan)
        self._prev = None

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def run(self, steps: int) -> None:
        if not self.step_by_step:
            self._inner.run(steps)
            return
        dt, g = self._dt, self._g
        prev = self._prev if self._prev is not None else body_state(self._inner)
        n = len(prev["y"])
        walls_prev = wall_state(self._inner, n)
        for _ in range(int(steps)):
            self._inner.run(1)
            now = body_state(self._inner)
            m, inertia = now["mass"], now["inertia"]
            vbar_x, vbar_y = 0.5 * (prev["vx"] + now["vx"]), 0.5 * (prev["vy"] + now["vy"])
            wbar = 0.5 * (prev["omega"] + now["omega"])
            # the forces of this step act on the new velocity: F_n is in `now`
            fx, fy, t = now["fx"], now["fy"], now["torque"]
            damp_x = m * (now["vx"] - prev["vx"]) / dt - fx
            damp_y = m * (now["vy"] - prev["vy"]) / dt - fy + m * g
            damp_t = inertia * (now["omega"] - prev["omega"]) / dt - t
            self.work["contact"] += dt * float(np.sum(fx * vbar_x + fy * vbar_y + t * wbar))
            self.work["gravity"] += dt * float(np.sum(-m * g * vbar_y))
            self.work["damping"] += dt * float(np.sum(damp_x * vbar_x + damp_y * vbar_y + damp_t * wbar))
            walls = wall_state(self._inner, n)
            for name, (position, force) in walls.items():
                self.work["walls"] += -force * (position - walls_prev.get(name, (position, 0.0))[0])
            walls_prev = walls
            prev = now
        self._prev = prev


def classify(s) -> dict:
    """Boolean masks over the disks of snapshot `s`, one per kind (module docstring)."""
    b, c = s.bodies, s.contacts
    n = s.n_disks
    index = {int(i): k for k, i in enumerate(b["id"])}
    part = (c["kind"] == "particle") & (c["fn"] > 0)
    i1 = np.array([index[int(i)] for i in c["id1"][part]], dtype=int)
    i2 = np.array([index[int(i)] for i in c["id2"][part]], dtype=int)
    degree = np.bincount(i1, minlength=n) + np.bincount(i2, minlength=n)
    rattler = degree < 2
    walls = c["kind"] == "wall"
    side = np.zeros(n, bool)
    for a, bb, w in zip(c["id1"][walls], c["id2"][walls], c["wall"][walls]):
        if w in ("left", "right"):
            side[index.get(int(a), index.get(int(bb), 0))] = True
    x, y, r = b["x"], b["y"], b["radius"]
    col_w = 2 * float(np.max(r)) * 2
    col = np.floor(x / col_w).astype(int)
    top = np.zeros(n, bool)
    for k in np.unique(col):
        members = np.flatnonzero(col == k)
        top[members[np.argmax(y[members] + r[members])]] = True
    # the disks the top ones rest on belong to the surface layer too
    for a, bb in zip(i1, i2):
        if top[a] or top[bb]:
            lower = a if y[a] < y[bb] else bb
            top[lower] = True
    side &= ~top
    rattler &= ~(top | side)
    bulk = ~(top | side | rattler)
    return dict(top=top, side_wall=side, rattler=rattler, bulk=bulk)


def figure(df: pd.DataFrame, path: str) -> None:
    """Kinetic energy by kind of disk; each phase's change of total and potential energy
    from the phase's start (a total that only falls in a phase without moving walls means
    nothing feeds energy in); and Z. The phases are shaded."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, 1, figsize=(8, 9), sharex=True)
    t = df["time"]
    ax[0].semilogy(t, df["kinetic"], color="k", label="kinetic, all disks")
    for k in CLASSES:
        ax[0].semilogy(t, df[f"kinetic_{k}"], lw=0.6, label=f"kinetic, {k.replace('_', ' ')}")
    top = float(df["kinetic"].max())
    ax[0].set_ylim(max(float(df["kinetic"][df["kinetic"] > 0].min()), top * 1e-12) / 3, top * 3)
    ax[0].set_ylabel("kinetic energy [J/m]")
    ax[0].legend(fontsize=7, ncol=3)
    phases = list(df.groupby("phase", sort=False))
    for k, (ph, d) in enumerate(phases):
        for col, style in (("total", "-"), ("potential", "--")):
            ax[1].plot(d["time"], d[col] - d[col].iloc[0], style, color=f"C{k}",
                       label=f"{col}, {ph.replace('_', ' ')}")
    ax[1].set_yscale("symlog", linthresh=1e-7)
    ax[1].set_yticks([-1, -1e-2, -1e-4, -1e-6, 0, 1e-6, 1e-4, 1e-2, 1])
    ax[1].set_ylabel("change since the phase began [J/m]")
    ax[1].legend(fontsize=6, ncol=2)
    ax[2].plot(t, df["coordination_number"], lw=0.7)
    ax[2].set_ylabel("Z = 2M/N (rattlers in)")
    ax[2].set_xlabel("simulated time [s]")
    for a in ax:
        for k, (ph, d) in enumerate(phases):
            a.axvspan(d["time"].iloc[0], d["time"].iloc[-1], color="0.9" if k % 2 else "0.97", zorder=0)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv) -> int:
    # samples_only: energies at the history samples only, no per-step works (for YADE, whose
    # per-step snapshot costs 100x its step)
    samples_only = "--samples-only" in argv
    p = validate(parse_words([a for a in argv if a != "--samples-only"]))
    p["out"] = check_output_folder(p["out"])
    folder = RunFolder(p["out"])
    try:
        folder.refuse_other_parameters(p)
    except OtherParameters as e:
        print(f"rollpack: error: {e}", file=sys.stderr)
        return 2
    folder.lock()
    if folder.is_finished() and os.path.exists(os.path.join(p["out"], "energy_budget.csv")):
        print(f"{p['out']} already holds a finished budget run; nothing to do")
        return 0
    # the works are booked in memory from the first step: an interrupted run starts again
    if os.path.isdir(folder.ckpt):
        shutil.rmtree(folder.ckpt)
    proto = protocol.Protocol(p, folder)
    proto.place()
    eng = BudgetEngine(proto.engine, p["gravity"], p["dt"], step_by_step=not samples_only)
    proto.engine = eng
    proto.state["params"] = p
    rows = []
    e0 = None
    measure = proto.measure

    def measured(motion: bool = True):
        nonlocal e0
        m, s = measure(motion)
        if motion:  # a history sample (exports measure without motion)
            b = s.bodies
            ke_each = 0.5 * b["mass"] * (b["vx"] ** 2 + b["vy"] ** 2) + 0.5 * b["inertia"] * b["omega"] ** 2
            row = dict(time=s.time, phase=proto.state["phase"], kinetic=float(np.sum(ke_each)),
                       elastic=eng.elastic_energy(), potential=float(np.sum(b["mass"] * p["gravity"] * b["y"])),
                       **{f"{k}_work": v for k, v in eng.work.items()},
                       volume_fraction=m["volume_fraction"], coordination_number=m["coordination_number"])
            if e0 is None:
                e0 = dict(row)
            row["total"] = row["kinetic"] + row["elastic"] + row["potential"]
            row["contact_loss"] = -(row["contact_work"] + row["elastic"] - e0["elastic"] - e0["contact_work"]) \
                + row["walls_work"] - e0["walls_work"]
            row["bookkeeping_error"] = (row["kinetic"] - e0["kinetic"]) - sum(
                row[f"{k}_work"] - e0[f"{k}_work"] for k in ("contact", "gravity", "damping"))
            for k, mask in classify(s).items():
                row[f"kinetic_{k}"] = float(np.sum(ke_each[mask]))
                row[f"n_{k}"] = int(np.count_nonzero(mask))
            rows.append(row)
        return m, s

    proto.measure = measured
    proto.run()
    df = pd.DataFrame(rows)
    path = os.path.join(p["out"], "energy_budget.csv")
    df.to_csv(path, index=False)
    figure(df, os.path.join(p["out"], "energy_budget.png"))
    print(f"energy budget -> {path} and energy_budget.png")
    for ph, d in df.groupby("phase", sort=False):
        first, last = d.iloc[0], d.iloc[-1]
        rises = np.diff(d["total"].to_numpy())
        print(f"{ph}: t {first.time:.3f}-{last.time:.3f} s; potential {last.potential - first.potential:+.3e} J, "
              f"elastic {last.elastic - first.elastic:+.3e}, kinetic {last.kinetic - first.kinetic:+.3e}, "
              f"damping work {last.damping_work - first.damping_work:+.3e}, walls' work "
              f"{last.walls_work - first.walls_work:+.3e}, contact loss {last.contact_loss - first.contact_loss:+.3e}; "
              f"largest rise of the total between samples {max(rises.max(initial=0.0), 0.0):.2e} J; "
              f"peak kinetic {d.kinetic.max():.2e} J, of it "
              + ", ".join(f"{k} {d.loc[d.kinetic.idxmax(), f'kinetic_{k}'] / max(d.kinetic.max(), 1e-300):.0%}"
                          for k in CLASSES))
    print(f"bookkeeping error (kinetic change - works): largest {df.bookkeeping_error.abs().max():.2e} J")
    return 0
