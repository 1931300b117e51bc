"""Figures of the manual are named by their path in the repository (``results/<study>/…``),
relative to the page, so the same Markdown reads on a code host.

TEMPORARY, while the committed study outputs move from ``docs/<study>/`` to
``results/<study>/``: a figure whose ``results/`` path does not exist yet is read from the
``docs/`` path it had before the move. Once ``results/`` holds every study this is a no-op;
then delete this file and its line in conf.py. A figure found under neither path is left as
written, so Sphinx reports it (and ``make docs``, with warnings as errors, fails).
"""
import os
import re

# new prefix -> old prefix, most specific first
_MOVED = [
    ("results/demo/yade/figures/", "docs/figures/"),
    ("results/biaxial/damping/", "docs/biaxial-damping/"),
    ("results/repose/damping/", "docs/repose-damping/"),
    ("results/repose/d0.2/", "docs/repose-d0.2/"),
    ("results/validation/engines/", "docs/validation/"),
    ("results/validation/methods/", "docs/validation-methods/"),
    ("results/validation/repose/", "docs/validation-repose/"),
    ("results/validation/scenarios/", "docs/validation-scenarios/"),
    ("results/", "docs/"),
]
_IMAGE = re.compile(r"(!\[[^\]]*\]\()((?:\.\./)+)(results/[^)\s]+)(\))")


def _old(path):
    for new, old in _MOVED:
        if path.startswith(new):
            return old + path[len(new):]
    return path


def _rewrite(app, docname, source):
    page_dir = os.path.dirname(app.env.doc2path(docname))

    def fix(m):
        ups, path = m.group(2), m.group(3)
        if os.path.exists(os.path.join(page_dir, ups, path)):
            return m.group(0)
        old = _old(path)
        if os.path.exists(os.path.join(page_dir, ups, old)):
            return m.group(1) + ups + old + m.group(4)
        return m.group(0)

    source[0] = _IMAGE.sub(fix, source[0])


def setup(app):
    app.connect("source-read", _rewrite)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
