"""Post-processing of rollpack 2-D DEM runs (see postproc/README.md).

Sub-modules, one job each:

* :mod:`postproc.io`        -- reading and validating a run folder, atomic writes
* :mod:`postproc.measures`  -- pure numerical measures (no I/O, no plotting)
* :mod:`postproc.figures`   -- matplotlib figures (Agg backend)
* :mod:`postproc.analyze`   -- one run folder  -> ``analysis.json`` + figures
* :mod:`postproc.aggregate` -- a sweep folder  -> ``summary.csv``, figures,
  ``comparison.md``

Command line: ``python3 -m postproc {analyze,aggregate} ...``.
"""

from .errors import PostprocError

__version__ = "1.0"

__all__ = ["PostprocError", "__version__"]
