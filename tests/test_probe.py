"""The contact probe (rollpack.probe, scripts/probe.py) against the mechanics of the study's law, on
the native engine: a free collision is elastic and lasts the linear spring's half period, a slide
loads with ks until the Coulomb cap and dissipates the friction work, a roll is the elastic rolling
moment and gives back all it took; bad input is refused naming the parameter, with nothing written.
The stand-in engine has no contact law (ft = 0, theta_r = 0): the probe refuses it."""
import json
import math
import os
import re
import subprocess

import numpy as np
import pytest

from rollpack import probe
from rollpack.model import disk_mass

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = "/usr/bin/python3"
R = probe.MEAN_RADIUS
KN, KS = 4.0e7, 1.0e7


def measure(**given):
    p = probe.validate(given)
    return p, *probe.RUNNERS[p["motion"]](p)[1:]


@pytest.mark.parametrize("partner", ["disk", "wall"])
@pytest.mark.parametrize("v0", [0.2, 2.0])
def test_free_collision_is_elastic_and_lasts_half_a_period(partner, v0):
    dt = 1e-7
    p, df, m = measure(motion="collision", partner=partner, v0=v0, dt=dt)
    assert m["restitution_measured"] == pytest.approx(1.0, abs=1e-3)
    assert m["v_rel_before_m_per_s"] == pytest.approx(-v0, rel=1e-12)
    mass = disk_mass(R)
    m_eff = mass / 2 if partner == "disk" else mass
    assert m["m_eff_kg"] == pytest.approx(m_eff, rel=1e-12)
    half_period = math.pi * math.sqrt(m_eff / KN)
    assert abs(m["contact_duration_s"] - half_period) < 3 * dt
    assert abs(m["contact_steps"] * dt - half_period) < 3 * dt
    # the largest overlap of an undamped linear spring: v0*sqrt(m_eff/kn)
    assert m["largest_overlap_m"] == pytest.approx(v0 * math.sqrt(m_eff / KN), rel=1e-2)
    # elastic: what the contact took it gave back
    assert abs(m["dissipated_energy_J"]) < 2e-3 * m["kinetic_energy_before_J"]


def test_collision_of_unequal_disks_has_the_reduced_mass():
    dt = 1e-7
    p, df, m = measure(motion="collision", r1=0.3e-3, r2=0.6e-3, v0=1.0, dt=dt)
    m1, m2 = disk_mass(0.3e-3), disk_mass(0.6e-3)
    assert m["restitution_measured"] == pytest.approx(1.0, abs=1e-3)
    assert abs(m["contact_duration_s"] - math.pi * math.sqrt(m1 * m2 / (m1 + m2) / KN)) < 3 * dt


def test_slide_loads_with_ks_caps_at_mu_fn_and_dissipates_the_friction_work():
    mu, delta, a, n = 0.36, 1e-6, 5e-6, 1000
    p, df, m = measure(motion="slide", mu=mu, overlap=delta, slide=a, steps=n)
    fn = KN * delta
    cap = mu * fn
    assert m["fn_N"] == pytest.approx(fn, rel=1e-9)
    assert np.allclose(df["overlap_m"], delta, rtol=1e-9, atol=0)
    ft, s = df["ft_N"].to_numpy(), df["slide_m"].to_numpy()
    assert m["coulomb_cap_N"] == pytest.approx(cap, rel=1e-9)
    assert m["largest_abs_ft_N"] == pytest.approx(cap, rel=1e-9)
    assert np.all(np.abs(ft) <= cap * (1 + 1e-9))
    # per displacement of the centres the slope is ks times the ratcheting factor (r1+r2)/(r1+r2-overlap)
    alpha = 2 * R / (2 * R - delta)
    for key in ("tangential_stiffness_loading_N_per_m", "tangential_stiffness_unloading_N_per_m"):
        assert m[key] == pytest.approx(KS * alpha, rel=1e-6), key
    # the unloading after the reversal is elastic: from +cap to -cap over 2*cap/(ks*alpha) of the way back
    turn = n + 1
    sliding_back = np.flatnonzero(np.isclose(ft[turn:], -cap, rtol=1e-9))
    assert s[turn] - s[turn + sliding_back[0]] == pytest.approx(2 * cap / (KS * alpha), abs=2 * a / n)
    # the energy the loop dissipated is the friction work: cap*|ds| over the sliding steps
    ds = np.abs(np.diff(s))
    on_cap = np.isclose(np.abs(ft[1:]), cap, rtol=1e-9) & np.isclose(np.abs(ft[:-1]), cap, rtol=1e-9)
    friction_work = float(np.sum(cap * ds[on_cap]))
    s_c = cap / (KS * alpha)
    assert m["friction_work_expected_J"] == pytest.approx(cap * (2 * a - 3 * s_c), rel=1e-12)
    assert m["dissipated_energy_J"] == pytest.approx(friction_work, abs=2 * cap * a / n)
    assert m["dissipated_energy_J"] == pytest.approx(m["friction_work_expected_J"], abs=2 * cap * a / n)
    # while it sticks nothing is dissipated, but for the ratcheting factor: the spring stores alpha times
    # the work the drive does on the centres, so the balance is short by (alpha - 1)*F_t**2/(2*ks)
    load = np.flatnonzero(np.abs(ft[:turn]) < 0.99 * cap)
    short = (alpha - 1) * ft[load] ** 2 / (2 * KS)
    assert np.all(np.abs(df["dissipated_energy_J"].to_numpy()[load] + short) < 0.05 * short.max() + 1e-11)


