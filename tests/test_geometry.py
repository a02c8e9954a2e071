import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from mapcli import geometry

quats = arrays(np.float64, (4,), elements=st.floats(-1, 1)).filter(
    lambda q: np.linalg.norm(q) > 0.1)


def test_multiply_matches_rotation_matrices():
    rng = np.random.default_rng(0)
    a, b = geometry.normalize(rng.normal(size=(2, 4)))
    np.testing.assert_allclose(geometry.to_matrix(geometry.multiply(a, b)),
                               geometry.to_matrix(a) @ geometry.to_matrix(b), atol=1e-12)


def test_conjugate_is_inverse():
    q = geometry.normalize(np.array([0.1, -0.4, 0.3, 0.8]))
    np.testing.assert_allclose(geometry.multiply(geometry.conjugate(q), q), [0, 0, 0, 1],
                               atol=1e-12)


@given(quats)
def test_canonical_has_nonnegative_w_and_same_rotation(q):
    q = geometry.normalize(q)
    c = geometry.canonical(-q)
    assert c[3] >= 0
    np.testing.assert_allclose(geometry.to_matrix(c), geometry.to_matrix(q), atol=1e-12)


def test_slerp_across_sign_flips_keeps_unit_norm():
    # Rotation about z from 0 to 90 degrees, every other sample negated.
    angles = np.linspace(0, np.pi / 2, 11)
    q = np.column_stack([np.zeros(11), np.zeros(11), np.sin(angles / 2), np.cos(angles / 2)])
    q[1::2] *= -1
    t = np.arange(11.0)
    out = geometry.slerp(t, q, np.linspace(0, 10, 101))
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    # Halfway between samples 0 and 1 is the rotation by 4.5 degrees.
    half = geometry.canonical(out[5])
    np.testing.assert_allclose(half, [0, 0, np.sin(np.pi / 80), np.cos(np.pi / 80)], atol=1e-12)


@settings(max_examples=50)
@given(st.lists(quats, min_size=2, max_size=8))
def test_slerp_keeps_endpoints(qs):
    q = geometry.normalize(np.array(qs))
    t = np.arange(len(q), dtype=float)
    out = geometry.slerp(t, q, np.array([0.0, t[-1]]))
    aligned = geometry.align_hemispheres(q)
    np.testing.assert_allclose(out[0], aligned[0], atol=1e-9)
    np.testing.assert_allclose(out[1], aligned[-1], atol=1e-9)
