"""The packing protocol as a sequence of phases.

placement -> deposition -> deposition_equilibrium -> [export deposited/]
          -> compression -> compression_equilibrium -> [export final state]

* deposition: gravity on, the study's local damping (0.2, sparing gravity),
  until steady (see steady.py).
* *_equilibrium: the same damping made to act on the whole force
  (dampGravity = True), until steady again. Damping that spares gravity lets a
  disk rest with its contact forces anywhere in a +-20 % band around its weight
  (YADE settles near 1.25 m*g), so the floor can carry up to 25 % more than the
  packing weighs; with the whole force damped, rest means static equilibrium.
  The exported states are those equilibria. With equilibrium=none (the paper as
  written) there are no such phases: each state is exported as soon as its phase
  is steady, damping sparing gravity to the end.
* compression: the top wall starts where the highest disk just touches it and
  is moved by a servo (engine.start_top_servo) that holds the force on it at
  F = sigma_v*width, approaching at most servo_speed; gravity stays on; until
  steady and sigma_v within sigma_tol of the target.

The protocol talks to the engine only through the seam of rollpack.engines and never
knows which engine it has; every measure (nu, Z, energies, stresses) is computed here
from the engine's snapshots (rollpack.snapshot), so both engines are measured alike.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from . import engines, export
from . import snapshot as snap
from .faults import maybe_die
from .model import CheckpointMismatch, ContactModel, Dynamics
from .params import DEFAULTS, box_size, mean_disk_area
from .placement import number_by_column, place_disks
from . import runfolder
from .runfolder import RunFolder, provenance
from .steady import SteadyState

#: parameters that may change between a run and its resumption
#: (threads too: a fixed thread count gives the same result whatever the count)
OPERATIONAL = {"out", "checkpoint_interval", "progress_interval", "threads"}

PHASES = ("deposition", "deposition_equilibrium", "compression", "compression_equilibrium")


def log(msg: str) -> None:
    print(f"rollpack: {msg}", flush=True)


class Protocol:
    def __init__(self, p: dict, folder: RunFolder):
        self.p = p
        self.folder = folder
        self.model = ContactModel.study(b=p["b"], mu=p["mu"], kn=p["kn"], ks=p["ks"],
                                        areal_density=p["areal_density"])
        self.dynamics = Dynamics(dt=p["dt"], gravity=p["gravity"], damping=p["damping"], damp_gravity=False)
        self.width, self.box_height = box_size(p["n"])
        self.engine = None
        d_mean = 0.5 * (p["d_min"] + p["d_max"])
        m_mean = p["areal_density"] * mean_disk_area(p["d_min"], p["d_max"])
        self.ke_ref = p["ke_tol"] * m_mean * max(p["gravity"], 1e-12) * d_mean
        self.steady = SteadyState(p["steady_window"], p["nu_tol"], p["z_tol"], self.ke_ref)
        self.state = dict(phase=PHASES[0], phase_t0=0.0, phase_iter0=0, entered=False, history=[], phases={},
                          wall_seconds=0.0)
        self._t_wall0 = time.time()
        self._last_ckpt = time.time()
        self._last_progress = 0.0
        self._rate = (time.time(), 0)

    # -- engine ------------------------------------------------------------------

    def _engine_options(self):
        return engines.engine_options(self.p["engine"], self.p)

    def place(self) -> None:
        p = self.p
        t0 = time.time()
        x, y, r = place_disks(p["n"], self.width, self.box_height, p["d_min"], p["d_max"], p["seed"])
        x, y, r = number_by_column(x, y, r, 2 * p["d_max"])
        eng = engines.create(p["engine"], self.model, self.dynamics, **self._engine_options())
        eng.add_disks(x, y, r)
        eng.add_wall("bottom", 0.0)
        eng.add_wall("left", 0.0)
        eng.add_wall("right", self.width)
        eng.start()
        self.engine = eng
        self.state["revisions"] = [runfolder.PROCESS_REVISION]  # the code that starts the run
        filling = float(np.sum(np.pi * r * r)) / (self.width * self.box_height)
        log(f"placed {p['n']} disks in a {self.width * 1e3:.1f} x {self.box_height * 1e3:.1f} mm box "
            f"(filling {filling:.1%}) in {time.time() - t0:.1f} s")

    def resume(self, state: dict, scene: str) -> None:
        written_by = state.get("engine", "yade")
        if written_by != self.p["engine"]:
            raise CheckpointMismatch(f"the checkpoint in {self.folder.ckpt} was written by engine {written_by}; "
                                     f"this run asks for engine {self.p['engine']}")
        self.engine = engines.load(self.p["engine"], scene, self.model, self.dynamics, **self._engine_options())
        self.state = state
        # a checkpoint from before revisions were kept: the code that started it is unknown
        revs = self.state.setdefault("revisions", ["unknown (before rollpack recorded the start)"])
        if revs[-1] != runfolder.PROCESS_REVISION:
            revs.append(runfolder.PROCESS_REVISION)
        self.state["timings_before"] = state.get("timings_saved", {})
        self.steady.samples = [tuple(x) for x in state.get("steady", [])]
        log(f"resumed from checkpoint at step {self.engine.iter} (phase {state['phase']}, "
            f"t = {self.engine.time:.4f} s)")

    # -- measurements --------------------------------------------------------------

    def measure(self, motion: bool = True) -> dict:
        """One history sample (plus motion_energy for the steady test when `motion`)."""
        s = self.engine.snapshot()
        b = s.bodies
        x, y, r = b["x"], b["y"], b["radius"]
        walls = s.wall_positions()
        top = walls.get("top", float(np.max(y + r)))
        height = top - walls["bottom"]
        sv, sh = snap.stresses(s.wall_forces(), self.width, height)
        n = len(r)
        # a disk whose centre left the box has gone through a wall
        outside = int(np.count_nonzero((x < 0) | (x > self.width) | (y < walls["bottom"]) | (y > top)))
        self.state["max_outside"] = max(self.state.get("max_outside", 0), outside)
        return dict(step=s.iter, time=s.time, phase=self.state["phase"],
                    volume_fraction=float(np.sum(np.pi * r * r)) / (self.width * height),
                    coordination_number=snap.coordination_number(s), sigma_v=sv, sigma_h=sh,
                    kinetic_energy=snap.kinetic_energy(s),
                    unbalanced_force=snap.unbalanced_force(s, self.p["gravity"]), top_y=top,
                    **({"motion_energy": snap.motion_energy(s)} if motion else {})), s

    # -- running -------------------------------------------------------------------

    def phases(self) -> tuple:
        """This run's phases: PHASES, without the equilibrium ones for equilibrium=none."""
        if self.p["equilibrium"] == "none":
            return tuple(ph for ph in PHASES if not ph.endswith("_equilibrium"))
        return PHASES

    def run(self) -> dict:
        while self.state["phase"] != "done":
            self.run_phase()
        return self.finish()

    def enter_phase(self) -> None:
        eng, ph = self.engine, self.state["phase"]
        if ph == "compression":
            b = eng.snapshot(contacts=False).bodies
            eng.add_wall("top", float(np.max(b["y"] + b["radius"])))
            eng.start_top_servo(self.p["sigma_v"] * self.width, self.p["servo_speed"])
        eng.set_damp_gravity(ph.endswith("_equilibrium"))
        self.state.update(entered=True, phase_t0=eng.time, phase_iter0=eng.iter)
        self.steady.reset()
        self.checkpoint()

    def run_phase(self) -> None:
        p, eng = self.p, self.engine
        if not self.state["entered"]:
            self.enter_phase()
        ph = self.state["phase"]
        loaded = ph.startswith("compression")
        steps = max(1, int(round(p["sample_interval"] / p["dt"])))
        samples = 0
        while True:
            t0 = time.time()
            eng.run(steps)
            t1 = time.time()
            self.state["seconds_in_engine"] = self.state.get("seconds_in_engine", 0.0) + t1 - t0
            m, snapshot = self.measure()
            self.state["history"].append(m)
            samples += 1
            if samples == 2:  # fault injection: a kill in the middle of this phase
                maybe_die(f"phase:{ph}")
            self.steady.add(m["time"], m["volume_fraction"], m["coordination_number"],
                            m.pop("motion_energy") / snapshot.n_disks)
            sigma_ok = (not loaded) or abs(m["sigma_v"] - p["sigma_v"]) <= p["sigma_tol"] * p["sigma_v"]
            steady = self.steady.is_steady() and sigma_ok
            timed_out = eng.time - self.state["phase_t0"] >= p["max_phase_time"]
            self.progress(m, sigma_ok)
            if steady or timed_out:
                self.end_phase(converged=steady)
                return
            if time.time() - self._last_ckpt >= p["checkpoint_interval"]:
                self.checkpoint()
            self.state["seconds_outside_engine"] = self.state.get("seconds_outside_engine", 0.0) + time.time() - t1

    def end_phase(self, converged: bool) -> None:
        eng, ph = self.engine, self.state["phase"]
        self.state["phases"][ph] = dict(steps=eng.iter - self.state["phase_iter0"],
                                        time=eng.time - self.state["phase_t0"], converged=bool(converged))
        log(f"{ph} {'steady' if converged else 'NOT steady (max_phase_time reached)'} after "
            f"{self.state['phases'][ph]['steps']} steps, {self.state['phases'][ph]['time']:.4f} s simulated")
        phases = self.phases()
        if ph == [q for q in phases if q.startswith("deposition")][-1]:
            self.export(os.path.join(self.folder.path, "deposited"), final=False)
        nxt = phases.index(ph) + 1
        self.state.update(phase=phases[nxt] if nxt < len(phases) else "done", entered=False)
        self.checkpoint()

    def progress(self, m: dict, sigma_ok: bool) -> None:
        now = time.time()
        if now - self._last_progress < self.p["progress_interval"]:
            return
        t_prev, it_prev = self._rate
        rate = (m["step"] - it_prev) / max(now - t_prev, 1e-9)
        self._rate = (now, m["step"])
        self._last_progress = now
        s = self.steady.status()
        t_phase = m["time"] - self.state["phase_t0"]
        left = max(self.p["steady_window"] - t_phase, 0.0)
        if self.state["phase"] == "deposition":
            # a disk at the top of the box needs about sqrt(2H/g) to land
            left = max(left, math.sqrt(2 * self.box_height / max(self.p["gravity"], 1e-12)) - t_phase)
        eta = left / self.p["dt"] / rate if rate > 0 else float("inf")
        log(f"[{self.state['phase']}] t={m['time']:.4f} s  {rate:,.0f} steps/s  nu={m['volume_fraction']:.4f}  "
            f"Z={m['coordination_number']:.3f}  sigma_v={m['sigma_v']:.4g} N/m  dnu={s['d_nu']:.1e}  "
            f"dZ={s['d_z']:.2g}  KE/ref={s['ke'] / self.ke_ref:.2g}{'' if sigma_ok else '  (sigma_v off target)'}  "
            f"phase time left >= {eta:.0f} s")

    # -- saving --------------------------------------------------------------------

    def checkpoint(self) -> None:
        self.state["steady"] = [list(s) for s in self.steady.samples]
        self.state["timings_saved"] = self._timings()
        self.state["engine"] = self.engine.name
        self.state["wall_seconds"] = self.state.get("wall_seconds", 0.0) + time.time() - self._t_wall0
        self._t_wall0 = time.time()
        self.folder.save_checkpoint(self.engine, self.state)
        self._last_ckpt = time.time()

    def summary(self, m: dict, final: bool, snapshot) -> dict:
        p, phases = self.p, self.state["phases"]
        sv, sh = m["sigma_v"], m["sigma_h"]
        done = [ph for ph in PHASES if ph in phases]
        s = dict(p)
        s.update(n_particles=snapshot.n_disks, width=self.width,
                 height=m["top_y"] - snapshot.wall_positions()["bottom"],
                 volume_fraction=m["volume_fraction"], coordination_number=m["coordination_number"],
                 sigma_v=sv, sigma_h=sh, K=(sh / sv) if sv > 0 else None,
                 phases={ph: phases[ph] for ph in done},
                 converged=all(phases[ph]["converged"] for ph in done),
                 steps=self.engine.iter, simulated_time=self.engine.time,
                 wall_clock_seconds=self.state.get("wall_seconds", 0.0) + time.time() - self._t_wall0,
                 state="final" if final else "deposited", finished=final,
                 max_particles_outside_box=self.state.get("max_outside", 0),
                 # where the wall time went (this process and the ones it resumed from)
                 seconds_in_engine=self.state.get("seconds_in_engine", 0.0),
                 seconds_outside_engine=self.state.get("seconds_outside_engine", 0.0),
                 seconds_in_kr_pass=self._timings().get("kr_pass", 0.0),
                 engine_seconds=self._timings(),
                 coordination_number_note="2M/N over all disks; rattler-free Z is post-processing's")
        s.update(provenance(self.engine, self.state.get("revisions")))
        return s

    def _timings(self) -> dict:
        """Seconds the engine spent on its own bookkeeping, this process and the ones it resumed from."""
        before = self.state.get("timings_before", {})
        now = self.engine.timings()
        return {k: before.get(k, 0.0) + now.get(k, 0.0) for k in set(before) | set(now)}

    def export(self, folder: str, final: bool) -> dict:
        m, s = self.measure(motion=False)
        summary = self.summary(m, final, s)
        particles = {k: s.bodies[k] for k in export.PARTICLE_COLUMNS}
        export.write_state(folder, particles, s.contacts, s.wall_forces(), s.wall_positions(),
                           history=self.state["history"], summary=summary, vtk=final)
        log(f"exported {'final' if final else 'deposited'} state to {folder}")
        return summary

    def finish(self) -> dict:
        summary = self.export(self.folder.path, final=True)
        log(f"done: nu={summary['volume_fraction']:.4f} Z={summary['coordination_number']:.3f} "
            f"K={summary['K']:.4f} converged={summary['converged']} -> {self.folder.path}")
        return summary


def main_run(p: dict, out: str) -> int:
    folder = RunFolder(out)
    folder.lock()
    if folder.is_finished():
        log(f"{out} already holds a finished run; nothing to do (delete summary.json to run it again)")
        return 0
    proto = Protocol(p, folder)
    ck = folder.load_checkpoint()
    if ck is not None:
        state, scene = ck
        recorded = state.get("params") or {}
        # a parameter added after the checkpoint was written ran as its default does
        diff = sorted(k for k in set(recorded) | set(p)
                      if k not in OPERATIONAL and recorded.get(k, DEFAULTS.get(k)) != p.get(k))
        if diff:
            log(f"error: {out} holds a run with other parameters ({', '.join(diff)}); use another folder")
            return 2
        proto.resume(state, scene)
    else:
        proto.place()
        proto.state["params"] = p
    proto.run()
    return 0
