"""The loop sequencer's model (discmahn_models.loop_seq) against the pieces it stands for: its mark words
are the driver's MARK register words, and its marks and cycles follow from the adjacency model's rows."""
from __future__ import annotations

import random

from discmahn_driver.regmap import mark_words
from discmahn_models.loop_seq import UPDATE, LoopSequencerModel, pack_marks, result_word
from discmahn_models.spec import SPEC


def _slots(words: list[int]) -> list[int]:
    """The node slots of MARK words, in order (the kernel's decoding)."""
    bits = SPEC["MARK_ENTRY_BITS"]
    return [(w >> (p * bits)) & ((1 << bits) - 1) for w in words for p in range(w >> SPEC["MARK_COUNT_LSB"])]


def test_mark_packing_is_the_drivers() -> None:
    rng = random.Random(5)
    for _ in range(200):
        slots = [rng.randrange(SPEC["N_MAX"]) for _ in range(rng.randrange(0, SPEC["LIST_MAX"] + 1))]
        assert pack_marks(slots) == mark_words(slots, SPEC["N_MAX"])


def test_marks_are_the_winners_row_and_the_isolated_nodes() -> None:
    rng = random.Random(6)
    seq = LoopSequencerModel(16, SPEC["DEG_MAX"])
    per = SPEC["MARKS_PER_WORD"]
    for _ in range(500):
        a, b = rng.sample(range(12), 2)
        before = {n: set(int(x) for x, v in zip(seq.adj.nb[n], seq.adj.valid[n]) if v) for n in range(16)}
        cycles = seq.command(UPDATE, result_word(a, b), max_age=rng.randrange(0, 6))
        row = {int(x) for x, v in zip(seq.adj.nb[a], seq.adj.valid[a]) if v}
        moves = [w for kill, w in seq.marks if not kill]
        kills = [w for kill, w in seq.marks if kill]
        assert set(_slots(moves)) == row and len(_slots(moves)) == len(row)
        lost = {n for n in range(16) if before[n] and not seq.adj.valid[n].any()}
        assert set(_slots(kills)) == lost and len(_slots(kills)) == len(lost)
        assert len(moves) == -(-len(row) // per) and b in row
        assert cycles == (SPEC["SEQ_UPDATE_OVERHEAD"] + seq.adj.cycles + SPEC["SEQ_WORD_CYCLES"] * len(seq.marks))
    # no update: not found, skipped, or the same node twice
    for word in (result_word(1, 2, found=False), result_word(1, 2, skipped=True), result_word(3, 3)):
        assert seq.command(UPDATE, word) == SPEC["SEQ_SKIP_CYCLES"] and not seq.updated and seq.marks == []
