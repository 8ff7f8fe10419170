"""The c2g-HOF model in torch (training only; the serving runtime reproduces it without torch)."""

from training.model.network import C2GNet, CostHead, PointNetHOF, configuration_features, model_config_for

__all__ = ["C2GNet", "CostHead", "PointNetHOF", "configuration_features", "model_config_for"]
