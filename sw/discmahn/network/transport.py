"""Eclipse Zenoh between cameras: sessions, a request server, the client link, liveliness.

Key space per deployment (`site`): `discmahn/<site>/cam/<id>/from/<asker>` carries requests to
camera `id` from camera `asker` (or `robot`), so access control can prove who asks (security.py);
`discmahn/<site>/alive/<id>` is a camera's liveliness token, `discmahn/<site>/cam/<id>/map` carries
its map updates. Sessions are peers with explicit
endpoints and multicast scouting off. Queries are served from our own threads (blocking in a Zenoh
callback can deadlock), from bounded queues, and every request has a timeout.
"""
from __future__ import annotations

import json
import logging
import math
import queue
import threading
import time
from typing import Callable
from urllib.parse import urlparse

import zenoh

from discmahn.config import NetworkOptions
from discmahn.errors import (
    BusyError, DiscmahnError, InputError, InternalError, MalformedRequest, NetworkError, UnreachableError,
)
from discmahn.network.messages import (
    ACK, MAX_MESSAGE_BYTES, ROBOT, ROBOT_KINDS, MalformedMessage, decode_reply, decode_request, encode_error, encode_reply,
    encode_request,
)
from discmahn.planning.links import LinkStats, call_handler, decode, encode, error_reply, raise_if_error

log = logging.getLogger("discmahn.network")
Handler = Callable[[str, dict], dict]
DEFAULT_TIMEOUT_S = NetworkOptions.timeout_ms / 1000.0  # the layout's default, config.NetworkOptions
# Reconnect to a lost peer within a second (Zenoh's default backs off to 4 s): a restarted camera
# listens but does not dial sessions that only connect, such as robots and `network status`.
CONNECT_RETRY = {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2}
# A handshake with a peer that accepted the TCP connection but does not answer (a stopped camera)
# gives up after this instead of Zenoh's 10 s, which every `robot` and `network status` paid.
OPEN_TIMEOUT_MS = 1000
LEASE_MS = 3000  # a silent link is closed after this (Zenoh: 10 s); keep-alives go 4 times per lease
QUEUE_LIMIT = 64  # queued requests per pool; past it the camera answers "busy" at once
PATIENCE = 10  # an acknowledged request may take this many request timeouts (queueing under load)
WARN_EVERY_S = 10.0  # a repeated warning is logged once per period, with the count it stood for
ENDPOINT_SCHEMES = ("tcp", "tls")


def rpc_key(site: str, cam_id: int, asker: int | str = "*") -> str:
    """The key of requests to `cam_id` from `asker` (a camera id, ROBOT, or `*` for all of them)."""
    who = "robot" if asker == ROBOT else asker
    return f"discmahn/{site}/cam/{cam_id}/from/{who}"


def alive_key(site: str, cam_id: int | str = "*") -> str:
    return f"discmahn/{site}/alive/{cam_id}"


def map_key(site: str, cam_id: int | str = "*") -> str:
    """Where camera `cam_id` publishes its map updates (network/living.py)."""
    return f"discmahn/{site}/cam/{cam_id}/map"


def check_endpoint(endpoint: str, allow_remote: bool = False) -> str:
    """Refuse anything but tcp|tls/127.0.0.1:PORT unless the deployment allows remote endpoints."""
    if not isinstance(endpoint, str) or endpoint.split("/", 1)[0] not in ENDPOINT_SCHEMES or "/" not in endpoint:
        raise InputError(f"endpoint {endpoint!r} is not tcp/HOST:PORT or tls/HOST:PORT")
    try:
        parsed = urlparse("tcp://" + endpoint.split("/", 1)[1])
        port = parsed.port
    except ValueError:  # urlparse refuses ports past 65535
        port = None
    if port is None or not 0 < port < 65536:
        raise InputError(f"endpoint {endpoint!r} needs a port from 1 to 65535")
    if not allow_remote and parsed.hostname != "127.0.0.1":
        raise InputError(f"endpoint {endpoint!r} is not on loopback (set allow_remote in the layout to deploy)")
    return endpoint


