"""The wire format between cameras: versioned JSON envelopes with one schema per kind, never pickle.

request: {"v": 1, "kind": str, "from": int (-1: a robot), "ttl_ms": int, "payload": {...}}
reply:   {"v": 1, "reply": {...}}  or  {"v": 1, "error": {"type": kind, "message": str}},
         after an acknowledgement {"v": 1, "ack": true} as soon as the request was read

Every field of a request is checked against its kind's schema (msgspec, strict: a boolean is not an
integer, a string is not a number, coordinates are finite and bounded, lists are bounded) before a
handler sees it, so whatever a handler raises afterwards is the camera's own bug, not the asker's.
Replies are checked the same way by the asker. Both directions keep to MAX_MESSAGE_BYTES: a camera
refuses to send a reply past it, as it refuses to read one.
"""
from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from discmahn.errors import MalformedRequest, NetworkError
from discmahn.planning.links import decode, encode

VERSION = 1
MAX_MESSAGE_BYTES = 1 << 20  # a border table of a busy camera is a few kB; 1 MiB is abuse
MAX_TTL_MS = 600_000  # an asker waiting longer than 10 minutes has gone
MAX_ITEMS = 4096  # any list in a message: ids, keys, points
COORD_LIMIT = 1e7  # global pixels; anything beyond is no map this software makes
ROBOT = -1  # the `from` of a robot client

Coord = Annotated[float, msgspec.Meta(ge=-COORD_LIMIT, le=COORD_LIMIT)]
Cost = Annotated[float, msgspec.Meta(ge=0, le=1e12)]
CamId = Annotated[int, msgspec.Meta(ge=0, le=1 << 20)]
Index = Annotated[int, msgspec.Meta(ge=0, le=1 << 24)]
Key = Annotated[str, msgspec.Meta(max_length=64)]
Point = tuple[Coord, Coord]
Ids = Annotated[list[CamId], msgspec.Meta(max_length=MAX_ITEMS)]
Keys = Annotated[list[Key], msgspec.Meta(max_length=MAX_ITEMS)]
Points = Annotated[list[Point], msgspec.Meta(max_length=MAX_ITEMS)]


class MalformedMessage(MalformedRequest):
    """A message that is not a valid envelope: the receiver answers with an error and carries on."""


class _Strict(msgspec.Struct, forbid_unknown_fields=True, omit_defaults=True):
    pass


class Node(_Strict):
    """A node of a camera's graph: {"wp": waypoint index} or {"tp": transition point key}."""

    wp: Index | None = None
    tp: Key | None = None

    def __post_init__(self) -> None:
        if (self.wp is None) == (self.tp is None):
            raise ValueError("a node is {'wp': index} or {'tp': key}")


class Snap(_Strict):
    point: Point
    what: Literal["start", "goal", "point"] = "point"


class Crossing(_Strict):
    entry: Node
    toward: Ids = []

    def __post_init__(self) -> None:
        self.toward = list(dict.fromkeys(self.toward))  # a repeated id would repeat its exits


class PointCosts(_Strict):
    source: Node


class Leg(_Strict):
    from_: Node = msgspec.field(name="from")
    to: Node


class GreedyStep(_Strict):
    entry: Node
    goal_camera: CamId
    goal: Node | None = None
    visited: Ids = []
    visited_entries: Annotated[list[tuple[CamId, Key]], msgspec.Meta(max_length=MAX_ITEMS)] = []


class Empty(_Strict):
    pass


class GatewaysRequest(_Strict):
    neighbour: CamId


class Plan(_Strict):
    start: Point
    goal: Point
    planner: Annotated[str, msgspec.Meta(max_length=16)] = "dastar"
    avoid: Ids = []  # cameras the robot found unreachable: planned around for this query only


Pixels = Annotated[int, msgspec.Meta(ge=0, le=1 << 30)]
Rect = tuple[Annotated[int, msgspec.Meta(ge=0, le=1 << 24)], Annotated[int, msgspec.Meta(ge=0, le=1 << 24)],
             Annotated[int, msgspec.Meta(gt=0, le=1 << 24)], Annotated[int, msgspec.Meta(gt=0, le=1 << 24)]]
Stamp = Annotated[int, msgspec.Meta(ge=0, le=1 << 62)]  # wall-clock nanoseconds


class GatewayItem(_Strict):
    side: Annotated[str, msgspec.Meta(max_length=16)]
    rect: Rect
    pixels: Pixels


class Agree(_Strict):
    """A camera whose border changed (or that starts) sends its gateways toward the receiver, stamped
    with when it computed them; both then run transitions_between on the same two lists."""

    neighbour: CamId
    stamp: Stamp
    gateways: Annotated[list[GatewayItem], msgspec.Meta(max_length=MAX_ITEMS)]


