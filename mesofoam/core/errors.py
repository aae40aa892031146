"""User-facing errors: one clear line, exit status 2, no traceback (see ``mesofoam.cli``)."""


class MesofoamError(Exception):
    """Bad input or an impossible request. The message names the problem and what is allowed."""

    exit_status = 2


class InputError(MesofoamError):
    """An unreadable or inconsistent input file, or a bad command-line value."""


class SceneError(MesofoamError):
    """A scene file key that is unknown, of the wrong type or out of range."""


class YieldError(MesofoamError):
    """An imposed stress the foam cannot hold quasistatically (|sigma| >= sigma_y)."""


class ConvergenceError(MesofoamError):
    """A solver that did not reach its tolerance."""
