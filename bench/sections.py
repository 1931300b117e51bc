"""From measurements to the report's tables: the arithmetic and the seven sections.

Each section_* function takes measurements (results of bench/timing.py, or stand-ins) and
returns the section's markdown lines and its csv rows; none measures, reads a file or
writes one, so any of them can be checked on numbers worked out by hand (tests/test_bench.py).
"""
from __future__ import annotations

import math
import os
import statistics

import numpy as np

import plan

#: each section's number and short title, for a section reported as failed
TITLES = {"throughput": (1, "Throughput"), "yade_law": (2, "YADE's law cost"), "threads": (3, "Threads"),
          "memory": (4, "Memory"), "time": (5, "Time to result"), "faster": (6, "Faster, same physics"),
          "scaling": (7, "Throughput against N")}


# ------------------------------------------------------------------ arithmetic

def rate(r: dict) -> float:
    """Particle-steps per second per core of one measurement."""
    return r["n"] * r["steps"] / r["wall"] / r.get("threads", 1)


def steps_per_s(r: dict) -> float:
    return r["steps"] / r["wall"]


def median_of(results: list, f) -> float:
    return float(statistics.median(f(r) for r in results))


def power_fit(ns, values, n_new):
    """values ~ c * n**p fitted on logs; returns (value at n_new, p)."""
    p, logc = np.polyfit(np.log(np.asarray(ns, float)), np.log(np.asarray(values, float)), 1)
    return float(np.exp(logc) * n_new ** p), float(p)


def rounds(jobs: int, slots: int) -> int:
    """Rounds of equal jobs run `slots` at a time."""
    return math.ceil(jobs / slots)


def fmt_rate(v: float) -> str:
    """Particle-steps per second in millions, three significant figures."""
    return f"{v / 1e6:.3g}"


# ------------------------------------------------------------------ sections (from measurements to tables)

