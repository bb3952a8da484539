"""The paper's own figures (Whitaker, Cunningham, Bobda, IET Computer Vision 2020), as constants
for the benchmarks to print beside ours. Transcribed from `../shared/design/paper-figures.md`;
values are as printed (Table 1's runtimes are not monotonic after epoch 8 in the paper)."""
from __future__ import annotations

GNG_EPOCHS = (2, 4, 6, 8, 10, 12, 14, 16, 18, 20)
GNG_COLUMNS = ("lab", "sub 1", "sub 7", "sub 8")
# Table 1: cumulative training runtime (s), per column, at each epoch of GNG_EPOCHS
TABLE1_SECONDS = {
    "lab": (4.2232, 7.5386, 10.6436, 14.4911, 13.6929, 12.9513, 13.0099, 13.7486, 13.2121, 12.7866),
    "sub 1": (2.9965, 5.2090, 7.2900, 11.0429, 10.6668, 10.2359, 10.5054, 10.4434, 10.3286, 10.4412),
    "sub 7": (0.6575, 0.9449, 1.2386, 1.5104, 1.6893, 2.0163, 2.4023, 2.4934, 2.8863, 3.0714),
    "sub 8": (3.0472, 4.9890, 7.2372, 9.6058, 10.4190, 10.2781, 10.7294, 12.0525, 10.7865, 10.3710),
}
# Table 2: waypoints (GNG nodes)
TABLE2_NODES = {
    "lab": (295, 589, 882, 1000, 1000, 1000, 1000, 1000, 1000, 1000),
    "sub 1": (242, 483, 724, 965, 1000, 1000, 1000, 1000, 1000, 1000),
    "sub 7": (84, 166, 249, 331, 413, 496, 578, 660, 743, 825),
    "sub 8": (240, 478, 716, 954, 1000, 1000, 1000, 1000, 1000, 1000),
}

DASTAR_GRIDS = (5, 10, 20, 50)
DASTAR_CONNECTIVITY = (0.25, 0.5, 0.75)
# Tables 3-5: D-A* divided by greedy, rows by DASTAR_GRIDS, columns by DASTAR_CONNECTIVITY
_TABLE3_LENGTH = ((0.888625, 0.902511, 0.954489), (0.854601, 0.871142, 0.894761),
                  (0.837341, 0.856450, 0.880150), (0.810573, 0.848751, 0.855922))
_TABLE4_REQUESTS = ((3.59, 3.77, 3.28), (6.04, 5.72, 5.53), (9.67, 9.77, 9.76), (22.58, 22.08, 22.43))
_TABLE5_RUNTIME = ((13.145036, 13.174933, 13.219170), (23.257459, 21.718941, 21.236186),
                   (35.641699, 37.617155, 38.646010), (83.810102, 82.483988, 83.024822))


def _cells(rows: tuple) -> dict[tuple[int, float], float]:
    return {(g, c): v for g, row in zip(DASTAR_GRIDS, rows) for c, v in zip(DASTAR_CONNECTIVITY, row)}


DASTAR = {3: _cells(_TABLE3_LENGTH), 4: _cells(_TABLE4_REQUESTS), 5: _cells(_TABLE5_RUNTIME)}


def dastar_value(table: int, grid: int, connectivity: float) -> float | None:
    """The paper's Table 3, 4 or 5 value for a cell, or None where the paper has no such cell."""
    return DASTAR[table].get((grid, round(connectivity, 2)))


def nodes_by_rule(free_pixels: int, epoch: int, n_start_nodes: int, every: int, max_nodes: int) -> int:
    """Nodes after `epoch` epochs when every sample is an update: NeuPy inserts one node every
    `every` updates, so the count grows by |S_free| / every per epoch until the cap (the paper's
    values are config.GngParams' defaults: 2 start nodes, a node every 100 updates, 1000 at most)."""
    return min(max_nodes, n_start_nodes + (free_pixels * epoch) // every)
