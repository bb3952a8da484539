"""What the network tests share: free loopback ports and a deployment file around a layout."""
from __future__ import annotations

import dataclasses
import socket
from pathlib import Path

from discmahn.layout import Layout, dump_layout


def free_ports(n: int) -> list[int]:
    """n loopback ports nothing listens on now (held open together so they differ)."""
    socks = [socket.socket() for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def write_deployment(path: Path, layout: Layout, site: str, tables: str, scheme: str = "tcp") -> Path:
    """The layout (`dump_layout`, with a site and a loopback endpoint per camera) and the
    deployment's other TOML tables after it."""
    cams = tuple(dataclasses.replace(c, endpoint=f"{scheme}/127.0.0.1:{port}")
                 for c, port in zip(layout.cameras, free_ports(len(layout.cameras))))
    path.write_text(dump_layout(dataclasses.replace(layout, cameras=cams, site=site)) + "\n" + tables + "\n")
    return path
