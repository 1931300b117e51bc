"""rollpack: the 2-D DEM packing protocol, its engines and its exports (docs/manual/developer/layout.md).

The package lives in scripts/, so the entry scripts there (run.py, pack.py, sweep.py,
slurm_sweep.py) import it with no path edit: Python puts a script's own folder first.
This file imports nothing on purpose: a module of the package costs only itself, so a
sweep reads tables without loading an engine and postproc takes ``rollpack.io`` alone.
"""
