"""The CPU stand-ins compute what torchvision's pieces compute."""

from collections import OrderedDict

import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from tiny import TINY_LATENT
from torchvision.models.detection.mask_rcnn import MaskRCNNPredictor
from torchvision.models.detection.roi_heads import paste_masks_in_image

from segmentation.fast_heads import MaskPredictor, paste_masks
from segmentation.latent import BiasInjection, ConvInjection

ROWS, COLS = 40, 56


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 40))
def test_paste_equals_torchvisions(seed, count):
    g = torch.Generator().manual_seed(seed)
    masks = torch.rand(count, 1, 28, 28, generator=g)
    corner = torch.rand(count, 2, generator=g) * torch.tensor([COLS, ROWS])
    size = torch.rand(count, 2, generator=g) * 40 + 0.2
    boxes = torch.cat([corner, corner + size], 1)
    boxes[:, 0::2] = boxes[:, 0::2].clamp(0, COLS)  # detections are clipped to the image
    boxes[:, 1::2] = boxes[:, 1::2].clamp(0, ROWS)
    ours = paste_masks(masks, boxes, (ROWS, COLS))
    theirs = paste_masks_in_image(masks, boxes, (ROWS, COLS))
    assert ours.shape == theirs.shape == (count, 1, ROWS, COLS)
    assert torch.allclose(ours, theirs, atol=1e-5)


def test_paste_of_no_masks_is_empty():
    assert paste_masks(torch.zeros(0, 1, 28, 28), torch.zeros(0, 4), (ROWS, COLS)).shape == (
        0, 1, ROWS, COLS)


def test_mask_predictor_equals_torchvisions_over_chunks():
    torch.manual_seed(0)
    theirs = MaskRCNNPredictor(8, 8, 2)
    ours = MaskPredictor(8, 8, 2)
    ours.load_state_dict(theirs.state_dict())
    x = torch.randn(2 * MaskPredictor.CHUNK + 5, 8, 14, 14)
    assert torch.allclose(ours(x), theirs(x), atol=1e-5)
    assert ours(x[:0]).shape == (0, 2, 28, 28)


def test_the_papers_injection_equals_its_convs_of_tiled_z_and_broadcasts_one_image():
    torch.manual_seed(0)
    injection = ConvInjection(TINY_LATENT.fpn_channels, TINY_LATENT)
    torch.nn.init.normal_(injection.last.bias)
    f = torch.randn(1, TINY_LATENT.fpn_channels, 6, 9)
    z = torch.randn(3, TINY_LATENT.latent_dim)
    out = injection(OrderedDict(a=f), z)["a"]
    tiled = z[:, :, None, None].expand(-1, -1, 6, 9)
    hidden = torch.relu(injection.first(torch.cat([f.expand(3, -1, -1, -1), tiled], 1)))
    assert out.shape == (3, TINY_LATENT.fpn_channels, 6, 9)
    assert torch.allclose(out, f + injection.last(hidden), atol=1e-4)


def test_the_bias_injection_equals_the_conv_of_tiled_z_and_broadcasts_one_image():
    torch.manual_seed(0)
    injection = BiasInjection(TINY_LATENT.fpn_channels, TINY_LATENT)
    torch.nn.init.normal_(injection.conv.weight)
    torch.nn.init.normal_(injection.conv.bias)
    f = torch.randn(1, TINY_LATENT.fpn_channels, 6, 9)
    z = torch.randn(3, TINY_LATENT.latent_dim)
    out = injection(OrderedDict(a=f), z)["a"]
    tiled = z[:, :, None, None].expand(-1, -1, 6, 9)
    direct = injection.conv(torch.cat([f.expand(3, -1, -1, -1), tiled], 1))
    assert out.shape == (3, TINY_LATENT.fpn_channels, 6, 9)
    assert torch.allclose(out, direct, atol=1e-4)
