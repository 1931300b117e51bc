"""rollpack_law -- the study's 2-D contact law realised with YADE's own classes.

The law (SI units throughout):

* disks of radius r [m] held in the x-y plane, mass m = rho_A*pi*r**2 [kg]
  (rho_A the areal density, 2400 kg/m**2) and moment of inertia I = m*r**2/2
  [kg*m**2] (a 2-D disk, not YADE's 2/5*m*r**2 sphere);
* particle-particle contacts: linear springs kn = 4.0e7 N/m, ks = 1.0e7 N/m
  whatever the radii, Coulomb friction mu, and an elastic rolling moment
  M_r = -kr*theta_r with kr = kn*(b*d_min)**2 [N*m/rad], d_min = 2*min(r1, r2),
  theta_r the relative rotation theta1 - theta2 since the contact formed; the
  moment is -kr*theta_r on body 1 and +kr*theta_r on body 2, with no threshold;
* particle-wall contacts: the same kn and ks, no friction, no rolling moment.

How it is realised in Debian's YADE 2023.02a, which ships no headers (so no
compiled plugin can be built):

* each disk gets its own CohFrictMat with young = kn/r and poisson = ks/kn,
  because Ip2_CohFrictMat_CohFrictMat_CohFrictPhys builds kn as the harmonic
  form 2*E1R1*E2R2/(E1R1 + E2R2): equal E*R on both sides gives exactly kn;
* walls carry a FrictMat with zero friction; the (CohFrictMat, FrictMat) pair
  falls through to Ip2_FrictMat_FrictMat_FrictPhys, whose kn and ks are set by
  constant MatchMakers, and to Law2_ScGeom_FrictPhys_CundallStrack (no moment);
* Law2_ScGeom6D_CohFrictPhys_CohesionMoment in its total form
  (useIncrementalForm=False) rebuilds M = kr*theta_r from the orientations
  every step, so a kr written after the contact is created is exact from then
  on. YADE's own kr (alphaKr-based) cannot equal kn*(b*d_min)**2 for all pairs,
  so the materials carry alphaKr = 0 and :meth:`DiskLaw.assign_rolling_stiffness`
  writes the exact kr into every contact made real in the current step. It runs
  as the last engine of every step; a new contact's first moment is evaluated
  at theta_r = 0 (its reference orientations are taken that same step), so
  nothing is lost and every moment that acts on a disk uses the exact kr.

The module knows nothing of any scenario: it adds disks and walls and builds the
engines that integrate them (the YADE engine, rollpack.engines.yade, reads the state
back).

It is imported one way: as ``rollpack.engines.yade.law``, which loads this file by its path
(nothing puts this folder on sys.path) and registers it as ``rollpack_law``. It takes the contact model from the package (rollpack.model), so
it is not imported on its own; a YADE script of yours gets it with scripts/ on its
path, ``from rollpack.engines.yade import law``.
"""
from __future__ import annotations

import math
import os
import sys
import time

# The contact model is a plain record that every engine takes (rollpack/model.py); it is
# re-exported here so that YADE users find the law beside its realisation.
from rollpack.model import (AREAL_DENSITY, KN, KS, CoulombTangential, ContactModel, ElasticRolling,  # noqa: F401
                            LinearNormal, disk_inertia, disk_mass, rolling_stiffness)

#: Debian's python3-yade installs YADE's modules here, outside python3's own path
YADE_PY = "/usr/lib/x86_64-linux-gnu/yade-double/py"


def import_yade():
    """Import YADE from Debian's package into a plain python3 as well as under
    ``yade``; one OpenMP thread unless OMP_NUM_THREADS says otherwise, so that
    a seed reproduces a run exactly."""
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    if YADE_PY not in sys.path:
        sys.path.insert(1, YADE_PY)
    import yade  # noqa: F401  (boots the C++ core and registers its classes)
    return yade


# ---------------------------------------------------------------- YADE binding

#: the law whose engines are running; PyRunner commands are strings, so the
#: per-step hook finds its law object here.
ACTIVE: "DiskLaw | None" = None

#: rolling-stiffness modes: "exact" (the study's law; every run uses it), and two
#: that are NOT the study's law, kept only as the benchmarks' references:
#: "stock" (YADE's own alphaKr-based kr, no Python pass), "none" (no moments).
MODES = ("exact", "stock", "none")


