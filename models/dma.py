"""Models of hw/rtl/gng_mm2s.v and hw/rtl/gng_s2mm.v, the DMA engines between DDR and gng_loop's streams:
the bursts each engine issues (address and beats), the words it moves, its status bits and its working
cycles (hw/gng_spec.toml [dma]). The bursts and the working cycles do not depend on the memory's wait
states or the stream's pauses, so the benches compare them exactly under random delays.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from discmahn_models.spec import SPEC

BEAT_BYTES = SPEC["DMA_DATA_BITS"] // 8
BURST = SPEC["DMA_BURST_BEATS"]


@dataclass
class DmaResult:
    """What one descriptor did: the bursts (byte address, beats) in issue order, the words moved, the
    status bits (DMA_ERR_*), the bytes written (S2MM) and the working cycles."""
    bursts: list[tuple[int, int]] = field(default_factory=list)
    words: list[int] = field(default_factory=list)
    status: int = 0
    bytes: int = 0
    cycles: int = 0


def descriptor_ok(addr: int, length: int, beat_bytes: int = BEAT_BYTES) -> bool:
    """The engines take a descriptor whose address is on a beat boundary and whose length is whole beats
    and not zero."""
    return addr % beat_bytes == 0 and length % beat_bytes == 0 and length > 0


def bursts(addr: int, beats: int, beat_bytes: int = BEAT_BYTES, burst: int = BURST) -> list[tuple[int, int]]:
    """`beats` from byte address `addr` as INCR bursts of at most `burst` beats, aligned to `burst` beats
    (the first one ends at the next boundary), so that none crosses a 4 KB page."""
    out = []
    while beats > 0:
        n = min(burst - (addr // beat_bytes) % burst, beats)
        out.append((addr, n))
        addr += n * beat_bytes
        beats -= n
    return out


def mm2s(memory: bytes | bytearray, addr: int, length: int, base: int = 0,
         beat_bytes: int = BEAT_BYTES, burst: int = BURST) -> DmaResult:
    """One MM2S descriptor over `memory` (its byte 0 at address `base`): the stream words it sends
    (little-endian beats, TLAST on the last), its read bursts and its working cycles."""
    r = DmaResult(cycles=SPEC["DMA_MM2S_OVERHEAD"])
    if not descriptor_ok(addr, length, beat_bytes):
        r.status = 1 << SPEC["DMA_ERR_DESC_BIT"]
        return r
    r.bursts = bursts(addr, length // beat_bytes, beat_bytes, burst)
    start = addr - base
    r.words = [int.from_bytes(memory[start + k:start + k + beat_bytes], "little")
               for k in range(0, length, beat_bytes)]
    r.cycles += len(r.words)
    return r


def s2mm(frame: list[int], addr: int, length: int, beat_bytes: int = BEAT_BYTES,
         burst: int = BURST) -> DmaResult:
    """One S2MM descriptor taking the stream frame `frame`: the words it writes (the frame's first
    length / beat_bytes words; the rest is dropped with DMA_ERR_OVERFLOW), its write bursts, the bytes
    written and its working cycles."""
    if not descriptor_ok(addr, length, beat_bytes):
        return DmaResult(status=1 << SPEC["DMA_ERR_DESC_BIT"], cycles=2)  # start, done
    space = length // beat_bytes
    kept = frame[:space]
    r = DmaResult(words=list(kept), bytes=len(kept) * beat_bytes)
    r.bursts = bursts(addr, len(kept), beat_bytes, burst)
    if len(frame) > space:
        r.status |= 1 << SPEC["DMA_ERR_OVERFLOW_BIT"]
    r.cycles = SPEC["DMA_S2MM_OVERHEAD"] + len(frame) + SPEC["DMA_S2MM_BURST_CYCLES"] * len(r.bursts)
    return r
