"""postproc methods: the study under several packing methods, compared finding by
finding and point by point, on synthetic runs whose answers are known (tests/synthetic.py): a
method that moves K by a known amount everywhere is found to move it by that amount, many standard
errors out, and to leave ν alone; a method whose K does not fall with b fails that finding alone."""
import json

import numpy as np
import pandas as pd
import pytest

import synthetic
from postproc import methods, recorded
from postproc.__main__ import main as postproc_main
from postproc.errors import PostprocError

BS = (0.0, 0.05, 0.15)
MUS = (0.08, 0.36)
SHIFT = 0.1  # what the second method adds to K everywhere


def sweep(folder, seeds=(1, 2, 3), k_shift=0.0, flat_k=False, method=None, rate=None, points=None):
    for mu, b in points or [(mu, b) for mu in MUS for b in BS]:
        for seed in seeds:
            target = synthetic.model(b, mu)
            # flat: K up and down again over b, no trend
            k = (target["K"] if not flat_k else 0.8 + 0.01 * (b == BS[1])) + k_shift + 0.004 * (seed - 2)
            path = folder / f"b={b}_mu={mu}_seed={seed}"
            synthetic.write_run(path, b=b, mu=mu, seed=seed, K=k, nx=12, ny=12)
            if method:
                s = json.loads((path / "summary.json").read_text())
                s.update(method=method, **({"pluviation_rate": rate} if rate else {}))
                (path / "summary.json").write_text(json.dumps(s))


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    root = tmp_path_factory.mktemp("methods")
    sweep(root / "dep")
    sweep(root / "shifted", k_shift=SHIFT, method="isotropic")
    sweep(root / "flat", flat_k=True, method="pluviation")
    sweep(root / "rate", method="pluviation", rate=50.0, points=[(0.36, 0.05)])
    res = methods.methods_study(root / "out", methods.parse_methods(
        [f"deposition={root / 'dep'}", f"isotropic={root / 'shifted'}", f"pluviation={root / 'flat'}"]),
        rate_dir=root / "rate")
    return root, res


def test_a_known_shift_of_k_is_recovered_point_by_point_and_nu_is_left_alone(study):
    _, res = study
    d = res["differences"]
    k = d[(d["method"] == "isotropic") & (d["measure"] == "K")]
    assert len(k) == len(BS) * len(MUS)
    # K = its target + SHIFT + the same seed offsets in both: the difference is SHIFT to rounding
    np.testing.assert_allclose(k["difference"], SHIFT, atol=1e-9)
    assert (k["z"] > 2).all()
    # ν is drawn from the same seeded generator for both methods: the same runs, no difference
    nu = d[(d["method"] == "isotropic") & (d["measure"] == "volume_fraction")]
    np.testing.assert_allclose(nu["difference"], 0.0, atol=1e-9)


def test_the_findings_say_which_method_breaks_which(study):
    _, res = study
    found = dict(res["findings"])
    k_falls = found["K falls as b grows"]
    assert k_falls["deposition"].startswith("yes") and k_falls["isotropic"].startswith("yes")
    assert k_falls["pluviation"].startswith("not resolved at μ = 0.08, 0.36")  # a flat line is not a fall
    # its ν is deposition's, and so is the verdict on ν
    assert found["ν falls as b grows"]["pluviation"] == found["ν falls as b grows"]["deposition"]


def test_the_k_a_line_moves_by_the_shift_and_the_nu_z_curve_does_not(study):
    _, res = study
    fits = res["fits"]
    dep, iso = fits["deposition"]["ka"], fits["isotropic"]["ka"]
    assert iso[2] == pytest.approx(dep[2], abs=1e-6)      # the same slope alpha
    assert iso[4] - dep[4] == pytest.approx(SHIFT, abs=1e-6)  # beta raised by the shift
    assert fits["isotropic"]["off_k"][0] == pytest.approx(SHIFT, abs=1e-6)
    assert fits["isotropic"]["off_nu"][0] == pytest.approx(0.0, abs=1e-9)


def test_the_report_files_and_the_rate_study(study):
    root, res = study
    out = root / "out"
    md = (out / "comparison.md").read_text()
    for heading in ("Which findings hold", "One ν(Z) curve", "How far each method", "K at μ = 0.08",
                    "The rain's rate"):
        assert heading in md
    g = pd.read_csv(out / "summary_methods.csv")
    assert set(g["method"]) == {"deposition", "isotropic", "pluviation"} and (g["K_count"] == 3).all()
    rates = res["rates"]
    # the rate study's own runs (50), pluviation's at that point (its rate, the default), deposition (inf)
    assert list(rates["pluviation_rate"]) == [50.0, recorded.UNRECORDED["pluviation_rate"], np.inf]
    assert list(rates["n_runs"]) == [3, 3, 3]
    for stem in ("nu_vs_b", "Z_vs_b", "K_vs_b", "A_vs_b", "nu_vs_Z", "K_vs_A", "rate"):
        assert (out / "figures" / f"{stem}.png").stat().st_size > 0


def test_bad_method_arguments_fail_naming_them(tmp_path, capsys):
    with pytest.raises(PostprocError, match="expected LABEL=DIR"):
        methods.parse_methods(["deposition"])
    with pytest.raises(PostprocError, match="folder .*nowhere not found"):
        methods.parse_methods([f"a={tmp_path}", f"b={tmp_path / 'nowhere'}"])
    with pytest.raises(PostprocError, match="at least two methods"):
        methods.parse_methods([f"a={tmp_path}"])
    assert postproc_main(["methods", str(tmp_path / "o"), "--method", f"a={tmp_path}", "--method",
                          f"a={tmp_path}"]) == 2
    assert "given twice" in capsys.readouterr().err
