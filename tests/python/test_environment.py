"""The environment from Python: the unilateral spring of eq. (15) and the seeded sensor noise."""

from __future__ import annotations

import numpy as np
import pytest

import iaac


def test_unilateral_spring_pushes_and_never_pulls():
    spring = iaac.Spring([27_000, 1000, 500, 10, 10, 10])
    xe = np.zeros(6)
    pressed = spring.force(xe, np.full(6, -0.001))  # 1 mm into the surface on every axis
    np.testing.assert_allclose(pressed, [27.0, 1.0, 0.5, 0.01, 0.01, 0.01])
    np.testing.assert_array_equal(spring.force(xe, np.full(6, 0.001)), np.zeros(6))
    bilateral = iaac.Spring(27_000, contact="bilateral")
    assert bilateral.force(xe, np.full(6, 0.001))[0] == pytest.approx(-27.0)


def test_noise_is_bounded_seeded_and_of_the_asked_width():
    a = iaac.UniformNoise([0.2, 0.2, 0.2, 0.0, 0.02, 0.02], seed=3).sample(20_000)
    b = iaac.UniformNoise([0.2, 0.2, 0.2, 0.0, 0.02, 0.02], seed=3).sample(20_000)
    c = iaac.UniformNoise([0.2, 0.2, 0.2, 0.0, 0.02, 0.02], seed=4).sample(20_000)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(np.abs(a[:, :3]) <= 0.2) and np.all(a[:, 3] == 0.0)
    # a uniform variable on [−w, w) has variance w²/3
    assert np.var(a[:, 0]) == pytest.approx(0.2**2 / 3, rel=0.05)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: iaac.Spring(-1.0), "ke"),
        (lambda: iaac.Spring([1.0, 2.0]), "ke"),
        (lambda: iaac.Spring(1.0, contact="glue"), "contact"),
        (lambda: iaac.UniformNoise(-0.1), "amplitude"),
        (lambda: iaac.UniformNoise(0.1, seed=-1), "seed"),
        (lambda: iaac.Spring(1.0).force(np.zeros(5), np.zeros(6)), "xe"),
    ],
)
def test_bad_environments_are_refused_by_name(make, match):
    with pytest.raises(ValueError, match=match):
        make()
