"""The CoordConv control: its fast forward is the 1 x 1 conv over [features, tiled z, x,
y] it stands for, it starts as the identity on the features, and a model builds with it."""

from collections import OrderedDict

import torch
import torch.nn.functional as F

from segmentation.latent_build import build_latent, check_config
from segmentation.latent_coords import CoordInjection, CoordsConfig, coordinate_maps


def test_the_forward_is_the_conv_over_features_tiled_z_and_coordinates():
    torch.manual_seed(0)
    config = CoordsConfig(latent_dim=5)
    injection = CoordInjection(6, config)
    with torch.no_grad():
        injection.conv.weight.normal_()
        injection.conv.bias.normal_()
    features = OrderedDict(a=torch.randn(3, 6, 4, 7), b=torch.randn(3, 6, 2, 3))
    z = torch.randn(3, 5)
    out = injection(features, z)
    for name, f in features.items():
        h, w = f.shape[-2:]
        stacked = torch.cat([f, z[:, :, None, None].expand(-1, -1, h, w),
                             coordinate_maps(h, w, f).expand(3, -1, -1, -1)], dim=1)
        torch.testing.assert_close(out[name], F.conv2d(stacked, injection.conv.weight,
                                                       injection.conv.bias))


def test_it_starts_near_the_identity_and_the_coordinates_span_the_map():
    torch.manual_seed(1)
    injection = CoordInjection(4, CoordsConfig(latent_dim=3,
                                               injection_init_std=0.0))
    f = torch.randn(2, 4, 5, 6)
    torch.testing.assert_close(injection(OrderedDict(a=f), torch.randn(2, 3))["a"], f)
    maps = coordinate_maps(5, 6, f)
    assert maps[0, 0, 0] == -1 and maps[0, 0, -1] == 1 and maps[1, -1, 0] == 1


def test_a_model_with_it_builds_and_samples():
    config = CoordsConfig()
    check_config(config)
    model = build_latent(config).eval()
    image = torch.rand(4, 64, 96)
    with torch.no_grad():
        samples = model.sample([image], 2, torch.Generator().manual_seed(0))
    assert len(samples) == 1 and len(samples[0]) == 2
