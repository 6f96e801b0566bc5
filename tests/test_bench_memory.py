"""The library-size curve of ``sins bench`` (``sins_cli.run.bench_memory.memory_curve``)."""

from sins_cli.run import bench_memory as B


def test_the_repeats_run_in_rounds_each_keeping_its_fastest(monkeypatch):
    """Every point is timed once per round, in turn (D101), and keeps its fastest round. Control: timing each point's
    repeats one after another (the order before D101) is another order, which this test would reject."""
    calls = []
    times = {("a", 20): [3.0, 1.0, 2.0], ("b", 1000): [5.0, 6.0, 4.0]}

    def timed(settings, saved, worlds):
        key = settings
        calls.append(key)
        return times[key][sum(1 for c in calls if c == key) - 1], {"worlds": worlds}, saved

    monkeypatch.setattr(B, "_timed", timed)
    points = [("a", 20), ("b", 1000)]
    best = B.timed_rounds(points, {p: (p, "lib") for p in points}, 7, 3)
    assert calls == points * 3
    assert calls != [p for p in points for _ in range(3)]
    assert {p: v[0] for p, v in best.items()} == {("a", 20): 1.0, ("b", 1000): 4.0}
    assert all(v[1] == {"worlds": 7} for v in best.values())


def test_a_small_quick_curve_has_its_keys_and_the_exact_memory_the_flat_rows():
    """Two small libraries, flat and columnar, quick: every key, the columnar memory's rows the flat memory's
    (its retrievals are exact), and each time over the smallest flat one's."""
    out = B.memory_curve(True, sizes=(5, 10), memories=("flat", "columnar"))
    for size in (5, 10):
        assert out[f"{size}_same_rows"] is True
        for m in ("flat", "columnar"):
            assert out[f"{size}_{m}_ms_per_world"] > 0 and out[f"{size}_{m}_retrieval_us"] > 0
            assert 0 < out[f"{size}_{m}_cases"] <= size
            ratio = out[f"{size}_{m}_ms_per_world"] / out["5_flat_ms_per_world"]
            assert abs(out[f"{size}_{m}_over_smallest_flat"] - ratio) < 1e-12
    assert out["5_flat_over_smallest_flat"] == 1.0
