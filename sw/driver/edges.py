"""ARM-side formats of the streaming update engine (hw/rtl/gng_update_axil.v): its register map, the
epoch's input buffer of (winner, second) pair words for the MM2S DMA, and the decoding of the output
buffer the S2MM DMA writes (ISO words, the edge table, END). All layouts from hw/gng_spec.toml.

The register sequence of an epoch, for the driver that will own the DMA: write MAX_AGE, write CTRL with
the irq enable (and clear [0] before the first epoch), start both DMA channels, wait for the irq (or poll
CTRL's pending bit), decode the output buffer, write CTRL with irq acknowledge [1]."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from discmahn_driver.errors import DeviceError, DriverInputError
from discmahn_models.spec import SPEC

UPD_REGS = {name[len("UPD_REG_"):]: value for name, value in SPEC.items() if name.startswith("UPD_REG_")}
_TAG_LSB = SPEC["UPD_TAG_LSB"]
_NODE = (1 << SPEC["MARK_ENTRY_BITS"]) - 1  # an EDGE word's node fields (N_MAX <= 2**MARK_ENTRY_BITS)
_LOW16 = 0xFFFF                              # an ISO word's node and END's edge count: bits [15:0]


@dataclass(frozen=True)
class EpochOutput:
    """One epoch's output buffer, decoded: nodes that lost their last edge (in the order they did) and
    the edge table (a < b, age), as the engine sent them."""

    freed: list[int]
    edges: list[tuple[int, int, int]]


def pair_buffer(winners: np.ndarray, seconds: np.ndarray, n_max: int) -> np.ndarray:
    """The input buffer: one uint32 word per pair; every node checked against n_max before anything is
    built, so a bad pair never reaches the device."""
    w = np.asarray(winners, dtype=np.int64)
    s = np.asarray(seconds, dtype=np.int64)
    if w.shape != s.shape or w.ndim != 1 or len(w) == 0:
        raise DriverInputError(f"winners {w.shape} and seconds {s.shape} must be equal, non-empty 1-D arrays")
    for name, v in (("winner", w), ("second", s)):
        bad = (v < 0) | (v >= n_max)
        if bad.any():
            raise DriverInputError(f"{name} {int(v[bad][0])} is outside 0..{n_max - 1}")
    return (w | (s << SPEC["UPD_B_LSB"])).astype(np.uint32)


def decode_frame(words: np.ndarray | list[int]) -> EpochOutput:
    """Decode the output buffer up to and including END; raises DeviceError when it is not a whole
    frame (no END, words after it, an unknown tag, or an edge count that disagrees)."""
    freed: list[int] = []
    edges: list[tuple[int, int, int]] = []
    ws = [int(x) for x in words]
    for k, word in enumerate(ws):
        tag = word >> _TAG_LSB
        if tag == SPEC["UPD_TAG_ISO"]:
            freed.append(word & _LOW16)
        elif tag == SPEC["UPD_TAG_EDGE"]:
            edges.append(((word >> SPEC["UPD_EDGE_A_LSB"]) & _NODE, word & _NODE,
                          (word >> SPEC["UPD_EDGE_AGE_LSB"]) & ((1 << SPEC["AGE_BITS"]) - 1)))
        elif tag == SPEC["UPD_TAG_END"]:
            if k != len(ws) - 1:
                raise DeviceError(f"END at word {k} of {len(ws)}")
            if word & _LOW16 != len(edges):
                raise DeviceError(f"END counts {word & _LOW16} edges, the buffer holds {len(edges)}")
            return EpochOutput(freed, edges)
        else:
            raise DeviceError(f"word {k} ({word:#010x}) has no known tag")
    raise DeviceError(f"no END word in {len(ws)} words")
