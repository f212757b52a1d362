"""Left-right consistent decompositions (clid/stereo.py): the right capture is kept, the
flash share follows the left view where the views match, and the matcher finds a known shift."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lightning_pipe.clid import stereo
from lightning_pipe.errors import ConfigError

COLOUR = np.array([1.0, 0.9, 0.8], np.float32)


def _texture(h=120, w=200, seed=0):
    rng = np.random.default_rng(seed)
    import cv2

    noise = rng.random((h // 4, w // 4)).astype(np.float32)
    return cv2.resize(noise, (w, h), interpolation=cv2.INTER_CUBIC).clip(0, 1)


def _pair(shift=12, seed=0):
    """A fronto-parallel plane at constant disparity: right pixel x sees left pixel x+shift."""
    right = _texture(seed=seed)
    left = np.concatenate([_texture(seed=seed + 1)[:, :shift], right[:, :-shift]], axis=1)
    return left, right


def test_matcher_finds_a_known_shift():
    left, right = _pair(shift=12)
    d = stereo.right_view_disparity(np.rint(255 * left).astype(np.uint8),
                                    np.rint(255 * right).astype(np.uint8))
    inner = d[10:-10, 10:200 - 64 - 5]   # SGBM leaves the last max_disparity columns unmatched
    assert np.isfinite(inner).mean() > 0.8
    assert np.nanmedian(inner) == pytest.approx(12.0, abs=0.5)


def test_warp_samples_the_left_pixel_the_disparity_names():
    values = np.arange(20, dtype=np.float32).reshape(1, 20).repeat(3, axis=0)
    d = np.full((3, 20), 2.0, np.float32)
    d[0, 5] = np.nan
    warped, valid = stereo.warp_left_to_right(values[..., None], d)
    assert warped[1, 4, 0] == pytest.approx(6.0)
    assert not valid[0, 5] and not valid[1, 19] and valid[1, 17]


@settings(deadline=None, max_examples=25)
@given(st.floats(0.1, 1.0), st.sampled_from([1, 3]), st.integers(0, 2**16))
def test_right_capture_is_kept_and_ambient_stays_non_negative(level, channels, seed):
    rng = np.random.default_rng(seed)
    h, w = 8, 16
    a_l, a_r = rng.random((h, w, 3), np.float32), rng.random((h, w, 3), np.float32)
    s_l, s_r = rng.random((h, w, channels), np.float32), rng.random((h, w, channels), np.float32)
    d = rng.uniform(-2, 6, (h, w)).astype(np.float32)
    d[rng.random((h, w)) < 0.2] = np.nan
    a, s, _ = stereo.consistent_right(a_l, s_l, a_r, s_r, COLOUR, level, d)
    assert a.shape == a_r.shape and s.shape == s_r.shape
    assert (a >= 0).all() and (s >= 0).all()
    before = a_r + level * s_r * COLOUR
    after = a + level * s * COLOUR
    np.testing.assert_allclose(after, before, rtol=1e-4, atol=1e-5)


def test_flash_share_follows_the_left_view_and_unmatched_pixels_keep_their_own():
    h, w = 4, 10
    a_l = np.full((h, w, 3), 0.2, np.float32)
    s_l = np.full((h, w, 3), 0.4, np.float32)           # left share = 0.5·0.4c / (0.2 + 0.5·0.4c)
    a_r = np.full((h, w, 3), 0.3, np.float32)           # right split wrongly: more ambient
    s_r = np.full((h, w, 3), 0.2, np.float32)
    d = np.zeros((h, w), np.float32)
    d[:, 0] = np.nan
    a, s, stats = stereo.consistent_right(a_l, s_l, a_r, s_r, COLOUR, 0.5, d)
    share_l = stereo.flash_share(a_l, s_l, COLOUR, 0.5)
    np.testing.assert_allclose(stereo.flash_share(a, s, COLOUR, 0.5)[:, 1:], share_l[:, 1:],
                               rtol=1e-5)
    np.testing.assert_allclose(a[:, 0], a_r[:, 0])
    np.testing.assert_allclose(s[:, 0], s_r[:, 0])
    assert stats["matched_fraction"] == pytest.approx(0.9)
    assert stats["share_disagreement_median"] > 0.05


def test_consistent_views_relight_alike_at_every_level():
    """After the re-split, a relit right frame equals the warped relit left frame wherever the
    captures agree (same scene point, same radiance) — at every level, not just the capture's."""
    h, w = 6, 30
    rng = np.random.default_rng(1)
    a_l = rng.random((h, w, 3), np.float32)
    s_l = rng.random((h, w, 3), np.float32)
    d = np.full((h, w), 3.0, np.float32)
    # the right camera records the same points: its capture is the left capture shifted
    cap_l = a_l + 0.5 * s_l * COLOUR
    cap_r, valid = stereo.warp_left_to_right(cap_l, d)
    a_r, s_r = 0.8 * cap_r, 0.2 * cap_r / (0.5 * COLOUR)  # CLID's own right split: other shares
    a, s, _ = stereo.consistent_right(a_l, s_l, a_r, s_r, COLOUR, 0.5, d)
    for k in (0.0, 0.2, 1.0):
        relit_l, _ = stereo.warp_left_to_right(a_l + k * s_l * COLOUR, d)
        relit_r = a + k * s * COLOUR
        np.testing.assert_allclose(relit_r[valid], relit_l[valid], rtol=1e-4, atol=1e-5)


def test_bad_settings_name_the_key():
    with pytest.raises(ConfigError, match="max_disparity"):
        stereo.StereoMatch(max_disparity=20)
    with pytest.raises(ConfigError, match="block"):
        stereo.StereoMatch(block=4)
    with pytest.raises(ValueError):
        stereo.consistent_right(*(np.ones((2, 2, 3), np.float32),) * 4, COLOUR, 0.0,
                                np.zeros((2, 2), np.float32))


def test_matcher_refuses_frames_narrower_than_its_disparity_range():
    match = stereo.StereoMatch(max_disparity=64, block=5)
    assert match.fits(67) and not match.fits(66)   # OpenCV needs width - 64 > 5 // 2
    narrow = np.zeros((24, 66), np.uint8)
    with pytest.raises(ValueError, match="too narrow"):
        stereo.right_view_disparity(narrow, narrow, match)
