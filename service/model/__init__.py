"""The c2g-HOF model on the serving path: config and features, manifest, ONNX + numpy runtime (no torch).

``C2GRuntime`` and ``GeneratedWeights`` are imported on first use, so config-only users need no onnxruntime.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from service.model.config import ModelConfig
from service.model.errors import ModelLoadError, WeightsMismatchError
from service.model.manifest import Manifest, load_manifest

if TYPE_CHECKING:
    from service.model.runtime import C2GRuntime, GeneratedWeights

__all__ = ["C2GRuntime", "GeneratedWeights", "Manifest", "ModelConfig", "ModelLoadError", "WeightsMismatchError",
           "load_manifest"]


def __getattr__(name: str):
    if name in ("C2GRuntime", "GeneratedWeights"):
        from service.model import runtime

        return getattr(runtime, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
