"""The manual (docs/manual/) builds without a warning, and its parameter reference, generated from
rollpack.params when it is built, lists every parameter with its doc, so a parameter declared
without one fails here rather than going undocumented."""
import html
import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MANUAL = os.path.join(ROOT, "docs", "manual")

try:
    import myst_parser  # noqa: F401
    import sphinx  # noqa: F401
except ImportError as e:  # make test installs both (TEST_DEBS); a bare pytest may lack them
    pytest.skip(f"the manual needs Debian's python3-sphinx and python3-myst-parser ({e}); make test installs them",
                allow_module_level=True)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The manual built as `make docs` builds it, warnings as errors, into a temporary folder."""
    out = tmp_path_factory.mktemp("manual")
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                        "-d", str(out / ".doctrees"), MANUAL, str(out / "html")],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, f"sphinx-build -W failed:\n{r.stdout[-4000:]}\n{r.stderr[-4000:]}"
    return out / "html"


def _declared():
    """Every parameter the package knows, by name: its declarations and, while it still has one,
    the dict of defaults that validation merges over."""
    from rollpack import params
    names = list(getattr(params, "DEFAULTS", {}))
    if hasattr(params, "parameters"):
        names += [p.name for p in params.parameters() if p.name not in names]
    return params, names


def _rows(built):
    """The reference table's rows: parameter name -> the texts of its cells."""
    page = (built / "reference" / "parameters.html").read_text()
    rows = {}
    for m in re.finditer(r'<tr[^>]*id="param-([^"]+)"[^>]*>(.*?)</tr>', page, re.S):
        cells = [html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
                 for c in re.findall(r"<td[^>]*>(.*?)</td>", m.group(2), re.S)]
        rows[m.group(1)] = cells
    return rows


def test_manual_builds_without_warnings(built):
    for page in ("index.html", "getting-started.html", "reference/parameters.html", "performance/results.html"):
        assert (built / page).is_file(), page


def test_reference_lists_every_parameter(built):
    _, names = _declared()
    rows = _rows(built)
    assert names, "rollpack.params declares no parameter"
    missing = [n for n in names if n not in rows]
    assert not missing, f"the parameter reference lacks {missing}"
    extra = sorted(set(rows) - set(names))
    assert not extra, f"the parameter reference lists parameters the package does not have: {extra}"
    for name in names:
        assert rows[name][0] == name, rows[name]


def test_every_parameter_has_its_doc(built):
    params, names = _declared()
    rows = _rows(built)
    undocumented = [n for n in names if n in rows and not rows[n][-1]]
    assert not undocumented, f"parameters declared without doc: {undocumented}"
    # and the declarations themselves: a doc, and a unit for every number
    for q in params.parameters():
        assert q.doc, q.name
        if isinstance(q.default, (int, float)):
            assert q.unit, f"parameter {q.name} declares no unit"
