"""The true shortest collision-free path (sins_cli/shortest.py): hand-solved worlds,
an independent sampled-graph bound, the py_func twin and the result columns."""

import heapq
import math

import numpy as np
import pytest

from sins_cli.kernels import shortest as sp
from sins_cli.model.simulate import iter_worlds, run_sequence
from sins_cli.model.world import World

from helpers import settings_for

KERNELS = [sp.shortest_path, sp.shortest_path.py_func]


def solve(fn, obstacles, start, goal, width=50.0, height=50.0):
    obs = np.array(obstacles, dtype=float).reshape(-1, 3)
    d, path = fn(obs[:, 0].copy(), obs[:, 1].copy(), obs[:, 2].copy(), float(start[0]), float(start[1]),
                 float(goal[0]), float(goal[1]), float(width), float(height))
    return d, path


def around_one(p, q, c, r, over_angle):
    """Tangent + arc + tangent from p to q around the disk (c, r); over_angle is the angle at c
    from direction c->p to c->q on the side the path goes round."""
    dp = math.dist(p, c)
    dq = math.dist(q, c)
    return (math.sqrt(dp * dp - r * r) + math.sqrt(dq * dq - r * r)
            + r * (over_angle - math.acos(r / dp) - math.acos(r / dq)))


@pytest.mark.parametrize("fn", KERNELS)
def test_no_obstacle_is_euclidean(fn):
    d, path = solve(fn, [], (3.0, 4.0), (33.0, 44.0))
    assert d == pytest.approx(50.0, rel=1e-12)
    assert path.shape == (2, 4)
    # an obstacle off the straight line changes nothing
    d, _ = solve(fn, [(40.0, 10.0, 5.0)], (3.0, 4.0), (33.0, 44.0))
    assert d == pytest.approx(50.0, rel=1e-12)


@pytest.mark.parametrize("fn", KERNELS)
def test_one_obstacle_on_the_segment_is_tangent_arc_tangent(fn):
    # start and goal 40 u apart, a radius-5 disk centred between them: D = 20 to the centre,
    # tangents sqrt(D^2 - r^2), arc r (pi - 2 acos(r / D))
    d, path = solve(fn, [(25.0, 25.0, 5.0)], (5.0, 25.0), (45.0, 25.0))
    expected = 2.0 * math.sqrt(375.0) + 5.0 * (math.pi - 2.0 * math.acos(0.25))
    assert d == pytest.approx(expected, rel=1e-12)
    assert d == pytest.approx(41.2566360135, rel=1e-10)
    assert path.shape[0] == 4 and abs(path[2, 3]) == 1  # start, tangent point, arc, goal
    # a slightly shifted disk: the path goes round the side the disk leaves open
    d_shift, _ = solve(fn, [(25.0, 24.0, 5.0)], (5.0, 25.0), (45.0, 25.0))
    assert d_shift < expected


@pytest.mark.parametrize("fn", KERNELS)
def test_the_world_border_blocks_the_short_side(fn):
    # a disk crossing the top wall: the path must go below it, round the long side
    c, r = (25.0, 45.0), 8.0
    p, q = (5.0, 45.0), (45.0, 45.0)
    d, _ = solve(fn, [(*c, r)], p, q)
    assert d == pytest.approx(around_one(p, q, c, r, math.pi), rel=1e-12)
    # in a taller world the same disk is passed above, and both sides are the same length
    d_tall, _ = solve(fn, [(*c, r)], p, q, height=60.0)
    assert d_tall == pytest.approx(d, rel=1e-12)
    # a disk lower down: going above would be shorter but the wall at y = 50 is too close
    c2 = (25.0, 46.0)
    d2, path2 = solve(fn, [(*c2, r)], (5.0, 46.0), (45.0, 46.0))
    assert d2 == pytest.approx(around_one((5.0, 46.0), (45.0, 46.0), c2, r, math.pi), rel=1e-12)
    assert path2[1, 1] < 46.0


WALL_X = 15.0
LOWER = [(WALL_X, 1.5 * k, 1.0) for k in range(9)]       # y = 0 ... 12, overlapping, touching y = 0
UPPER = [(WALL_X, 18.0, 1.0), (WALL_X, 19.5, 1.0)]       # y = 17 ... 20.5, touching y = 20
GAP_FILL = [(WALL_X, 13.5, 1.0), (WALL_X, 15.0, 1.0), (WALL_X, 16.5, 1.0)]