def section_throughput(tp: dict) -> tuple:
    """tp: {n: {variant: [results]}} -> (markdown lines, csv rows)."""
    md = ["## 1. Throughput: particle-steps per second per core (millions), settled packings", "",
          "| N | native, 1 thread | YADE exact kr | YADE stock rolling | LAMMPS granular | native / YADE exact "
          "| native / YADE stock | native / LAMMPS | contacts after the timed steps (native / YADE exact / LAMMPS) |",
          "|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for n in sorted(tp):
        v = tp[n]
        med = {k: median_of(v[k], rate) for k in v if v[k]}
        for k, x in med.items():
            rows.append(dict(section="throughput", n=n, variant=k, particle_steps_per_s_per_core=x,
                             steps_per_s=median_of(v[k], steps_per_s), contacts=v[k][-1].get("contacts"),
                             steps=v[k][-1]["steps"]))

        def cell(k):
            return fmt_rate(med[k]) if k in med else "not measured"

        def ratio(a, b):
            if a in med and b in med:
                rows.append(dict(section="throughput_ratio", n=n, variant=f"{a}/{b}", value=med[a] / med[b]))
                return f"{med[a] / med[b]:.1f}"
            return "-"

        contacts = " / ".join(str(v[k][-1].get("contacts")) if v.get(k) else "-" for k in ("native", "yade_exact", "lammps"))
        md.append(f"| {n} | {cell('native')} | {cell('yade_exact')} | {cell('yade_stock')} | {cell('lammps')} | "
                  f"{ratio('native', 'yade_exact')} | {ratio('native', 'yade_stock')} | {ratio('native', 'lammps')} | "
                  f"{contacts} |")
    md += ["", "Each cell is the median of the repetitions; the variants alternate on the same state (the real "
           "native run's exported final state, loaded into each engine by bench/convert.py; the top wall held "
           "still, no servo). YADE exact is the study's law in YADE (what `engine=yade` runs); YADE stock is "
           "YADE's alphaKr-based rolling stiffness, not the study's law, with no Python pass. LAMMPS (Debian's "
           "`lmp`, serial) steps the nearest law pair_style granular has: hooke normal, linear_history "
           "tangential, rolling sds with k_roll = 16 b^2 kn (rollpack's kr for equal disks) and no threshold, "
           "frictionless fix wall/gran walls, dimension 2, fix nve/sphere disc, fix enforce2d; LAMMPS has no "
           "local damping, so its contacts are damped instead (0.2 of critical for the mean disk). The contacts re-form from the overlaps in the first step with their "
           "springs at zero, so each packing relaxes a little while it is timed (last column).", ""]
    return md, rows


def section_yade_law(tp: dict) -> tuple:
    md = ["## 2. YADE's law cost (steps per second; the reference engine's own variants)", "",
          "| N | exact kr | stock rolling | no moments | exact / stock | stock / no moments | kr pass share of exact |",
          "|---|---|---|---|---|---|---|"]
    rows = []
    for n in sorted(tp):
        v = tp[n]
        if not all(v.get(k) for k in ("yade_exact", "yade_stock", "yade_none")):
            continue
        s = {k: median_of(v[k], steps_per_s) for k in ("yade_exact", "yade_stock", "yade_none")}
        share = median_of(v["yade_exact"], lambda r: r["timings"].get("kr_pass", 0.0) / r["wall"])
        md.append(f"| {n} | {s['yade_exact']:.1f} | {s['yade_stock']:.1f} | {s['yade_none']:.1f} | "
                  f"{s['yade_exact'] / s['yade_stock']:.2f} | {s['yade_stock'] / s['yade_none']:.2f} | {share:.0%} |")
        rows.append(dict(section="yade_law", n=n, variant="kr_pass_share", value=share))
    md += ["", "The exact kr costs YADE a Python pass over the contacts every step (Debian's YADE ships no headers, "
           "so no compiled plugin); the native engine computes the same kr in C++.", ""]
    return md, rows


def section_threads(th: dict, n: int) -> tuple:
    """th: {"j1": [..], "j2": [..], "two_j1": [[r, r], ...]} at n disks."""
    j1, j2 = median_of(th["j1"], steps_per_s), median_of(th["j2"], steps_per_s)
    per_job = float(statistics.median(statistics.mean(steps_per_s(r) for r in pair) for pair in th["two_j1"]))
    slowdown = j1 / per_job
    md = [f"## 3. Threads (native engine, {n} disks; steps per second)", "",
          "| one job, 1 thread | one job, 2 threads | 2 threads / 1 | two 1-thread jobs at once: each | "
          "together | each / alone |", "|---|---|---|---|---|---|",
          f"| {j1:.0f} | {j2:.0f} | {j2 / j1:.2f} | {per_job:.0f} | {2 * per_job:.0f} | {per_job / j1:.2f} |", "",
          "A fixed thread count gives the same result whatever it is. The last columns are `make paper`'s "
          "question: on 2 cores it runs two one-thread jobs at once; each runs at that share of a lone job's rate "
          "(memory bandwidth and the shared cache), which section 5 applies to the full study.", ""]
    rows = [dict(section="threads", n=n, variant="j1", steps_per_s=j1),
            dict(section="threads", n=n, variant="j2", steps_per_s=j2),
            dict(section="threads", n=n, variant="j2/j1", value=j2 / j1),
            dict(section="threads", n=n, variant="two_j1_jobs_each", steps_per_s=per_job),
            dict(section="threads", n=n, variant="alone/each_of_two", value=slowdown)]
    return md, rows, slowdown


def section_memory(tp: dict, th: dict | None, recs: dict, full: int) -> tuple:
    """Peak RSS [MB] of every measured process, by size: the throughput runs (tp), the two-thread
    native run at the largest size (th) and the real protocol runs (recs)."""
    sizes = sorted(set(tp) | {full})
    md = ["## 4. Memory: peak resident set size (MB)", "",
          "| process | " + " | ".join(f"N = {n}" for n in sizes) + " |", "|---|" + "---|" * len(sizes)]
    rows = []

    def line(label, key, per_size):
        cells = []
        for n in sizes:
            res = [r for r in per_size.get(n, []) if r.get("peak_rss_kb")]
            if not res:
                cells.append("-")
                continue
            kb = median_of(res, lambda r: r["peak_rss_kb"])
            cells.append(f"{kb / 1024:.0f}")
            rows.append(dict(section="memory", n=n, variant=key, peak_rss_kb=kb))
        if any(c != "-" for c in cells):
            md.append(f"| {label} | " + " | ".join(cells) + " |")

    for k, label in plan.THROUGHPUT.items():
        line(f"{label} (loaded state, stepped)", k, {n: tp[n].get(k, []) for n in tp})
    if th:
        line("native, 2 threads (loaded state, stepped)", "native_j2", {full: th["j2"]})
    line("the real protocol run (scripts/pack.py, native; threads: section 5)", "native_protocol_run",
         {n: [dict(peak_rss_kb=(recs[n].get("run") or {}).get("maxrss_kb"))] for n in recs})
    md += ["", "Peak RSS of each whole process (Python and numpy, or LAMMPS and MPI, the engine and the state), "
           "by GNU time; median of the repetitions.", ""]
    return md, rows


def section_time(recs: dict, full: int, slowdown: float | None, cores: int, paper: list,
                 speedup2: float | None = None, compare: dict | None = None) -> tuple:
    """recs: {n: run record}; paper: the paper table's rows (parameter dicts); compare: the
    full-size run again on another thread count (--compare-threads), or None."""
    md = ["## 5. Time to result: real runs of the protocol (native engine, dt = 5e-7 s)", "",
          "| N | threads | native build | steps | simulated s | wall s | steps/s | particle-steps/s | outside the engine "
          "| load average at start → end |", "|---|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for n, rec in [(n, recs[n]) for n in sorted(recs)] + ([(full, compare)] if compare else []):
        s, r = rec["summary"], rec.get("run") or {}
        wall = s["wall_clock_seconds"]
        inside, outside = s.get("seconds_in_engine"), s.get("seconds_outside_engine")
        share = f"{outside / (inside + outside):.1%}" if inside else "not recorded"
        build = s.get("engine_version", "?") + (" (not the current build)" if rec.get("stale") else "")
        load = f"{r.get('load_start', '?').split()[0]} → {r.get('load_end', '?').split()[0]}" if r else "not recorded"
        md.append(f"| {n} | {s.get('threads', 1)} | {build} | {s['steps']} | {s['simulated_time']:.3f} | {wall:.0f} | {s['steps'] / wall:.0f} | "
                  f"{fmt_rate(n * s['steps'] / wall)} M | {share} | {load} |")
        rows.append(dict(section="time", n=n, variant="total" if rec is not compare else f"threads{s.get('threads', 1)}",
                         steps=s["steps"], wall=wall,
                         simulated_time=s["simulated_time"],
                         value=(outside / (inside + outside)) if inside else None))
    md += ["", "| N | phase | steps | simulated s | converged |", "|---|---|---|---|---|"]
    for n in sorted(recs):
        for ph, v in recs[n]["summary"]["phases"].items():
            md.append(f"| {n} | {ph} | {v['steps']} | {v['time']:.3f} | {'yes' if v['converged'] else 'NO'} |")
            rows.append(dict(section="phase", n=n, variant=ph, steps=v["steps"], simulated_time=v["time"]))
    md.append("")
    small = [n for n in sorted(recs) if n != full]
    t_measured = recs[full]["summary"]["wall_clock_seconds"]
    full_threads = recs[full]["summary"].get("threads", 1)
    threads_of = {full_threads: t_measured}
    if compare:
        sc = compare["summary"]
        t_c, threads_c = sc["wall_clock_seconds"], sc.get("threads", 1)
        (t_lo, k_lo), (t_hi, k_hi) = sorted([(t_measured, full_threads), (t_c, threads_c)], key=lambda v: v[1])
        same = sc["steps"] == recs[full]["summary"]["steps"] and \
            {p: v["steps"] for p, v in sc["phases"].items()} == {p: v["steps"] for p, v in recs[full]["summary"]["phases"].items()}
        md += [f"The same {full}-disk run on {k_lo} and on {k_hi} threads: {t_lo / 60:.1f} min against "
               f"{t_hi / 60:.1f} min, **{t_lo / t_hi:.2f}x** measured on a whole run"
               + (f" (section 3's settled packing: {speedup2:.2f}x)" if speedup2 and {k_lo, k_hi} == {1, 2} else "")
               + (". Both took the same steps in every phase (any thread count gives the same result)."
                  if same else ". **The two runs took different steps**: they are not the same run."), ""]
        rows.append(dict(section="time", n=full, variant=f"threads{k_hi}/threads{k_lo}_whole_run", value=t_lo / t_hi))
        threads_of[threads_c] = t_c
    one_measured = 1 in threads_of
    # the one-thread time of the full-size run: measured, or from section 3's thread speed-up
    t_full = threads_of[1] if one_measured else t_measured * (speedup2 or 1.0)
    if full_threads == 2 and speedup2 and not one_measured:
        md += [f"The {full}-disk run used 2 threads: {t_measured / 60:.1f} min. On one thread it would take "
               f"{t_full / 60:.1f} min (section 3's 2-thread speed-up, {speedup2:.2f}x).", ""]
    if len(small) >= 2 and one_measured:
        pred, p = power_fit(small, [recs[n]["summary"]["wall_clock_seconds"] for n in small], full)
        md += [f"Wall time fitted as c·N^p on the runs of {', '.join(map(str, small))} disks: p = {p:.2f}, which "
               f"predicts {pred:.0f} s at N = {full}; measured: {t_full:.0f} s ({t_full / pred:.2f}x the fit).", ""]
        rows.append(dict(section="time_fit", n=full, variant="wall_exponent", value=p))
        rows.append(dict(section="time_fit", n=full, variant="wall_predicted", wall=pred))
    # make paper: the paper table's runs, `cores` one-thread jobs at a time
    jobs = len(paper)
    sizes = sorted({int(r.get("n", 0)) for r in paper})
    per_job = t_full * (slowdown or 1.0)
    k = rounds(jobs, cores)
    total_h = k * per_job / 3600
    md += [f"**`make paper`** ({os.path.relpath(plan.PAPER_TABLE, plan.ROOT)}: {jobs} runs of {', '.join(map(str, sizes))} disks)"
           f", from the measured {full}-disk run ({t_full / 3600:.2f} h alone on one core"
           + (f", {per_job / 3600:.2f} h with another job beside it: section 3's {slowdown:.2f}x)" if slowdown else ")")
           + f": {cores} one-thread jobs at a time, {k} rounds, **{total_h:.1f} h** ({total_h / 24:.2f} days); "
           f"{jobs * t_full / 3600:.1f} core-hours of runs alone.", ""]
    if sizes != [full]:
        md += [f"(The paper's runs have {', '.join(map(str, sizes))} disks, this bench's largest run {full}: "
               f"the projection is of the paper's number of runs at this size.)", ""]
    md += [f"Measured, not projected: the full-size run{'s' if compare else ''} above. Projected: the paper, which assumes every row "
           "takes as long as this one (b = 0.05, mu = 0.36); rows with other b and mu settle in other times "
           "(the phases' steps above are this row's).", ""]
    if speedup2 or 2 in threads_of:
        # measured on a whole run when there is one on 2 threads, else section 3's speed-up
        t_two = threads_of.get(2) or t_full / speedup2
        alone2 = jobs * t_two / 3600
        md += [f"Or one 2-thread job at a time: {jobs} x {t_two / 60:.1f} min = **{alone2:.1f} h**"
               + (" (faster: threads beat two jobs at once here)." if alone2 < total_h else
                  " (slower than two one-thread jobs at once).") , ""]
        rows.append(dict(section="paper", n=full, variant="hours_2threads_one_job", value=alone2))
    rows.append(dict(section="paper", n=full, variant="hours", value=total_h))
    rows.append(dict(section="paper", n=full, variant="rounds", value=k))
    rows.append(dict(section="paper", n=full, variant="core_hours", value=jobs * t_full / 3600))
    return md, rows


def section_scaling(sc: dict | None, source: int) -> tuple:
    """sc: {n: {"j1": [results], "j2": [results]}} on packings tiled from the `source`-disk run."""
    if not sc:
        return [], []
    md = [f"## 7. Throughput against N (native engine; packings tiled from the settled {source}-disk run)", "",
          "| N | contacts | M particle-steps/s, 1 thread | 2 threads, per core | 2 threads / 1 | peak RSS, 1 thread (MB) "
          "| bytes per disk |", "|---|---|---|---|---|---|---|"]
    rows = []
    # the tiled packing's own disk count (a full rectangle of copies: at least the size asked);
    # sizes tiled to the same disks are one packing, reported once (fixtures.tiled_sizes does
    # not measure them twice), so that bytes per disk always divides by the disks added
    disks, ns = {}, []
    for n in sorted(sc):
        d = sc[n]["j1"][0].get("n", n)
        if d not in disks.values():
            disks[n] = d
            ns.append(n)
    rss = {n: median_of(sc[n]["j1"], lambda r: r["peak_rss_kb"] or 0) * 1024 for n in ns}
    base = ns[0]
    for n in ns:
        r1, r2 = median_of(sc[n]["j1"], rate), median_of(sc[n]["j2"], rate)
        per = (rss[n] - rss[base]) / (disks[n] - disks[base]) if n != base else None
        contacts = sc[n]["j1"][0].get("contacts")
        md.append(f"| {disks[n]} | {contacts} | {fmt_rate(r1)} | {fmt_rate(r2)} | {2 * r2 / r1:.2f} | {rss[n] / 1e6:.0f} | "
                  + (f"{per:.0f} |" if per is not None else "– |"))
        rows.append(dict(section="scaling", n=n, variant="native_1thread", value=r1))
        rows.append(dict(section="scaling", n=n, variant="native_2threads_per_core", value=r2))
        rows.append(dict(section="scaling", n=n, variant="peak_rss_bytes", value=rss[n]))
    md += ["", f"Each packing is copies of the settled {source}-disk run's final state side by side and stacked, "
           "each the mirror image of its neighbours across the seam between them, every contact kept with its "
           "history (bench/convert.py tile): the same local structure at every N, so what changes with N is the "
           "cost of memory. The seams are not in equilibrium (a disk meets the image of the disk that pressed on the "
           "wall there, at twice the overlap), so the packing loses some contacts near them before it is timed "
           "(the contacts column, after the timed steps, against about 1.6 per disk in the original). Bytes per "
           "disk: the peak RSS above the smallest packing's, over the disks added (the interpreter and numpy are in "
           f"every process). Timed steps: {plan.SCALING_BUDGET:.0e} particle-steps over N, at least {plan.SCALING_MIN_STEPS}, "
           f"after {plan.SCALING_WARMUP} steps of warm-up.", ""]
    return md, rows


def section_faster(kr: dict | None, skins: dict | None, n: int) -> tuple:
    md = ["## 6. Faster, same physics: each choice against its alternatives", ""]
    rows = []
    if kr:
        md.append(f"* **YADE's kr pass** (n={n}, {kr['contacts']} contacts): the current pass, a for loop over "
                  f"`O.interactions`, takes {kr['loop'] * 1e6:.0f} us against {kr['comprehension'] * 1e6:.0f} us for "
                  f"a list comprehension over `O.interactions.all(True)`: {kr['comprehension'] / kr['loop']:.2f}x "
                  f"faster (the same contacts found, so the same physics).")
        rows.append(dict(section="faster", n=n, variant="kr_pass_comprehension/loop", value=kr["comprehension"] / kr["loop"]))
    if skins:
        for eng, name, label in (("yade", "collider Verlet distance", "YADE"), ("native", "neighbour skin", "native")):
            med = {v: median_of(skins[f"{eng}_{-v:g}"], steps_per_s) for v in plan.SKINS if skins.get(f"{eng}_{-v:g}")}
            if not med:
                continue
            md.append(f"* **{label}: {name}** (n={n}, disks landing and piling up; steps/s): "
                      + ", ".join(f"{-v:g} r_min: {med[v]:.0f}" for v in med)
                      + f". rollpack keeps 0.5 r_min ({med[-0.5] / med[-0.25]:.2f}x the rate at 0.25, "
                        f"{med[-0.5] / med[-1.0]:.2f}x the rate at 1).")
            for v in med:
                rows.append(dict(section="faster", n=n, variant=f"{eng}_skin_{-v:g}rmin", steps_per_s=med[v]))
    md.append("")
    return md, rows
