"""The main of the run scripts (scripts/run.py, scripts/pack.py): parameters in, one run out.

Exit codes: 0 done (or already done with these parameters), 2 bad input, a folder in use or holding
another run, 1 failure.
"""
from __future__ import annotations

import sys

from .params import ParameterError, check_output_folder, read


def main(argv: list[str]) -> int:
    try:
        p, source = read(argv)
        out = check_output_folder(p["out"])
        p["out"] = out
    except ParameterError as e:
        print(f"rollpack: error: {e}", file=sys.stderr, flush=True)
        return 2
    # imported only once the parameters are good: a bad word fails before any engine loads
    from .engines import EngineUnavailable, check_available
    from .model import CheckpointMismatch
    from .placement import PlacementError
    from .protocol import log, main_run
    from .runfolder import LockedError, OtherParameters
    log(f"parameters from {source}: scenario={p['scenario']} method={p['method']} engine={p['engine']} "
        f"b={p['b']} mu={p['mu']} n={p['n']} seed={p['seed']} dt={p['dt']} -> {out}")
    try:
        check_available(p["engine"])
        return main_run(p, out)
    except (LockedError, OtherParameters, PlacementError, CheckpointMismatch, EngineUnavailable) as e:
        print(f"rollpack: error: {e}", file=sys.stderr, flush=True)
        return 2
