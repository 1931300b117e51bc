"""What a run recorded, and what old exports lack: the one place postproc assumes a value.

Post-processing reads what a run recorded: its summary.json holds every parameter the run ran
with. Summaries written before a parameter existed lack its key; the value such a run ran with is
given here, once, with which committed exports lack it, so that no other module carries a copy of
a simulation default. A key neither recorded nor listed here is an error of the reader's making.
"""
from __future__ import annotations

#: The protocol of the study: the values of the choices the paper leaves open that the study's
#: runs recorded (every summary.json of the study's packings, e.g. the seeds sweep). The choices
#: study names a run's variant by those in which it differs from these.
STUDY_PROTOCOL = {"servo_speed": 0.05, "steady_window": 0.04, "nu_tol": 1e-3, "z_tol": 0.02,
                  "ke_tol": 1e-4, "sigma_tol": 0.01, "equilibrium": "whole_force", "dt": 5e-7,
                  "damping": 0.2}

#: key -> the value a run whose summary.json lacks it (or holds null or "") ran with
UNRECORDED = {
    # written before scenarios and packing methods were parameters (the paper, seeds, size, plateau,
    # choices and validation sweeps): every run was the study's packing, prepared by deposition
    "scenario": "packing",
    "method": "deposition",
    # written before the equilibrium phases were a choice (some runs of the paper, seeds and
    # validation sweeps): they ran the study's, the whole force damped
    "equilibrium": STUDY_PROTOCOL["equilibrium"],
    # the native engine's rotations before the angle variant existed (some validation runs)
    "native_rotation": "quaternion",
    # runs from before the engine seam were all YADE's (no committed summary lacks the key)
    "engine": "yade",
    # no committed summary lacks these; a run without them ran under the study's protocol
    **{k: v for k, v in STUDY_PROTOCOL.items() if k != "equilibrium"},
    # a pluviation run written without its rain's rate ran at rollpack's first one [kg/(m*s)]
    # (no committed pluviation run lacks it)
    "pluviation_rate": 150.0,
}


def get(summary: dict, key: str):
    """The value of ``key`` that the run of ``summary`` ran with: recorded, or for a summary written
    before the key existed, the one :data:`UNRECORDED` gives."""
    value = summary.get(key)
    return UNRECORDED[key] if value is None or value == "" else value


def run_kind(summary: dict) -> dict:
    """``{"scenario": ..., "method": ...}`` of the run whose summary.json is ``summary``."""
    return {k: str(get(summary, k)) for k in ("scenario", "method")}