@pytest.mark.parametrize("rotation", ["angle", "quaternion"])
def test_roll_is_the_elastic_rolling_moment_and_gives_back_what_it_took(rotation):
    b, theta = 0.1, 1e-3
    p, df, m = measure(motion="roll", b=b, theta=theta, steps=500, native_rotation=rotation)
    kr = KN * (b * 2 * R) ** 2
    mr, tr = df["mr_Nm"].to_numpy(), df["theta_r_rad"].to_numpy()
    assert m["rolling_stiffness_expected_Nm_per_rad"] == pytest.approx(kr, rel=1e-15)
    assert m["rolling_stiffness_measured_Nm_per_rad"] == pytest.approx(kr, rel=1e-9)
    assert np.allclose(mr, -kr * tr, rtol=1e-9, atol=1e-12 * kr * theta)
    assert np.max(np.abs(tr)) == pytest.approx(theta, rel=1e-9)
    assert m["rolling_cap_Nm"] is None
    # back at theta = 0, the moment is back at 0, and nothing was dissipated
    assert abs(tr[-1]) < 1e-12 * theta and abs(mr[-1]) < 1e-12 * kr * theta
    assert abs(m["dissipated_energy_J"]) < 1e-12 * df["elastic_energy_J"].max()
    # turning disk 1 drags the contact point too: the tangential spring takes ks*r1*theta, below the cap here
    assert m["largest_abs_ft_N"] == pytest.approx(KS * R * theta, rel=1e-3)
    assert m["largest_abs_ft_N"] < m["coulomb_cap_N"]


def test_wall_contacts_are_frictionless_and_carry_no_moment():
    p, df, m = measure(motion="slide", partner="wall", steps=50)
    assert m["largest_abs_ft_N"] == 0.0 and m["coulomb_cap_N"] == 0.0 and m["dissipated_energy_J"] == 0.0
    p, df, m = measure(motion="roll", partner="wall", b=0.5, steps=50)
    assert m["largest_abs_mr_Nm"] == 0.0 and m["rolling_stiffness_expected_Nm_per_rad"] == 0.0


def test_the_script_writes_csv_json_and_figure(tmp_path):
    out = tmp_path / "p"
    r = subprocess.run([PY, os.path.join(ROOT, "scripts", "probe.py"), "motion=roll", "b=0.1", "steps=20",
                        f"out={out}"], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(out)) == ["probe.csv", "probe.json", "probe.png"]
    with open(out / "probe.csv") as f:
        assert f.readline().strip().split(",") == probe.COLUMNS
    with open(out / "probe.json") as f:
        d = json.load(f)
    assert d["motion"] == "roll" and d["parameters"]["b"] == 0.1 and d["samples"] == 2 * 20 + 2
    assert d["provenance"]["engine"] == "native" and d["provenance"]["rollpack_revision"]
    assert d["measures"]["rolling_cap_Nm"] is None
    assert (out / "probe.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("words, name", [
    (["motion=spin"], "motion"), (["partner=floor"], "partner"), (["v0=0"], "v0"), (["v0=-1"], "v0"),
    (["motion=slide", "overlap=0"], "overlap"), (["motion=roll", f"overlap={R}"], "overlap"),
    (["motion=slide", "slide=-1e-6"], "slide"), (["motion=roll", "theta=0"], "theta"),
    (["motion=slide", "steps=3"], "steps"), (["r1=0"], "r1"), (["mu=-1"], "mu"), (["b=2"], "b"),
    (["dt=1e-3"], "dt"), (["engine=standin"], "engine"), (["engine=lammps"], "engine"),
    (["motion=slide", "v0=2"], "v0"), (["v0=20"], "v0"), (["v0=fast"], "v0"), (["partner=wall", "r2=1e-3"], "r2"),
    (["n=10"], "n"),
])
def test_bad_values_are_refused_naming_the_parameter_and_nothing_is_written(tmp_path, capsys, words, name):
    out = tmp_path / "p"
    assert probe.main(words + [f"out={out}"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("probe: error: ") and re.search(rf"parameter(\(s\))? {name}\b", err), err
    assert not out.exists()


def test_the_script_exits_2_on_bad_input(tmp_path):
    out = tmp_path / "p"
    r = subprocess.run([PY, os.path.join(ROOT, "scripts", "probe.py"), "motion=roll", "overlap=-1",
                        f"out={out}"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "probe: error: parameter overlap" in r.stderr
    assert not out.exists()


def _yade_or_skip():
    from rollpack.engines import EngineUnavailable, check_available
    try:
        check_available("yade")
    except EngineUnavailable as e:
        pytest.skip(str(e))


def test_yade_shows_the_same_contact():
    """The reference engine through the same probe: the same collision, slope, cap and rolling stiffness."""
    _yade_or_skip()
    p, df, m = measure(motion="collision", v0=1.0, dt=1e-7, engine="yade")
    assert m["restitution_measured"] == pytest.approx(1.0, abs=1e-3)
    assert abs(m["contact_duration_s"] - m["contact_duration_expected_s"]) < 3e-7
    p, df, m = measure(motion="slide", steps=200, engine="yade")
    assert m["tangential_stiffness_loading_N_per_m"] == pytest.approx(m["tangential_stiffness_expected_N_per_m"],
                                                                      rel=1e-6)
    assert m["largest_abs_ft_N"] == pytest.approx(m["coulomb_cap_N"], rel=1e-9)
    p, df, m = measure(motion="roll", b=0.1, steps=50, engine="yade")
    assert m["rolling_stiffness_measured_Nm_per_rad"] == pytest.approx(KN * (0.1 * 2 * R) ** 2, rel=1e-9)
    assert abs(m["dissipated_energy_J"]) < 1e-12 * df["elastic_energy_J"].max()
