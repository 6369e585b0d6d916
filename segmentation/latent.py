"""Latent-MaskRCNN (paper, section III-B and appendix): MaskRCNN plus three small modules.

- `LatentPrior` p(z|x): convolutions over the FPN levels, spatial mean, MLP -> N(mu, var).
- `LatentEncoder` q(z|x, y), training only: RoIAlign of each ground-truth box on the FPN
  plus its ground-truth mask, a small CNN per instance, a fully connected graph network
  over the instances, mean-pool, FC -> N(mu, var).
- The injection of z into every FPN level. `BiasInjection` is the form of the authors'
  public implementation: one 1 x 1 conv over [features, tiled z] whose output replaces
  the features. `ConvInjection` is the paper's text, "a few convolutional layers": two
  3 x 3 convs over [features, tiled z], added back to the features.
- `LatentMaskRCNN`: MaskRCNN's forward with z put in before the RPN, built from the three
  parts passed to it. In training it also returns `kl` (nats per image) and `kl_per_dim`;
  `sample(images, k)` runs the backbone once and decodes k prior samples as one batch;
  eval-mode `forward` decodes the prior mean (section IV-D).

The extensions (placed, spatial, truth path) live in modules of their own;
`segmentation.latent_build` makes a model from a config. Why each constant is what it is:
docs/LATENT.md.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.image_list import ImageList
from torchvision.ops import MultiScaleRoIAlign, roi_align

from segmentation.fast_heads import as_native
from segmentation.maskrcnn import ModelConfig

LOGVAR_RANGE = (-10.0, 6.0)  # clamped: exp() of a runaway log-variance overflows


# The paper's forms, by the injection: its public implementation's (segmentation.
# latent_reference), the shared budget form of that injection (today's `latent`), its text's.
PAPER_FORMS = {"levels": "reference", "bias": "shared", "convs": "text"}


@dataclass(frozen=True)
class LatentConfig(ModelConfig):
    """The paper's latent model, stored in every checkpoint: one global z, put into the
    features by one of the paper's injections, with the prior and encoder of its text
    (pooled, graph) or of its public implementation (levels, attention). An extension's
    config subclasses this and adds its own fields (segmentation.latent_truth, _placed,
    _spatial, _coords)."""

    latent_dim: int = 64  # the reference's z size
    encoder_width: int = 64
    graph_layers: int = 2
    prior_width: int = 128
    injection: str = "convs"  # a key of PAPER_FORMS
    injection_start: str = "default"  # "levels": torch's default init or "identity"
    injection_width: int = 64  # channels between the two 3 x 3 convs
    injection_gain: float = 0.3  # the residual branch starts small (docs/LATENT.md)
    injection_z_std: float = 1.0  # init std of the convs' weights on z (docs/LATENT.md)
    injection_tiled_z_std: float | None = None  # of the tiled z's weights alone, if set
    injection_init_std: float = 0.01  # "bias": init std of the z part of its 1 x 1 conv
    prior: str = "pooled"  # "pooled": the text's; "levels": the reference's
    encoder: str = "graph"  # "graph": the text's; "attention": the reference's
    encoder_roi: int = 32  # "attention": crop size (the reference's 64; docs/LATENT.md)
    encoder_node: int = 512  # "attention": node width
    attention_layers: int = 8  # "attention": layers over the image's nodes
    posterior_logvar_init: float = -4.0  # at 0 the posterior collapsed (docs/LATENT.md)

    @property
    def form(self) -> str:
        """Which latent model this config builds: one of PAPER_FORMS' values here, an
        extension's own name in a subclass (checkpoints store it; the registry checks a
        checkpoint against the name it is run under by it)."""
        return PAPER_FORMS.get(self.injection, "unknown")


def gaussian_kl(mu_q: Tensor, logvar_q: Tensor, mu_p: Tensor, logvar_p: Tensor) -> Tensor:
    """KL(N(mu_q, var_q) || N(mu_p, var_p)) per dimension, in nats."""
    return 0.5 * (logvar_p - logvar_q + (logvar_q.exp() + (mu_q - mu_p) ** 2) / logvar_p.exp()
                  - 1.0)


def gaussian_head(width: int, latent_dim: int, logvar_init: float, spread_means: bool,
                   per_cell: bool = False) -> nn.Linear | nn.Conv2d:
    """A linear layer (`per_cell`: a 1 x 1 conv) to (mu, logvar), the log-variance starting
    near `logvar_init`.

    `spread_means` keeps torch's default init for the mean rows (the encoder: its means
    differ between images from the start, so z carries information the decoder can learn
    to use); otherwise they start near 0 (the prior). A first run with the encoder's
    means started near 0 as well left z as noise: in 354 steps the injection's z weights
    grew from std 0.010 to 0.017 and the KL stayed at its starting 97 nats.
    """
    head = nn.Conv2d(width, 2 * latent_dim, 1) if per_cell else nn.Linear(width, 2 * latent_dim)
    with torch.no_grad():
        rows = slice(latent_dim, None) if spread_means else slice(None)
        nn.init.normal_(head.weight[rows], std=0.01)
        head.bias[rows] = 0.0
        head.bias[latent_dim:] = logvar_init
    return head


def split_gaussian(out: Tensor, dim: int = -1) -> tuple[Tensor, Tensor]:
    mu, logvar = out.chunk(2, dim=dim)
    return mu, logvar.clamp(*LOGVAR_RANGE)


def prior_convs(channels: int, out: int, kernel: int, groups: int) -> nn.Sequential:
    """The priors' conv stack: a 3 x 3 conv with GroupNorm, then a `kernel` conv to `out`
    channels, each with a ReLU. Its layer numbers are the checkpoints' parameter names
    (conv.0, conv.1, conv.3): keep the order."""
    return nn.Sequential(
        nn.Conv2d(channels, channels, 3, padding=1), nn.GroupNorm(groups, channels), nn.ReLU(),
        nn.Conv2d(channels, out, kernel, padding=kernel // 2), nn.ReLU())


class LatentPrior(nn.Module):
    """p(z|x) from the FPN maps: a shared conv per level, spatial means concatenated, MLP."""

    def __init__(self, channels: int, levels: int, config: LatentConfig) -> None:
        super().__init__()
        self.conv = prior_convs(channels, channels, 3, config.groups)
        self.mlp = nn.Sequential(nn.Linear(channels * levels, config.prior_width), nn.ReLU(),
                                 gaussian_head(config.prior_width, config.latent_dim, 0.0,
                                                spread_means=False))

    def forward(self, features: OrderedDict[str, Tensor]) -> tuple[Tensor, Tensor]:
        pooled = [self.conv(f).mean(dim=(2, 3)) for f in features.values()]
        return split_gaussian(self.mlp(torch.cat(pooled, dim=1)))


class GraphLayer(nn.Module):
    """One message-passing step on the fully connected graph of an image's instances."""

    def __init__(self, width: int) -> None:
        super().__init__()
        self.edge = nn.Sequential(nn.Linear(2 * width, width), nn.ReLU(), nn.Linear(width, width))
        self.node = nn.Sequential(nn.Linear(2 * width, width), nn.ReLU(), nn.Linear(width, width))

    def forward(self, nodes: Tensor) -> Tensor:
        n = len(nodes)
        pairs = torch.cat([nodes[:, None].expand(n, n, -1), nodes[None].expand(n, n, -1)], -1)
        messages = self.edge(pairs) * (1.0 - torch.eye(n, device=nodes.device))[..., None]
        incoming = messages.sum(dim=1) / max(n - 1, 1)
        return nodes + self.node(torch.cat([nodes, incoming], dim=1))


