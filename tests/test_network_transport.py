"""Zenoh transport on loopback: requests, error kinds, timeouts, suspicion, bounded queues, schemas."""
from __future__ import annotations

import json
import logging
import socket
import time

import msgspec
import pytest
import zenoh

from discmahn.errors import (
    BusyError, InputError, InternalError, MalformedRequest, ObstacleError, PlanningError, UnreachableError,
)
from discmahn.network.messages import (
    ACK, MAX_MESSAGE_BYTES, REQUESTS, MalformedMessage, decode_reply, decode_request, encode_reply, encode_request,
)
from discmahn.network.transport import (
    QUEUE_LIMIT, PeerTracker, Prober, RpcServer, ZenohLink, alive_key, check_endpoint, open_session, rpc_key,
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Add(msgspec.Struct, forbid_unknown_fields=True):
    x: int
    s: float = 0.0


def _handler(kind: str, payload: dict) -> dict:
    if kind == "ping":
        return {"id": 0, "ready": True, "sees": [0]}
    if kind == "fail":
        raise PlanningError("no path: nothing here")
    if kind == "blocked":
        raise ObstacleError("start (1, 1) is on an obstacle")
    if kind == "bug":
        return {"sum": payload["not there"]}  # a KeyError inside a handler is the camera's bug
    if kind == "slow":
        time.sleep(payload["s"])
    return {"sum": payload["x"] + 1}


SCHEMAS = {**{k: Add for k in ("add", "fail", "blocked", "bug", "slow")}, "ping": REQUESTS["ping"]}


@pytest.fixture
def pair():
    a_ep, b_ep = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    a = open_session([a_ep], [])
    b = open_session([b_ep], [a_ep])
    server = RpcServer(a, "t", 0, _handler, SCHEMAS, workers=1)
    token = a.liveliness().declare_token(alive_key("t", 0))
    peers = PeerTracker(b, "t")
    assert peers.wait_for(lambda alive: 0 in alive, 5.0)
    yield a, b, server, token, peers
    peers.close()
    server.close()
    a.close()
    b.close()


def test_request_reply_and_error_kinds(pair):
    _, b, server, _, peers = pair
    link = ZenohLink(b, "t", 1, peers=peers)
    assert link.request(0, "add", {"x": 41}) == {"sum": 42}
    assert link.stats.requests == 1 and link.stats.bytes > 20
    with pytest.raises(PlanningError, match="nothing here"):
        link.request(0, "fail", {"x": 0})
    with pytest.raises(ObstacleError):  # told by its kind, not by its message
        link.request(0, "blocked", {"x": 0})
    with pytest.raises(MalformedRequest, match="malformed"):
        link.request(0, "add", {"y": 1})
    assert link.request(0, "add", {"x": 1}) == {"sum": 2}  # still serving
    assert server.rejected == 1
    with pytest.raises(MalformedRequest, match="exceeds"):  # the limit holds for what it sends too
        link.request(0, "add", {"x": 1, "pad": "x" * MAX_MESSAGE_BYTES})
    assert server.rejected == 1 and link.stats.requests == 5


def test_a_bug_in_a_handler_is_internal_not_the_askers_fault(pair):
    _, b, server, _, peers = pair
    link = ZenohLink(b, "t", 1, peers=peers)
    with pytest.raises(UnreachableError, match="internal|failed on bug") as info:
        link.request(0, "bug", {"x": 1})
    assert not isinstance(info.value, InputError) and server.rejected == 0
    raw = [r.ok.payload.to_bytes() for r in b.get(rpc_key("t", 0, 1), payload=encode_request("bug", 1, {"x": 1}, 1.0),
                                                   timeout=2.0, consolidation=zenoh.ConsolidationMode.NONE) if r.ok]
    assert raw[0] == ACK and decode_reply(raw[1])["error"]["type"] == InternalError.kind


def test_garbage_gets_an_error_reply(pair):
    _, b, server, _, _ = pair
    deep = b'{"v": 1, "kind": "add", "from": 1, "ttl_ms": 500, "payload": {"x": ' + b"[" * 100_000 + b"]" * 100_000 + b"}}"
    junks = (b"\xff\xfe", b"[1, 2]", json.dumps({"v": 9}).encode(), b"x" * (MAX_MESSAGE_BYTES + 1), deep)
    for junk in junks:
        replies = [r for r in b.get(rpc_key("t", 0, 1), payload=junk, timeout=2.0,
                                    consolidation=zenoh.ConsolidationMode.NONE) if r.ok]
        assert replies and decode_reply(replies[0].ok.payload.to_bytes())["error"]["type"] == "malformed"
    assert server.rejected == len(junks)


def test_the_asker_in_the_key_must_be_the_from_field(pair):
    _, b, server, _, _ = pair
    forged = encode_request("add", 3, {"x": 1}, 1.0)  # says camera 3, sent on camera 1's key
    replies = [r for r in b.get(rpc_key("t", 0, 1), payload=forged, timeout=2.0) if r.ok]
    assert "from 3" in decode_reply(replies[0].ok.payload.to_bytes())["error"]["message"]
    robot_asks = encode_request("add", -1, {"x": 1}, 1.0)  # a robot may ask only plan and ping
    replies = [r for r in b.get(rpc_key("t", 0, -1), payload=robot_asks, timeout=2.0) if r.ok]
    assert "robot may not" in decode_reply(replies[0].ok.payload.to_bytes())["error"]["message"]
    assert server.rejected == 2


def test_a_hung_camera_is_suspected_at_once_and_cleared_when_it_answers(pair):
    a, b, _, _, peers = pair
    hung = a.declare_queryable(rpc_key("t", 5, "*"))  # takes requests and never acknowledges them
    token = a.liveliness().declare_token(alive_key("t", 5))
    assert peers.wait_for(lambda alive: 5 in alive, 5.0)
    link = ZenohLink(b, "t", 1, timeout=0.2, peers=peers)
    t0 = time.monotonic()
    with pytest.raises(UnreachableError, match="no answer within 200 ms"):
        link.request(5, "add", {"x": 0})
    assert time.monotonic() - t0 < 0.6
    assert not peers.is_alive(5) and 5 not in peers.alive()  # routed around, though its token lives
    t0 = time.monotonic()
    with pytest.raises(UnreachableError):
        link.request(5, "add", {"x": 1})  # no second wait for the timeout
    assert time.monotonic() - t0 < 0.1  # half the 200 ms timeout: no wait, with room for a loaded machine
    hung.undeclare()
    server = RpcServer(a, "t", 5, _handler, SCHEMAS)  # it answers again
    prober = Prober(b, "t", 1, 0.5, peers)
    try:
        assert peers.wait_for(lambda alive: 5 in alive, 5.0), "an answering camera stays suspected"
    finally:
        prober.close()
        server.close()
        token.undeclare()


def test_a_busy_camera_is_awaited_not_suspected(pair):
    _, b, _, _, peers = pair
    link = ZenohLink(b, "t", 1, timeout=0.2, peers=peers)  # patience: 10 x 0.2 s
    t0 = time.monotonic()
    assert link.request(0, "slow", {"s": 1.0, "x": 0}) == {"sum": 1}  # acknowledged at once, answered late
    assert 1.0 <= time.monotonic() - t0 < 1.8 and peers.is_alive(0)
    with pytest.raises(UnreachableError, match="did not answer within 2000 ms"):
        link.request(0, "slow", {"s": 3.0, "x": 0})


def test_dead_peer(pair):
    _, b, _, token, peers = pair
    link = ZenohLink(b, "t", 1, timeout=0.2, peers=peers)
    token.undeclare()
    assert peers.wait_for(lambda alive: 0 not in alive, 2.0)
    with pytest.raises(UnreachableError, match="unreachable"):
        link.request(0, "add", {"x": 1})


def test_full_queue_answers_busy_at_once_and_abandoned_work_is_dropped(pair):
    _, b, server, _, _ = pair
    slow = encode_request("slow", 1, {"s": 1.0, "x": 0}, 0.3)  # askers that wait 0.3 s
    t0 = time.monotonic()
    sent = QUEUE_LIMIT + 11
    pending = [b.get(rpc_key("t", 0, 1), payload=slow, timeout=5.0) for _ in range(sent)]
    def busy_replies(handlers) -> int:
        busy = 0
        for handler in handlers:
            for r in handler:
                data = r.ok.payload.to_bytes() if r.ok else ACK
                if data != ACK and decode_reply(data).get("error", {}).get("type") == BusyError.kind:
                    busy += 1
        return busy

    late = busy_replies(pending[QUEUE_LIMIT + 1:])
    assert time.monotonic() - t0 < 2.0  # 75 s if queued behind 1 s jobs
    # one running, QUEUE_LIMIT queued, the rest refused: 10; 9 when a second starts before the queue
    # fills, 11 when the worker has not taken the first one yet (seen once on a loaded CI run); queries
    # sent together may reach the queue out of order, so a refused one can be among the first
    busy = late + busy_replies(pending[:QUEUE_LIMIT + 1])
    assert busy in (9, 10, 11) and busy == server.busy and late >= 8
    deadline = time.monotonic() + 10.0
    while server.expired + server.served < sent - busy and time.monotonic() < deadline:
        time.sleep(0.05)
    # everything queued behind the first slow request outlived its asker and was not worked on
    assert server.served <= 2 and server.expired == sent - busy - server.served


def test_repeated_warnings_are_rate_limited(pair, caplog):
    _, b, server, _, _ = pair
    with caplog.at_level(logging.WARNING, logger="discmahn.network"):
        for _ in range(50):
            list(b.get(rpc_key("t", 0, 1), payload=b"junk", timeout=2.0))
    assert server.rejected == 50
    assert sum("malformed" in r.getMessage() for r in caplog.records) == 1


@pytest.mark.parametrize("payload, kind", [
    ({"entry": {"wp": True}, "toward": [1]}, "crossing"),
    ({"entry": {"wp": 1, "tp": "0-1-0"}}, "crossing"),
    ({"point": ["inf", "-inf"]}, "snap"),
    ({"point": [1e300, 0]}, "snap"),
    ({"entry": {"wp": 0}, "toward": list(range(150_000))}, "crossing"),
    ({"start": [0, 0], "goal": [1, 1], "planner": "dastar", "extra": 1}, "plan"),
    ({"neighbour": 2}, "gateways"),  # asked by camera 1 for camera 2's side
])
def test_every_field_is_checked_against_its_kind(payload, kind):
    with pytest.raises(MalformedMessage):
        decode_request(encode_request(kind, 1, payload, 0.5), REQUESTS)


def test_envelopes_are_validated():
    good = {"v": 1, "kind": "ping", "from": 0, "ttl_ms": 500, "payload": {}}
    assert decode_request(json.dumps(good).encode(), REQUESTS)[0] == "ping"
    for change, message in ((("v", True), "bool"), (("kind", "nope"), "kind"), (("from", "x"), "from"),
                            (("payload", []), "payload"), (("ttl_ms", 0), "ttl_ms")):
        with pytest.raises(MalformedMessage, match=message):
            decode_request(json.dumps({**good, change[0]: change[1]}).encode(), REQUESTS)
    with pytest.raises(MalformedMessage):
        decode_reply(json.dumps({"v": 1}).encode())
    # a repeated neighbour id is asked once: the reply cannot be inflated by repetition
    kind, _, _, payload = decode_request(encode_request("crossing", 1, {"entry": {"wp": 0}, "toward": [2, 2, 1]}, 0.5),
                                         REQUESTS)
    assert payload == {"entry": {"wp": 0}, "toward": [2, 1]}


def test_replies_are_checked_and_never_sent_past_the_limit():
    big = encode_reply({"exits": [[1, "0-1-0", 1.0, 2.0, 3.0]] * 50_000, "component": None})
    assert len(big) < 1000 and b"exceed" in big
    with pytest.raises(MalformedMessage, match="snap reply"):
        decode_reply(encode_reply({"waypoint": True, "distance": 1.0, "point": [1, 2]}), "snap")


def test_endpoints_loopback_and_port_range():
    assert check_endpoint("tcp/127.0.0.1:7447") and check_endpoint("tls/127.0.0.1:7447")
    for bad in ("tcp/10.0.0.5:7447", "udp/127.0.0.1:7447", "tcp/127.0.0.1", "tcp/127.0.0.1:99999",
                "tls/127.0.0.1:0"):
        with pytest.raises(InputError):
            check_endpoint(bad)
    assert check_endpoint("tcp/10.0.0.5:7447", allow_remote=True)
