"""Vision backbones: a registry of ImageNet models with their classifier
removed, each carrying its default input size (timm style).

torchvision provides VGG16, ResNet, Inception-v3, DenseNet, MobileNet, EfficientNet and ViT; timm
provides Inception-ResNet-v2 and NASNet. Weights: ``none`` (random initialisation, the offline
default), ``imagenet`` (the library's pretrained weights, downloaded from its hub when reachable)
or a path to a local state-dict file. What was loaded is logged.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn

from models.registry import Registry

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class BackboneSpec:
    """How to build one backbone: ``build(pretrained) -> module`` returning (B, D) features."""

    name: str
    build: Callable[[bool], nn.Module]
    feature_dim: int         # width D of the (B, D) features
    input_size: int          # the architecture's usual input (e.g. 224), named in the input-size error
    min_input: int           # smallest input the architecture accepts (build_backbone refuses less)
    source: str              # torchvision | timm


BACKBONES: Registry = Registry("backbone")
RANDOM_INIT_SEED = 0


def _tv(name: str, builder: str, dim: int, strip: Callable[[nn.Module], nn.Module], input_size: int, min_input: int, **kw):
    def build(pretrained: bool) -> nn.Module:
        import torchvision.models as tvm

        fn = getattr(tvm, builder)
        model = fn(weights="DEFAULT" if pretrained else None, **kw)
        return strip(model)

    spec = BackboneSpec(name, build, dim, input_size, min_input, "torchvision")
    BACKBONES.register(name)(lambda: spec)
    return spec


def _timm(name: str, model_name: str, dim: int, input_size: int, min_input: int):
    def build(pretrained: bool) -> nn.Module:
        import timm

        return timm.create_model(model_name, pretrained=pretrained, num_classes=0)

    spec = BackboneSpec(name, build, dim, input_size, min_input, "timm")
    BACKBONES.register(name)(lambda: spec)
    return spec


def _classifier_to_identity(attr: str) -> Callable[[nn.Module], nn.Module]:
    def strip(m: nn.Module) -> nn.Module:
        setattr(m, attr, nn.Identity())
        return m

    return strip


def _vgg_strip(m: nn.Module) -> nn.Module:
    # drop the last two classifier layers: the first fully connected layer (4096) gives the features
    m.classifier = nn.Sequential(*list(m.classifier.children())[:2])
    return m


def _inception_strip(m: nn.Module) -> nn.Module:
    m.fc = nn.Identity()
    m.aux_logits, m.AuxLogits = False, None
    return m


def _vit_strip(m: nn.Module) -> nn.Module:
    m.heads = nn.Identity()
    return m


_tv("vgg16", "vgg16", 4096, _vgg_strip, 224, 32)
_tv("resnet18", "resnet18", 512, _classifier_to_identity("fc"), 224, 32)
_tv("resnet50", "resnet50", 2048, _classifier_to_identity("fc"), 224, 32)
_tv("inception_v3", "inception_v3", 2048, _inception_strip, 299, 75, aux_logits=True, init_weights=True)
_tv("densenet121", "densenet121", 1024, _classifier_to_identity("classifier"), 224, 32)
_tv("densenet201", "densenet201", 1920, _classifier_to_identity("classifier"), 224, 32)
_tv("mobilenet_v3_small", "mobilenet_v3_small", 576, _classifier_to_identity("classifier"), 224, 32)
_tv("efficientnet_b0", "efficientnet_b0", 1280, _classifier_to_identity("classifier"), 224, 32)
_tv("vit_b_16", "vit_b_16", 768, _vit_strip, 224, 224)
_tv("vit_l_16", "vit_l_16", 1024, _vit_strip, 224, 224)
_timm("inception_resnet_v2", "inception_resnet_v2", 1536, 299, 75)
_timm("nasnet", "nasnetalarge", 4032, 331, 331)


def build_backbone(name: str, weights: str = "none", input_size: int | None = None) -> tuple[nn.Module, BackboneSpec]:
    """The backbone in eval mode. ``weights``: none | imagenet | a local state-dict path; frames of
    ``input_size`` pixels (when given) must be at least the architecture's ``min_input``."""
    spec = BACKBONES.build(name)
    if input_size is not None and int(input_size) < spec.min_input:
        raise ValueError(f"backbone {name} needs inputs of at least {spec.min_input} pixels (usually {spec.input_size}), "
                         f"got model.input_size={input_size}")
    if weights == "none":
        # a fixed seed, and the caller's random stream untouched: the same random features whenever
        # and wherever they are computed (they are cached under weights=none)
        with torch.random.fork_rng():
            torch.manual_seed(RANDOM_INIT_SEED)
            model = spec.build(False)
        log.info("backbone %s: random initialisation, seed %d (weights=none; no pretrained weights offline)", name, RANDOM_INIT_SEED)
    elif weights == "imagenet":
        try:
            model = spec.build(True)
        except Exception as exc:  # no network, no cached weights
            raise RuntimeError(f"backbone {name}: ImageNet weights from the {spec.source} hub could not be loaded ({exc}); "
                               "use model.weights=none or a local file model.weights=/path/to/state_dict.pt") from exc
        log.info("backbone %s: ImageNet weights from the %s hub", name, spec.source)
    else:
        path = Path(weights)
        if not path.exists():
            raise FileNotFoundError(f"backbone {name}: weights file {path} not found (valid: none, imagenet, a path)")
        model = spec.build(False)
        state = torch.load(path, map_location="cpu", weights_only=True)
        missing, unexpected = model.load_state_dict(state, strict=False)
        log.info("backbone %s: weights from %s (%d missing, %d unexpected keys)", name, path, len(missing), len(unexpected))
    return model.eval(), spec