class MapUpdate(_Strict):
    """What a camera publishes on its map key whenever its map changes (and answers to map_state):
    its graph's version, the rectangle that changed, its transient obstacles (global px) until
    `stamp` + `expires_ms`, the neighbours it shares transition points with (its edges in P) and
    its transition points."""

    v: Literal[1]
    camera: CamId
    version: Annotated[int, msgspec.Meta(ge=0, le=1 << 62)]
    stamp: Stamp
    links: Ids
    transitions: Annotated[list[tuple[Key, Coord, Coord]], msgspec.Meta(max_length=MAX_ITEMS)] = []
    rect: Rect | None = None
    transient: Annotated[list[Rect], msgspec.Meta(max_length=MAX_ITEMS)] = []
    expires_ms: Annotated[int, msgspec.Meta(ge=0, le=MAX_TTL_MS)] = 0
    added: Index = 0
    removed: Index = 0


REQUESTS: dict[str, type[msgspec.Struct]] = {
    "snap": Snap, "crossing": Crossing, "point_costs": PointCosts, "local_cost": Leg, "local_path": Leg,
    "greedy_step": GreedyStep, "border_table": Empty, "gateways": GatewaysRequest, "ping": Empty, "plan": Plan,
    "agree": Agree, "map_state": Empty,
}
ROBOT_KINDS = frozenset({"plan", "ping", "map_state"})  # what a robot may ask; the rest is between cameras


# ---- replies ----------------------------------------------------------------------------------

class _Reply(msgspec.Struct):
    pass


class SnapReply(_Reply):
    waypoint: Index
    distance: Cost
    point: Point


class CrossingReply(_Reply):
    exits: Annotated[list[tuple[CamId, Key, Cost, Coord, Coord]], msgspec.Meta(max_length=MAX_ITEMS)]
    component: Keys | None


class PointCostsReply(_Reply):
    keys: Keys
    costs: Annotated[list[Cost | None], msgspec.Meta(max_length=MAX_ITEMS)]


class CostReply(_Reply):
    cost: Cost | None


class PathReply(_Reply):
    cost: Cost
    points: Points
    transition: Annotated[list[bool], msgspec.Meta(max_length=MAX_ITEMS)]


class GreedyReply(_Reply):
    arrived: bool
    next: CamId | None
    component: Keys | None
    cost: Cost | None = None
    tp: Key | None = None
    points: Points = []
    transition: Annotated[list[bool], msgspec.Meta(max_length=MAX_ITEMS)] = []


class BorderReply(_Reply):
    camera: CamId
    keys: Keys
    neighbours: Ids
    points: Points
    costs: Annotated[list[Annotated[list[Cost | None], msgspec.Meta(max_length=MAX_ITEMS)]],
                     msgspec.Meta(max_length=MAX_ITEMS)]


class Gateway(_Reply):
    side: Annotated[str, msgspec.Meta(max_length=16)]
    rect: tuple[Annotated[int, msgspec.Meta(ge=0)], Annotated[int, msgspec.Meta(ge=0)],
                Annotated[int, msgspec.Meta(gt=0)], Annotated[int, msgspec.Meta(gt=0)]]
    pixels: Annotated[int, msgspec.Meta(ge=0)]


class GatewaysReply(_Reply):
    gateways: Annotated[list[Gateway], msgspec.Meta(max_length=MAX_ITEMS)]


class AgreeReply(_Reply):
    stamp: Stamp
    gateways: Annotated[list[Gateway], msgspec.Meta(max_length=MAX_ITEMS)]


class MapStateReply(_Reply):
    """A camera's own map state and the latest it holds of every other camera (a restarted camera
    catches up from these)."""

    maps: Annotated[list[MapUpdate], msgspec.Meta(max_length=MAX_ITEMS)]


class PingReply(_Reply):
    id: CamId
    ready: bool
    sees: Ids


class PlanReply(_Reply):
    path: Points
    transition: Annotated[list[bool], msgspec.Meta(max_length=MAX_ITEMS)]
    length: Cost
    cost: Cost
    cameras: Ids
    requests: Index
    bytes: Annotated[int, msgspec.Meta(ge=0)]
    planner: str
    asked: CamId
    # the map version of each camera on the path as the asked camera knew it (its own, the peers'
    # last published): a robot that hears a newer update of one of them knows its path is stale
    versions: Annotated[list[tuple[CamId, Annotated[int, msgspec.Meta(ge=-1)]]], msgspec.Meta(max_length=MAX_ITEMS)] = []


REPLIES: dict[str, type[msgspec.Struct]] = {
    "snap": SnapReply, "crossing": CrossingReply, "point_costs": PointCostsReply, "local_cost": CostReply,
    "local_path": PathReply, "greedy_step": GreedyReply, "border_table": BorderReply,
    "gateways": GatewaysReply, "ping": PingReply, "plan": PlanReply, "agree": AgreeReply, "map_state": MapStateReply,
}


class _Request(msgspec.Struct, forbid_unknown_fields=True):
    v: Literal[1]
    kind: Annotated[str, msgspec.Meta(max_length=32)]
    from_: Annotated[int, msgspec.Meta(ge=ROBOT, le=1 << 20)] = msgspec.field(name="from")
    ttl_ms: Annotated[int, msgspec.Meta(gt=0, le=MAX_TTL_MS)]
    payload: msgspec.Raw


# ---- encoding and decoding ----------------------------------------------------------------------

