#!/usr/bin/python3
"""One packing run of the study: placement, deposition, compression, export.

    /usr/bin/python3 scripts/pack.py b=0.05 mu=0.36 n=1000 seed=1 out=runs/demo
    yade -n -x scripts/pack.py          # with YADE_BATCH=table:line (yade-batch does this)
    yade-batch params/smoke.table scripts/pack.py   # each row -> runs/smoke/<row name>/ (no out column)

Parameters and their defaults: scripts/rollpack/params.py (and the README).
Exit codes: 0 done (or already done), 2 bad input or folder in use, 1 failure.
"""
import os
import sys

# under `yade -x` the script is exec'd in YADE's globals, where __file__ is YADE's own
_me = globals().get("__file__", "")
HERE = os.path.dirname(os.path.abspath(_me if os.path.basename(_me) == "pack.py" else sys.argv[0]))
# rollpack's modules, the YADE law and the repository root (rollpack_io, the one atomic writer)
sys.path[:0] = [HERE, os.path.join(os.path.dirname(HERE), "yade-law"), os.path.dirname(HERE)]

from rollpack.params import ParameterError, check_output_folder, read  # noqa: E402


def main(argv):
    try:
        p, source = read(argv)
        out = check_output_folder(p["out"])
        p["out"] = out
    except ParameterError as e:
        print(f"rollpack: error: {e}", file=sys.stderr, flush=True)
        return 2
    from rollpack.engines import EngineUnavailable, check_available
    from rollpack.model import CheckpointMismatch
    from rollpack.placement import PlacementError
    from rollpack.protocol import log, main_run
    from rollpack.runfolder import LockedError
    log(f"parameters from {source}: engine={p['engine']} b={p['b']} mu={p['mu']} n={p['n']} seed={p['seed']} "
        f"dt={p['dt']} -> {out}")
    try:
        check_available(p["engine"])
        return main_run(p, out)
    except (LockedError, PlacementError, CheckpointMismatch, EngineUnavailable) as e:
        print(f"rollpack: error: {e}", file=sys.stderr, flush=True)
        return 2


if __name__ == "__main__":
    # under `yade -x`, sys.argv holds the script's own arguments after its name
    code = main(sys.argv[1:])
    sys.stdout.flush()
    os._exit(code)  # YADE's atexit handlers can hang or print noise after a run
