"""Fault injection for the reliability tests.

With ROLLPACK_KILL_AT=<point> in the environment the run kills itself with
SIGKILL when it reaches <point>: ``placement`` (half-way through placing the
disks) or the name of a file (``state.json``, ``scene``, ``contacts.csv``,
``summary.json``, ...) after its temporary copy is written and before it is
renamed into place -- the worst moment for a crash. Unset, this does nothing.
"""
import os
import signal


def maybe_die(point: str) -> None:
    if os.environ.get("ROLLPACK_KILL_AT") == point:
        os.kill(os.getpid(), signal.SIGKILL)
