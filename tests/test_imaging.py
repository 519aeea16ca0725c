"""The golden-image helper itself: a regenerating run writes references but reports no passes, and
is refused under CI."""

import numpy as np
import pytest

import imaging
from imaging import assert_matches_golden, read_png


@pytest.fixture
def golden(tmp_path, monkeypatch):
    monkeypatch.setattr(imaging, "GOLDEN", tmp_path / "golden")
    monkeypatch.setattr(imaging, "OUTPUT", tmp_path / "output")
    (tmp_path / "golden").mkdir()
    monkeypatch.delenv("SVO_REGENERATE_GOLDEN", raising=False)
    monkeypatch.delenv("CI", raising=False)
    return tmp_path / "golden"


def picture(value=100):
    img = np.zeros((8, 12, 3), np.uint8)
    img[2:6, 3:9] = value
    return img


def test_regenerating_writes_the_reference_and_skips(golden, monkeypatch):
    monkeypatch.setenv("SVO_REGENERATE_GOLDEN", "1")
    with pytest.raises(pytest.skip.Exception, match="regenerated"):
        assert_matches_golden("pic", picture())
    np.testing.assert_array_equal(read_png(golden / "pic.png"), picture())
    # An existing, different reference is rewritten, and still nothing passes.
    with pytest.raises(pytest.skip.Exception, match="regenerated"):
        assert_matches_golden("pic", picture(200))
    np.testing.assert_array_equal(read_png(golden / "pic.png"), picture(200))


def test_regenerating_is_refused_under_ci(golden, monkeypatch):
    monkeypatch.setenv("SVO_REGENERATE_GOLDEN", "1")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(AssertionError, match="refused under CI"):
        assert_matches_golden("pic", picture())
    assert not (golden / "pic.png").exists()


def test_comparison_passes_on_a_match_and_fails_on_a_difference(golden):
    with pytest.raises(AssertionError, match="no golden image"):
        assert_matches_golden("pic", picture())
    from PIL import Image

    Image.fromarray(picture()).save(golden / "pic.png")
    assert_matches_golden("pic", picture())
    with pytest.raises(AssertionError, match="mean difference"):
        assert_matches_golden("pic", picture(200))
    assert (imaging.OUTPUT / "pic.actual.png").exists() and (imaging.OUTPUT / "pic.diff.png").exists()
    with pytest.raises(AssertionError, match="shape"):
        assert_matches_golden("pic", picture()[:4])
