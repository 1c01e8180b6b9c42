import numpy as np

from toonstudio.nurbs.arrays import dots, nonzero2, norms


def test_nonzero2_is_numpys_nonzero():
    rng = np.random.default_rng(0)
    for shape, share in (((37, 53), 0.05), ((1, 9), 0.5), ((6, 1), 1.0), ((4, 5), 0.0)):
        mask = rng.random(shape) < share
        for m in (mask, mask.T, mask[:, ::-1]):                    # views too, any strides
            rows, cols = nonzero2(m)
            expected = np.nonzero(m)
            np.testing.assert_array_equal(rows, expected[0])
            np.testing.assert_array_equal(cols, expected[1])


def test_dots_and_norms_are_numpys_sums_bit_for_bit():
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(7, 11, 3)), rng.normal(size=(11, 3))       # broadcast, as the callers do
    np.testing.assert_array_equal(dots(a, b), (a * b).sum(-1))
    x, y = a[:, :5], a[:, 1::2]                                         # views, other strides
    np.testing.assert_array_equal(dots(x, y), (x * y).sum(-1))
    np.testing.assert_array_equal(norms(a), np.linalg.norm(a, axis=-1))
