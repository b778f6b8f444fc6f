import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from lab.agent.support import (
    from_two_hot,
    h_inverse,
    h_transform,
    logits_to_scalar,
    scalar_to_support,
    two_hot,
)


def test_h_transform_known_values():
    np.testing.assert_allclose(
        h_transform(jnp.array([0.0, 3.0, -8.0])), [0.0, 1.0 + 0.003, -2.0 - 0.008], rtol=1e-6
    )


@settings(max_examples=50, deadline=None)
@given(st.floats(-1e4, 1e4))
def test_h_inverse_round_trip(x):
    y = h_inverse(h_transform(jnp.float32(x)))
    assert abs(float(y) - x) <= 1e-3 * max(1.0, abs(x))


def test_two_hot_round_trip_and_shape():
    x = jnp.array([-5.0, -2.3, 0.0, 0.5, 4.99, 5.0])
    enc = two_hot(x, 5)
    assert enc.shape == (6, 11)
    np.testing.assert_allclose(enc.sum(-1), 1.0, rtol=1e-6)
    assert float(enc.min()) >= 0.0
    assert int((enc[2] > 0).sum()) == 1  # an integer is one-hot
    np.testing.assert_allclose(from_two_hot(enc, 5), x, atol=1e-5)


def test_two_hot_clips_out_of_range():
    np.testing.assert_allclose(from_two_hot(two_hot(jnp.array([-30.0, 30.0]), 5), 5), [-5, 5])


def test_scalar_support_round_trip_through_logits():
    x = jnp.array([-40.0, -1.0, 0.0, 7.5, 100.0])
    logits = jnp.log(scalar_to_support(x, 20) + 1e-12)
    np.testing.assert_allclose(logits_to_scalar(logits, 20), x, rtol=1e-3, atol=1e-3)


def test_auto_bound_holds_four_times_the_largest_return():
    from lab.agent.support import auto_bound, symlog

    assert auto_bound(1.0, 0.99) == 6.0  # classic control: |r| <= 1, horizon 100
    for scale, discount in [(1.0, 0.99), (50.0, 0.99), (0.01, 0.9), (3.0, 0.997), (1.0, 1.0)]:
        b = auto_bound(scale, discount)
        largest = scale / max(1.0 - discount, 1e-4)
        assert b == int(b) and b >= 1.0
        lowest = float(symlog(jnp.float32(4 * largest)))
        assert lowest <= b < lowest + 1
    assert auto_bound(1e3, 0.99) > auto_bound(1.0, 0.99) > auto_bound(0.01, 0.99)
