#!/usr/bin/python3
"""Run a yade-batch parameter table as a sweep, then aggregate it: rollpack.sweep says how.

    /usr/bin/python3 scripts/sweep.py TABLE SWEEP_DIR [--jobs N] [--engine native|yade]
                                      [--runner own|yade-batch] [--no-aggregate] [--published DIR]
    /usr/bin/python3 scripts/sweep.py --check TABLE        # validate only
"""
import sys

from rollpack.sweep import main

if __name__ == "__main__":
    sys.exit(main())
