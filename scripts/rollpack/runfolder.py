"""A run's folder: its lock, its provenance, its checkpoint.

* ``.lock``: held with flock() for the life of the run, so a second run on the
  same folder refuses at once, and a crashed run (whose lock the kernel drops)
  never leaves it stuck.
* ``checkpoint/``: ``scene-<iter><suffix>`` (the engine's own save: ``.yade.gz``
  or ``.native.npz``) and ``state.json`` (the protocol's position and history, and
  the engine that wrote the scene), written in that order, each atomically;
  state.json names the scene it goes with, so a crash between the two writes
  leaves the previous, consistent pair in force.
* ``summary.json`` is written last of all: its ``finished`` key marks a run done, and its
  ``parameters`` key holds the parameters the run was made with, so a finished folder asked to
  run other parameters refuses (differences) instead of answering for them.
"""
from __future__ import annotations

import fcntl
import glob
import json
import os
import socket
import subprocess
import sys

from .export import write_json
from .params import DEFAULTS, describe_differences, differing

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


#: parameter names that a summary.json from before summaries kept ``parameters`` uses for a measure:
#: box_summary's sigma_v is the stress measured on the top wall, not the parameter (the target)
MEASURED_IN_OLD_SUMMARIES = ("sigma_v",)


#: what a native run whose summary.json is from before a parameter was recorded ran with, where that
#: is not the parameter's default today: the native engine turned disks by quaternions before the
#: angle variant existed (and became the default). postproc.recorded holds the same fact for
#: post-processing, which reads no rollpack module of the simulation.
RAN_BEFORE_RECORDED = {"native": {"native_rotation": "quaternion"}}


def recorded_parameters(summary: dict) -> dict:
    """The parameters the run of `summary` (its summary.json) was made with: its ``parameters``
    key; an older summary has them only at its top level, beside its measures, where the names of
    MEASURED_IN_OLD_SUMMARIES hold measures, so those count as unknown there (not compared), and a
    parameter it lacks ran as RAN_BEFORE_RECORDED says for its engine, or else as its default."""
    if isinstance(summary.get("parameters"), dict):
        return dict(summary["parameters"])
    old = {k: v for k, v in summary.items() if k in DEFAULTS and k not in MEASURED_IN_OLD_SUMMARIES}
    return {**RAN_BEFORE_RECORDED.get(old.get("engine"), {}), **old}


def differences(summary: dict | None, asked: dict) -> list | None:
    """None when `summary` is not that of a finished run; else the parameters (params.differing)
    on which its run and one asked for with `asked` differ ([] when it is the same run). A
    parameter an old summary cannot tell (MEASURED_IN_OLD_SUMMARIES) is taken as asked."""
    if not (summary and summary.get("finished")):
        return None
    recorded = recorded_parameters(summary)
    if "parameters" not in summary:
        recorded.update({k: asked[k] for k in MEASURED_IN_OLD_SUMMARIES if k in asked})
    return differing(recorded, asked)


def read_summary(path: str) -> dict | None:
    """The summary.json in folder `path`, or None when there is none or it cannot be read."""
    try:
        with open(os.path.join(path, "summary.json")) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


class LockedError(RuntimeError):
    """Another live run holds the folder."""


class OtherParameters(ValueError):
    """The folder holds a run (finished or not) made with other parameters than those asked for."""


class RunFolder:
    def __init__(self, path: str):
        self.path = path
        self.ckpt = os.path.join(path, "checkpoint")
        self._lock = None

    # -- lock -------------------------------------------------------------------

    def lock(self) -> None:
        f = open(os.path.join(self.path, ".lock"), "a+")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            f.close()
            raise LockedError(f"run folder {self.path} is in use by {holder}; wait for it to finish "
                              f"or stop it before starting another run here") from None
        f.seek(0)
        f.truncate()
        f.write(f"pid {os.getpid()} on {socket.gethostname()}\n")
        f.flush()
        self._lock = f
        # temporary files of a run that was killed mid-write: never renamed, never read
        for stale in glob.glob(os.path.join(self.path, "*.tmp*")) + glob.glob(os.path.join(self.path, "*", "*.tmp*")):
            os.remove(stale)

    # -- state ------------------------------------------------------------------

    def summary(self) -> dict | None:
        return read_summary(self.path)

    def refuse_other_parameters(self, asked: dict) -> None:
        """Raise OtherParameters, naming each parameter that differs with both values, when the folder
        holds a finished run made with parameters other than `asked` (differences). Only reads: call it
        before lock(), so that a refused run leaves every file of the folder as it was."""
        diff = differences(self.summary(), asked)
        if diff:
            raise OtherParameters(f"{self.path} holds a finished run with other parameters: "
                                  f"{describe_differences(diff)}; nothing was run and its files are unchanged: "
                                  f"use another folder, or delete this one to run it again")

    def is_finished(self) -> bool:
        s = self.summary()
        return bool(s and s.get("finished"))

    def load_checkpoint(self) -> tuple[dict, str] | None:
        """(protocol state, scene path) of the last complete checkpoint, or None."""
        try:
            with open(os.path.join(self.ckpt, "state.json")) as f:
                state = json.load(f)
        except (OSError, ValueError):
            return None
        scene = os.path.join(self.ckpt, state["scene"])
        return (state, scene) if os.path.exists(scene) else None

    def save_checkpoint(self, engine, state: dict) -> None:
        os.makedirs(self.ckpt, exist_ok=True)
        name = f"scene-{engine.iter:012d}{engine.checkpoint_suffix}"
        engine.save(os.path.join(self.ckpt, name))
        write_json(os.path.join(self.ckpt, "state.json"), dict(state, scene=name, engine=engine.name))
        for old in glob.glob(os.path.join(self.ckpt, "scene-*")):
            if os.path.basename(old) != name:
                os.remove(old)


def revision(root: str = ROOT) -> str:
    """rollpack's git revision now (``+modified`` with uncommitted changes to tracked files outside
    results/ and docs/: results/ holds published study outputs, which sweeps rewrite while they run,
    and docs/ prose, neither of them code)."""
    try:
        rev = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10).stdout.strip() or "unknown"
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no", "--",
                                ".", ":(exclude)results", ":(exclude)docs"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        if dirty and rev != "unknown":
            rev += "+modified"
    except (OSError, subprocess.SubprocessError):
        rev = "unknown"
    return rev


#: the revision of the code this process runs: taken once, when it starts (the checkout may move on
#: while a long run goes; the code the process imported does not)
PROCESS_REVISION = revision()


def provenance(engine, revisions=None) -> dict:
    """The engine and its version, rollpack's git revision and the command that made the run.

    ``revisions``: the revisions of every process that ran a part of it (a resumed run has
    several), first the one that started it; rollpack_revision is that first one."""
    revisions = list(revisions or [PROCESS_REVISION])
    return dict(engine=engine.name, engine_version=engine.version,
                yade_version=engine.version if engine.name == "yade" else None,
                rollpack_revision=revisions[0], rollpack_revisions=revisions,
                command=" ".join([sys.executable] + sys.argv), yade_batch=os.environ.get("YADE_BATCH", ""),
                omp_threads=os.environ.get("OMP_NUM_THREADS", ""), host=socket.gethostname())