ACK = encode({"v": VERSION, "ack": True})


def encode_request(kind: str, sender: int, payload: dict, ttl_s: float) -> bytes:
    return encode({"v": VERSION, "kind": kind, "from": sender, "ttl_ms": max(1, round(ttl_s * 1000)),
                   "payload": payload})


def encode_reply(reply: dict) -> bytes:
    """A handler's reply; an {"error": ...} reply stays an error envelope. A reply past the size
    limit is not sent: the asker gets an error saying so (its request asked for too much)."""
    if "error" in reply and len(reply) == 1:
        return encode({"v": VERSION, "error": reply["error"]})
    data = encode({"v": VERSION, "reply": reply})
    if len(data) > MAX_MESSAGE_BYTES:
        return encode_error(MalformedRequest.kind, f"malformed request: its reply of {len(data)} bytes "
                                                   f"would exceed the {MAX_MESSAGE_BYTES}-byte limit")
    return data


def encode_error(kind: str, message: str) -> bytes:
    return encode({"v": VERSION, "error": {"type": kind, "message": message}})


def decode_request(data: bytes, schemas: dict[str, type[msgspec.Struct]]) -> tuple[str, int, int, dict]:
    """(kind, sender, ttl_ms, payload) of a request, the payload checked against its kind's schema
    (`schemas`: the kinds this receiver answers) and in canonical form; or MalformedMessage."""
    if len(data) > MAX_MESSAGE_BYTES:
        raise MalformedMessage(f"message of {len(data)} bytes exceeds the {MAX_MESSAGE_BYTES}-byte limit")
    try:
        req = msgspec.json.decode(data, type=_Request)
    except msgspec.DecodeError as exc:
        raise MalformedMessage(f"not a version-{VERSION} request envelope ({exc})") from None
    except RecursionError:  # skipping a deeply nested payload recurses in msgspec
        raise MalformedMessage("request is nested too deeply") from None
    if req.kind not in schemas:
        raise MalformedMessage(f"unknown request kind {req.kind!r}")
    try:
        payload = msgspec.json.decode(req.payload, type=schemas[req.kind])
    except msgspec.DecodeError as exc:
        raise MalformedMessage(f"{req.kind} payload: {exc}") from None
    except RecursionError:
        raise MalformedMessage(f"{req.kind} payload is nested too deeply") from None
    if isinstance(payload, (GatewaysRequest, Agree)) and payload.neighbour != req.from_:
        raise MalformedMessage(f"camera {req.from_} asked for the gateways toward camera {payload.neighbour}")
    return req.kind, req.from_, req.ttl_ms, msgspec.to_builtins(payload)


def encode_map(update: dict) -> bytes:
    return encode({**update, "v": VERSION})


def decode_map(data: bytes, camera: int) -> dict:
    """A map update published on camera `camera`'s key (access control proves who may publish
    there), checked against its schema; MalformedMessage when it is not one, or names another camera."""
    if len(data) > MAX_MESSAGE_BYTES:
        raise MalformedMessage(f"message of {len(data)} bytes exceeds the {MAX_MESSAGE_BYTES}-byte limit")
    try:
        update = msgspec.json.decode(data, type=MapUpdate)
    except msgspec.DecodeError as exc:
        raise MalformedMessage(f"not a version-{VERSION} map update ({exc})") from None
    except RecursionError:
        raise MalformedMessage("map update is nested too deeply") from None
    if update.camera != camera:
        raise MalformedMessage(f"map update of camera {update.camera} published on camera {camera}'s key")
    return msgspec.structs.asdict(update)  # every field, the defaults too


def full_map(update: dict) -> dict:
    """A map update of a checked map_state reply with every field (those left at their defaults too)."""
    return msgspec.structs.asdict(msgspec.convert(update, MapUpdate, strict=True))


def decode_reply(data: bytes, kind: str | None = None) -> dict:
    """The reply dict (checked against `kind`'s reply schema when given), or {"error": {...}} as
    planners' raise_if_error expects."""
    if len(data) > MAX_MESSAGE_BYTES:
        raise MalformedMessage(f"message of {len(data)} bytes exceeds the {MAX_MESSAGE_BYTES}-byte limit")
    try:
        doc = decode(data)
    except ValueError as exc:
        raise MalformedMessage(f"message is not UTF-8 JSON ({exc})") from None
    if not isinstance(doc, dict) or doc.get("v") != VERSION or isinstance(doc.get("v"), bool):
        raise MalformedMessage(f"message is not a version-{VERSION} envelope")
    if "reply" in doc and isinstance(doc["reply"], dict):
        if kind in REPLIES:
            try:
                msgspec.convert(doc["reply"], REPLIES[kind], strict=True)
            except msgspec.ValidationError as exc:
                raise MalformedMessage(f"{kind} reply: {exc}") from None
        return doc["reply"]
    error = doc.get("error")
    if isinstance(error, dict) and isinstance(error.get("message"), str):
        return {"error": {"type": str(error.get("type", NetworkError.kind)), "message": error["message"]}}
    raise MalformedMessage("reply has neither 'reply' nor 'error'")
