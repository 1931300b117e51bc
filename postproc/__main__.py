"""Command line: ``python3 -m postproc {analyze,aggregate} ...``.

Exit status: 0 on success, 2 on bad input or usage (message on stderr as
``postproc: error: <message>``).
"""

from __future__ import annotations

import argparse
import sys

from .errors import PostprocError

DESCRIPTION = """\
Post-processing of rollpack 2-D DEM runs.

  analyze RUN_DIR...   write RUN_DIR/analysis.json and RUN_DIR/figures/*.png
                       (also for RUN_DIR/deposited/ when present)
  aggregate SWEEP_DIR  analyse every run below SWEEP_DIR and write
                       SWEEP_DIR/summary.csv, summary_grouped.csv,
                       comparison.md and figures/*.png|pdf
  publish SWEEP_DIR DOCS_DIR
                       copy each finished run's summary.json and analysis.json
                       to DOCS_DIR and aggregate DOCS_DIR from them alone
                       (summary.csv, summary_grouped.csv, comparison.md,
                       figures/*.png): the small outputs to commit
  size OUT_DIR DIR...  one (b, mu) against the number of disks, over the
                       runs below the DIRs: OUT_DIR/size.csv, size.md,
                       figures/size.png
  choices OUT_DIR DIR...
                       runs that differ from the study's protocol in a choice
                       (servo speed, steady tolerances, equilibrium phases, dt)
                       against those that do not: OUT_DIR/choices.csv, .md
  compare-engines DIR  the runs below DIR grouped by (b, mu) and engine: mean
                       and standard error over seeds of nu, Z, K, A per engine
                       and their difference in units of its standard error
  methods OUT_DIR --method LABEL=DIR ... [--rate DIR]
                       the study under several packing methods (the first the
                       reference): which findings hold under which method, and
                       how far the methods differ in standard errors:
                       OUT_DIR/comparison.md, summary_methods.csv, figures/
"""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="postproc", description=DESCRIPTION,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", metavar="{analyze,aggregate,publish,size,choices,compare-engines,methods}")
    sub.required = True

    a = sub.add_parser("analyze", help="analyse run folder(s)",
                       description="Analyse run folder(s): analysis.json + figures.")
    a.add_argument("run_dirs", nargs="+", metavar="RUN_DIR")
    a.add_argument("--no-figures", action="store_true", help="write analysis.json only")
    a.add_argument("--no-deposited", action="store_true",
                   help="skip the deposited/ subfolder")

    g = sub.add_parser("aggregate", help="aggregate a sweep folder",
                       description="Analyse every run below SWEEP_DIR (reusing up-to-date "
                                   "analysis.json) and write summary.csv, comparison.md "
                                   "and figures/.")
    g.add_argument("sweep_dir", metavar="SWEEP_DIR")
    g.add_argument("--force", action="store_true",
                   help="re-analyse runs even if analysis.json is up to date")
    g.add_argument("--no-run-figures", action="store_true",
                   help="do not write per-run figures when (re-)analysing runs")
    g.add_argument("--strict", action="store_true",
                   help="fail on the first bad run instead of skipping it")
    g.add_argument("--mu-ref", type=float, default=0.36,
                   help="μ for the fn_angular and pfn figures (closest present; default 0.36)")
    g.add_argument("--fabric-pairs", default="0.08:0.02,0.36:0.05,0.70:0.15",
                   help="(μ:b) pairs for fabric_polar, comma separated "
                        "(nearest present are used; default %(default)s)")
    pb = sub.add_parser("publish", help="publish a sweep's small outputs",
                        description="Copy each finished run's summary.json and analysis.json "
                                    "below SWEEP_DIR to DOCS_DIR, then aggregate DOCS_DIR from "
                                    "them alone (PNG figures).")
    pb.add_argument("sweep_dir", metavar="SWEEP_DIR")
    pb.add_argument("docs_dir", metavar="DOCS_DIR")
    pb.add_argument("--mu-ref", type=float, default=0.36,
                    help="μ for the fn_angular and pfn figures (closest present; default 0.36)")
    pb.add_argument("--fabric-pairs", default="0.08:0.02,0.36:0.05,0.70:0.15",
                    help="(μ:b) pairs for fabric_polar (default %(default)s)")
    z = sub.add_parser("size", help="one (b, mu) against the number of disks",
                       description="Gather the runs at (b, mu) below the DIRs and write "
                                   "OUT_DIR/size.csv, size.md and figures/size.png.")
    z.add_argument("out_dir", metavar="OUT_DIR")
    z.add_argument("dirs", nargs="+", metavar="DIR")
    z.add_argument("--b", type=float, default=0.05, help="rolling coefficient b (default 0.05)")
    z.add_argument("--mu", type=float, default=0.36, help="friction coefficient (default 0.36)")
    ch = sub.add_parser("choices", help="what each protocol choice moves",
                        description="Group the runs below the DIRs by (n, b, mu) and protocol "
                                    "variant; write OUT_DIR/choices.csv and choices.md.")
    ch.add_argument("out_dir", metavar="OUT_DIR")
    ch.add_argument("dirs", nargs="+", metavar="DIR")
    for sp in (g, pb):
        sp.add_argument("--reference", metavar="DIR",
                        help="another sweep (runs or published, e.g. results/seeds): its seed "
                             "scatter per (μ, b) drawn behind the ν, Z, K, A figures and "
                             "compared point by point in comparison.md")
        sp.add_argument("--full-size", metavar="DIR",
                        help="a biaxial sweep only: a full-size packing sweep (e.g. results/paper) whose K is "
                             "set beside Jaky's K0 = 1 - sin(phi) too (jaky_full_size.csv)")
    c = sub.add_parser("compare-engines", help="compare two engines over seeds",
                       description="Group the runs below DIR by (b, mu) and engine and compare the "
                                   "engines' means over seeds (markdown table).")
    c.add_argument("sweep_dir", metavar="DIR")
    c.add_argument("--out", help="also write the table to this file")
    mt = sub.add_parser("methods", help="the study under several packing methods",
                        description="Compare the runs of several packing methods (LABEL=DIR, the first the "
                                    "reference) finding by finding and point by point; write "
                                    "OUT_DIR/comparison.md, summary_methods.csv and figures/.")
    mt.add_argument("out_dir", metavar="OUT_DIR")
    mt.add_argument("--method", action="append", default=[], metavar="LABEL=DIR", required=True,
                    help="a method's label and the folder of its runs (give it once per method)")
    mt.add_argument("--rate", metavar="DIR", help="runs of the pluviation rate study (one (μ, b) point)")
    return p


