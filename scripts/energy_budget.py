#!/usr/bin/python3
"""The energy budget of a packing run, phase by phase (rollpack.budget; `make frictionless`).

    /usr/bin/python3 scripts/energy_budget.py b=0 mu=0 n=500 seed=7 dt=1e-6 out=runs/budget [--samples-only]

Writes <out>/energy_budget.csv and energy_budget.png besides the run's own exports.
"""
import os
import sys

# one thread unless asked: set before numpy and the engines load
os.environ.setdefault("OMP_NUM_THREADS", "1")

from rollpack.budget import main  # noqa: E402  (python3 puts scripts/, the package's folder, first on the path)

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
