"""The cameras' traffic rules: space-time reservations, their order, and no cycle of waits."""
from __future__ import annotations

import numpy as np

from discmahn.config import RobotOptions, TrafficOptions
from discmahn.layout import grid_layout
from discmahn.robots.roadmap import Roadmap
from discmahn.robots.traffic import Traffic, find_cycle


def corridor_map() -> np.ndarray:
    """A 1-lane corridor 44 px wide with a wide bay half-way (where robots can pass)."""
    free = np.zeros((160, 400), dtype=bool)
    free[58:102, 10:390] = True
    free[4:156, 170:250] = True
    return free


def run(traffic: Traffic, plans: dict, seed: int, steps: int = 2000) -> tuple[int, bool]:
    """Execute the plans with random delays under the order rule: each robot, at random, tries
    to start its next visit and may only when `blocker` says none. Returns how many steps it
    took, and whether two robots ever stood on conflicting nodes."""
    rng = np.random.default_rng(seed)
    rm = traffic.roadmap
    clash = False
    for k in range(steps):
        if all(traffic.parked(r) for r in plans):
            return k, clash
        waits = {}
        for r in rng.permutation(list(plans)):
            r = int(r)
            if traffic.parked(r) or rng.random() < 0.4:  # 40 % of the time a robot is late
                continue
            i = traffic.progress[r] + 1
            b = traffic.blocker(r, i, int(rm.owner[traffic.plans[r].visits[i].node]))
            if b is None:
                traffic.advance(r, i)
            else:
                waits[r] = b
        assert find_cycle(waits) is None
        at = {r: traffic.current(r).node for r in plans}
        for a in plans:
            for b in plans:
                if a < b and at[b] in rm.conflicts[at[a]]:
                    clash = True
    return steps, clash


def test_head_on_in_a_corridor_waits_in_the_bay_and_never_cycles():
    free = corridor_map()
    layout = grid_layout((400, 160), 1, 2, overlap=20)
    robot, opts = RobotOptions(), TrafficOptions()
    rm = Roadmap(free, layout, robot, opts)
    traffic = Traffic(rm, [c.id for c in layout.cameras], opts)
    left, right = rm.nearest(35, 75), rm.nearest(365, 75)
    traffic.park(1, left, 0)
    traffic.park(2, right, 0)
    plans = {}
    for r, start, goal in ((1, left, rm.nearest(300, 75)), (2, right, rm.nearest(100, 75))):
        plan = traffic.plan(r, start, 0, goal)
        assert plan is not None
        traffic.commit(plan)
        plans[r] = plan
    # the second plan had to step aside into the bay for the first
    bay = [v.node for v in plans[2].visits if rm.points[v.node][1] < 58 or rm.points[v.node][1] > 102]
    assert bay
    for seed in range(5):
        for r, plan in plans.items():
            traffic.commit(plan)  # from the start again
        steps, clash = run(traffic, plans, seed)
        assert steps < 2000 and not clash


def test_many_random_plans_never_cycle_and_never_clash():
    """Eight robots with random goals on an open floor, each plan made against the others',
    executed with random delays: always finishes, never two robots on conflicting nodes."""
    free = np.zeros((200, 300), dtype=bool)
    free[8:192, 8:292] = True
    free[60:140, 140:160] = False  # a pillar in the middle
    layout = grid_layout((300, 200), 1, 2, overlap=20)
    robot, opts = RobotOptions(), TrafficOptions()
    rm = Roadmap(free, layout, robot, opts)
    rng = np.random.default_rng(1)
    nodes = rng.permutation(len(rm))
    starts, goals = [], []
    for n in nodes:
        spot = int(n)
        if all(spot not in rm.conflicts[o] for o in starts + goals):
            (starts if len(starts) < 8 else goals).append(spot)
        if len(goals) == 8:
            break
    traffic = Traffic(rm, [c.id for c in layout.cameras], opts)
    for r, s in enumerate(starts):
        traffic.park(r, s, 0)
    plans = {}
    for _ in range(8):  # a robot walled in by parked ones gets its plan once they have theirs
        for r, (s, g) in enumerate(zip(starts, goals)):
            if r not in plans:
                plan = traffic.plan(r, s, 0, g)
                if plan is not None:
                    traffic.commit(plan)
                    plans[r] = plan
    # a goal walled in for good by others' goals is prioritised planning's known gap (in the fleet
    # such a robot stays parked and tries again once the others move on); the others have plans
    assert len(plans) >= len(starts) - 2
    for r in set(range(len(starts))) - set(plans):
        plans[r] = traffic.plans[r]  # parked where it stands
    steps, clash = run(traffic, plans, seed=3)
    assert steps < 2000 and not clash
    assert traffic.messages["reserve"] >= len(plans)


def test_a_parked_robot_on_the_goal_means_no_plan_yet():
    free = corridor_map()
    layout = grid_layout((400, 160), 1, 2, overlap=20)
    rm = Roadmap(free, layout, RobotOptions(), TrafficOptions())
    traffic = Traffic(rm, [c.id for c in layout.cameras], TrafficOptions())
    a, b = rm.nearest(35, 75), rm.nearest(365, 75)
    traffic.park(1, a, 0)
    traffic.park(2, b, 0)
    assert traffic.plan(1, a, 0, b) is None
