"""A simulated warehouse that changes: the built-in hall plus scripted events, rendered frame by frame.

The world is apart from the cameras: it knows the truth (where everything stands at time t) and
renders what each camera would photograph, and the cameras see it only through those frames.
Benchmarks and tests may read the truth to judge the cameras; the cameras never do.

Events come from a TOML file (`load_events`), one `[[event]]` table each:

    kind = "pallet" | "close" | "remove" | "move" | "person" | "forklift"
    at = 2.0                 # seconds from the start
    until = 6.0              # optional: the event is undone then
    rect = [x, y, w, h]      # global px: what is dropped, closed or removed, or the rack that moves
    to = [x, y]              # "move": where the rack's top-left corner goes
    path = [[x, y], ...]     # "person", "forklift": the way it walks or drives (global px)
    speed = 80.0             # px per second along the path
    size = [w, h]            # optional, the body (a person 16x16 px, a forklift 40x24 px)

Floor, light and every object's colours stay put when objects come, go or move (`render.scene_layers`),
so only what really changed differs between frames, besides each frame's own sensor noise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from discmahn.config import check_seed, read_toml
from discmahn.errors import InputError
from discmahn.layout import Rect
from discmahn.render import lit_scene, object_colours, scene_layers, sensor_image

STATIC_KINDS = ("pallet", "close", "remove", "move")
MOVER_SIZES = {"person": (16, 16), "forklift": (40, 24)}
KINDS = STATIC_KINDS + tuple(MOVER_SIZES)
_FIELDS = {"pallet": {"rect"}, "close": {"rect"}, "remove": {"rect"}, "move": {"rect", "to"},
           "person": {"path", "speed"}, "forklift": {"path", "speed"}}
_OPTIONAL = {"kind", "at", "until", "size"}


@dataclass(frozen=True)
class Event:
    """One scripted change of the world, active from `at` until `until` (None: for good)."""

    kind: str
    at: float
    until: float | None = None
    rect: Rect | None = None
    to: tuple[int, int] | None = None
    path: tuple[tuple[float, float], ...] = ()
    speed: float = 0.0
    size: tuple[int, int] | None = None

    @property
    def moving(self) -> bool:
        return self.kind in MOVER_SIZES

    def active(self, t: float) -> bool:
        return self.at <= t and (self.until is None or t < self.until)

    def position(self, t: float) -> tuple[float, float] | None:
        """Where a person or forklift is at time t (its centre), None before it starts or after its path ends."""
        if not self.active(t):
            return None
        travelled = (t - self.at) * self.speed
        for (ax, ay), (bx, by) in zip(self.path, self.path[1:]):
            leg = math.hypot(bx - ax, by - ay)
            if travelled <= leg:
                f = travelled / leg if leg else 0.0
                return ax + f * (bx - ax), ay + f * (by - ay)
            travelled -= leg
        return None

    def body(self, t: float) -> Rect | None:
        """The mover's rectangle at time t."""
        p = self.position(t)
        if p is None:
            return None
        w, h = self.size or MOVER_SIZES[self.kind]
        return (int(round(p[0] - w / 2)), int(round(p[1] - h / 2)), w, h)


def load_events(path: str | Path, map_size: tuple[int, int]) -> list[Event]:
    """The events of a TOML file, every field checked (one-line InputError naming the field)."""
    path = Path(path)
    doc = read_toml(path, "events")
    unknown = sorted(set(doc) - {"event"})
    if unknown:
        raise InputError(f"{path}: unknown top-level fields {unknown} (events are [[event]] tables)")
    tables = doc.get("event", [])
    if not isinstance(tables, list) or not tables:
        raise InputError(f"{path}: no [[event]] tables")
    return [parse_event(t, map_size, f"{path}: event {k + 1}") for k, t in enumerate(tables)]


