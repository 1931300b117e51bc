#!/usr/bin/python3
"""The contact probe: two disks, or a disk and a wall, through one prescribed motion on a real engine,
to see the contact law before trusting it (rollpack.probe says what it does and writes).

    /usr/bin/python3 scripts/probe.py motion=collision partner=disk v0=1 out=runs/probe
    /usr/bin/python3 scripts/probe.py motion=slide overlap=1e-6 slide=5e-6 mu=0.36
    /usr/bin/python3 scripts/probe.py motion=roll theta=1e-3 b=0.1 engine=yade

Writes probe.csv, probe.png and probe.json into `out`. Exit codes: 0 done, 2 bad input (nothing
written), 1 failure.
"""
import sys

from rollpack.probe import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
