"""A networked camera's living map: it watches its own frames, repairs its own graph, agrees its
borders again with the neighbour concerned, and publishes what changed (issue 8, networked part).

The per-frame steps are the in-process ones (livemap.observe_frame: change detection, static versus
transient, segmentation of the static tiles; repair.repair_graph: the local repair), run on this
camera's view alone. What crosses the network:
- `agree` (request): a camera whose border band changed, or that starts, sends its gateways toward
  the receiver, stamped with the wall-clock time it computed them; the receiver keeps the newest
  list it has of each neighbour and answers with its own, so both run transitions_between on the
  same two lists (a stale answer, older than one already taken, is ignored). A pair whose
  transitions change attaches them again on both sides; a pair left with none drops its edge from
  P on both sides, one that gains some adds it.
- `discmahn/<site>/cam/<id>/map` (publication, `MapUpdate`): version, changed rectangle, transient
  obstacles with their expiry, P edges and transition points; every camera subscribes, keeps the
  latest of each peer, and treats the transient obstacles inside its own view as blocked while
  they last (so the paths it hands out avoid them); P's edges follow the peers' links.
- `map_state` (request): a camera's own update and the latest it holds of the others, so a camera
  that restarts catches up with what changed while it was down.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np
import zenoh

from discmahn.changes import ChangeDetector
from discmahn.errors import DiscmahnError, InputError, MalformedRequest
from discmahn.frames import Frame, StalledSource, camera_frames, stall_guard
from discmahn.gateways import Gateway, Transition, camera_gateways, transitions_between
from discmahn.gng.backends import make_backend
from discmahn.hierarchy import ParentGraph
from discmahn.layout import Rect
from discmahn.lineofsight import segment_clear
from discmahn.livemap import LiveCamera, border_hits, compile_kernels, observe_frame, own_planning_mask
from discmahn.mapping import border_width, camera_seed
from discmahn.network.deploy import Deployment
from discmahn.network.messages import VERSION, decode_map, encode_map, full_map
from discmahn.network.transport import RateLimitedLog, ZenohLink, map_key
from discmahn.occupancy import FloorModel, segment_view
from discmahn.repair import attach_transition_points, repair_graph
from discmahn.waypoints import CameraGraph, TransitionPoint

log = logging.getLogger("discmahn.camera")


def gateways_message(gws: list[Gateway]) -> list[dict]:
    return [{"side": g.side, "rect": list(g.rect), "pixels": g.pixels} for g in gws]


def gateways_from_message(items: list[dict]) -> list[Gateway]:
    """Gateways a neighbour sent (their schema was checked on receipt)."""
    return [Gateway(d["side"], tuple(d["rect"]), d["pixels"]) for d in items]


def first_frame(dep: Deployment, cam_id: int) -> tuple[Iterator[Frame], np.ndarray, FloorModel, np.ndarray]:
    """The camera's frame source opened and its first frame read: (the frames after it, the first
    image, its floor model, its occupancy). A source that cannot be opened, or a first frame that
    cannot be used, is the one-line InputError at start."""
    path = dep.frames[cam_id]
    frames = camera_frames(path, dep.layout, cam_id, dep.live.fps)
    try:
        first = next(frames)
    except StopIteration:
        raise InputError(f"{path}: no frames") from None
    if first.problem is not None:
        raise InputError(f"{path}: {first.problem}")
    image = first.views[cam_id]
    view, model = segment_view(image)
    return frames, image, model, view


def blocked(graph: CameraGraph, rects: list[Rect], clearance: float) -> CameraGraph:
    """The graph with the cells of `rects` (global px, grown by the clearance) blocked: edges and
    transition-point joins through them go, a start or goal inside them sees no waypoint. The
    waypoints keep their indices (requests name them)."""
    x0, y0, w, h = graph.subview
    r = math.ceil(clearance)
    free = graph.free.copy()
    for x, y, rw, rh in rects:
        ax, ay, bx, by = max(0, x - x0 - r), max(0, y - y0 - r), min(w, x - x0 + rw + r), min(h, y - y0 + rh + r)
        if ax < bx and ay < by:
            free[ay:by, ax:bx] = False
    origin = np.array([x0, y0], dtype=np.float64)
    local = graph.waypoints - origin
    keep = np.ones(len(graph.edges), dtype=bool)
    if len(graph.edges):  # only the edges whose box meets a blocked rectangle are walked
        a, b = local[graph.edges[:, 0]], local[graph.edges[:, 1]]
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        near = np.zeros(len(graph.edges), dtype=bool)
        for x, y, rw, rh in rects:
            bx0, by0, bx1, by1 = x - x0 - r - 1, y - y0 - r - 1, x - x0 + rw + r + 1, y - y0 + rh + r + 1
            near |= (lo[:, 0] <= bx1) & (hi[:, 0] >= bx0) & (lo[:, 1] <= by1) & (hi[:, 1] >= by0)
        for k in np.nonzero(near)[0]:
            keep[k] = segment_clear(free, *a[k], *b[k])
    tps = [TransitionPoint(tp.key, tp.neighbour, tp.point,
                           [a for a in tp.attached if segment_clear(free, tp.point[0] - x0, tp.point[1] - y0, *local[a])])
           for tp in graph.transition_points]
    return CameraGraph(graph.id, graph.subview, graph.neighbours, graph.waypoints,
                       graph.edges[keep].reshape(-1, 2), tps, free)


@dataclass
class PeerMap:
    """The latest update a camera heard from one peer (as published: a MapUpdate dict)."""

    update: dict

    @property
    def version(self) -> int:
        return self.update["version"]

    def transient(self, now: float) -> list[Rect]:
        """The peer's transient obstacles that have not lapsed (wall clock: across processes)."""
        if now > self.update["stamp"] / 1e9 + self.update["expires_ms"] / 1000:
            return []
        return [tuple(r) for r in self.update["transient"]]


