"""LAMMPS (pair_style granular, fix wall/gran) as the oracle for what its law shares with rollpack's, on the
contact probe's motions (bench/lammps_probe.py): where the formulas coincide the forces and moments agree
to rounding; where they differ the difference is the one named, of the size its cause gives.
Skipped without `lmp` (Debian's lammps, in the Makefile's TEST_DEBS)."""
import shutil

import numpy as np
import pytest

if shutil.which("lmp") is None:
    pytest.skip("LAMMPS (lmp) is not installed: apt-get install lammps, or make test, which installs it",
                allow_module_level=True)

import lammps_probe  # noqa: E402  (bench/, on the tests' path through pytest.ini)
from rollpack import probe  # noqa: E402
from rollpack.model import rolling_stiffness  # noqa: E402

#: relative rounding allowed where the formulas coincide: a force from an overlap that is a difference of
#: positions of size r carries eps*r/overlap, about 1e-13 at the probe's 1e-6 m
ROUNDING = 1e-11


def both(**given):
    p = probe.validate(given)
    pr, measures = lammps_probe.run_probe(p)
    lm, _ = lammps_probe.run_lammps(p)
    return p, pr, measures, lm


def at(lm, key, lag, n):
    """LAMMPS's `key` at the steps of the probe's samples 0..n-1, `lag` steps later."""
    return lm[key].to_numpy()[lag:lag + n]


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(a)), np.max(np.abs(b))))


@pytest.mark.parametrize("partner", ["disk", "wall"])
def test_free_collision_is_the_same_trajectory_force_for_force(partner):
    # velocity Verlet and the leapfrog give the same positions from the same start when the first force is
    # zero, as it is in a collision begun apart: the normal force agrees step for step, not only in measures
    dt = 1e-7
    p, pr, m, lm = both(motion="collision", partner=partner, v0=1.0, dt=dt, r1=0.3e-3,
                        **({"r2": 0.6e-3} if partner == "disk" else {}))
    n = len(pr)
    for key in ("overlap_m", "fn_N"):
        assert rel(pr[key].to_numpy(), at(lm, key, 0, n)) < ROUNDING, key
    assert np.all(pr["ft_N"] == 0) and np.all(lm["ft_N"] == 0)
    lmm = lammps_probe.collision_measures(lm, p)
    for e in (m["restitution_measured"], lmm["restitution_measured"]):
        assert e == pytest.approx(1.0, abs=1e-3)
    assert abs(m["restitution_measured"] - lmm["restitution_measured"]) < 1e-12
    assert abs(m["contact_duration_s"] - lmm["contact_duration_s"]) < 1e-3 * dt
    for d in (m["contact_duration_s"], lmm["contact_duration_s"]):
        assert abs(d - m["contact_duration_expected_s"]) < dt


