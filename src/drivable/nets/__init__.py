"""RGB-D segmentation networks (needs PyTorch: ``pip install -e '.[nets]'``)."""

from .models import MODELS, build_model, count_parameters, uses_depth

__all__ = ["MODELS", "build_model", "count_parameters", "uses_depth"]
