"""The 40-disk collapsing heap the engines are compared on, step by step.

A loose heap of 40 disks of every size (d = 0.474-1.423 mm) between three walls collapses
under gravity with the study's damping (b = 0.1, mu = 0.36, dt = 1e-6 s). The tests that hold
the engines' agreement (tests/test_engines_agree.py, tests/test_seam.py) and the script that
reports how far it goes (bench/agreement.py) build it here, so the bound tested and the number
reported are of the same heap.
"""
import numpy as np

import repo_path  # noqa: F401  (bench/repo_path.py: makes rollpack importable)
from rollpack import engines
from rollpack.model import ContactModel, Dynamics
from rollpack.placement import place_disks

WIDTH, HEIGHT = 0.009, 0.0085
#: the body quantities compared
KEYS = ("x", "y", "vx", "vy", "omega", "angle", "fx", "fy", "torque")


def heap(name, damp_gravity=False, **opts):
    """The heap on engine `name`, started (engine options in opts)."""
    if name == "native":
        opts.setdefault("native_rotation", "quaternion")  # YADE's arithmetic: bit for bit
    x, y, r = place_disks(40, WIDTH, HEIGHT, 0.474e-3, 1.423e-3, seed=5)
    e = engines.create(name, ContactModel.study(b=0.1, mu=0.36),
                       Dynamics(dt=1e-6, gravity=9.81, damping=0.2, damp_gravity=damp_gravity), **opts)
    e.add_disks(x, y, r)
    for wall, pos in (("bottom", 0.0), ("left", 0.0), ("right", WIDTH)):
        e.add_wall(wall, pos)
    e.start()
    return e


def state(e):
    """(the KEYS of every body as arrays, the snapshot they come from)."""
    s = e.snapshot()
    return {k: np.asarray(s.bodies[k]) for k in KEYS}, s


def rel_diff(a, b):
    """The largest difference of each of the KEYS, relative to the largest value of either."""
    out = {}
    for k in KEYS:
        scale = max(np.max(np.abs(a[k])), np.max(np.abs(b[k])), 1e-300)
        out[k] = float(np.max(np.abs(a[k] - b[k]))) / scale
    return out


def unsorted_from_a_frozen_state(steps=60000):
    """Both engines at the same mid-collapse state (reached bit for bit, YADE in sorted
    order: contacts with shear springs and rolling references), then YADE switched to its
    own storage order, which sums each body's forces in another order."""
    nat, yad = heap("native"), heap("yade", sorted_loop=True)
    nat.run(steps)
    yad.run(steps)
    a, s = state(nat)
    if not all(np.array_equal(a[k], state(yad)[0][k]) for k in KEYS):
        raise RuntimeError(f"the engines parted before the frozen state at step {steps}: "
                           "the sorted order should keep them bit for bit equal")
    loop = next(e for e in yad.O.engines if type(e).__name__ == "InteractionLoop")
    loop.loopOnSortedInteractions = False
    return nat, yad, s