def _pairs(text: str):
    try:
        pairs = [tuple(float(v) for v in item.split(":")) for item in text.split(",") if item]
    except ValueError:
        pairs = None
    if not pairs or any(len(p) != 2 for p in pairs):
        raise PostprocError(f"--fabric-pairs: expected MU:B[,MU:B...], got {text!r}")
    return pairs


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "compare-engines":
            from .compare_engines import main as compare_main
            return compare_main(args.sweep_dir, args.out)
        if args.command == "methods":
            from .methods import methods_study, parse_methods

            res = methods_study(args.out_dir, parse_methods(args.method), args.rate)
            print(f"{args.out_dir}: {len(res['runs'])} runs of {res['runs']['method'].nunique()} methods compared")
            return 0
        if args.command == "choices":
            from .choices import choices_study

            table = choices_study(args.out_dir, args.dirs)
            print(f"{args.out_dir}: {len(table)} (n, b, mu, variant) groups")
            return 0
        if args.command == "size":
            from .size import size_study

            table = size_study(args.out_dir, args.dirs, b=args.b, mu=args.mu)
            print(f"{args.out_dir}: sizes {', '.join(str(n) for n in table['n'])} "
                  f"({int(table['n_runs'].sum())} runs)")
            return 0
        if args.command == "publish":
            from .publish import publish

            res = publish(args.sweep_dir, args.docs_dir, fabric_pairs=_pairs(args.fabric_pairs),
                          mu_ref=args.mu_ref, reference=args.reference,
                          full_size=args.full_size)
            print(f"{args.docs_dir}: {len(res['published'])} run(s) published from "
                  f"{args.sweep_dir}, {res['n_runs']} aggregated")
            return 0
        if args.command == "analyze":
            from .analyze import analyze_run, describe

            for run in args.run_dirs:
                a = analyze_run(run, figures=not args.no_figures,
                                deposited=not args.no_deposited)
                print(f"{run}: {describe(a)}")
        else:
            from .aggregate import aggregate

            res = aggregate(args.sweep_dir, force=args.force,
                            run_figures=not args.no_run_figures, strict=args.strict,
                            fabric_pairs=_pairs(args.fabric_pairs), mu_ref=args.mu_ref,
                            reference=args.reference, full_size=args.full_size)
            print(f"{args.sweep_dir}: {res['n_runs']} run(s) aggregated"
                  + (f", {res['n_skipped']} skipped" if res["n_skipped"] else ""))
    except PostprocError as exc:
        print(f"postproc: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
