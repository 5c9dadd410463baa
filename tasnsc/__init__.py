"""TASNSC: transferable pedestrian motion prediction at intersections (Jaipuria, Habibi, How).

Core library: curbside frames, scenes in the common format, the evaluation protocol, ASNSC
dictionary learning, GP motion patterns, predictors and metrics. Imports no SUMO code.
"""

from .frame import CurbsideFrame
from .models import ASNSC, TASNSC, ConstantVelocity, CurbsideKNN, Prediction, Predictor, load_model
from .protocol import ProtocolConfig, entry_events, sliding_windows, split_tracks
from .scene import Corner, Crossing, Scene, SceneError, load_scene, save_scene

__version__ = "0.2.4"

__all__ = ["ASNSC", "TASNSC", "ConstantVelocity", "Corner", "CurbsideKNN", "Crossing", "CurbsideFrame", "Prediction",
           "Predictor",
           "ProtocolConfig", "Scene", "SceneError", "entry_events", "load_model", "load_scene", "save_scene",
           "sliding_windows", "split_tracks", "__version__"]