def parse_event(table: dict, map_size: tuple[int, int], where: str) -> Event:
    """One `[[event]]` table as an Event; `where` prefixes the error."""
    kind = table.get("kind")
    if kind not in KINDS:
        raise InputError(f"{where}: field 'kind' must be one of {', '.join(KINDS)}, got {kind!r}")
    where = f"{where} ({kind})"
    allowed = _FIELDS[kind] | _OPTIONAL
    extra = sorted(set(table) - allowed)
    if extra:
        raise InputError(f"{where}: unknown field '{extra[0]}' (a {kind} has {', '.join(sorted(allowed))})")
    missing = sorted(_FIELDS[kind] - set(table))
    if missing:
        raise InputError(f"{where}: missing field '{missing[0]}'")
    at = _number(table.get("at"), "at", where, low=0.0)
    until = table.get("until")
    if until is not None and _number(until, "until", where, low=0.0) <= at:
        raise InputError(f"{where}: field 'until' must be later than 'at' ({until} <= {at})")
    fields: dict = {"kind": kind, "at": at, "until": None if until is None else float(until)}
    if "rect" in table:
        fields["rect"] = _rect(table["rect"], map_size, where)
    if "to" in table:
        x, y = _ints(table["to"], 2, "to", where)
        w, h = fields["rect"][2:]
        fields["to"] = (x, y)
        _rect([x, y, w, h], map_size, where, name="to")
    if "path" in table:
        fields["path"] = _path(table["path"], map_size, where)
        fields["speed"] = _number(table["speed"], "speed", where, low=0.0, strict=True)
    if "size" in table:
        if kind not in MOVER_SIZES:
            raise InputError(f"{where}: field 'size' is only for a person or forklift")
        w, h = _ints(table["size"], 2, "size", where)
        if w < 1 or h < 1:
            raise InputError(f"{where}: field 'size' must be positive, got {[w, h]}")
        fields["size"] = (w, h)
    return Event(**fields)


def _number(value: object, name: str, where: str, low: float, strict: bool = False) -> float:
    if value is None:
        raise InputError(f"{where}: missing field '{name}'")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: field '{name}' must be a number, got {value!r}")
    if value < low or (strict and value == low):
        raise InputError(f"{where}: field '{name}' must be {'>' if strict else '>='} {low:g}, got {value}")
    return float(value)


def _ints(value: object, n: int, name: str, where: str) -> tuple[int, ...]:
    if not isinstance(value, list) or len(value) != n or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value):
        raise InputError(f"{where}: field '{name}' must be a list of {n} integers, got {value!r}")
    return tuple(value)


def _rect(value: object, map_size: tuple[int, int], where: str, name: str = "rect") -> Rect:
    x, y, w, h = _ints(value, 4, name, where)
    if w < 1 or h < 1 or x < 0 or y < 0 or x + w > map_size[0] or y + h > map_size[1]:
        raise InputError(f"{where}: field '{name}' {list(value)} must be a positive rectangle inside the "
                         f"{map_size[0]}x{map_size[1]} map")
    return (x, y, w, h)


def _path(value: object, map_size: tuple[int, int], where: str) -> tuple[tuple[float, float], ...]:
    ok = isinstance(value, list) and len(value) >= 2 and all(
        isinstance(p, list) and len(p) == 2 and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                    and math.isfinite(v) for v in p) for p in value)
    if not ok:
        raise InputError(f"{where}: field 'path' must be a list of at least 2 [x, y] points, got {value!r}")
    for x, y in value:
        if not (0 <= x < map_size[0] and 0 <= y < map_size[1]):
            raise InputError(f"{where}: field 'path' point {[x, y]} is outside the {map_size[0]}x{map_size[1]} map")
    return tuple((float(x), float(y)) for x, y in value)


