"""One smart camera as its own process: maps its own view, agrees transitions with its neighbours
over Zenoh, then answers planning requests and plans for the robots that ask it.

It holds only its own subview, its waypoint graph and the parent graph P. Startup order: serve
`gateways` at once (neighbours need them to agree transition points), fetch each neighbour's,
train the GNG, then declare the liveliness token that tells everyone it is up. While planning it
checks every answer against what it knows (answers.py) and routes around a camera that fails.
"""
from __future__ import annotations

import argparse
import logging
import signal
import threading
import time

from discmahn.errors import InputError, MalformedRequest, NetworkError, PlanningError, UnreachableError
from discmahn.gateways import Gateway, camera_gateways, transitions_between
from discmahn.gng.backends import make_backend
from discmahn.hierarchy import ParentGraph
from discmahn.lineofsight import inflate_obstacles
from discmahn.mapping import border_width, build_camera_graph
from discmahn.network.answers import AnswerCheck
from discmahn.network.deploy import PLAIN_WARNING, Deployment, load_deployment
from discmahn.network.messages import REQUESTS
from discmahn.network.transport import PeerTracker, RpcServer, ZenohLink, alive_key
from discmahn.planning.camera import CameraAgent
from discmahn.planning.path import polyline_length
from discmahn.planning.planners import decentralised_planner

log = logging.getLogger("discmahn.camera")

SCHEMAS = {kind: REQUESTS[kind] for kind in CameraAgent.KINDS | {"gateways", "ping", "plan"}}


def gateways_message(gws: list[Gateway]) -> list[dict]:
    return [{"side": g.side, "rect": list(g.rect), "pixels": g.pixels} for g in gws]


def gateways_from_message(items: list[dict]) -> list[Gateway]:
    """Gateways a neighbour sent (their schema was checked on receipt, messages.GatewaysReply)."""
    return [Gateway(d["side"], tuple(d["rect"]), d["pixels"]) for d in items]


class NetworkCamera:
    """A camera on the network: its server, its view of who is alive, and its planner."""

    def __init__(self, dep: Deployment, cam_id: int) -> None:
        self.dep, self.id = dep, cam_id
        self.view = dep.own_view(cam_id)  # a view with no free space is a camera with an empty graph
        # the clearance is part of the map: gateways and graph on the view with obstacles grown by it
        # (a networked camera sees no neighbour's occupancy, so it grows its own view's only)
        self.safe = inflate_obstacles(self.view, dep.mapping.clearance)
        self.gateways = camera_gateways(self.safe, dep.layout, cam_id, border_width(dep.layout, cam_id, dep.mapping))
        self.parent = dep.parent()
        self.agent: CameraAgent | None = None
        self.check: AnswerCheck | None = None
        self.session = dep.open_session(cam_id)
        self.peers = PeerTracker(self.session, dep.site, cam_id, dep.timeout_s)
        self.server = RpcServer(self.session, dep.site, cam_id, self.handle, SCHEMAS, nested_kinds={"plan"})
        self.token = None

    # --- startup ---------------------------------------------------------------------------

    def start(self) -> None:
        """Agree transitions with every neighbour, map the view, then announce we are alive."""
        transitions = []
        deadline = time.monotonic() + self.dep.startup_timeout_s
        link = ZenohLink(self.session, self.dep.site, self.id, timeout=self.dep.timeout_s)
        for nb in self.dep.layout.camera(self.id).neighbours:
            theirs = self._fetch_gateways(link, nb, deadline)
            transitions += transitions_between(self.id, self.gateways[nb], nb, theirs,
                                               self.dep.layout.overlap(self.id, nb))
        graph, stats = build_camera_graph(self.id, self.view, self.dep.layout, transitions, self.dep.mapping,
                                          make_backend("cpu"), safe_local=self.safe)
        self.agent = CameraAgent.from_camera(graph, self.parent)
        self.check = AnswerCheck(self.parent, self.id, self.view, transitions)
        log.info("camera %d mapped: %s", self.id, stats)
        self.token = self.session.liveliness().declare_token(alive_key(self.dep.site, self.id))

    def _fetch_gateways(self, link: ZenohLink, nb: int, deadline: float) -> list[Gateway]:
        while True:
            try:
                return gateways_from_message(link.request(nb, "gateways", {"neighbour": self.id})["gateways"])
            except (NetworkError, MalformedRequest) as exc:
                if isinstance(exc, MalformedRequest) or time.monotonic() > deadline:
                    raise NetworkError(f"camera {self.id} could not agree transitions with camera {nb}: {exc}")
                time.sleep(0.1)

    # --- serving ---------------------------------------------------------------------------

    def handle(self, kind: str, payload: dict) -> dict:
        if kind == "ping":  # what it sees, never who it is on this machine (no process id)
            return {"id": self.id, "ready": self.agent is not None, "sees": sorted(self.peers.alive() | {self.id})}
        if kind == "gateways":
            nb = payload["neighbour"]
            if nb not in self.gateways:
                raise InputError(f"camera {nb} is not a neighbour of camera {self.id}")
            return {"gateways": gateways_message(self.gateways[nb])}
        if self.agent is None:
            raise NetworkError(f"camera {self.id} is still mapping")
        if kind == "plan":
            return self.plan(payload)
        return self.agent.handle(kind, payload)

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
                    "requests": path.requests, "bytes": path.bytes, "planner": name, "asked": self.id}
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
        if self.token is not None:
            self.token.undeclare()
        self.server.close()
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
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s cam{args.id} %(levelname)s %(message)s")
    dep = load_deployment(args.layout)
    dep.layout.camera(args.id)
    if dep.security is None:
        log.warning(PLAIN_WARNING)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    cam = NetworkCamera(dep, args.id)
    try:
        cam.start()
        log.info("camera %d up", args.id)
        stop.wait()
    finally:
        cam.close()
    return 0