class DiskLaw:
    """Binds a :class:`ContactModel` to YADE's Omega.

    Attributes: ``model`` (the ContactModel), ``mode`` (one of MODES),
    ``wall_ids`` (set of wall body ids), ``radius`` (dict id -> r [m]),
    ``n_assigned`` (contacts given their exact kr so far), ``pass_seconds``
    (wall time spent writing them, this process).
    """

    def __init__(self, model: ContactModel, mode: str = "exact", O=None):
        global ACTIVE
        if mode not in MODES:
            raise ValueError(f"unknown rolling-stiffness mode {mode!r}; choose one of {MODES}")
        yade = import_yade()
        self.y = yade
        self.O = O if O is not None else yade.Omega()
        self.model = model
        self.mode = mode
        self.radius: dict[int, float] = {}
        self.wall_ids: set[int] = set()
        self._wall_material = None
        self._checked_iter = -1
        self.n_assigned = 0
        self.pass_seconds = 0.0  #: wall time spent in assign_rolling_stiffness [s]
        ACTIVE = self

    # -- bodies ---------------------------------------------------------------

    def add_disk(self, x: float, y: float, r: float) -> int:
        """Add a disk of radius r [m] centred at (x, y) [m]; returns its body id."""
        y_ = self.y
        m = self.model
        if not r > 0:
            raise ValueError(f"disk radius must be > 0, got {r}")
        alpha = 2.0 if self.mode == "stock" else 0.0
        mat = y_.CohFrictMat(young=m.normal.kn / r, poisson=m.tangential.ks / m.normal.kn,
                             frictionAngle=math.atan(m.tangential.mu), isCohesive=False,
                             momentRotationLaw=self.mode != "none", alphaKr=alpha, alphaKtw=0.0,
                             etaRoll=-1.0, etaTwist=-1.0, density=m.areal_density)
        mid = self.O.materials.append(mat)
        body = y_.utils.sphere((x, y, 0.0), r, material=mid)
        mass = disk_mass(r, m.areal_density)
        inertia = 0.5 * mass * r * r
        body.state.mass = mass
        body.state.inertia = (inertia, inertia, inertia)
        body.state.blockedDOFs = "zXY"
        bid = self.O.bodies.append(body)
        self.radius[bid] = r
        return bid

    def add_wall(self, position: float, axis: int) -> int:
        """Add an infinite fixed wall normal to `axis` (0: x, 1: y) at `position` [m]."""
        y_ = self.y
        if self._wall_material is None:
            self._wall_material = self.O.materials.append(
                y_.FrictMat(young=self.model.normal.kn, poisson=self.model.tangential.ks / self.model.normal.kn,
                            frictionAngle=0.0, density=1.0))
        pos = [0.0, 0.0, 0.0]
        pos[axis] = position
        wid = self.O.bodies.append(y_.utils.wall(tuple(pos), axis=axis, sense=0, material=self._wall_material))
        self.wall_ids.add(wid)
        return wid

    # -- engines --------------------------------------------------------------

    def interaction_loop(self, sorted_loop: bool = False):
        """sorted_loop: visit contacts in (min id, max id) order, so that each body's forces are
        summed in an order any engine can reproduce (the native engine's; bit-for-bit tests)."""
        y_ = self.y
        kn, ks = self.model.normal.kn, self.model.tangential.ks
        # without always_use_moment_law YADE applies moments to cohesive contacts only
        laws = [y_.Law2_ScGeom6D_CohFrictPhys_CohesionMoment(
                    always_use_moment_law=self.mode != "none", useIncrementalForm=False, label="rollingLaw"),
                y_.Law2_ScGeom_FrictPhys_CundallStrack()]
        return y_.InteractionLoop(
            [y_.Ig2_Sphere_Sphere_ScGeom6D(), y_.Ig2_Wall_Sphere_ScGeom()],
            [y_.Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(),
             y_.Ip2_FrictMat_FrictMat_FrictPhys(kn=y_.MatchMaker(algo="val", val=kn),
                                                ks=y_.MatchMaker(algo="val", val=ks))],
            laws, label="interactions", loopOnSortedInteractions=bool(sorted_loop))

    def stiffness_runner(self):
        """The engine that writes the exact kr into new contacts; it must run after
        the InteractionLoop of a step and before the next one (last is safest)."""
        if self.mode in ("stock", "none"):
            return None
        return self.y.PyRunner(command="__import__('rollpack_law').ACTIVE.assign_rolling_stiffness()",
                               iterPeriod=1, initRun=True, label="rollingStiffness")

    def engines(self, gravity=(0.0, -9.81, 0.0), damping: float = 0.2, verlet_dist: float = -0.5, extra=(),
                sorted_loop: bool = False):
        """The full engine list: reset, collide, interact, `extra`, integrate, kr pass.
        Local damping spares gravity (dampGravity=False), as in the study."""
        y_ = self.y
        engines = [y_.ForceResetter(),
                   y_.InsertionSortCollider([y_.Bo1_Sphere_Aabb(), y_.Bo1_Wall_Aabb()], verletDist=verlet_dist,
                                            label="collider"),
                   self.interaction_loop(sorted_loop), *extra,
                   y_.NewtonIntegrator(damping=damping, gravity=gravity, dampGravity=False, label="newton")]
        runner = self.stiffness_runner()
        if runner is not None:
            engines.append(runner)
        return engines

    def assign_rolling_stiffness(self) -> int:
        """Write kr = kn*(b*d_min)**2 into every particle contact made real since
        the last pass; returns how many were written."""
        t0 = time.perf_counter()
        it_min = self._checked_iter
        radius = self.radius
        kr_of = self.model.kr
        walls = self.wall_ids
        # the pass visits every contact each step, and this lazy walk over O.interactions is
        # its cheapest form measured (bench/RESULTS.md section 6: a list comprehension over
        # O.interactions.all(True) took 1.4-1.9x as long); only the few contacts made real
        # since the last pass reach the body
        n = 0
        for i in self.O.interactions:
            if i.iterMadeReal <= it_min:
                continue
            id1, id2 = i.id1, i.id2
            if id1 in walls or id2 in walls:
                continue
            i.phys.kr = kr_of(radius[id1], radius[id2])
            n += 1
        # the pass runs after the InteractionLoop, so no contact of this step is left
        self._checked_iter = self.O.iter
        self.n_assigned += n
        self.pass_seconds += time.perf_counter() - t0
        return n

    def rebind(self):
        """After O.load(): rebuild radius and wall tables from the loaded bodies."""
        global ACTIVE
        self.radius = {}
        self.wall_ids = set()
        for b in self.O.bodies:
            if isinstance(b.shape, self.y.Sphere):
                self.radius[b.id] = b.shape.radius
            else:
                self.wall_ids.add(b.id)
        self._checked_iter = self.O.iter - 1
        ACTIVE = self