class LatentEncoder(nn.Module):
    """q(z|x, y): a 'reverse mask head' per ground-truth instance, a graph net, mean-pool."""

    ROI = 14

    def __init__(self, channels: int, config: LatentConfig) -> None:
        super().__init__()
        w = config.encoder_width
        self.roi_pool = MultiScaleRoIAlign(["0", "1", "2", "3"], self.ROI, sampling_ratio=2)
        self.cnn = nn.Sequential(
            nn.Conv2d(channels + 1, w, 3, stride=2, padding=1), nn.GroupNorm(config.groups, w),
            nn.ReLU(), nn.Conv2d(w, w, 3, stride=2, padding=1), nn.GroupNorm(config.groups, w),
            nn.ReLU())
        self.place = nn.Linear(4, w)  # where the box lies, relative to the image
        self.graph = nn.ModuleList(GraphLayer(w) for _ in range(config.graph_layers))
        self.head = gaussian_head(w, config.latent_dim, config.posterior_logvar_init,
                                   spread_means=True)

    def forward(self, features: OrderedDict[str, Tensor], targets: list[dict[str, Tensor]],
                image_sizes: list[tuple[int, int]]) -> tuple[Tensor, Tensor]:
        boxes = [t["boxes"] for t in targets]
        crops = self.roi_pool(features, boxes, image_sizes)  # (sum N, C, 14, 14)
        masks = []
        for t, b in zip(targets, boxes, strict=True):  # mask i cropped by box i
            rois = torch.cat([torch.arange(len(b), dtype=b.dtype, device=b.device)[:, None], b], 1)
            masks.append(roi_align(t["masks"][:, None].float(), rois, self.ROI, aligned=True))
        embedded = self.cnn(torch.cat([crops, torch.cat(masks)], dim=1)).mean(dim=(2, 3))
        pooled = []
        start = 0
        for b, (h, w) in zip(boxes, image_sizes, strict=True):
            nodes = embedded[start:start + len(b)]
            start += len(b)
            if not len(b):  # an empty tote: nothing to encode but the image itself
                pooled.append(torch.zeros(embedded.shape[1], device=embedded.device))
                continue
            nodes = nodes + self.place(b / b.new_tensor([w, h, w, h]))
            for layer in self.graph:
                nodes = layer(nodes)
            pooled.append(nodes.mean(dim=0))
        return split_gaussian(self.head(torch.stack(pooled)))