def test_slide_differs_by_the_ratcheting_factor_alone():
    n, a, delta = 200, 5e-6, 1e-6
    p, pr, m, lm = both(motion="slide", steps=n, slide=a, overlap=delta)
    rows = len(pr)
    # LAMMPS gives a step's force at the positions the step ends at: the probe's sample j is its step j + 1
    for key in ("overlap_m", "fn_N"):
        assert rel(pr[key].to_numpy(), at(lm, key, 1, rows)) < ROUNDING, key
    ft_p, ft_l, s = pr["ft_N"].to_numpy(), at(lm, "ft_N", 1, rows), pr["slide_m"].to_numpy()
    cap = p["mu"] * p["kn"] * delta
    alpha = 2 * p["r1"] / (2 * p["r1"] - delta)
    # both cap at mu*F_n
    assert np.max(np.abs(ft_p)) == pytest.approx(cap, rel=ROUNDING)
    assert np.max(np.abs(ft_l)) == pytest.approx(cap, rel=ROUNDING)
    stick = (np.abs(ft_p) < 0.9 * cap) & (np.abs(ft_l) < 0.9 * cap)
    stick[0] = stick[n + 1:] = False
    slope_p, slope_l = (np.polyfit(s[stick], f[stick], 1)[0] for f in (ft_p, ft_l))
    # LAMMPS's spring turns with the normal keeping its magnitude: its slope is ks
    assert slope_l == pytest.approx(p["ks"], rel=1e-9)
    # rollpack's (YADE's) turns to first order, growing by sqrt(1 + o**2) a step, o the normal's turn per
    # step; over the k steps of loading that is at most k*o**2/2 on top of the ratcheting factor
    o = a / n / (2 * p["r1"] - delta)
    k = int(np.count_nonzero(stick))
    assert abs(slope_p / slope_l / alpha - 1) < k * o ** 2 / 2
    # the loops differ most where the probe's unloading reaches -cap: 2*cap*(alpha - 1)/alpha, less
    # than one step's (alpha - 1)*ks*ds
    worst = 2 * cap * (alpha - 1) / alpha
    assert worst - (alpha - 1) * p["ks"] * a / n * 1.01 < np.max(np.abs(ft_p - ft_l)) < worst * (1 + 1e-6)
    # no turn, no rolling moment: what is left of LAMMPS's torque past the tangential force's lever is rounding
    assert np.max(np.abs(lm["mr_Nm"])) < 1e-14 * cap * p["r1"]


def test_roll_is_the_same_law_one_step_apart_in_the_rolling_moment():
    n, b, theta, r1, r2 = 100, 0.3, 1e-2, 0.3e-3, 0.6e-3  # unequal disks: kr of d_min, R_eff in k_roll
    p, pr, m, lm = both(motion="roll", steps=n, b=b, theta=theta, r1=r1, r2=r2)
    rows = len(pr)
    kr = rolling_stiffness(p["kn"], b, r1, r2)
    for key in ("fn_N", "ft_N"):  # the tangential spring of the turn (here up to the cap) on step j + 1
        assert rel(pr[key].to_numpy(), at(lm, key, 1, rows)) < ROUNDING, key
    assert np.max(np.abs(pr["ft_N"])) == pytest.approx(p["mu"] * p["kn"] * p["overlap"], rel=ROUNDING)
    # rollpack's moment is of the rotation at the step's start (orientations), LAMMPS's rolling spring has
    # taken the step's omega*dt already: the same moment one step earlier, to rounding
    mr_p = pr["mr_Nm"].to_numpy()
    assert rel(mr_p, at(lm, "mr_Nm", 0, rows)) < ROUNDING
    assert rel(pr["theta_r_rad"].to_numpy(), at(lm, "theta_r_rad", 0, rows)) < ROUNDING
    # and compared at the tangential force's step they differ by one step's turn, kr*theta/n
    assert np.max(np.abs(mr_p - at(lm, "mr_Nm", 1, rows))) == pytest.approx(kr * theta / n, rel=1e-9)
    assert np.max(np.abs(mr_p)) == pytest.approx(kr * theta, rel=1e-12)


@pytest.mark.parametrize("motion", ["slide", "roll"])
def test_wall_is_frictionless_and_without_moment_in_both(motion):
    p, pr, m, lm = both(motion=motion, partner="wall", steps=20, b=0.5)
    rows = len(pr)
    assert rel(pr["fn_N"].to_numpy(), at(lm, "fn_N", 1, rows)) < ROUNDING
    for df in (pr, lm):
        assert np.all(df["ft_N"] == 0) and np.all(df["mr_Nm"] == 0)


def test_the_script_writes_its_report(tmp_path):
    assert lammps_probe.main(["--motion", "roll", "--out", str(tmp_path), "b=0.1", "steps=20"]) == 0
    text = (tmp_path / "lammps_vs_probe.md").read_text()
    assert "| mr_Nm |" in text and "rolling sds" in text
    assert {"lammps.csv", "probe.csv", "lammps_vs_probe.md", "in.probe"} <= set(p.name for p in tmp_path.iterdir())
    assert float(text.split("| fn_N |")[1].split("|")[2]) < ROUNDING
