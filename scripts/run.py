#!/usr/bin/python3
"""One run of any scenario (rollpack.scenarios): build, phases, exports.

    /usr/bin/python3 scripts/run.py scenario=packing b=0.05 mu=0.36 n=1000 seed=1 out=runs/demo
    yade -n -x scripts/run.py          # with YADE_BATCH=table:line (yade-batch does this)
    yade-batch params/smoke.table scripts/run.py   # each row -> runs/smoke/<row name>/ (no out column)

Parameters and their defaults: the manual's parameter reference (docs/manual/reference/parameters.md); scenario
defaults to packing, the study. scripts/pack.py is this script under the study's name.
Exit codes: 0 done (or already done with these parameters), 2 bad input, a folder in use or holding
another run, 1 failure.
"""
import os
import sys

# under `yade -x` the script is exec'd in YADE's globals, where __file__ is YADE's own
_me = globals().get("__file__", "")
HERE = os.path.dirname(os.path.realpath(_me if os.path.basename(_me) in ("run.py", "pack.py") else sys.argv[0]))
# python3 puts this folder, the package's, first on sys.path; YADE's execfile does not
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from rollpack.cli import main  # noqa: E402

if __name__ == "__main__":
    # under `yade -x`, sys.argv holds the script's own arguments after its name
    code = main(sys.argv[1:])
    sys.stdout.flush()
    os._exit(code)  # YADE's atexit handlers can hang or print noise after a run