class ConvInjection(nn.Module):
    """[f, tiled z] -> two 3 x 3 convs with a ReLU between -> added to f, on every level."""

    def __init__(self, channels: int, config: LatentConfig) -> None:
        super().__init__()
        width = config.injection_width
        self.channels, self.z_dim = channels, config.latent_dim
        self.first = nn.Conv2d(self.first_inputs(channels, config), width, 3, padding=1)
        self.last = nn.Conv2d(width, channels, 3, padding=1)
        with torch.no_grad():
            nn.init.normal_(self.first.weight[:, channels:], std=config.injection_z_std)
            if config.injection_tiled_z_std is not None:
                nn.init.normal_(self.first.weight[:, -config.latent_dim:],
                                std=config.injection_tiled_z_std)
            self.last.weight.mul_(config.injection_gain)
            self.last.bias.zero_()

    @staticmethod
    def first_inputs(channels: int, config: LatentConfig) -> int:
        """The first conv's input maps: the level's, then the tiled z's (a subclass may put
        maps of its own between them)."""
        return channels + config.latent_dim

    def zero_z(self) -> None:
        """Make the maps independent of z (tests start from a model that ignores it)."""
        with torch.no_grad():
            self.first.weight[:, self.channels:] = 0

    def image_part(self, f: Tensor) -> Tensor:
        """The first conv's part from the level's maps (and its bias), (B, width, h, w)."""
        return F.conv2d(f, self.first.weight[:, :self.channels], self.first.bias, padding=1)

    def code_part(self, z: Tensor, shape: tuple[int, int]) -> Tensor:
        """The first conv's part from the code, (k, width, h, w): here the tiled z's."""
        return self.tiled_part(z, shape)

    def tiled_part(self, z: Tensor, shape: tuple[int, int]) -> Tensor:
        """The first conv's part from z (k, d) tiled over the map, (k, width, h, w), done
        without tiling: each of the 9 taps adds W_tap z where the tap falls inside it."""
        h, w = shape
        weight = self.first.weight[:, -self.z_dim:]  # (width, d, 3, 3)
        taps = torch.einsum("kd,odt->kto", z, weight.flatten(2))  # (k, 9, width)
        inside = F.pad(z.new_ones(1, 1, h, w), (1, 1, 1, 1))
        reach = torch.stack([inside[0, 0, dy:dy + h, dx:dx + w] for dy in range(3)
                             for dx in range(3)])  # (9, h, w): tap t reads inside the map
        return torch.einsum("kto,thw->kohw", taps, reach)

    def forward(self, features: OrderedDict[str, Tensor], z: Tensor) -> OrderedDict[str, Tensor]:
        """(B, d) latents on (B or 1, C, h, w) maps; one image's maps are convolved once
        for all of its k samples (`sample`)."""
        out = OrderedDict()
        for name, f in features.items():
            hidden = F.relu(self.image_part(f) + self.code_part(z, f.shape[-2:]))
            out[name] = f + self.last(hidden)
        return out