@pytest.mark.parametrize("fn", KERNELS)
def test_a_wall_with_one_gap_is_crossed_through_the_gap(fn):
    p, q = (5.0, 5.0), (25.0, 5.0)
    d, path = solve(fn, LOWER + UPPER, p, q, width=30.0, height=20.0)
    # over the top of the gap's lower disk (15, 12): CP = (-10, -7), CQ = (10, -7)
    over = 2.0 * math.pi - 2.0 * math.atan2(10.0, 7.0)
    expected = around_one(p, q, (WALL_X, 12.0), 1.0, over)
    assert d == pytest.approx(expected, rel=1e-12)
    assert d == pytest.approx(2.0 * math.sqrt(148.0) + (over - 2.0 * math.acos(1.0 / math.sqrt(149.0))), rel=1e-12)
    assert np.all(path[1:-1, 2] == 8)  # every bend is on the disk at (15, 12)
    # the gap closed: the wall reaches both borders, the goal cannot be reached
    d_closed, path_closed = solve(fn, LOWER + UPPER + GAP_FILL, p, q, width=30.0, height=20.0)
    assert math.isinf(d_closed) and path_closed.shape[0] == 0


@pytest.mark.parametrize("fn", KERNELS)
def test_an_enclosed_goal_is_unreachable(fn):
    ring = [(25.0 + 5.0 * math.cos(a), 25.0 + 5.0 * math.sin(a), 2.0) for a in np.linspace(0, 2 * math.pi, 13)[:-1]]
    assert math.isinf(solve(fn, ring, (5.0, 5.0), (25.0, 25.0))[0])
    assert math.isinf(solve(fn, ring, (25.0, 25.0), (5.0, 5.0))[0])
    # one disk of the ring removed: a way in exists, and it is longer than the straight line
    d, _ = solve(fn, ring[1:], (5.0, 5.0), (25.0, 25.0))
    assert math.isfinite(d) and d > math.dist((5.0, 5.0), (25.0, 25.0))
    # a start inside an obstacle has no path
    assert math.isinf(solve(fn, [(5.0, 5.0, 2.0)], (5.5, 5.0), (40.0, 40.0))[0])


@pytest.mark.parametrize("fn", KERNELS)
def test_two_overlapping_disks_are_bridged_by_their_outer_bitangent(fn):
    # a peanut: disks r = 2 at x = 20 and 23 overlap; the path hugs the top: tangent, arc, the
    # outer bitangent y = 27 (3 u), arc, tangent
    d, _ = solve(fn, [(20.0, 25.0, 2.0), (23.0, 25.0, 2.0)], (10.0, 25.0), (33.0, 25.0))
    expected = 2.0 * math.sqrt(96.0) + 2.0 * 2.0 * (math.pi / 2 - math.acos(0.2)) + 3.0
    assert d == pytest.approx(expected, rel=1e-12)


def sampled_upper_bound(world, per_circle=64):
    """An independent feasible path length: a visibility graph over points sampled just outside
    every circle (pushed out so that chords between neighbours stay clear), plain Dijkstra."""
    step = 2.0 * math.pi / per_circle
    grow = 1.0 / math.cos(step / 2.0) * (1.0 + 1e-9)
    pts = [tuple(world.start), tuple(world.goal)]
    for x, y, r in zip(world.obs_x, world.obs_y, world.obs_r):
        for t in np.arange(per_circle) * step:
            px, py = x + r * grow * math.cos(t), y + r * grow * math.sin(t)
            inside = np.hypot(world.obs_x - px, world.obs_y - py) < world.obs_r
            if 0 <= px <= world.width and 0 <= py <= world.height and not inside.any():
                pts.append((px, py))
    P = np.array(pts)
    # segment-disk distances for every pair, vectorised over a block of start points at a time (the
    # same element-wise arithmetic; a block keeps the arrays in cache, the whole P x P x disks did not)
    b = P[None, :, None, :]
    c = np.stack([world.obs_x, world.obs_y], axis=1)[None, None, :, :]
    free = np.empty((len(P), len(P)), dtype=bool)
    for lo in range(0, len(P), 64):
        a = P[lo:lo + 64, None, None, :]
        e = b - a
        ll = np.maximum((e * e).sum(-1), 1e-300)
        s = np.clip(((c - a) * e).sum(-1) / ll, 0.0, 1.0)
        q = a + s[..., None] * e - c
        free[lo:lo + 64] = (np.sqrt((q * q).sum(-1)) >= world.obs_r[None, None, :]).all(-1)
    w = np.hypot(P[:, None, 0] - P[None, :, 0], P[:, None, 1] - P[None, :, 1])
    dist = np.full(len(P), math.inf)
    dist[0] = 0.0
    heap = [(0.0, 0)]
    while heap:
        du, u = heapq.heappop(heap)
        if du > dist[u]:
            continue
        nd = du + w[u]
        better = free[u] & (nd < dist)
        for v in np.nonzero(better)[0]:
            dist[v] = nd[v]
            heapq.heappush(heap, (nd[v], int(v)))
    return dist[1], 1.0 / math.cos(step / 2.0)