def zenoh_config(listen: list[str], connect: list[str], allow_remote: bool = False,
                 tls: dict | None = None, acl: dict | None = None) -> zenoh.Config:
    """A peer session on exactly these endpoints, with multicast scouting off; with `tls` (the
    `transport/link/tls` section) and `acl` (`access_control`), a session of a secured site."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("listen/endpoints", json.dumps([check_endpoint(e, allow_remote) for e in listen]))
    cfg.insert_json5("connect/endpoints", json.dumps([check_endpoint(e, allow_remote) for e in connect]))
    cfg.insert_json5("connect/retry", json.dumps(CONNECT_RETRY))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("transport/unicast/open_timeout", json.dumps(OPEN_TIMEOUT_MS))
    cfg.insert_json5("transport/link/tx/lease", json.dumps(LEASE_MS))
    if tls is not None:
        cfg.insert_json5("transport/link/tls", json.dumps(tls))
    if acl is not None:
        cfg.insert_json5("access_control", json.dumps(acl))
    return cfg


def open_session(listen: list[str], connect: list[str], allow_remote: bool = False,
                 tls: dict | None = None, acl: dict | None = None) -> zenoh.Session:
    try:
        return zenoh.open(zenoh_config(listen, connect, allow_remote, tls, acl))
    except zenoh.ZError as exc:
        raise NetworkError(f"cannot open a Zenoh session on {listen or connect}: {exc}") from None


class RateLimitedLog:
    """Warnings that a peer can provoke at will (malformed requests, a full queue) are logged
    once per period and reason, then summed, so a flood cannot grow the camera's log."""

    def __init__(self, logger: logging.Logger, period_s: float = WARN_EVERY_S) -> None:
        self.logger, self.period = logger, period_s
        self._last: dict[str, float] = {}
        self._held: dict[str, int] = {}
        self._lock = threading.Lock()

    def warning(self, reason: str, detail: str, exc_info: bool = False) -> None:
        now = time.monotonic()
        with self._lock:
            if now - self._last.get(reason, -self.period) < self.period:
                self._held[reason] = self._held.get(reason, 0) + 1
                return
            self._last[reason] = now
            held = self._held.pop(reason, 0)
        more = f" ({held} more since the last one)" if held else ""
        self.logger.warning("%s: %s%s", reason, detail, more, exc_info=exc_info)


_FAILURES = RateLimitedLog(log)  # a hung peer fails every request sent to it


class _Work:
    """One accepted request: when it arrived and how long its asker waits for it."""

    __slots__ = ("query", "kind", "payload", "expires")

    def __init__(self, query: zenoh.Query, kind: str, payload: dict, ttl_ms: int) -> None:
        self.query, self.kind, self.payload = query, kind, payload
        self.expires = time.monotonic() + ttl_ms / 1000.0


class _Pool:
    """Worker threads on a bounded queue: `offer` refuses work at once when the queue is full."""

    def __init__(self, name: str, workers: int, run: Callable[[_Work], None]) -> None:
        self.queue: queue.Queue[_Work | None] = queue.Queue(maxsize=QUEUE_LIMIT)
        self._run = run
        self._threads = [threading.Thread(target=self._loop, name=f"{name}-{k}", daemon=True) for k in range(workers)]
        for t in self._threads:
            t.start()

    def offer(self, work: _Work) -> bool:
        try:
            self.queue.put_nowait(work)
            return True
        except queue.Full:
            return False

    def _loop(self) -> None:
        while (work := self.queue.get()) is not None:
            self._run(work)

    def close(self) -> None:
        while True:  # drop what waits, then stop every worker
            try:
                work = self.queue.get_nowait()
            except queue.Empty:
                break
            if work is not None:
                work.query.drop()
        for _ in self._threads:
            self.queue.put(None)
        for t in self._threads:
            t.join(timeout=5.0)