def resized_conv(maps: Tensor, weight: Tensor, shape: tuple[int, int]) -> Tensor:
    """(k, m, rows, cols) maps resized bilinearly to `shape`, then a 3 x 3 conv by `weight`."""
    resized = F.interpolate(maps, size=shape, mode="bilinear", align_corners=False)
    return F.conv2d(resized, weight, padding=1)


class BiasInjection(nn.Module):
    """One 1 x 1 conv over [features, tiled z] back to the FPN width, shared by every level,
    started as the identity on the features with z's weights at `injection_init_std`: the
    shipped `latent`, a budget form of the reference's injection (whose own form, a conv
    per level at the framework's default init, is latent_reference.LevelInjection)."""

    def __init__(self, channels: int, config: LatentConfig) -> None:
        super().__init__()
        self.conv = nn.Conv2d(channels + config.latent_dim, channels, 1)
        with torch.no_grad():
            self.conv.weight.zero_()
            self.conv.weight[:, :channels, 0, 0] = torch.eye(channels)
            nn.init.normal_(self.conv.weight[:, channels:], std=config.injection_init_std)
            self.conv.bias.zero_()

    def zero_z(self) -> None:
        with torch.no_grad():
            self.conv.weight[:, self.conv.out_channels:] = 0

    def forward(self, features: OrderedDict[str, Tensor], z: Tensor) -> OrderedDict[str, Tensor]:
        """(B, d) latents on (B or 1, C, h, w) maps. A 1 x 1 conv of [f, tiled z] is the conv
        of f plus a per-channel shift from z, so one image's maps are convolved once for
        all of its k samples (`sample`) and z is never tiled."""
        c = self.conv.in_channels - z.shape[1]
        weight = self.conv.weight
        shift = (z @ weight[:, c:, 0, 0].T + self.conv.bias)[:, :, None, None]
        return OrderedDict((name, F.conv2d(f, weight[:, :c]) + shift)
                           for name, f in features.items())


def kl_terms(mu_q: Tensor, logvar_q: Tensor, mu_p: Tensor, logvar_p: Tensor
             ) -> dict[str, Tensor]:
    """The batch's mean KL(q || p) (`kl`); the same KL with the posterior held fixed
    (`kl_prior`), whose gradient moves only the prior (and the features it reads) toward
    the posterior, the prior's half of KL balancing and the prior stage's loss; and the KL
    per dimension (cells summed), detached, for the log."""
    kl = gaussian_kl(mu_q, logvar_q, mu_p, logvar_p)  # (B, d) or (B, d, rows, cols)
    kl_prior = gaussian_kl(mu_q.detach(), logvar_q.detach(), mu_p, logvar_p)
    per_dim = kl.detach().reshape(*kl.shape[:2], -1).sum(dim=2)  # (B, d)
    return {"kl": kl.flatten(1).sum(dim=1).mean(),
            "kl_prior": kl_prior.flatten(1).sum(dim=1).mean(),
            "kl_per_dim": per_dim.mean(dim=0)}


