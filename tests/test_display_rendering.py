"""acbook.book.display's picture helpers for chapter 11: the strip re-laid in rows, and the sentence on
where and why a rendered episode ends."""

import io

import numpy as np
import pytest
from PIL import Image

from acbook.book.display import episode_ending, strip_grid


def _strip(colors, w=5, h=3, gap=4) -> bytes:
    """A strip as acbook.render.write_strip draws it: frames of one colour each, grey gaps."""
    out = Image.new("RGB", (len(colors) * w + gap * (len(colors) - 1), h), (128, 128, 128))
    for i, c in enumerate(colors):
        out.paste(Image.new("RGB", (w, h), c), (i * (w + gap), 0))
    buf = io.BytesIO()
    out.save(buf, format="PNG")
    return buf.getvalue()


def test_the_frames_keep_their_pixels_in_rows_of_columns():
    colors = [(255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 0), (0, 255, 255)]
    grid = np.asarray(Image.open(io.BytesIO(strip_grid(_strip(colors), 5, columns=2))))
    assert grid.shape == (3 * 3 + 2 * 4, 2 * 5 + 4, 3)        # 3 rows, 2 columns, 4-pixel gaps
    for i, c in enumerate(colors):
        r, k = divmod(i, 2)
        tile = grid[r * 7:r * 7 + 3, k * 9:k * 9 + 5]
        assert (tile == c).all(), f"frame {i}"
    assert (grid[14:17, 9:14] == 128).all()                   # the sixth cell is empty


def test_a_strip_that_is_not_that_many_frames_is_refused():
    with pytest.raises(ValueError, match="not 4 frames 4 pixels apart"):
        strip_grid(_strip([(0, 0, 0)] * 3), 4)


def test_where_a_humanoid_episode_ends_and_why():
    fell = {"env_id": "Humanoid-v5", "episode": {"steps": 243}}
    # Humanoid-v5's documented defaults: healthy_z_range (1.0, 2.0), 1,000 steps per episode
    assert episode_ending(fell) == ("The episode ends after 243 of 1,000 steps: the torso's height left its "
                                    "healthy range (1.0, 2.0) m, which terminates the episode: the walker fell.")
    up = {"env_id": "Humanoid-v5", "episode": {"steps": 1000}}
    assert episode_ending(up) == "The episode runs to the time limit of 1,000 steps: the walker stays up."


def test_a_grid_wider_than_the_column_is_scaled_to_it():
    grid = Image.open(io.BytesIO(strip_grid(_strip([(9, 9, 9)] * 8, w=320, h=240), 8, columns=4, max_width=660)))
    assert grid.size == (660, round((2 * 240 + 4) * 660 / (4 * 320 + 3 * 4)))