class RpcServer:
    """Answers requests for one camera: a receiver thread hands queries to bounded worker pools.

    Requests that themselves ask other cameras (`nested_kinds`, such as a robot's plan) get a pool
    of their own, so they can never occupy every worker that the other cameras' requests need:
    two cameras planning at once cannot deadlock waiting for each other. A full queue answers
    "busy" at once; a request whose asker has stopped waiting (its `ttl_ms` passed while queued) is
    dropped unanswered. The asker named in the key must be the `from` of the request, and robots
    may ask only ROBOT_KINDS.
    """

    def __init__(self, session: zenoh.Session, site: str, cam_id: int, handler: Handler,
                 schemas: dict[str, type], nested_kinds: set[str] = frozenset(), workers: int = 4) -> None:
        self.handler, self.schemas, self.nested = handler, dict(schemas), frozenset(nested_kinds)
        self.warn = RateLimitedLog(log)
        self.served = self.rejected = self.busy = self.expired = 0
        self.queryable = session.declare_queryable(rpc_key(site, cam_id))
        self.pool = _Pool(f"cam{cam_id}-rpc", workers, self._answer)
        self.nested_pool = _Pool(f"cam{cam_id}-plan", workers, self._answer)
        self._thread = threading.Thread(target=self._receive, name=f"cam{cam_id}-recv", daemon=True)
        self._thread.start()

    def _receive(self) -> None:
        try:
            for query in self.queryable:
                self._take(query)
        except zenoh.ZError:
            pass  # the queryable was undeclared: we are closing

    def _take(self, query: zenoh.Query) -> None:
        """Validate a request here (cheap), acknowledge it, then queue it on its kind's pool."""
        try:
            work = self._accept(query)
        except MalformedRequest as exc:
            self._reject(query, exc)
            return
        try:
            query.reply(query.key_expr, ACK)  # read and valid: the asker now knows we are not hung
        except zenoh.ZError:
            query.drop()  # the asker has gone already
            return
        pool = self.nested_pool if work.kind in self.nested else self.pool
        if not pool.offer(work):
            self.busy += 1
            self.warn.warning("busy", f"queue of {QUEUE_LIMIT} full, refused a {work.kind} request")
            self._send(query, encode_error(BusyError.kind, f"camera is busy: {QUEUE_LIMIT} requests queued"))

    def _accept(self, query: zenoh.Query) -> _Work:
        data = query.payload.to_bytes() if query.payload is not None else b""
        kind, sender, ttl_ms, payload = decode_request(data, self.schemas)
        asker = str(query.key_expr).rsplit("/", 1)[-1]
        if asker != ("robot" if sender == ROBOT else str(sender)):
            raise MalformedMessage(f"request says it is from {sender} but came on the key of {asker}")
        if sender == ROBOT and kind not in ROBOT_KINDS:
            raise MalformedMessage(f"a robot may not ask {kind!r}")
        return _Work(query, kind, payload, ttl_ms)

    def _answer(self, work: _Work) -> None:
        if time.monotonic() > work.expires:
            self.expired += 1
            work.query.drop()  # its asker has gone: do not spend the camera on it
            return
        self.served += 1
        self._send(work.query, encode_reply(self._call(work.kind, work.payload)))

    def _reject(self, query: zenoh.Query, exc: MalformedRequest) -> None:
        self.rejected += 1
        self.warn.warning("rejected a malformed request", str(exc)[:200])
        self._send(query, encode_error(MalformedRequest.kind, f"malformed request: {exc}"))

    def _send(self, query: zenoh.Query, data: bytes) -> None:
        try:
            query.reply(query.key_expr, data)
        except zenoh.ZError:
            pass  # the asker went away meanwhile
        finally:
            query.drop()  # finalises the query now, so the asker does not wait for its timeout

    def _call(self, kind: str, payload: dict) -> dict:
        """The handler's reply, or its failure by kind. The payload was checked against its schema
        already, so anything but a DiscmahnError is this camera's bug: an internal error."""
        try:
            return call_handler(self.handler, kind, payload)
        except Exception as exc:  # keep serving whatever one request did
            self.warn.warning("handler failed", f"on a {kind} request: {exc!r}", exc_info=True)
            return error_reply(InternalError(f"camera failed on {kind}: {type(exc).__name__}"))

    def close(self) -> None:
        self.queryable.undeclare()
        for pool in (self.nested_pool, self.pool):
            pool.close()


ReplyCheck = Callable[[int, str, dict], None]


