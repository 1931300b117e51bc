"""The error an engine that cannot be used here raises: its own module, so that the engines
import it without importing the seam that imports them."""


class EngineUnavailable(RuntimeError):
    """The engine cannot be used on this machine (not built, not installed)."""