def some_worlds(clutter, n, *extra):
    settings = settings_for("static15", *extra)
    return [w for _, _, w in iter_worlds(settings, "test-shortest", f"c{clutter}", [{"clutter": clutter, "worlds": n}],
                                         0)]


def test_random_worlds_lie_between_euclid_and_a_sampled_feasible_path():
    checked = 0
    for clutter in (0.15, 0.5):
        for world in some_worlds(clutter, 6):
            exact = sp.shortest_of_world(world)
            upper, factor = sampled_upper_bound(world)
            euclid = world.optimal_distance
            if math.isinf(exact):
                assert math.isinf(upper)
                continue
            assert exact >= euclid - 1e-9
            # the sampled graph only has feasible paths: never shorter than the exact optimum,
            # and within its chord factor of it
            assert exact <= upper + 1e-9
            assert upper <= exact * factor + 1e-6
            checked += exact > euclid + 1e-6
    assert checked >= 5  # enough worlds where the obstacles really lengthen the path


def test_the_path_is_collision_free_and_as_long_as_its_length():
    for world in some_worlds(0.5, 10):
        d, line = sp.path_of_world(world)
        if math.isinf(d):
            continue
        seg = np.diff(line, axis=0)
        length = np.hypot(seg[:, 0], seg[:, 1]).sum()
        assert length == pytest.approx(d, rel=2e-3)  # arcs drawn as chords, slightly short
        assert length <= d + 1e-9
        fine = np.concatenate([a + np.linspace(0, 1, 20)[:, None] * (b - a) for a, b in zip(line[:-1], line[1:])])
        gap = np.hypot(fine[:, None, 0] - world.obs_x, fine[:, None, 1] - world.obs_y) - world.obs_r
        assert gap.min() > -1e-2  # chords of arcs cut in by at most r (1 - cos(step / 2))
        assert (fine >= -1e-9).all() and (fine[:, 0] <= world.width + 1e-9).all()


def test_jit_and_py_func_agree_on_random_worlds():
    for clutter, extra in ((0.15, ()), (0.5, ()), (0.3, ("world.radius_min=1.0", "world.radius_max=3.0"))):
        for world in some_worlds(clutter, 4, *extra):
            args = (world.obs_x, world.obs_y, world.obs_r, *map(float, world.start), *map(float, world.goal),
                    float(world.width), float(world.height))
            d1, p1 = sp.shortest_path(*args)
            d2, p2 = sp.shortest_path.py_func(*args)
            assert d1 == pytest.approx(d2, rel=1e-12) or (math.isinf(d1) and math.isinf(d2))
            assert p1.shape == p2.shape
            np.testing.assert_allclose(p1, p2, rtol=1e-12, atol=1e-12)


