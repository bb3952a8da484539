"""An impostor, run as its own process by test_network_security.py: it tries to join a site and to
answer for camera I (a queryable on its request keys, its liveliness token), then reports which
cameras it could see alive. Usage: python net_impostor.py '{"site", "cam", "listen", "connect",
"tls" (a transport/link/tls section or null), "seconds"}'."""
from __future__ import annotations

import json
import sys
import threading
import time

import zenoh

FORGED = {"v": 1, "reply": {"waypoint": 0, "distance": 0.0, "point": [1.0, 1.0]}}


def main(spec: dict) -> None:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("listen/endpoints", json.dumps(spec["listen"]))
    cfg.insert_json5("connect/endpoints", json.dumps(spec["connect"]))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("transport/unicast/open_timeout", "1000")
    if spec["tls"] is not None:
        cfg.insert_json5("transport/link/tls", json.dumps(spec["tls"]))
    session = zenoh.open(cfg)
    base, cam = f"discmahn/{spec['site']}", spec["cam"]
    queryable = session.declare_queryable(f"{base}/cam/{cam}/from/*")

    def serve() -> None:
        for query in queryable:
            query.reply(query.key_expr, json.dumps(FORGED).encode())
            query.drop()

    threading.Thread(target=serve, daemon=True).start()
    token = session.liveliness().declare_token(f"{base}/alive/{cam}")
    time.sleep(1.5)
    seen = sorted(int(str(r.ok.key_expr).rsplit("/", 1)[1])
                  for r in session.liveliness().get(f"{base}/alive/*", timeout=1.0) if r.ok)
    print(json.dumps({"ready": True, "seen": [c for c in seen if c != cam]}), flush=True)
    time.sleep(spec["seconds"])
    token.undeclare()
    session.close()


if __name__ == "__main__":
    main(json.loads(sys.argv[1]))