class ZenohLink:
    """A camera's way to ask its peers, with the same protocol and counters as the in-process link.

    Requests to the asking camera itself go straight to its own handler (no message). Every camera
    acknowledges a request as soon as it has read it, from its receiver thread: one that does not
    within `timeout` is hung or gone, and is suspected at once (`peers.suspect`), so the next search
    routes around it instead of waiting again; one that does is only busy, and its answer is awaited
    up to `patience` (default PATIENCE x timeout). `check(camera, kind, reply)` may reject an answer
    that contradicts what the asker knows, which counts as that camera failing too."""

    def __init__(self, session: zenoh.Session, site: str, asker: int, local: Handler | None = None,
                 timeout: float = DEFAULT_TIMEOUT_S, peers: "PeerTracker | None" = None,
                 check: ReplyCheck | None = None, patience: float | None = None) -> None:
        self.session, self.site, self.asker = session, site, asker
        self.local, self.timeout, self.peers, self.check = local, timeout, peers, check
        self.patience = PATIENCE * timeout if patience is None else max(patience, timeout)
        self.stats = LinkStats()

    def request(self, camera_id: int, kind: str, payload: dict) -> dict:
        if camera_id == self.asker and self.local is not None:
            self.stats.local_calls += 1
            return raise_if_error(decode(encode(call_handler(self.local, kind, payload))))
        if self.peers is not None and not self.peers.is_alive(camera_id):
            raise UnreachableError(f"camera {camera_id} is unreachable")
        message = encode_request(kind, self.asker, payload, self.patience)
        if len(message) > MAX_MESSAGE_BYTES:  # the receiver would refuse it: do not send it
            raise MalformedRequest(f"a {kind} request of {len(message)} bytes exceeds the "
                                   f"{MAX_MESSAGE_BYTES}-byte limit")
        answer = self._get(camera_id, message)
        self.stats.requests += 1
        self.stats.bytes += len(message) + len(answer)
        try:
            reply = raise_if_error(decode_reply(answer, kind))
            if self.check is not None:
                self.check(camera_id, kind, reply)
        except (MalformedMessage, InternalError) as exc:
            self._fail(camera_id, f"camera {camera_id} failed on {kind}: {exc}")
        return reply

    def _get(self, camera_id: int, message: bytes) -> bytes:
        """The answer; UnreachableError (and the camera suspected) when within the timeout it
        neither acknowledged this request nor showed any sign of life (a reply to another request
        of this process since this one was sent: then it is behind, not hung), or when it did not
        answer within the patience."""
        box: queue.Queue = queue.Queue()
        start = time.monotonic()
        self.session.get(rpc_key(self.site, camera_id, self.asker), zenoh.handlers.Callback(box.put, lambda: box.put(None)),
                         payload=message, timeout=self.patience, consolidation=zenoh.ConsolidationMode.NONE)
        deadline, acked = start + self.timeout, False
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                if not acked and self.peers is not None and self.peers.heard_since(camera_id, start):
                    acked, deadline = True, start + self.patience
                    continue
                break
            try:
                reply = box.get(timeout=left)
            except queue.Empty:
                continue
            if reply is None:  # the query is over: nobody (else) answers
                break
            if reply.ok is None:
                continue
            if self.peers is not None:
                self.peers.heard(camera_id)
            data = reply.ok.payload.to_bytes()
            if data != ACK:
                return data
            acked, deadline = True, start + self.patience
        if acked:
            self._fail(camera_id, f"camera {camera_id} took the request but did not answer within "
                                  f"{self.patience * 1000:.0f} ms")
        self._fail(camera_id, f"camera {camera_id} is unreachable: no answer within {self.timeout * 1000:.0f} ms")

    def _fail(self, camera_id: int, why: str) -> None:
        if self.peers is not None:
            self.peers.suspect(camera_id)
        _FAILURES.warning("a peer failed", why)
        raise UnreachableError(why)


