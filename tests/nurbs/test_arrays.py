import numpy as np

from toonstudio.nurbs.arrays import nonzero2


def test_nonzero2_is_numpys_nonzero():
    rng = np.random.default_rng(0)
    for shape, share in (((37, 53), 0.05), ((1, 9), 0.5), ((6, 1), 1.0), ((4, 5), 0.0)):
        mask = rng.random(shape) < share
        for m in (mask, mask.T, mask[:, ::-1]):                    # views too, any strides
            rows, cols = nonzero2(m)
            expected = np.nonzero(m)
            np.testing.assert_array_equal(rows, expected[0])
            np.testing.assert_array_equal(cols, expected[1])
