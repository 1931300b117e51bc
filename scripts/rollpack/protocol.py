"""The driver: runs a scenario's phases (rollpack.scenarios) on one engine, and saves them.

For each phase of the run's scenario, in order:

* enter: apply the phase's entry actions, reset the steady test, checkpoint;
* loop: run sample_interval of simulated time, take a history sample (the scenario's
  measures), feed the steady test (rollpack.steady), apply the phase's controls, and end
  the phase when it is steady and its own end conditions hold (or, unconverged, after
  max_phase_time); print progress and checkpoint every checkpoint_interval wall-clock
  seconds on the way;
* end: record its steps, simulated time and convergence, export its state if it
  declares an export, checkpoint, go to the next.

The final state is exported after the last phase. The checkpoint's state.json names the
phase it stopped in, so a run resumes in the middle of any phase. The driver knows no
phase by name: what a phase does is its declaration.

The driver talks to the engine only through the seam of rollpack.engines and never
knows which engine it has; every measure (nu, Z, energies, stresses) is computed
from the engine's snapshots (rollpack.snapshot, rollpack.measures), so both engines are measured alike.
"""
from __future__ import annotations

import os
import time

from . import engines, export
from . import scenarios
from . import snapshot as snap
from .faults import maybe_die
from .model import CheckpointMismatch, ContactModel, Dynamics
from .params import DEFAULTS, describe_differences, differing
from .scenarios.phases import Phase, Scenario
from . import runfolder
from .runfolder import RunFolder, provenance
from .steady import SteadyState

#: the phase names of the default study (packing, equilibrium=whole_force), for readers of its runs
PHASES = tuple(ph.name for ph in scenarios.SCENARIOS["packing"].phases(DEFAULTS))


def log(msg: str) -> None:
    print(f"rollpack: {msg}", flush=True)


