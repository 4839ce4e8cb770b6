"""The exception hierarchy of ballbotnav.

Every error a user can cause (a bad config, artifact, map, goal or port) is a
:class:`BallbotnavError`; the command-line layer turns these into exit code 2
with one line on stderr. Each class also derives from the matching Python
built-in so library users can catch what they already know.
"""

from __future__ import annotations


class BallbotnavError(Exception):
    """Base class of every error ballbotnav raises on bad user input."""


class ConfigError(BallbotnavError, ValueError):
    """A configuration file or value is malformed, unknown or out of range."""


class ArtifactError(BallbotnavError, ValueError):
    """An HDF5 artifact cannot be used as it is."""


class CorruptArtifactError(ArtifactError):
    """The file is empty, truncated, not HDF5 or not a ballbotnav artifact."""


class WrongKindError(ArtifactError):
    """The artifact is of another kind than the stage expects."""


class SchemaVersionError(ArtifactError):
    """The artifact was written with a newer schema than this version reads."""


class MissingDataError(ArtifactError):
    """A dataset or attribute required by the schema is absent."""


class StaleInputError(ArtifactError):
    """An upstream artifact changed after this artifact was made from it."""


class MapError(BallbotnavError, ValueError):
    """A map file (YAML or image) is missing, malformed or unusable."""


class GoalError(BallbotnavError, ValueError):
    """A goal or start state is malformed, outside the map or unreachable."""


class InfeasibleError(BallbotnavError, RuntimeError):
    """An optimisation or verification could not produce a valid result."""


class DriverError(BallbotnavError, OSError):
    """A robot driver failed: port missing, link lost or protocol violated."""


class MissingExtraError(BallbotnavError, ImportError):
    """A command needs an optional dependency that is not installed (the message says which extra)."""


class Interrupted(BaseException):
    """The process received SIGINT, SIGTERM or SIGHUP.

    A ``BaseException`` (like ``KeyboardInterrupt``) so that no ``except
    Exception`` swallows it; every writer cleans up on the way out, and the
    command line exits with ``128 + signum``.

    Parameters
    ----------
    signum
        The signal that was received.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
