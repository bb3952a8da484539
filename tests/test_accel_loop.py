"""The loop sequencer's model (discmahn_models.loop_seq) against the pieces it stands for: its mark words
are the driver's MARK register words, and its marks and cycles follow from the adjacency model's rows."""
from __future__ import annotations

import random

from discmahn_driver.regmap import mark_words
from discmahn_models.adjacency import AdjacencyModel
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
        max_age = rng.randrange(0, 6)
        cycles = seq.command(UPDATE, result_word(a, b), max_age=max_age)
        row = {int(x) for x, v in zip(seq.adj.nb[a], seq.adj.valid[a]) if v}
        moves = [w for kill, w in seq.marks if not kill]
        kills = [w for kill, w in seq.marks if kill]
        assert set(_slots(moves)) == row and len(_slots(moves)) == len(row)
        # the winner stays, whatever it lost; b counts as having had the edge (max_age 0 removes it)
        lost = {n for n in range(16) if n != a and (before[n] or n == b) and not seq.adj.valid[n].any()}
        assert set(_slots(kills)) == lost and len(_slots(kills)) == len(lost)
        assert len(moves) == -(-len(row) // per) and (b in row) == (max_age > 0)
        assert cycles == (SPEC["SEQ_UPDATE_OVERHEAD"] + seq.adj.cycles + SPEC["SEQ_WORD_CYCLES"] * len(seq.marks))
    # no update: not found, skipped, or the same node twice
    for word in (result_word(1, 2, found=False), result_word(1, 2, skipped=True), result_word(3, 3)):
        assert seq.command(UPDATE, word) == SPEC["SEQ_SKIP_CYCLES"] and not seq.updated and seq.marks == []


def _cpu_edge_step(adj: dict[int, dict[int, int]], a: int, b: int, max_age: int) -> set[int]:
    """The cpu GNG's edge step (sw/discmahn/gng/cpu.py `_train`, NeuPy's order): link (a, b) at age 0,
    then drop every edge of a aged >= max_age (removing a neighbour left without edges), age the rest.
    Returns the removed nodes."""
    adj[a][b] = adj[b][a] = 0
    removed = set()
    for n in list(adj[a]):
        if adj[a][n] >= max_age:
            del adj[a][n], adj[n][a]
            if not adj[n]:
                removed.add(n)
        else:
            adj[a][n] = adj[n][a] = adj[a][n] + 1
    return removed


def test_adjacency_update_is_the_cpu_gngs_edge_step() -> None:
    """Ages, removals and isolated nodes as the float GNG has them, the refreshed (a, b) at age 1; with
    fewer nodes than DEG_MAX + 1 the degree limit never binds, so the two must agree exactly."""
    deg = SPEC["DEG_MAX"]
    rng = random.Random(7)
    for nodes, ages in ((deg + 1, (1, 2, 3, 5, 20)), (5, (0, 1, 2)), (3, (0, 1))):
        adj_model = AdjacencyModel(16, deg)
        cpu: dict[int, dict[int, int]] = {n: {} for n in range(16)}
        kills = 0
        for _ in range(2000):
            a, b = rng.sample(range(nodes), 2)
            max_age = rng.choice(ages)
            removed = _cpu_edge_step(cpu, a, b, max_age)
            adj_model.execute(SPEC["ADJ_OP_UPDATE"], a, b, max_age)
            iso = {int(adj_model.iso_node[t]) for t in range(deg + 2) if adj_model.iso[t]}
            assert iso == removed
            kills += len(removed)
            want = {(i, j, age) for i in cpu for j, age in cpu[i].items() if i < j}
            assert adj_model.edges() == want
        assert kills  # removals occurred
