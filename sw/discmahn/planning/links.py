"""The one interface through which a camera asks another: `Link.request(camera_id, kind, payload)`.

Payloads and replies are plain JSON-able dicts. A handler's expected failure travels back as
`{"error": {"type": kind, "message": ...}}` (the class's `kind`, errors.py) and is raised again as
the same class on the asking side, so a network transport (one process per camera) can sit behind
the same protocol without changing planners.
The in-process network serialises every message as a network would, and counts requests and bytes.
"""
from __future__ import annotations

import orjson
from dataclasses import dataclass
from typing import Callable, Protocol

from discmahn.errors import DiscmahnError, NetworkError, error_class

Handler = Callable[[str, dict], dict]
_JSON_OPTIONS = orjson.OPT_NON_STR_KEYS | orjson.OPT_SERIALIZE_NUMPY


def encode(message: dict) -> bytes:
    """Compact JSON, as on the wire. orjson: encoding and decoding with the standard library were
    half of a D-A* query's time. Non-finite floats become null, as unreachable costs travel anyway."""
    return orjson.dumps(message, option=_JSON_OPTIONS)


def decode(data: bytes | str) -> object:
    """JSON back to Python (orjson.JSONDecodeError is a ValueError)."""
    return orjson.loads(data)


@dataclass
class LinkStats:
    """Requests to other cameras and the bytes of their JSON messages (request and reply)."""

    requests: int = 0
    bytes: int = 0
    local_calls: int = 0  # the asking camera answering itself: no message on the network


class Link(Protocol):
    """What a planner needs from the network: ask camera `camera_id` a question of some `kind`."""

    stats: LinkStats

    def request(self, camera_id: int, kind: str, payload: dict) -> dict: ...


class Network(Protocol):
    """Hands out the link of the camera that asks (the camera where the AGV starts)."""

    def link(self, asker: int) -> Link: ...


def call_handler(handler: Handler, kind: str, payload: dict) -> dict:
    """Run a camera's handler, turning its expected failure into an error reply."""
    try:
        return handler(kind, payload)
    except DiscmahnError as exc:
        return error_reply(exc)


def error_reply(exc: DiscmahnError) -> dict:
    """The reply that carries an expected failure by its kind."""
    return {"error": {"type": exc.kind, "message": str(exc)}}


def raise_if_error(reply: dict) -> dict:
    """The reply itself, or the error it carries raised as the matching DiscmahnError."""
    error = reply.get("error")
    if error is None:
        return reply
    if not isinstance(error, dict) or "message" not in error:
        raise NetworkError(f"malformed error reply: {error!r}")
    raise error_class(error.get("type"))(str(error["message"]))


class InProcessNetwork:
    """All cameras' handlers in one process, for tests and the simulation benchmarks."""

    def __init__(self, handlers: dict[int, Handler]) -> None:
        self.handlers = handlers

    def link(self, asker: int) -> "InProcessLink":
        """A link for camera `asker`, with its own counters."""
        if asker not in self.handlers:
            raise NetworkError(f"camera {asker} is not on the network")
        return InProcessLink(self, asker)


class InProcessLink:
    """One camera's link: every message goes through JSON both ways, as it would on a wire."""

    def __init__(self, network: InProcessNetwork, asker: int) -> None:
        self.network = network
        self.asker = asker
        self.stats = LinkStats()

    def request(self, camera_id: int, kind: str, payload: dict) -> dict:
        handler = self.network.handlers.get(camera_id)
        if handler is None:
            raise NetworkError(f"camera {camera_id} is not on the network")
        message = encode({"kind": kind, "payload": payload})
        received = decode(message)
        answer = encode(call_handler(handler, received["kind"], received["payload"]))
        if camera_id == self.asker:
            self.stats.local_calls += 1
        else:
            self.stats.requests += 1
            self.stats.bytes += len(message) + len(answer)
        return raise_if_error(decode(answer))
