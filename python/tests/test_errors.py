"""Bad input raises im2path.Error with one line naming the problem; nothing panics."""

import threading

import numpy as np
import pytest

import im2path


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: im2path.AlDmp.fit(np.array([[0.0, 0.0], [np.nan, 1.0]])), r"points\[1, 0\] is not finite"),
        (lambda: im2path.AlDmp.fit(np.zeros((0, 2))), "points is empty"),
        (lambda: im2path.AlDmp.from_vec(np.zeros(10)), "10"),
        (lambda: im2path.TimeDmp.fit(np.zeros((50, 2))), "301"),
        (lambda: im2path.Config(n_basis=0), "n_basis must be at least 1"),
        (lambda: im2path.Config(tau=1.0, dt=0.3), "whole multiple"),
        (lambda: im2path.sensitivity_matrix(np.linspace(0, 1, 5), kind="spline"), 'kind must be "aldmp" or "time"'),
        (lambda: im2path.dtw(np.zeros((0, 2)), np.zeros((3, 2))), "sequence a is empty"),
        (lambda: im2path.dtw(np.zeros((3, 2)), np.zeros((3, 3))), "point dimensions differ: 2 vs 3"),
        (lambda: im2path.dtw(np.zeros((3, 2)), np.full((3, 2), np.inf)), "not finite"),
        (lambda: im2path.generate("mnist", 2), "unknown dataset kind"),
        (lambda: im2path.generate("smnist", 0), "per_digit 0 is out of range"),
        (lambda: im2path.generate("smnist", 2, [0, 11]), "11"),
        (lambda: im2path.generate("smnist", 2, sizes=[60]), "has no background"),
        (lambda: im2path.Model.load("/nonexistent/model"), "/nonexistent/model/best.safetensors"),
        (lambda: im2path.Model.load().predict(np.zeros((8, 8), np.uint8)), "at least 16"),
        (lambda: im2path.Model.load().predict(np.zeros((40, 40, 3), np.uint8)), "2-D gray array"),
        (lambda: im2path.Model.load().predict(np.full((40, 40), 2.0)), r"in \[0, 1\]"),
        (lambda: im2path.robot.sample(im2path.AlDmp.fit([[0, 0], [1, 1], [2, 0]])), "exactly one of duration"),
        (lambda: im2path.robot.sample(im2path.AlDmp.fit([[0, 0], [1, 1], [2, 0]]), duration=1.0, dt=0.0), "controller step must be finite and positive"),
    ],
)
def test_bad_input_raises_one_line(call, message):
    with pytest.raises(im2path.Error, match=message) as info:
        call()
    assert "\n" not in str(info.value)


def test_a_missing_model_file_is_named(tmp_path):
    (tmp_path / "best.safetensors").write_bytes(b"not a checkpoint")
    with pytest.raises(im2path.Error, match=str(tmp_path / "best.safetensors")):
        im2path.Model.load(str(tmp_path))


def test_calls_from_threads_give_the_same_results():
    rng = np.random.default_rng(0)
    pairs = [(rng.normal(size=(300, 2)), rng.normal(size=(280, 2))) for _ in range(4)]
    expected = [im2path.dtw(a, b).cost for a, b in pairs]
    got = [None] * 4

    def work(i):
        got[i] = im2path.dtw(*pairs[i]).cost

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert got == expected
