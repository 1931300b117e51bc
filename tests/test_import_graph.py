"""The import graph of the package (scripts/rollpack), the post-processing (postproc) and the
benchmarks (bench): no module imports one that imports it back, however far round and even inside
a function, and nothing outside tests/ imports a module of tests/.

Read from the source (ast), never by importing: every ``import`` and ``from ... import`` anywhere
in a file counts, relative imports resolved against the file's package. A folder without
``__init__.py`` (bench/) holds scripts: Python puts a script's own folder first on sys.path, so
``import worker`` there is bench/worker.py.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
#: the folders checked: a package (its modules named from its parent, rollpack.io) or a folder of
#: scripts (no __init__.py: its modules named by their files, worker)
FOLDERS = ("bench", "postproc", "scripts/rollpack")
TESTS = "tests"


def _root(repo: Path, folder: str) -> Path:
    """Where the names of the folder's modules start: a package's parent, a script's own folder."""
    return (repo / folder).parent if (repo / folder / "__init__.py").exists() else repo / folder


def module_names(repo: Path, folders) -> dict:
    """{module name: (file, folder it belongs to)} of every .py file below the folders."""
    out = {}
    for folder in folders:
        root = _root(repo, folder)
        for path in sorted((repo / folder).rglob("*.py")):
            parts = list(path.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = (path, folder)
    return out


def imports_of(name: str, path: Path, folder: str, modules: dict, scripts: set, test_names: set
               ) -> tuple[set, set]:
    """(the checked modules that module ``name`` (file ``path`` of ``folder``) imports, and the
    modules of tests/ it imports). ``scripts``: the folders of scripts, whose modules only their
    own folder's files see by name."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found, tests = set(), set()

    def module(target: str) -> str | None:
        """The checked module that importing ``target`` (dotted, absolute) runs last: the longest
        prefix of it that is one (``from a import b``: a.b if a module, else a)."""
        parts = target.split(".")
        for k in range(len(parts), 0, -1):
            candidate = ".".join(parts[:k])
            if candidate in modules and (modules[candidate][1] not in scripts or modules[candidate][1] == folder):
                return candidate
        return None

    def add(target: str) -> None:
        hit = module(target)
        if hit is not None:
            found.add(hit)
        elif target.split(".")[0] in test_names | {TESTS}:
            tests.add(target)

    for node in ast.walk(tree):  # every node: imports inside functions and branches count too
        if isinstance(node, ast.Import):
            for alias in node.names:
                add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: the file's package, one level up per dot beyond the first
                base = package.split(".") if package else []
                if node.level - 1 > len(base):
                    continue
                target = ".".join(base[:len(base) - (node.level - 1)] + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:
                add(f"{target}.{alias.name}" if target else alias.name)
    found.discard(name)
    return found, tests


def graph(repo: Path = REPO, folders=FOLDERS) -> tuple[dict, dict, dict]:
    """(the import graph {module: set of modules}, {module: its folder}, {module: tests imports})."""
    modules = module_names(repo, folders)
    scripts = {f for f in folders if _root(repo, f) == repo / f}
    test_names = {p.stem for p in (repo / TESTS).glob("*.py")} if (repo / TESTS).is_dir() else set()
    edges, tests = {}, {}
    for name, (path, folder) in modules.items():
        edges[name], tests[name] = imports_of(name, path, folder, modules, scripts, test_names)
    return edges, {m: f for m, (_, f) in modules.items()}, tests


def cycles(edges: dict) -> list[tuple[list[str], list[str]]]:
    """Every set of modules that import each other round a cycle (a strongly connected set of two or
    more: Tarjan's algorithm, iterative), sorted, with one cycle through it (a list of modules, the
    first repeated at the end)."""
    index, low, on_stack, stack, sets = {}, {}, set(), [], []
    counter = 0
    for root in sorted(edges):
        if root in index:
            continue
        work = [(root, iter(sorted(edges[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in edges:
                    continue
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                members = []
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    members.append(m)
                    if m == node:
                        break
                if len(members) > 1:
                    sets.append(sorted(members))
    return sorted((s, _one_cycle(edges, s)) for s in sets)


def _one_cycle(edges: dict, members: list) -> list[str]:
    """A shortest path from the set's first module back to itself, inside the set (breadth first)."""
    inside, start = set(members), members[0]
    previous, frontier = {start: None}, [start]
    while frontier:
        nxt = []
        for node in frontier:
            for child in sorted(edges[node] & inside):
                if child == start:
                    path = [node]
                    while previous[path[-1]] is not None:
                        path.append(previous[path[-1]])
                    return [start, *reversed(path[:-1]), start] if len(path) > 1 else [start, node, start]
                if child not in previous:
                    previous[child] = node
                    nxt.append(child)
        frontier = nxt
    return [start, start]


def _report(found) -> str:
    return "; ".join(f"{{{', '.join(members)}}}, e.g. {' -> '.join(cycle)}" for members, cycle in found)


@pytest.fixture(scope="module")
def repo_graph():
    return graph()


@pytest.mark.parametrize("folder", sorted(FOLDERS))
def test_no_module_imports_one_that_imports_it_back(repo_graph, folder):
    edges, folder_of, _ = repo_graph
    found = [c for c in cycles(edges) if any(folder_of[m] == folder for m in c[0])]
    assert not found, f"import cycles in {folder}: {_report(found)}"


@pytest.mark.parametrize("folder", sorted(FOLDERS))
def test_nothing_outside_tests_imports_a_test_module(repo_graph, folder):
    _, folder_of, tests = repo_graph
    bad = sorted(f"{m} imports {t}" for m, ts in tests.items() if folder_of[m] == folder for t in ts)
    assert not bad, f"{folder} imports tests/: {'; '.join(bad)}"


def test_postproc_takes_only_pure_modules_of_the_package(repo_graph):
    """postproc reads exported files: the package's modules it reaches import no other module of
    the package (rollpack.io, rollpack.surface), never a scenario or an engine."""
    edges, folder_of, _ = repo_graph
    reached = {t for m, ts in edges.items() if folder_of[m] == "postproc"
               for t in ts if folder_of[t] == "scripts/rollpack"}
    assert reached, "postproc takes rollpack's writer and surface: the graph should show them"
    impure = sorted(f"{t} imports {', '.join(sorted(edges[t]))}" for t in reached if edges[t])
    assert not impure, f"postproc reaches modules of the package that import more of it: {'; '.join(impure)}"


def test_the_checker_finds_a_cycle_through_a_function_and_a_relative_import(tmp_path):
    """A cycle closed by an import inside a function, through a relative import two levels up, and a
    script that imports a test module: all found, and named."""
    (tmp_path / "pkg" / "sub").mkdir(parents=True)
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "a.py").write_text("from .sub import b\n")
    (tmp_path / "pkg" / "sub" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "sub" / "b.py").write_text("def f():\n    from .. import a\n    return a\n")
    (tmp_path / "pkg" / "c.py").write_text("from pkg import a  # no cycle: nothing imports c\n")
    (tmp_path / "tools").mkdir()
    (tmp_path / "tools" / "run.py").write_text("import helper\nimport test_thing as t\n")
    (tmp_path / "tools" / "helper.py").write_text("def g():\n    import run\n")
    (tmp_path / "tests").mkdir()
    (tmp_path / "tests" / "test_thing.py").write_text("")
    edges, folder_of, tests = graph(tmp_path, ("pkg", "tools"))
    assert edges["pkg.sub.b"] == {"pkg.a"} and edges["pkg.c"] == {"pkg.a"}
    assert cycles(edges) == [(["helper", "run"], ["helper", "run", "helper"]),
                             (["pkg.a", "pkg.sub.b"], ["pkg.a", "pkg.sub.b", "pkg.a"])]
    assert tests["run"] == {"test_thing"} and not tests["helper"]
    assert folder_of["run"] == "tools"
