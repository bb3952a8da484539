"""Model of hw/rtl/gng_loop_seq.v, the loop sequencer between the kernel's search and the next sweep:
a search result (the kernel's RES_WIN word) becomes the adjacency's UPDATE(winner, second) and the mark
words of the next sweep (the winner's surviving neighbours as moves, the isolated nodes as kills), with
the sequencer's cycle count from hw/gng_spec.toml.

The edge rules are discmahn_models.adjacency's; this class adds the result decoding, the mark packing
(the kernel's MARK word format) and the sequencer's cycles.
"""
from __future__ import annotations

from discmahn_models.adjacency import AdjacencyModel
from discmahn_models.spec import SPEC

UPDATE, READ, CLEAR, SPLIT = SPEC["ADJ_OP_UPDATE"], SPEC["ADJ_OP_READ"], SPEC["ADJ_OP_CLEAR"], SPEC["ADJ_OP_SPLIT"]


def result_word(winner: int, second: int, found: bool = True, skipped: bool = False) -> int:
    """The kernel's RES_WIN word of one search."""
    return (int(found) << SPEC["RES_FOUND_BIT"]) | (int(skipped) << SPEC["RES_SKIP_BIT"]) \
        | (second << SPEC["RES_SECOND_LSB"]) | winner


def pack_marks(slots: list[int]) -> list[int]:
    """MARKS_PER_WORD slots to a word, the count in the top bits, in the order given."""
    per, bits = SPEC["MARKS_PER_WORD"], SPEC["MARK_ENTRY_BITS"]
    words = []
    for start in range(0, len(slots), per):
        chunk = slots[start:start + per]
        word = len(chunk) << SPEC["MARK_COUNT_LSB"]
        for p, slot in enumerate(chunk):
            word |= slot << (p * bits)
        words.append(word)
    return words


class LoopSequencerModel:
    """State of one gng_loop_seq: its adjacency; per command the marks (kill, word) and cycles."""

    def __init__(self, n_max: int = SPEC["N_MAX"], deg: int = SPEC["DEG_MAX"]):
        self.adj = AdjacencyModel(n_max, deg)
        self.n_max, self.deg = n_max, deg
        self.updated = False
        self.marks: list[tuple[bool, int]] = []

    def reset(self) -> None:
        """Registers cleared, rows kept (block RAM)."""
        self.adj.reset()
        self.updated = False
        self.marks = []

    def command(self, op: int, result: int = 0, node_a: int = 0, max_age: int = 0, node_b: int = 0,
                node_c: int = 0) -> int:
        """One command; returns its cycles from start to done. After a SAMPLE, `marks` holds the mark
        words in the order they leave (moves, then kills), and `updated` whether the adjacency changed."""
        mask = self.n_max - 1
        self.marks = []
        if op == UPDATE:
            a, b = result & mask, (result >> SPEC["RES_SECOND_LSB"]) & mask
            found, skipped = (result >> SPEC["RES_FOUND_BIT"]) & 1, (result >> SPEC["RES_SKIP_BIT"]) & 1
            self.updated = bool(found and not skipped and a != b)
            if not self.updated:
                return SPEC["SEQ_SKIP_CYCLES"]
            cycles = self.adj.execute(UPDATE, a, b, max_age)
            valid, nb, _ = self.adj.res
            moves = pack_marks([int(nb[j]) for j in range(self.deg) if valid[j]])
            kills = pack_marks([int(self.adj.iso_node[t]) for t in range(self.deg + 2) if self.adj.iso[t]])
            self.marks = [(False, w) for w in moves] + [(True, w) for w in kills]
            # the moves leave once row a is written, while the adjacency's tasks run; the kills after them
            return SPEC["SEQ_UPDATE_OVERHEAD"] + cycles + SPEC["SEQ_WORD_CYCLES"] * len(kills)
        if op in (READ, CLEAR):
            return SPEC["SEQ_CMD_OVERHEAD"] + self.adj.execute(op, node_a & mask, 0, 0)
        if op == SPLIT:  # an insertion's edge split (a, b) -> (a, c), (b, c)
            return SPEC["SEQ_CMD_OVERHEAD"] + self.adj.execute(op, node_a, node_b, 0, node_c)
        return SPEC["SEQ_SKIP_CYCLES"]
