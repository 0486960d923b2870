"""Errors a user can cause and fix: each carries a one-line message naming the problem."""

__all__ = ["CybhandError", "ConfigError", "ModelError", "GraspError", "ResultsError", "shown"]


def shown(value, limit: int = 60) -> str:
    """A value as a message shows it: its repr (one line, whatever it holds), cut to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


class CybhandError(Exception):
    """Base of every error the command line reports as one line and a non-zero exit."""


class ConfigError(CybhandError):
    """A scenario parameter is missing, malformed or out of range."""


class ModelError(CybhandError):
    """A model file is missing, malformed, or not a model this library can use."""


class GraspError(CybhandError):
    """The fingers cannot reach a requested grasp or trajectory."""


class ResultsError(CybhandError):
    """Logs lack the columns a figure needs, or an output cannot be written where asked."""
