"""Focus (space-to-depth) and its inverse: YOLOv5 channel order, exact inversion, clear errors."""

import pytest
import torch

from sacfae.modules import Focus, InverseFocus, focus, inverse_focus


def test_focus_order_on_a_hand_made_2x2_block():
    # x = [[a, b], [c, d]]: YOLOv5 order is (even row, even col), (odd row, even col),
    # (even row, odd col), (odd row, odd col) = a, c, b, d.
    x = torch.tensor([[[[1.0, 2.0], [3.0, 4.0]]]])
    assert focus(x).flatten().tolist() == [1.0, 3.0, 2.0, 4.0]


def test_focus_matches_yolov5_slicing_with_channels():
    x = torch.arange(2 * 3 * 4 * 6, dtype=torch.float32).reshape(2, 3, 4, 6)
    ref = torch.cat([x[..., ::2, ::2], x[..., 1::2, ::2], x[..., ::2, 1::2], x[..., 1::2, 1::2]], 1)
    y = Focus()(x)
    assert y.shape == (2, 12, 2, 3)
    assert torch.equal(y, ref)
    # channel c of block k comes from input channel c
    assert torch.equal(y[:, 3 + 1], x[:, 1, 1::2, ::2])


@pytest.mark.parametrize("shape", [(1, 1, 2, 2), (3, 4, 120, 160), (2, 5, 3, 8, 6)])
def test_inverse_is_exact(shape):
    x = torch.randn(shape)
    assert torch.equal(inverse_focus(focus(x)), x)
    y = torch.randn(*shape[:-3], 4 * shape[-3], shape[-2] // 2 or 1, shape[-1] // 2 or 1)
    assert torch.equal(focus(InverseFocus()(y)), y)


def test_odd_sizes_and_bad_channels_raise():
    with pytest.raises(ValueError, match="even height and width.*H=15"):
        focus(torch.zeros(1, 4, 15, 20))
    with pytest.raises(ValueError, match="divisible by 4"):
        inverse_focus(torch.zeros(1, 6, 4, 4))
    with pytest.raises(ValueError, match=r"\(\.\.\., C, H, W\)"):
        focus(torch.zeros(4, 4))
