"""The ``rollpack-parameters`` directive: the table of every run parameter, generated from the
package's declarations (``rollpack.params.parameters()``), so the reference cannot drift from
the code. One row per parameter, in declaration order: name, default, unit, rule, who reads it
(scope) and its one line of doc. Each row carries the anchor ``param-<name>``. With
``:module: rollpack.probe`` it is that tool's own declarations instead (its ``PARAMETERS``), each
row's anchor ``<last part of the module>-param-<name>``.
"""
import importlib

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.util.docutils import SphinxDirective

COLUMNS = (("name", 14), ("default", 10), ("unit", 8), ("rule", 14), ("read by", 14), ("doc", 40))


def parameter_rows(module=None):
    """Every parameter (of a run, or of `module`'s PARAMETERS) as a dict with the columns of the table."""
    if module:
        declared = importlib.import_module(module).PARAMETERS
    else:
        from rollpack import params
        declared = params.parameters()
    return [dict(name=p.name, default=p.default, unit=p.unit, rule=p.rule, scope=p.scope, doc=p.doc)
            for p in declared]


def _default(value):
    """A default as it would be written on the command line: 1e+05 rather than 100000.0."""
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def _cell(text, literal=False):
    entry = nodes.entry()
    para = nodes.paragraph()
    if text != "":
        para += nodes.literal(text, text) if literal else nodes.Text(text)
    entry += para
    return entry


class ParameterTable(SphinxDirective):
    has_content = False
    option_spec = {"module": directives.unchanged}

    def run(self):
        table = nodes.table(classes=["rollpack-parameters"])
        group = nodes.tgroup(cols=len(COLUMNS))
        table += group
        for _, width in COLUMNS:
            group += nodes.colspec(colwidth=width)
        head = nodes.thead()
        row = nodes.row()
        for title, _ in COLUMNS:
            row += _cell(title)
        head += row
        group += head
        body = nodes.tbody()
        module = self.options.get("module")
        rows = parameter_rows(module)
        prefix = f"{module.rpartition('.')[2]}-param-" if module else "param-"
        # the table is the code's: rebuild this page whenever a module of the package or this file changes
        import sys
        for name, module in list(sys.modules.items()):
            if (name == "rollpack" or name.startswith("rollpack.")) and getattr(module, "__file__", None):
                self.env.note_dependency(module.__file__)
        self.env.note_dependency(__file__)
        for p in rows:
            row = nodes.row(ids=[f"{prefix}{p['name']}"])
            row += _cell(p["name"], literal=True)
            row += _cell(_default(p["default"]), literal=True)
            for key in ("unit", "rule", "scope", "doc"):
                row += _cell(str(p[key]))
            body += row
        group += body
        return [table]


def setup(app):
    app.add_directive("rollpack-parameters", ParameterTable)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
