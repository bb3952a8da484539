"""One smart camera as its own process: maps its own view, agrees transitions with its neighbours
over Zenoh, then answers planning requests and plans for the robots that ask it.

It holds only its own subview, its waypoint graph and the parent graph P. Startup order: serve
`gateways` and `agree` at once (neighbours need them to agree transition points), agree with each
neighbour (which agrees again with us if it is up already, as after our restart), train the GNG,
declare the liveliness token that tells everyone it is up, then catch up with the other cameras'
map states. While planning it checks every answer against what it knows (answers.py) and routes
around a camera that fails. Its map stays current (living.py): with `--frames` it watches its view
frame by frame, and it follows its peers' published map updates either way.
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import signal
import threading
import time
from pathlib import Path

from discmahn.errors import InputError, MalformedRequest, NetworkError, PlanningError, UnreachableError
from discmahn.gateways import camera_gateways, transitions_between
from discmahn.gng.backends import make_backend
from discmahn.hierarchy import ParentGraph
from discmahn.lineofsight import inflate_obstacles
from discmahn.mapping import border_width, build_camera_graph
from discmahn.network.answers import AnswerCheck
from discmahn.network.deploy import PLAIN_WARNING, Deployment, load_deployment
from discmahn.network.living import LivingMap, blocked, first_frame, gateways_from_message, gateways_message
from discmahn.network.messages import REQUESTS
from discmahn.network.transport import PeerTracker, RpcServer, ZenohLink, alive_key
from discmahn.planning.camera import CameraAgent
from discmahn.planning.path import polyline_length
from discmahn.planning.planners import decentralised_planner

log = logging.getLogger("discmahn.camera")

SCHEMAS = {kind: REQUESTS[kind] for kind in CameraAgent.KINDS | {"gateways", "ping", "plan", "agree", "map_state"}}
# Services composed into every camera by a command outside network/ (robots.net adds its traffic):
# each is made with the camera once it has mapped (it may `serve` more kinds) and closed with it.
EXTENSIONS: list = []


class NetworkCamera:
    """A camera on the network: its server, its view of who is alive, and its planner."""

    def __init__(self, dep: Deployment, cam_id: int, first: tuple | None = None) -> None:
        """`first`: what living.first_frame read of the camera's frame source, when it watches one."""
        self.dep, self.id = dep, cam_id
        self.frames = self.image = self.model = None
        if first is not None:  # its first frame is its map
            self.frames, self.image, self.model, self.view = first
        else:
            self.view = dep.own_view(cam_id)  # a view with no free space is a camera with an empty graph
        # the clearance is part of the map: gateways and graph on the view with obstacles grown by it
        # (a networked camera sees no neighbour's occupancy, so it grows its own view's only)
        self.safe = inflate_obstacles(self.view, dep.mapping.clearance)
        self.gateways = camera_gateways(self.safe, dep.layout, cam_id, border_width(dep.layout, cam_id, dep.mapping))
        self.parent = dep.parent()
        self.stamp = time.time_ns()  # when self.gateways were computed (an agree request carries it)
        self.agent: CameraAgent | None = None
        self.check: AnswerCheck | None = None
        self.map: LivingMap | None = None
        self._agent_key: tuple | None = None
        self._epoch = 0  # counts the map's changes: the agent is rebuilt when it moved
        self._agent_lock = threading.Lock()
        self.session = dep.open_session(cam_id)
        self.peers = PeerTracker(self.session, dep.site, cam_id, dep.timeout_s)
        self.server = RpcServer(self.session, dep.site, cam_id, self.handle, SCHEMAS, nested_kinds={"plan"})
        self.token = None
        self.extra: dict = {}  # request kind -> handler, of the composed services
        self.extensions: list = []

    # --- startup ---------------------------------------------------------------------------

    def start(self) -> None:
        """Agree transitions with every neighbour, map the view, then announce we are alive."""
        transitions = []
        deadline = time.monotonic() + self.dep.startup_timeout_s
        link = ZenohLink(self.session, self.dep.site, self.id, timeout=self.dep.timeout_s)
        pairs, stamps = {}, {}
        for nb in self.dep.layout.camera(self.id).neighbours:
            stamps[nb], theirs = self._fetch_gateways(link, nb, deadline)
            pairs[nb] = transitions_between(self.id, self.gateways[nb], nb, theirs, self.dep.layout.overlap(self.id, nb))
            transitions += pairs[nb]
        graph, stats = build_camera_graph(self.id, self.view, self.dep.layout, transitions, self.dep.mapping,
                                          make_backend("cpu"), safe_local=self.safe)
        living = LivingMap(self.dep, self.id, self.session, graph, self.view, pairs, self.gateways,
                           self._map_changed, self.image, self.model)
        living.stamp, living.theirs = self.stamp, stamps  # what we agreed on (requests see it from now on)
        graph.neighbours = living.links()  # P's edges: the pairs that share a transition point
        self.map = living
        self.refresh()
        log.info("camera %d mapped: %s", self.id, stats)
        self.extensions = [make(self) for make in EXTENSIONS]
        self.token = self.session.liveliness().declare_token(alive_key(self.dep.site, self.id))
        self.peers.wait_for(lambda alive: len(alive) > 1, min(1.0, self.dep.timeout_s))
        newer = self.map.catch_up(ZenohLink(self.session, self.dep.site, self.id, timeout=self.dep.timeout_s,
                                            peers=self.peers), self.peers.alive())
        if newer:
            log.info("camera %d caught up with %d map update(s) of its peers", self.id, newer)
        self.map.publish()
        if self.frames is not None:
            self.map.watch(self.frames, ZenohLink(self.session, self.dep.site, self.id, timeout=self.dep.timeout_s,
                                                  peers=self.peers))

    def serve(self, kinds: dict, handler) -> None:
        """Answer more request kinds (a composed service's), checked against their schemas like the rest."""
        self.extra.update(dict.fromkeys(kinds, handler))
        self.server.schemas.update(kinds)

    def _fetch_gateways(self, link: ZenohLink, nb: int, deadline: float) -> tuple[int, list]:
        """A neighbour's gateways toward us (and their stamp), sending it ours: an `agree` request,
        so a neighbour that is up already agrees the pair again too."""
        request = {"neighbour": self.id, "stamp": self.stamp, "gateways": gateways_message(self.gateways[nb])}
        while True:
            try:
                reply = link.request(nb, "agree", request)
                return reply["stamp"], gateways_from_message(reply["gateways"])
            except (NetworkError, MalformedRequest) as exc:
                if isinstance(exc, MalformedRequest) or time.monotonic() > deadline:
                    raise NetworkError(f"camera {self.id} could not agree transitions with camera {nb}: {exc}")
                time.sleep(0.1)

    # --- serving ---------------------------------------------------------------------------

    def handle(self, kind: str, payload: dict) -> dict:
        if kind == "ping":  # what it sees, never who it is on this machine (no process id)
            return {"id": self.id, "ready": self.agent is not None, "sees": sorted(self.peers.alive() | {self.id})}
        if kind in ("gateways", "agree"):
            nb = payload["neighbour"]
            if nb not in self.gateways:
                raise InputError(f"camera {nb} is not a neighbour of camera {self.id}")
            if self.map is not None:
                if kind == "gateways":
                    return {"gateways": self.map.agree_request(nb)["gateways"]}
                return self.map.on_agree(nb, payload["stamp"], gateways_from_message(payload["gateways"]))
            # still mapping: our start-up agrees with it from the gateways it answers us
            return {"stamp": self.stamp, "gateways": gateways_message(self.gateways[nb])} if kind == "agree" else \
                {"gateways": gateways_message(self.gateways[nb])}
        if kind in self.extra:
            return self.extra[kind](kind, payload)
        if self.map is None:
            raise NetworkError(f"camera {self.id} is still mapping")
        if kind == "map_state":
            return self.map.state()
        agent = self.refresh()
        if kind == "plan":
            return self.plan(payload)
        return agent.handle(kind, payload)

    # --- the living map ----------------------------------------------------------------------

    def _map_changed(self) -> None:
        self._epoch += 1  # one int store: atomic; the next request rebuilds the agent

    def refresh(self) -> CameraAgent:
        """The planning agent on the current map: our graph with the transient obstacles in our
        view blocked while they last, P as the peers' links say, and the answer checks on our
        current occupancy and transition points; rebuilt only when one of those moved."""
        rects = self.map.blocked_now()
        key = (self._epoch, tuple(rects))
        with self._agent_lock:
            if key != self._agent_key:
                graph = self.map.graph
                self.parent = self.map.parent()
                self.agent = CameraAgent.from_camera(blocked(graph, rects, self.dep.mapping.clearance) if rects
                                                     else graph, self.parent)
                self.check = AnswerCheck(self.parent, self.id, self.map.cam.view, self.map.all_transitions())
                self._agent_key = key
            return self.agent

    def plan(self, payload: dict) -> dict:
        """Plan for a robot: the whole path across cameras, asking peers that are alive.

        A camera that fails mid-query (dead, hung past the timeout, or answering what the checks
        reject) is suspected at once by the link, so the search is redone without it, once."""
        name = payload["planner"]
        planner = decentralised_planner(name)  # an unknown name is an InputError reply
        start, goal = tuple(payload["start"]), tuple(payload["goal"])
        avoid = set(payload.get("avoid", [])) - {self.id}
        for attempt in range(2):
            parent = self._alive_parent(start, goal, avoid)
            network = _OwnLink(self)
            try:
                path = planner(network, parent, start, goal)
            except UnreachableError:
                if attempt == 1:
                    raise
                continue
            return {"path": path.points.tolist(), "transition": path.transition.tolist(),
                    "length": polyline_length(path.points), "cost": path.cost, "cameras": path.cameras,
                    "requests": path.requests, "bytes": path.bytes, "planner": name, "asked": self.id,
                    "versions": self.map.versions(path.cameras)}
        raise AssertionError("unreachable")

    def _alive_parent(self, start: tuple[float, float], goal: tuple[float, float], avoid: set[int]) -> ParentGraph:
        """P without the cameras that are down, or that the asking robot found unreachable (it
        waited out the timeout on one already: waiting again here would double it; a robot that
        lies about this only spoils its own query); a start or goal only they see has no path."""
        alive = (self.peers.alive() - avoid) | {self.id}
        dead = set(self.parent.subviews) - alive
        for what, xy in (("start", start), ("goal", goal)):
            seeing = self.parent.cameras_seeing(*xy)
            if seeing and not set(seeing) & alive:
                raise PlanningError(f"no path: camera {seeing[0]} is unreachable (it sees the {what})")
        return self.parent.restricted(alive) if dead else self.parent

    def close(self) -> None:
        for ext in self.extensions:
            ext.close()
        if self.token is not None:
            self.token.undeclare()
        self.server.close()
        if self.map is not None:
            self.map.close()
        self.peers.close()
        self.session.close()