class PeerTracker:
    """Which cameras are up: their liveliness tokens (a killed camera's token vanishes), less the
    ones suspected of hanging or lying until they answer again. With `asker` (who this session is),
    a Prober pings the suspects, and every camera once alive whose token is gone, and takes back
    each one that answers: a token can be lost for good when a hung camera's old link closes after
    its new one opened, and a camera that answers is up whatever its token says."""

    def __init__(self, session: zenoh.Session, site: str, asker: int | None = None,
                 timeout: float = DEFAULT_TIMEOUT_S) -> None:
        self._alive: set[int] = set()
        self._known: set[int] = set()  # every camera ever alive
        self._suspects: set[int] = set()
        self._heard: dict[int, float] = {}  # when each camera last replied to this process
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self.subscriber = session.liveliness().declare_subscriber(alive_key(site), history=True)
        self._thread = threading.Thread(target=self._watch, name="liveliness", daemon=True)
        self._thread.start()
        self._prober = None if asker is None else Prober(session, site, asker, timeout, self)

    def _watch(self) -> None:
        try:
            for sample in self.subscriber:
                cam = cam_of_key(str(sample.key_expr))
                if cam is None:
                    continue
                with self._changed:
                    if sample.kind == zenoh.SampleKind.PUT:
                        self._alive.add(cam)
                        self._known.add(cam)
                    else:
                        self._alive.discard(cam)
                        self._suspects.discard(cam)  # a restarted camera starts unsuspected
                    self._changed.notify_all()
                log.info("camera %d %s", cam, "alive" if sample.kind == zenoh.SampleKind.PUT else "gone")
        except zenoh.ZError:
            pass

    def is_alive(self, cam_id: int) -> bool:
        with self._lock:
            return cam_id in self._alive and cam_id not in self._suspects

    def alive(self) -> set[int]:
        with self._lock:
            return self._alive - self._suspects

    def suspect(self, cam_id: int) -> None:
        with self._changed:
            fresh = cam_id not in self._suspects
            self._suspects.add(cam_id)
            self._changed.notify_all()
        if fresh:
            log.info("camera %d suspected", cam_id)

    def clear(self, cam_id: int) -> None:
        """`cam_id` answered: usable again."""
        with self._changed:
            was = cam_id in self._suspects or cam_id not in self._alive
            self._suspects.discard(cam_id)
            self._alive.add(cam_id)
            self._changed.notify_all()
        if was:
            log.info("camera %d answers again", cam_id)

    def heard(self, cam_id: int) -> None:
        self._heard[cam_id] = time.monotonic()  # one float per camera: a plain dict store is atomic

    def heard_since(self, cam_id: int, t: float) -> bool:
        return self._heard.get(cam_id, -math.inf) > t

    def suspects(self) -> set[int]:
        with self._lock:
            return self._suspects & self._alive

    def unusable(self) -> set[int]:
        """Cameras once alive that planning leaves out now: suspected, or their token gone."""
        with self._lock:
            return self._suspects | (self._known - self._alive)

    def wait_for(self, predicate: Callable[[set[int]], bool], timeout: float) -> bool:
        """Block until predicate(alive set) holds or the timeout passes."""
        deadline = time.monotonic() + timeout
        with self._changed:
            while not predicate(self._alive - self._suspects):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._changed.wait(left)
            return True

    def close(self) -> None:
        if self._prober is not None:
            self._prober.close()
        self.subscriber.undeclare()


class Prober:
    """Pings unusable cameras in the background and clears each one that answers again, so a
    camera that was stopped and resumed is used again without anyone waiting on it meanwhile (a
    camera that is gone has no queryable: its ping fails at once)."""

    PERIOD_S = 0.25

    def __init__(self, session: zenoh.Session, site: str, asker: int, timeout: float, peers: PeerTracker) -> None:
        self.link = ZenohLink(session, site, asker, timeout=timeout)  # no tracker: it asks suspects too
        self.peers = peers
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="prober", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(self.PERIOD_S):
            for cam in sorted(self.peers.unusable()):
                try:
                    self.link.request(cam, "ping", {})
                except DiscmahnError:
                    continue
                self.peers.clear(cam)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


def cam_of_key(key: str) -> int | None:
    """The camera id a liveliness key ends with, or None for a key that does not."""
    try:
        return int(key.rsplit("/", 1)[1])
    except (IndexError, ValueError):
        return None