class LatentMaskRCNN(MaskRCNN):
    """MaskRCNN whose RPN and heads see FPN maps augmented with a latent z: MaskRCNN's parts
    plus the three of the paper, each passed in (`segmentation.latent_build` makes them
    from a config, the paper's or a variant's)."""

    def __init__(self, prior: nn.Module, encoder: nn.Module, injection: nn.Module,
                 latent_dim: int, **maskrcnn_parts) -> None:
        super().__init__(**maskrcnn_parts)
        self.transform = as_native(self.transform)
        self.prior, self.encoder, self.injection = prior, encoder, injection
        self.latent_dim = latent_dim
        self.posterior_share = 0.5  # images per batch decoded from q; the rest the prior mean

    def _decode(self, images: ImageList, features: OrderedDict[str, Tensor], z: Tensor,
                targets: list[dict[str, Tensor]] | None = None):
        features = self.injection(features, z)
        proposals, proposal_losses = self.rpn(images, features, targets)
        detections, detector_losses = self.roi_heads(features, proposals, images.image_sizes,
                                                     targets)
        return detections, {**detector_losses, **proposal_losses}

    def forward(self, images: list[Tensor], targets: list[dict[str, Tensor]] | None = None):
        """Training: losses plus `kl` and `kl_per_dim`. Eval: detections of the prior mean."""
        if self.training and targets is None:
            raise ValueError("in training mode targets are needed")
        sizes = [tuple(im.shape[-2:]) for im in images]
        images, targets = self.transform(images, targets)
        features = self.backbone(images.tensors)
        mu_p, logvar_p = self.prior(features)
        if not self.training:
            detections, _ = self._decode(images, features, mu_p)
            return self.transform.postprocess(detections, images.image_sizes, sizes)
        mu_q, logvar_q = self.encoder(features, targets, images.image_sizes)
        posterior = mu_q + torch.randn_like(mu_q) * (0.5 * logvar_q).exp()
        per_image = (len(mu_q),) + (1,) * (mu_q.dim() - 1)
        use_posterior = torch.rand(per_image, device=mu_q.device) < self.posterior_share
        z = torch.where(use_posterior, posterior, mu_p)
        _, losses = self._decode(images, features, z, targets)
        return {**losses, **kl_terms(mu_q, logvar_q, mu_p, logvar_p)}

    def prior_fit_loss(self, images: list[Tensor], targets: list[dict[str, Tensor]]
                       ) -> dict[str, Tensor]:
        """KL(sg(q) || p) for the prior alone, without decoding: the loss of the prior stage
        (`TrainConfig.prior_only`), whose optimum is the moment match of the posteriors the
        prior cannot tell apart: the mean of their means and a variance that spans them.
        Backbone and encoder run without gradient."""
        images_t, targets = self.transform(images, targets)
        with torch.no_grad():
            features = self.backbone(images_t.tensors)
            mu_q, logvar_q = self.encoder(features, targets, images_t.image_sizes)
        terms = kl_terms(mu_q, logvar_q, *self.prior(features))
        return {**terms, "kl": terms["kl"].detach()}  # only kl_prior is the stage's loss

    @torch.no_grad()
    def sample(self, images: list[Tensor], k: int, generator: torch.Generator | None = None,
               temperature: float = 1.0) -> list[list[dict[str, Tensor]]]:
        """k samples per image (torchvision's detection dicts): backbone and prior once per
        batch, then each image's k latents decoded as one batch of k. `temperature` scales
        the prior's standard deviation (1: the model's prior; an ablation knob)."""
        if k < 1:
            raise ValueError(f"k must be at least 1, got {k}")
        if temperature < 0:
            raise ValueError(f"temperature must be non-negative, got {temperature}")
        sizes = [tuple(im.shape[-2:]) for im in images]
        batch, _ = self.transform(images)
        features = self.backbone(batch.tensors)
        mu_p, logvar_p = self.prior(features)
        return [self.decode_codes(batch, features, b,
                                  self.draw(mu_p[b], logvar_p[b], k, generator, temperature),
                                  sizes[b])
                for b in range(len(images))]

    @staticmethod
    def draw(mu_p: Tensor, logvar_p: Tensor, k: int, generator: torch.Generator | None,
             temperature: float = 1.0) -> Tensor:
        """k codes from one image's prior (its mu and log-variance), the prior's standard
        deviation scaled by `temperature`: the draws `sample` decodes."""
        eps = torch.randn((k, *mu_p.shape), generator=generator, device=mu_p.device)
        return mu_p + temperature * eps * (0.5 * logvar_p).exp()

    @torch.no_grad()
    def decode_codes(self, batch: ImageList, features: OrderedDict[str, Tensor], b: int,
                     z: Tensor, size: tuple[int, int]) -> list[dict[str, Tensor]]:
        """Image `b` of a transformed batch decoded once per code in `z` (k, ...), as one
        batch of k, the detections in the image's original `size`: a sample, or what the
        decoder makes of any code a measurement hands it."""
        k = len(z)
        repeated = ImageList(batch.tensors[b:b + 1].expand(k, -1, -1, -1),
                             [batch.image_sizes[b]] * k)
        feats = OrderedDict((n, f[b:b + 1]) for n, f in features.items())
        detections, _ = self._decode(repeated, feats, z)
        return self.transform.postprocess(detections, repeated.image_sizes, [size] * k)