class Protocol:
    """One run of a scenario: `scenario` (a rollpack.scenarios.phases.Scenario) or else the one the
    parameter ``scenario`` names."""
    log = staticmethod(log)

    def __init__(self, p: dict, folder: RunFolder, scenario: Scenario | None = None):
        self.p = p
        self.folder = folder
        self.scenario = scenario or scenarios.get(p.get("scenario", DEFAULTS["scenario"]))
        self._phases = tuple(self.scenario.phases(p))
        self.model = ContactModel.study(b=p["b"], mu=p["mu"], kn=p["kn"], ks=p["ks"],
                                        areal_density=p["areal_density"])
        self.dynamics = Dynamics(dt=p["dt"], gravity=p["gravity"], damping=p["damping"], damp_gravity=False)
        #: the box (and base) the scenario builds and its phases use [m], a pure function of the parameters
        self.geometry = self.scenario.geometry(p)
        self.engine = None
        self.state = dict(phase=self._phases[0].name, phase_t0=0.0, phase_iter0=0, entered=False, history=[],
                          phases={}, wall_seconds=0.0)
        # the kinetic-energy bound is the phase's (Phase.steady_energy); run_phase sets it for each
        self.steady = SteadyState(p["steady_window"], p["nu_tol"], p["z_tol"], self._phases[0].steady_energy(self))
        self._t_wall0 = time.time()
        self._last_ckpt = time.time()
        self._last_progress = 0.0
        self._rate = (time.time(), 0)

    # -- engine ------------------------------------------------------------------

    def _engine_options(self):
        return engines.engine_options(self.p["engine"], self.p)

    def place(self) -> None:
        """The scenario's build step: the engine with its disks and walls, started."""
        self.engine = self.scenario.build(self)
        self.state["revisions"] = [runfolder.PROCESS_REVISION]  # the code that starts the run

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

    def measure(self, motion: bool = True) -> tuple:
        """(one history sample of the scenario's measures, the snapshot it was taken from);
        with `motion`, the sample also holds motion_energy [J], for the steady test."""
        s = self.engine.snapshot()
        m = self.scenario.measure(self, s)
        if motion:
            m["motion_energy"] = snap.motion_energy(s)
        return m, s

    # -- running -------------------------------------------------------------------

    def phases(self) -> tuple:
        """This run's phase names, in order (its scenario's phases for its parameters)."""
        return tuple(ph.name for ph in self._phases)

    def current(self) -> Phase:
        """The phase the run is in (by the name its state, and so its checkpoint, records)."""
        names = self.phases()
        if self.state["phase"] not in names:
            raise CheckpointMismatch(f"the run stopped in phase {self.state['phase']}, which scenario "
                                     f"{self.scenario.name} does not have (its phases: {', '.join(names)})")
        return self._phases[names.index(self.state["phase"])]

    def run(self) -> dict:
        while self.state["phase"] != "done":
            self.run_phase()
        return self.finish()

    def enter_phase(self) -> None:
        eng = self.engine
        for action in self.current().on_entry:
            action.apply(self)
        self.state.update(entered=True, phase_t0=eng.time, phase_iter0=eng.iter)
        self.steady.reset()
        self.checkpoint()

    def run_phase(self) -> None:
        p, eng = self.p, self.engine
        if not self.state["entered"]:
            self.enter_phase()
        phase = self.current()
        self.steady.ke_ref = phase.steady_energy(self)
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
                maybe_die(f"phase:{phase.name}")
            self.steady.add(m["time"], m["volume_fraction"], m["coordination_number"],
                            m.pop("motion_energy") / snapshot.n_disks)
            for control in phase.control:
                control.apply(self, m)
            off = [c.off for c in phase.until if not c.holds(self, m)]
            steady = (self.steady.is_steady() or not phase.needs_steady) and not off
            timed_out = eng.time - self.state["phase_t0"] >= p["max_phase_time"]
            self.progress(m, off)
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
        done = "steady" if self.current().needs_steady else "done"
        log(f"{ph} {done if converged else 'NOT ' + done + ' (max_phase_time reached)'} after "
            f"{self.state['phases'][ph]['steps']} steps, {self.state['phases'][ph]['time']:.4f} s simulated")
        phases, declared = self.phases(), self.current().export
        if declared:
            self.export(os.path.join(self.folder.path, declared), final=False, state=declared)
        nxt = phases.index(ph) + 1
        self.state.update(phase=phases[nxt] if nxt < len(phases) else "done", entered=False)
        self.checkpoint()

    def progress(self, m: dict, off: list) -> None:
        """A progress line every progress_interval wall-clock seconds; `off`: what the
        phase's end conditions lack."""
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
        least = self.current().lasts_at_least
        if least is not None:
            left = max(left, least(self) - t_phase)
        eta = left / self.p["dt"] / rate if rate > 0 else float("inf")
        # each piece of the steady test against its tolerance (KE as a multiple of the phase's bound
        # per disk, Phase.steady_energy), then what the phase still waits for: the steady test's
        # wants only where the phase needs it to end (a shear is never steady)
        waiting = (self.steady.lacking() if self.current().needs_steady else []) + list(off)
        # a scenario with no wall to load (repose) has no sigma_v
        sigma = f"sigma_v={m['sigma_v']:.4g} N/m  " if "sigma_v" in m else ""
        log(f"[{self.state['phase']}] t={m['time']:.4f} s  {rate:,.0f} steps/s  nu={m['volume_fraction']:.4f}  "
            f"Z={m['coordination_number']:.3f}  {sigma}"
            f"dnu={s['d_nu']:.1e}/{self.p['nu_tol']:g}  dZ={s['d_z']:.2g}/{self.p['z_tol']:g}  "
            f"KE/tol={s['ke'] / self.steady.ke_ref:.2g}  "
            + (f"waiting for: {'; '.join(waiting)}" if waiting else "steady")
            + (f"  (phase time left >= {eta:.0f} s)" if eta >= 0.5 else ""))

    # -- saving --------------------------------------------------------------------

    def checkpoint(self) -> None:
        self.state["steady"] = [list(s) for s in self.steady.samples]
        self.state["timings_saved"] = self._timings()
        self.state["engine"] = self.engine.name
        self.state["wall_seconds"] = self.state.get("wall_seconds", 0.0) + time.time() - self._t_wall0
        self._t_wall0 = time.time()
        self.folder.save_checkpoint(self.engine, self.state)
        self._last_ckpt = time.time()

    def summary(self, m: dict, final: bool, snapshot, state: str | None = None) -> dict:
        """The parameters, the scenario's measures of sample `m`, the phases so far and where
        the time went; `state` names the exported state (default: final, or deposited)."""
        p, phases = self.p, self.state["phases"]
        done = [ph for ph in self.phases() if ph in phases]
        s = dict(p)
        s.update(self.scenario.summarize(self, m, snapshot))
        s["parameters"] = dict(p)  # the run's own, apart: a measure may take a parameter's name (sigma_v)
        s.update(phases={ph: phases[ph] for ph in done},
                 converged=all(phases[ph]["converged"] for ph in done),
                 steps=self.engine.iter, simulated_time=self.engine.time,
                 wall_clock_seconds=self.state.get("wall_seconds", 0.0) + time.time() - self._t_wall0,
                 state=state or ("final" if final else "deposited"), finished=final,
                 # where the wall time went (this process and the ones it resumed from)
                 seconds_in_engine=self.state.get("seconds_in_engine", 0.0),
                 seconds_outside_engine=self.state.get("seconds_outside_engine", 0.0),
                 seconds_in_kr_pass=self._timings().get("kr_pass", 0.0),
                 engine_seconds=self._timings())
        s.update(provenance(self.engine, self.state.get("revisions")))
        return s

    def _timings(self) -> dict:
        """Seconds the engine spent on its own bookkeeping, this process and the ones it resumed from."""
        before = self.state.get("timings_before", {})
        now = self.engine.timings()
        return {k: before.get(k, 0.0) + now.get(k, 0.0) for k in set(before) | set(now)}

    def export(self, folder: str, final: bool, state: str | None = None) -> dict:
        m, s = self.measure(motion=False)
        summary = self.summary(m, final, s, state)
        particles = {k: s.bodies[k] for k in export.PARTICLE_COLUMNS}
        export.write_state(folder, particles, s.contacts, s.wall_forces(), s.wall_positions(),
                           history=self.state["history"], summary=summary, vtk=final)
        log(f"exported {summary['state']} state to {folder}")
        return summary

    def finish(self) -> dict:
        summary = self.export(self.folder.path, final=True)
        k = summary.get("K")
        log(f"done: nu={summary['volume_fraction']:.4f} Z={summary['coordination_number']:.3f} "
            f"K={'undefined (no vertical stress)' if k is None else format(k, '.4f')} "
            f"converged={summary['converged']} -> {self.folder.path}")
        return summary


def main_run(p: dict, out: str) -> int:
    folder = RunFolder(out)
    folder.refuse_other_parameters(p)  # before the lock, which writes in the folder
    folder.lock()
    if folder.is_finished():
        log(f"{out} already holds a finished run; nothing to do (delete summary.json to run it again)")
        return 0
    proto = Protocol(p, folder)
    ck = folder.load_checkpoint()
    if ck is not None:
        state, scene = ck
        diff = differing(state.get("params") or {}, p)
        if diff:
            raise runfolder.OtherParameters(f"{out} holds an unfinished run with other parameters: "
                                            f"{describe_differences(diff)}; use another folder (or delete this "
                                            f"one to start again)")
        proto.resume(state, scene)
    else:
        proto.place()
        proto.state["params"] = p
    proto.run()
    return 0
