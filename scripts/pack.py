#!/usr/bin/python3
"""One packing run of the study: placement, deposition, compression, export.

    /usr/bin/python3 scripts/pack.py b=0.05 mu=0.36 n=1000 seed=1 out=runs/demo
    yade -n -x scripts/pack.py          # with YADE_BATCH=table:line (yade-batch does this)
    yade-batch params/smoke.table scripts/pack.py   # each row -> runs/smoke/<row name>/ (no out column)

The same script as scripts/run.py (one main, rollpack.cli), whose scenario defaults to
the packing study. Parameters and their defaults: scripts/rollpack/params.py (and the README).
Exit codes: 0 done (or already done), 2 bad input or folder in use, 1 failure.
"""
import os
import sys

# under `yade -x` the script is exec'd in YADE's globals, where __file__ is YADE's own
_me = globals().get("__file__", "")
HERE = os.path.dirname(os.path.abspath(_me if os.path.basename(_me) in ("run.py", "pack.py") else sys.argv[0]))
# rollpack's modules, the YADE law and the repository root (rollpack_io, the one atomic writer)
sys.path[:0] = [HERE, os.path.join(os.path.dirname(HERE), "yade-law"), os.path.dirname(HERE)]

from rollpack.cli import main  # noqa: E402

if __name__ == "__main__":
    # under `yade -x`, sys.argv holds the script's own arguments after its name
    code = main(sys.argv[1:])
    sys.stdout.flush()
    os._exit(code)  # YADE's atexit handlers can hang or print noise after a run