class _OwnLink:
    """The Network protocol for planners running in this camera: every link asks from here."""

    def __init__(self, cam: NetworkCamera) -> None:
        self.cam = cam

    def link(self, asker: int) -> ZenohLink:
        return ZenohLink(self.cam.session, self.cam.dep.site, self.cam.id, local=self.cam.agent.handle,
                         timeout=self.cam.dep.timeout_s, peers=self.cam.peers, check=self.cam.check)


# ---- the `camera` command ------------------------------------------------------------------

def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("camera", help="run one camera of a layout as a Zenoh peer")
    p.add_argument("--id", type=int, required=True)
    p.add_argument("--layout", required=True)
    p.add_argument("--frames", type=Path, help="watch this folder of images or video (the camera's own view, "
                                               "or the whole hall), mapping its first frame (default: the "
                                               "camera's `frames` in the layout, else its source, once)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s cam{args.id} %(levelname)s %(message)s")
    dep = load_deployment(args.layout)
    dep.layout.camera(args.id)
    if args.frames is not None:
        dep = dataclasses.replace(dep, frames={**(dep.frames or {}), args.id: args.frames})
    # a frame source that cannot be used is the one-line error, before anything else is said or opened
    first = first_frame(dep, args.id) if args.id in (dep.frames or {}) else None
    if dep.security is None:
        log.warning(PLAIN_WARNING)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    cam = NetworkCamera(dep, args.id, first)
    try:
        cam.start()
        log.info("camera %d up", args.id)
        stop.wait()
    finally:
        cam.close()
    return 0