class LivingMap:
    """One networked camera's map state between frames, shared by its frame thread, its request
    workers (agree, map_state, planning) and its subscriber thread; `changed()` tells the camera
    to rebuild its planning agent and answer checks."""

    def __init__(self, dep: Deployment, cam_id: int, session: zenoh.Session, graph: CameraGraph,
                 view: np.ndarray, transitions: dict[int, list[Transition]], gateways: dict[int, list[Gateway]],
                 changed: Callable[[], None], image: np.ndarray | None = None, model: FloorModel | None = None) -> None:
        self.dep, self.id, self.session = dep, cam_id, session
        self.cam = LiveCamera(graph, view, model, ChangeDetector(image, dep.live) if image is not None else None,
                              gateways)
        self.transitions = transitions
        self.stamp = time.time_ns()  # when our gateways were computed
        self.theirs: dict[int, int] = {}  # neighbour -> stamp of the newest gateways we agreed on
        self.peers: dict[int, PeerMap] = {}
        self.lock = threading.RLock()
        self.changed = changed
        self.warn = RateLimitedLog(log)
        self.backend = make_backend("cpu") if image is not None else None
        self.last_rect: Rect | None = None
        self.taken_ns = 0  # wall-clock time the last frame that changed the map was taken
        self.counts = (0, 0)  # waypoints added and removed by the last repair
        self._repairs = 0
        self._stop = threading.Event()
        self.publisher = session.declare_publisher(map_key(dep.site, cam_id))
        self.subscriber = session.declare_subscriber(map_key(dep.site))
        self._threads = [threading.Thread(target=self._listen, name=f"cam{cam_id}-maps", daemon=True)]
        self._threads[0].start()
        if image is not None:
            compile_kernels()

    # --- what this camera knows ----------------------------------------------------------------

    @property
    def graph(self) -> CameraGraph:
        return self.cam.graph

    @property
    def version(self) -> int:
        return self.cam.version

    def all_transitions(self) -> list[Transition]:
        return [t for nb in sorted(self.transitions) for t in self.transitions[nb]]

    def links(self) -> list[int]:
        """Our edges in P: the neighbours we share a transition point with."""
        return sorted(nb for nb, ts in self.transitions.items() if ts)

    def parent(self) -> ParentGraph:
        """P as we know it: a pair is linked while both of its cameras say so (our own pairs from
        our agreements, the others from the peers' latest updates; the layout until a peer spoke)."""
        base = self.dep.parent()
        with self.lock:
            links = {c: set(ns) for c, ns in base.neighbours.items()}
            for c, peer in self.peers.items():
                links[c] = set(peer.update["links"])
            links[self.id] = set(self.links())
        return ParentGraph(base.subviews, {c: tuple(n for n in ns if n in links[c] and c in links.get(n, ()))
                                           for c, ns in base.neighbours.items()})

    def versions(self, cameras: list[int]) -> list[list[int]]:
        """[camera, version] of each camera as we know it now (-1: none heard from it yet)."""
        with self.lock:
            known = {c: p.version for c, p in self.peers.items()} | {self.id: self.version}
        return [[c, known.get(c, -1)] for c in dict.fromkeys(cameras)]

    def blocked_now(self) -> list[Rect]:
        """Transient obstacles inside our view now: our own and the peers' that have not lapsed."""
        now = time.time()
        x0, y0, w, h = self.graph.subview
        with self.lock:  # ours lapse as the peers' do, should the frames stop coming
            ttl = self.dep.live.transient_ttl_s
            rects = list(self.cam.transient) if now <= self.taken_ns / 1e9 + ttl else []
            for peer in self.peers.values():
                rects += [r for r in peer.transient(now)
                          if r[0] < x0 + w and x0 < r[0] + r[2] and r[1] < y0 + h and y0 < r[1] + r[3]]
        return sorted(set(rects))

    def update(self) -> dict:
        """Our MapUpdate as published and answered to map_state: stamped with when the frame that
        made it was taken (its transient obstacles lapse from then), or now when none did."""
        with self.lock:
            stamp = self.taken_ns or time.time_ns()
            return {"v": VERSION, "camera": self.id, "version": self.version, "stamp": stamp, "links": self.links(),
                    "transitions": [[t.key, float(t.point[0]), float(t.point[1])] for t in self.all_transitions()],
                    "rect": None if self.last_rect is None else list(self.last_rect),
                    "transient": [list(r) for r in self.cam.transient],
                    "expires_ms": round(self.dep.live.transient_ttl_s * 1000),
                    "added": self.counts[0], "removed": self.counts[1]}

    def state(self) -> dict:
        """The map_state answer: our update and the latest of every peer we heard."""
        with self.lock:
            return {"maps": [self.update()] + [p.update for _, p in sorted(self.peers.items())]}

    def publish(self) -> None:
        try:
            self.publisher.put(encode_map(self.update()))
        except zenoh.ZError as exc:
            self.warn.warning("publish failed", str(exc))

    # --- peers' updates ---------------------------------------------------------------------------

    def _listen(self) -> None:
        try:
            for sample in self.subscriber:
                self._heard(str(sample.key_expr), sample.payload.to_bytes())
        except zenoh.ZError:
            pass  # undeclared: we are closing

    def _heard(self, key: str, data: bytes) -> None:
        try:
            cam = int(key.rsplit("/", 2)[-2])
        except ValueError:
            return
        if cam == self.id:
            return
        try:
            update = decode_map(data, cam)
        except MalformedRequest as exc:
            self.warn.warning("dropped a malformed map update", f"on {key}: {str(exc)[:200]}")
            return
        self.take(update)

    def take(self, update: dict) -> bool:
        """A peer's update, if newer than what we hold (its version, then its stamp)."""
        cam = update["camera"]
        with self.lock:
            old = self.peers.get(cam)
            if old is not None and (old.version, old.update["stamp"]) >= (update["version"], update["stamp"]):
                return False
            self.peers[cam] = PeerMap(update)
        if old is None or old.update["links"] != update["links"]:
            self.changed()  # P moved; its transient obstacles reach the agent through blocked_now
        return True

    def catch_up(self, link: ZenohLink, cameras: set[int]) -> int:
        """Every camera's latest map state from the cameras that are up (a restart misses the
        updates published while it was down); returns how many updates were newer than ours."""
        newer = 0
        for cam in sorted(cameras - {self.id}):
            try:
                maps = link.request(cam, "map_state", {})["maps"]
            except DiscmahnError as exc:
                log.warning("camera %d: no map state from camera %d (%s)", self.id, cam, exc)
                continue
            for update in map(full_map, maps):
                if update["camera"] != self.id and (update["camera"] == cam or update["camera"] not in cameras):
                    newer += self.take(update)  # a camera that is up speaks for itself
        return newer

    # --- borders ------------------------------------------------------------------------------------

    def agree_request(self, nb: int) -> dict:
        with self.lock:
            return {"neighbour": self.id, "stamp": self.stamp, "gateways": gateways_message(self.cam.gateways[nb])}

    def on_agree(self, nb: int, stamp: int, gateways: list[Gateway]) -> dict:
        """A neighbour's gateways (its agree request, or its answer to ours): agree the pair again."""
        if nb not in self.cam.gateways:
            raise InputError(f"camera {nb} is not a neighbour of camera {self.id}")
        self.agreed(nb, stamp, gateways)
        with self.lock:
            return {"stamp": self.stamp, "gateways": gateways_message(self.cam.gateways[nb])}

    def agreed(self, nb: int, stamp: int, gateways: list[Gateway]) -> bool:
        """The pair's transitions from our gateways and the neighbour's newest; attached again when
        they changed (P's edge goes with the last of them, comes with the first). True on a change."""
        with self.lock:
            if stamp < self.theirs.get(nb, -1):
                return False  # older than the list we agreed on already
            self.theirs[nb] = stamp
            new = transitions_between(self.id, self.cam.gateways[nb], nb, gateways, self.dep.layout.overlap(self.id, nb))
            if new == self.transitions.get(nb):
                return False
            self.transitions[nb] = new
            points = [TransitionPoint(t.key, nb2, t.point) for nb2 in sorted(self.transitions)
                      for t in self.transitions[nb2]]
            graph = attach_transition_points(self.cam.graph, points, self.dep.mapping)
            graph.neighbours = self.links()
            self.cam.graph = graph
            self.cam.version += 1
        log.info("camera %d agreed %d transition point(s) with camera %d again (version %d)",
                 self.id, len(new), nb, self.version)
        self.changed()
        self.publish()
        return True

    def agree_with(self, link: ZenohLink, nb: int) -> bool:
        reply = link.request(nb, "agree", self.agree_request(nb))
        return self.agreed(nb, reply["stamp"], gateways_from_message(reply["gateways"]))

    # --- frames ---------------------------------------------------------------------------------------

    def watch(self, frames: Iterator[Frame], link: ZenohLink) -> None:
        """Start the frame thread: frames are taken at their own times (the first frame, mapped
        at start, is time zero), each one as `step` says."""
        t = threading.Thread(target=self._watch, args=(frames, link), name=f"cam{self.id}-frames", daemon=True)
        self._threads.append(t)
        t.start()

    def _watch(self, frames: Iterator[Frame], link: ZenohLink) -> None:
        start = time.monotonic()
        try:
            for frame in stall_guard(frames, self.dep.live.stall_s):
                if self._stop.wait(max(0.0, start + frame.t - time.monotonic())):
                    return
                self.step(frame, link)
        except StalledSource as exc:
            log.warning("camera %d: %s", self.id, exc)
            return
        except InputError as exc:  # the source failed while reading (a file share gone, say)
            log.warning("camera %d: the frame source failed (%s); the map is kept", self.id, exc)
            return
        log.info("camera %d: the frames ended; the map is kept", self.id)

    def step(self, frame: Frame, link: ZenohLink) -> None:
        """One frame: detect, segment, repair; agree the borders it reached; publish what changed.
        A frame that cannot be used, or a blank one, changes nothing (a warning)."""
        taken, taken_ns = time.perf_counter(), time.time_ns()
        if frame.problem is not None:  # logged once a period per kind of problem (a broken source repeats it)
            kind = "frame of the wrong size" if " px, " in frame.problem else "bad frame"
            self.warn.warning(kind, f"camera {self.id}: {frame.problem}; the map is kept")
            return
        image = frame.views[self.id]
        with self.lock:
            before = list(self.cam.transient)
            seen = observe_frame(self.cam, image, frame.t, self.dep.live)
            if seen.blank:
                self.warn.warning("blank frame", f"camera {self.id}: frame {frame.index} is blank (covered or "
                                                 "blinded); no update, the map is kept")
                return
            hits = self._repair(seen.rect) if seen.rect is not None else None
        if hits is None and self.cam.transient == before and not before:
            return
        self.taken_ns = taken_ns  # transient obstacles still there are published again: their expiry moves on
        repaired = time.perf_counter()
        if hits is not None:
            for nb in hits:
                try:
                    self.agree_with(link, nb)
                except DiscmahnError as exc:  # it agrees with us when it comes back (its start-up)
                    log.warning("camera %d: could not agree again with camera %d (%s)", self.id, nb, exc)
            ms = (time.perf_counter() - taken) * 1000
            log.info("camera %d: frame %d changed %s: version %d, %d waypoint(s) added, %d removed, "
                     "frame to graph %.1f ms (detection %.1f, segmentation %.1f, repair %.1f, agreement %.1f)",
                     self.id, frame.index, seen.rect, self.version, *self.counts, ms, seen.detect_ms, seen.segment_ms,
                     (repaired - taken) * 1000 - seen.detect_ms - seen.segment_ms, (time.perf_counter() - repaired) * 1000)
        self.changed()
        self.publish()

    def _repair(self, rect: Rect) -> list[int] | None:
        """The graph repaired where the planning mask changed round `rect`; the neighbours whose
        border band it reached get our new gateways (returned); None when the mask did not change."""
        g = self.cam.graph
        safe = own_planning_mask(self.cam.view, g.free, rect, g.subview[:2], self.dep.mapping.clearance)
        changed = safe != g.free
        if not changed.any():
            return None
        self._repairs += 1
        seed = (camera_seed(self.dep.mapping.seed, self.id) + self._repairs) % 2**32
        result = repair_graph(g, safe, changed, self.dep.mapping, self.dep.live, self.backend, seed)
        self.cam.graph = result.graph
        self.cam.version += 1
        self.last_rect, self.counts = rect, (result.added, result.removed)
        hits = border_hits(self.dep.layout, self.id, self.dep.mapping, changed)
        if hits:
            self.cam.gateways = camera_gateways(self.cam.graph.free, self.dep.layout, self.id,
                                                border_width(self.dep.layout, self.id, self.dep.mapping))
            self.stamp = time.time_ns()
        return hits

    def close(self) -> None:
        self._stop.set()
        self.subscriber.undeclare()
        self.publisher.undeclare()
        for t in self._threads:
            t.join(timeout=2.0)
        if self.backend is not None:
            self.backend.close()
