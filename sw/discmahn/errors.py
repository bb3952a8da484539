"""One exception family, so the CLI can turn every expected failure into a one-line error.

Each class names its `kind`: the word an error reply carries on the wire between cameras, so the
asking side raises the same class again without reading the message text.
"""
from __future__ import annotations


class DiscmahnError(Exception):
    """Base class: bad input, an impossible request or a failing peer. The CLI prints it in one line."""

    kind = "error"


class InputError(DiscmahnError):
    """A file, map, layout or argument that cannot be used as given."""

    kind = "input"


class MalformedRequest(InputError):
    """A request whose envelope or payload does not follow the protocol: the asker's fault."""

    kind = "malformed"


class PlanningError(DiscmahnError):
    """A query with no answer: start or goal blocked, unreachable goal, a camera with no waypoints."""

    kind = "no_path"


class ObstacleError(PlanningError):
    """A start or goal on an obstacle: the same in every view, so no other camera need be asked."""

    kind = "obstacle"


class NetworkError(DiscmahnError):
    """A peer that does not answer in time or answers with a malformed message."""

    kind = "network"


class UnreachableError(NetworkError):
    """A camera that is down, or did not answer within the request timeout."""

    kind = "unreachable"


class BusyError(NetworkError):
    """A camera whose request queue is full: it answers at once rather than late."""

    kind = "busy"


class InternalError(NetworkError):
    """A camera failed while answering (a bug, not the asker's fault); it keeps serving."""

    kind = "internal"


ERROR_KINDS: dict[str, type[DiscmahnError]] = {cls.kind: cls for cls in (
    DiscmahnError, InputError, MalformedRequest, PlanningError, ObstacleError, NetworkError,
    UnreachableError, BusyError, InternalError)}


def error_class(kind: object) -> type[DiscmahnError]:
    """The class an error reply of this kind is raised as; an unknown kind is a failing peer."""
    return ERROR_KINDS.get(kind, NetworkError) if isinstance(kind, str) else NetworkError
