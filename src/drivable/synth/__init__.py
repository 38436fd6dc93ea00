"""Procedural RGB-D scenes that look to our algorithms like a RealSense D415 on a
wheelchair, with exact labels.

``scene``   samples a scene (camera pose, ground, surroundings, objects, light),
``raycast`` intersects camera rays with the scene's primitives,
``textures`` paints surfaces, ``sensor`` turns exact depth and colour into what
the camera delivers, and ``generate`` renders frames and writes datasets in the
GMRPD layout.
"""

from .generate import SynthConfig, generate_dataset, render_frame
from .scene import Scene, sample_scene

__all__ = ["SynthConfig", "Scene", "sample_scene", "render_frame", "generate_dataset"]
