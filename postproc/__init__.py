"""Post-processing of rollpack 2-D DEM runs (docs/manual/guide/postproc.md).

Sub-modules, one job each:

* :mod:`postproc.io`        -- reading and validating a run folder, the file names, atomic writes
* :mod:`postproc.recorded`  -- what a run recorded, and what old exports lack (the one place)
* :mod:`postproc.measures`  -- pure numerical measures (no I/O, no plotting)
* :mod:`postproc.stats`     -- statistics over runs: seed means, Welch's test, trends against b
* :mod:`postproc.figures`   -- matplotlib figures (Agg backend)
* :mod:`postproc.kinds`     -- the table of scenarios: each one's analysis, freshness and aggregation
* :mod:`postproc.analyze`   -- one run folder  -> ``analysis.json`` + figures, by its kind
  (:mod:`postproc.packing`, :mod:`postproc.repose`, :mod:`postproc.avalanche`)
* :mod:`postproc.runs`      -- finding a sweep's runs and gathering their analyses
* :mod:`postproc.aggregate` -- a sweep folder  -> ``summary.csv``, figures, ``comparison.md``, by
  its kind (:mod:`postproc.packing_sweep` with :mod:`postproc.paper` and
  :mod:`postproc.comparison`; :mod:`postproc.strength`; :mod:`postproc.heaps`)
* :mod:`postproc.publish`, :mod:`postproc.size`, :mod:`postproc.choices`, :mod:`postproc.methods`,
  :mod:`postproc.compare_engines` -- the studies across sweeps

Command line: ``python3 -m postproc {analyze,aggregate,publish,size,choices,compare-engines,methods} ...``.
"""

from .errors import PostprocError

__version__ = "1.0"

__all__ = ["PostprocError", "__version__"]