class World:
    """The hall (its free mask at time 0) and the events that change it, rendered on request."""

    def __init__(self, free: np.ndarray, events: list[Event], seed: int = 0) -> None:
        check_seed(seed)
        self.base = free.copy()
        self.events = list(events)
        self.seed = seed
        self.floor, self.colours, self.light = scene_layers(free, np.random.default_rng(seed))
        self._looks = [object_colours(np.ones(self._extent(e)[::-1], bool), np.random.default_rng([seed, 1, k]))
                       for k, e in enumerate(self.events)]
        self._scenes: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray]] = {}

    @property
    def size(self) -> tuple[int, int]:
        return int(self.base.shape[1]), int(self.base.shape[0])

    @staticmethod
    def _extent(e: Event) -> tuple[int, int]:
        """Width and height of what an event brings into view (a mover's body, a dropped object)."""
        if e.moving:
            return e.size or MOVER_SIZES[e.kind]
        return e.rect[2], e.rect[3]

    def static_free(self, t: float) -> np.ndarray:
        """Truth without people and forklifts: the free mask of the hall at time t."""
        return ~self._scene(t)[0]

    def movers(self, t: float) -> list[tuple[int, str, Rect]]:
        """(event index, kind, body clipped to the hall) of every person and forklift on its way at t."""
        out = []
        for k, e in enumerate(self.events):
            body = _clip(e.body(t), self.size) if e.moving and e.body(t) is not None else None
            if body is not None and body[2] > 0 and body[3] > 0:
                out.append((k, e.kind, body))
        return out

    def truth(self, t: float) -> np.ndarray:
        """Truth with everything, movers included, at time t."""
        free = self.static_free(t).copy()
        for _, _, (x, y, w, h) in self.movers(t):
            free[y : y + h, x : x + w] = False
        return free

    def render(self, rect: Rect, t: float, frame: int, stream: int = 0,
               overlay: Callable[[np.ndarray, Rect, np.ndarray], None] | None = None) -> np.ndarray:
        """The uint8 BGR frame of the view `rect` at time t; its sensor noise is seeded by the frame
        number and the stream (one per camera), so two cameras never share noise. `overlay(view,
        rect, light)` draws more into the noiseless lit view first (the robots, `robots.body`)."""
        occupied, lit = self._scene(t)
        x0, y0, w, h = rect
        view = lit[y0 : y0 + h, x0 : x0 + w].copy()
        for k, e in enumerate(self.events):
            body = e.body(t) if e.moving else None
            if body is not None:
                self._paste_mover(view, rect, body, self._looks[k])
        if overlay is not None:
            overlay(view, rect, self.light)
        return sensor_image(view, np.random.default_rng([self.seed, 2, frame, stream]))

    def _paste_mover(self, view: np.ndarray, rect: Rect, body: Rect, look: np.ndarray) -> None:
        bx, by, bw, bh = body
        x0, y0, w, h = rect
        ax, ay = max(bx, x0), max(by, y0)
        ex, ey = min(bx + bw, x0 + w), min(by + bh, y0 + h)
        if ex <= ax or ey <= ay:
            return
        part = look[ay - by : ey - by, ax - bx : ex - bx]
        view[ay - y0 : ey - y0, ax - x0 : ex - x0] = part * self.light[ay:ey, ax:ex, None]

    def _scene(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(occupied mask, noiseless lit image) of the static world at t, one per set of active events."""
        key = tuple(k for k, e in enumerate(self.events) if not e.moving and e.active(t))
        if key not in self._scenes:
            occupied = ~self.base
            colours = self.colours.copy()
            for k in key:
                self._apply(self.events[k], self._looks[k], occupied, colours)
            self._scenes[key] = (occupied, lit_scene(self.floor, colours, occupied, self.light))
        return self._scenes[key]

    @staticmethod
    def _apply(e: Event, look: np.ndarray, occupied: np.ndarray, colours: np.ndarray) -> None:
        x, y, w, h = e.rect
        if e.kind in ("pallet", "close"):
            occupied[y : y + h, x : x + w] = True
            colours[y : y + h, x : x + w] = look
        elif e.kind == "remove":
            occupied[y : y + h, x : x + w] = False
        else:  # move: what stands in the rectangle, with its colours, goes to `to`
            what = occupied[y : y + h, x : x + w].copy()
            look_there = colours[y : y + h, x : x + w].copy()
            occupied[y : y + h, x : x + w] = False
            tx, ty = e.to
            occupied[ty : ty + h, tx : tx + w] |= what
            colours[ty : ty + h, tx : tx + w][what] = look_there[what]


def _clip(r: Rect, size: tuple[int, int]) -> Rect:
    x0, y0 = max(0, r[0]), max(0, r[1])
    x1, y1 = min(size[0], r[0] + r[2]), min(size[1], r[1] + r[3])
    return (x0, y0, max(0, x1 - x0), max(0, y1 - y0))
