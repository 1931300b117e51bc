"""Fault injection for the reliability tests: named points, never moments in time.

A run passes through named points: ``placement`` (half-way through placing the
disks), ``phase:<name>`` (the second history sample of each phase of the
scenario, by its name; the packing's: deposition, deposition_equilibrium,
compression, compression_equilibrium; repose's: fill, fill_equilibrium, collapse,
collapse_equilibrium; avalanche's: fill, fill_equilibrium, tilt, avalanche,
avalanche_equilibrium) and the name of a
file it writes (``state.json``, ``scene``, ``particles.csv``, ``contacts.csv``,
``summary.json``, ...), reached once the file's temporary copy is complete and
before it is renamed into place -- the worst moment for a crash.

* ``ROLLPACK_KILL_AT=<point>``: the run kills itself with SIGKILL there;
* ``ROLLPACK_STOP_AT=<point>``: the run stops itself with SIGSTOP there, frozen with
  everything it holds (its folder's lock, say) until it is sent SIGCONT or SIGKILL.
  A test learns that it stopped with ``os.waitpid(pid, os.WUNTRACED)``.

Unset, this does nothing. However fast the engine, a point is reached exactly when
the run gets there, so a test never races the run.
"""
import os
import signal


def maybe_die(point: str) -> None:
    if os.environ.get("ROLLPACK_KILL_AT") == point:
        os.kill(os.getpid(), signal.SIGKILL)
    if os.environ.get("ROLLPACK_STOP_AT") == point:
        os.kill(os.getpid(), signal.SIGSTOP)
