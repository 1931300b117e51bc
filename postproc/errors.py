"""Error type raised by postproc for bad or missing input."""


class PostprocError(Exception):
    """Input problem that the user must fix (bad/missing file, column, key).

    The message always names the offending file and, where relevant, the
    column or key, so the CLI can print it verbatim and exit with status 2.
    """