def test_helpers_agree_with_their_py_func():
    ox, oy, orad = np.array([10.0, 13.0, 48.0]), np.array([10.0, 10.0, 25.0]), np.array([2.0, 2.0, 4.0])
    out = [np.zeros((3, 7)), np.zeros((3, 7)), np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.bool_)]
    out_py = [np.zeros((3, 7)), np.zeros((3, 7)), np.zeros(3, dtype=np.int64), np.zeros(3, dtype=np.bool_)]
    sp.blocked_intervals(ox, oy, orad, 50.0, 50.0, *out)
    sp.blocked_intervals.py_func(ox, oy, orad, 50.0, 50.0, *out_py)
    for a, b in zip(out, out_py):
        np.testing.assert_allclose(a, b, rtol=1e-14)
    # disk 0 is blocked by disk 1 around angle 0 (half-width acos(3/4)); disk 2 by the right wall
    assert out[2].tolist() == [1, 1, 1]
    assert out[1][0, 0] == pytest.approx(2 * math.acos(0.75))
    assert out[1][2, 0] == pytest.approx(2 * math.acos(0.5))
    assert sp.point_blocked(0, 0.0, *out) and not sp.point_blocked(0, math.pi, *out)
    assert sp.arc_free(0, 1.0, 1.0, *out) and not sp.arc_free(0, 6.0, 1.0, *out)
    assert sp.arc_free.py_func(0, 6.0, 1.0, *out) == sp.arc_free(0, 6.0, 1.0, *out)


def test_result_rows_carry_the_shortest_distance():
    settings = settings_for("static15", "world.clutter=0.5")
    rows, _, _ = run_sequence(settings, "test-shortest", "rows", [{"clutter": 0.5, "worlds": 6}], 0, "static15")
    for row in rows:
        assert row["shortest_distance"] >= row["optimal_distance"] - 1e-9
        if math.isfinite(row["shortest_distance"]):
            assert row["actual_shortest_ratio"] == pytest.approx(row["distance"] / row["shortest_distance"])
            assert row["actual_shortest_ratio"] <= row["actual_optimal_ratio"] + 1e-12
    off = settings_for("static15", "world.clutter=0.5", "world.shortest_path=false")
    rows_off, _, _ = run_sequence(off, "test-shortest", "rows", [{"clutter": 0.5, "worlds": 2}], 0, "static15")
    assert all(math.isnan(r["shortest_distance"]) and math.isnan(r["actual_shortest_ratio"]) for r in rows_off)
    # the steps and distances do not depend on the extra columns
    assert [r["steps"] for r in rows_off] == [r["steps"] for r in rows[:2]]


def test_a_world_file_override_is_solved_once_per_sequence():
    world = World(50.0, 50.0, np.array([5.0, 25.0]), np.array([45.0, 25.0]), np.array([25.0]), np.array([25.0]),
                  np.array([5.0]))
    settings = settings_for("static15")
    rows, _, _ = run_sequence(settings, "test-shortest", "file", [{"clutter": 0.15, "worlds": 3}], 0, "static15",
                              world_override=world)
    expected = 2.0 * math.sqrt(375.0) + 5.0 * (math.pi - 2.0 * math.acos(0.25))
    assert [r["shortest_distance"] for r in rows] == pytest.approx([expected] * 3)


def test_packed_blocked_arcs_equal_the_dense_ones():
    for clutter, extra in ((0.5, ()), (0.3, ("world.radius_min=1.0", "world.radius_max=3.0"))):
        for world in some_worlds(clutter, 4, *extra):
            n = world.obs_x.shape[0]
            dense = [np.zeros((n, n + 4)), np.zeros((n, n + 4)), np.zeros(n, dtype=np.int64),
                     np.zeros(n, dtype=np.bool_)]
            sp.blocked_intervals(world.obs_x, world.obs_y, world.obs_r, world.width, world.height, *dense)
            offsets, starts, widths, full = sp.blocked_intervals_sparse(world.obs_x, world.obs_y, world.obs_r,
                                                                        world.width, world.height)
            assert np.array_equal(np.diff(offsets), dense[2]) and np.array_equal(full, dense[3])
            for i in range(n):
                k = dense[2][i]
                assert np.array_equal(starts[offsets[i]:offsets[i + 1]], dense[0][i, :k])
                assert np.array_equal(widths[offsets[i]:offsets[i + 1]], dense[1][i, :k])
                t = float(i)  # some angle: the packed and dense predicates agree
                assert sp.point_blocked_in(t, starts, widths, offsets[i], offsets[i + 1], full[i]) == \
                    sp.point_blocked(i, t, *dense)


def test_shortest_memory_bound_by_hand():
    # 3 obstacles: 4 * 3 + 2 * 3 * 2 = 24 candidate segments; 4 * 3 + 3 * 2 = 18 blocked arcs at most
    assert sp.candidate_segments(3) == 24
    assert sp.shortest_memory_bound(3) == sp.BYTES_PER_SEGMENT * 24 + 16 * 18 + 64 * 3
