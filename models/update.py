"""Model of hw/rtl/gng_update.v, the streaming update engine: (winner, second) pair words in, ISO words
as nodes lose their last edge, the edge table and an END word after the epoch's last pair, and the
engine's working cycles (which the stream pauses do not change).

The edge rules are discmahn_models.adjacency's (the Numba model of gng_adjacency); this class adds the
stream formats and the engine's cycle count, both from hw/gng_spec.toml.
"""
from __future__ import annotations

from discmahn_models.adjacency import AdjacencyModel
from discmahn_models.spec import SPEC

TAG_LSB = SPEC["UPD_TAG_LSB"]
ISO_WORD = SPEC["UPD_TAG_ISO"] << TAG_LSB
EDGE_WORD = SPEC["UPD_TAG_EDGE"] << TAG_LSB
END_WORD = SPEC["UPD_TAG_END"] << TAG_LSB


def pair_word(winner: int, second: int) -> int:
    """The input stream word of one (winner, second) pair."""
    return (second << SPEC["UPD_B_LSB"]) | winner


def edge_word(a: int, b: int, age: int) -> int:
    """The EDGE word of edge a < b with its age."""
    return EDGE_WORD | (age << SPEC["UPD_EDGE_AGE_LSB"]) | (a << SPEC["UPD_EDGE_A_LSB"]) | b


class UpdateEngineModel:
    """State of one gng_update instance: its adjacency, the output words of the epoch so far, cycles."""

    def __init__(self, n_max: int = SPEC["N_MAX"], deg: int = SPEC["DEG_MAX"]):
        self.adj = AdjacencyModel(n_max, deg)
        self.n_max, self.deg = n_max, deg
        self.cycles = 0
        self.out: list[int] = []

    def reset(self) -> None:
        """Registers cleared (the cycle counter, the epoch's words so far), rows kept (block RAM)."""
        self.adj.reset()
        self.cycles = 0
        self.out = []

    def clear(self) -> None:
        """CLEAR: every row emptied."""
        self.cycles += SPEC["UPD_CLEAR_OVERHEAD"] + self.adj.execute(SPEC["ADJ_OP_CLEAR"], 0, 0, 0)

    def pair(self, word: int, max_age: int, last: bool) -> list[int] | None:
        """One input word; returns the epoch's output frame (ISO words, edges, END) after its last pair,
        else None."""
        mask = self.n_max - 1
        a, b = word & mask, (word >> SPEC["UPD_B_LSB"]) & mask
        if a == b:
            self.cycles += 1  # the accept cycle alone: a pair without two nodes is ignored
        else:
            self.cycles += SPEC["UPD_PAIR_OVERHEAD"] + self.adj.execute(SPEC["ADJ_OP_UPDATE"], a, b, max_age)
            for t in range(self.deg + 2):
                if self.adj.iso[t]:
                    self.out.append(ISO_WORD | int(self.adj.iso_node[t]))
                    self.cycles += SPEC["UPD_WORD_CYCLES"]
        if not last:
            return None
        return self._write_back()

    def _write_back(self) -> list[int]:
        edges = 0
        for r in range(self.n_max):
            self.cycles += SPEC["UPD_ROW_OVERHEAD"] + self.adj.execute(SPEC["ADJ_OP_READ"], r, 0, 0)
            valid, nb, age = self.adj.res
            for j in range(self.deg):
                if valid[j] and nb[j] > r:
                    self.out.append(edge_word(r, int(nb[j]), int(age[j])))
                    self.cycles += SPEC["UPD_WORD_CYCLES"]
                    edges += 1
        self.out.append(END_WORD | edges)
        self.cycles += SPEC["UPD_WORD_CYCLES"]
        frame, self.out = self.out, []
        return frame

    def edges(self) -> set[tuple[int, int, int]]:
        """Every edge (a < b, age), both rows checked to agree."""
        return self.adj.edges()
