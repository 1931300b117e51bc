"""The one definition of "steady" used by every phase.

A phase is steady at simulated time t when, over the trailing window
[t - window, t] of history samples,

* the volume fraction nu varied by less than ``nu_tol`` (max - min),
* the coordination number Z varied by less than ``z_tol`` (max - min),
* the kinetic energy per disk at t is below the phase's bound ``ke_ref``
  (rollpack.scenarios.phases.Phase.steady_energy: ``ke_tol * m_mean * g * d_mean``, the energy
  of lifting a mean disk by its own diameter, under gravity; a fraction ke_tol of the
  stored elastic energy in the gravity-free isotropic phase), and
  counting translation of every body and rotation of every disk that touches
  another (a disk with no particle contact spins freely forever: no torque, so
  local damping cannot stop it, and its spin says nothing of the packing); and
* the window is full: the phase has lasted at least one window.

Phases that hold a load add their own condition (top-wall stress within
sigma_tol of the target) on top of this one. The window is a parameter; the
test suite shows the deposited state does not depend on it (doubling it moves the
deposited nu by < 1e-3 and Z by < 0.02). The final state moves more, as another
seed would: a slightly different deposited state is compressed along another path
(docs/manual/guide/protocol.md, "Steady").
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class SteadyState:
    window: float
    nu_tol: float
    z_tol: float
    ke_ref: float  #: the kinetic-energy bound per disk [J]: the phase's (rollpack.scenarios.phases.Phase.steady_energy)
    samples: list = field(default_factory=list)  #: (t, nu, Z, ke_per_disk)

    def add(self, t: float, nu: float, z: float, ke_per_disk: float) -> None:
        self.samples.append((t, nu, z, ke_per_disk))
        # keep one sample older than the window so the window is known to be full
        while len(self.samples) > 2 and self.samples[1][0] <= t - self.window:
            self.samples.pop(0)

    def reset(self) -> None:
        self.samples.clear()

    def status(self) -> dict:
        """The criterion's pieces, for progress lines and the summary."""
        if not self.samples:
            return dict(full=False, d_nu=float("inf"), d_z=float("inf"), ke=float("inf"))
        t = self.samples[-1][0]
        full = self.samples[0][0] <= t - self.window
        win = [s for s in self.samples if s[0] >= t - self.window]
        nus = [s[1] for s in win]
        zs = [s[2] for s in win]
        return dict(full=full, d_nu=max(nus) - min(nus), d_z=max(zs) - min(zs), ke=self.samples[-1][3])

    def lacking(self) -> list:
        """What the criterion still waits for, each with its value against its tolerance
        (empty when steady), for the progress line: a run that never ends should say why."""
        s = self.status()
        out = [] if s["full"] else ["a full window"]
        if not s["d_nu"] < self.nu_tol:
            out.append(f"dnu {s['d_nu']:.2g} >= {self.nu_tol:g}")
        if not s["d_z"] < self.z_tol:
            out.append(f"dZ {s['d_z']:.2g} >= {self.z_tol:g}")
        if not s["ke"] < self.ke_ref:
            out.append(f"KE {s['ke'] / self.ke_ref:.2g} x its tolerance")
        return out

    def is_steady(self) -> bool:
        return not self.lacking()
