"""One exception root for gustcli and its families, mapped to exit codes in ``cli.main``.

Exit codes: 2 for :class:`InputError` (the user can fix it), 3 for
:class:`StrictCheckError` (``--strict`` turned a numerical warning into a failure),
1 for everything else.
"""

__all__ = [
    "GustError",
    "InputError",
    "CampaignError",
    "ArtefactError",
    "StageError",
    "NumericalError",
    "SynthesisError",
    "IdentificationError",
    "StrictCheckError",
]


class GustError(Exception):
    """Root of every error gustcli raises on purpose."""

    exit_code = 1


class InputError(GustError):
    """A user error: bad option, missing or malformed file.  Exit code 2.

    The message must name the file, the place (row, column or key) and what was
    expected, on one line.
    """

    exit_code = 2

    def __init__(self, message, *, path=None, where=None):
        self.path = None if path is None else str(path)
        self.where = where
        parts = []
        if self.path is not None:
            parts.append(self.path)
        if where:
            parts.append(str(where))
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)


class CampaignError(InputError):
    """A campaign file (pipelines/*.toml) is malformed."""


class ArtefactError(InputError):
    """An artefact file is missing, corrupt or does not match its schema."""


class StageError(GustError):
    """A stage failed while running (internal error or numerical failure)."""


class NumericalError(StageError):
    """A numerical method failed in a way that has a name (infeasible, unstable...)."""


class SynthesisError(NumericalError):
    """Controller synthesis failed (e.g. infeasible H-infinity problem)."""


class IdentificationError(NumericalError):
    """System identification failed (e.g. unstable identified model)."""


class StrictCheckError(GustError):
    """A check that only warns by default failed under ``--strict``.  Exit code 3."""

    exit_code = 3
