"""The packing methods on both engines, whole runs: with YADE visiting its contacts in sorted
order and the native engine in YADE's quaternion arithmetic, a run of 40 disks by
method=isotropic (servos on all four walls, no gravity, then the oedometric loading) and by
method=pluviation (a parked reservoir rained at a rate, then the loading) gives the very same
disks on both engines, bit for bit, through every phase and every entry action of the seam
(walls added and removed, servos started, re-targeted and stopped, gravity off and on, disks
blocked and released), and so does a biaxial test (scenario=biaxial) of a deposited sample. The contacts are the same set with the same values (each engine lists
them in its own order); the history's sums agree to rounding. How far the engines' default orders
(YADE's storage order) part over a run, as seed scatter, is docs/manual/engines/validation.md's."""
import os

import numpy as np
import pandas as pd
import pytest

import runs
from rollpack import engines, params, protocol
from rollpack.scenarios import biaxial


def twin_options(monkeypatch):
    """The engines' options for a bit-for-bit pair: YADE in sorted order, native in quaternions."""
    plain = engines.engine_options

    def options(name, p):
        o = plain(name, p)
        if name == "yade":
            o["sorted_loop"] = True
        if name == "native":
            o["native_rotation"] = "quaternion"
        return o
    monkeypatch.setattr(engines, "engine_options", options)


def run_on(engine, out, **kw) -> str:
    p = params.validate({**dict(engine=engine, n=40, b=0.1, mu=0.36, seed=3, dt=1e-6, out=str(out),
                                progress_interval=1e9), **kw})
    os.makedirs(out, exist_ok=True)
    assert protocol.main_run(p, str(out)) == 0
    return str(out)


def contacts(folder, state=""):
    c = pd.read_csv(os.path.join(folder, state, "contacts.csv"))
    return c.sort_values(["kind", "id1", "id2"]).reset_index(drop=True)


@pytest.mark.parametrize("method,kw,states", [
    ("isotropic", {}, ("", "prepared")), ("pluviation", {}, ("", "deposited")),
    # the biaxial test: side-wall servos, a wall at a fixed velocity, gravity switched off
    ("deposition", dict(scenario="biaxial", n=biaxial.SMALLEST.n, axial_strain_max=0.05),
     ("", "deposited", "consolidated"))])
def test_a_method_runs_bit_for_bit_alike_on_native_and_yade(tmp_path, monkeypatch, method, kw, states):
    twin_options(monkeypatch)
    nat, yad = (run_on(e, tmp_path / e, method=method, **kw) for e in ("native", "yade"))
    for state in states:
        for f in ("particles.csv", "walls.csv"):
            a, b = (open(os.path.join(d, state, f)).read() for d in (nat, yad))
            assert a == b, (state, f)
        assert contacts(nat, state).equals(contacts(yad, state)), state
    ha, hb = (pd.read_csv(os.path.join(d, "history.csv")) for d in (nat, yad))
    assert list(ha["phase"]) == list(hb["phase"]) and len(ha) > 20
    num = ha.select_dtypes("number").columns
    np.testing.assert_allclose(hb[num].to_numpy(), ha[num].to_numpy(), rtol=1e-12, atol=1e-300)
    sa, sb = (runs.summary(d) for d in (nat, yad))
    assert sa["converged"] and sb["converged"] and sa["phases"] == sb["phases"]
    assert (sa["volume_fraction"], sa["K"]) == (sb["volume_fraction"], sb["K"])
