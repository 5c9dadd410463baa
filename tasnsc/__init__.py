"""TASNSC: transferable pedestrian motion prediction at intersections (Jaipuria, Habibi, How).

The core library, in subpackages that follow the data (each ``__init__`` says its job and what it
may import; lower ones never import higher ones, and none imports SUMO, ``sim`` or ``experiments``):

1. :mod:`tasnsc.curbside`: curbside frames and plane geometry.
2. :mod:`tasnsc.data`: scenes in the common format, their I/O and validation, manoeuvre labels,
   walker kinematics, corners estimated from tracks, synthetic scenes, and the adapters.
3. :mod:`tasnsc.evaluation`: the protocol (samples, splits), metrics, intervals, evaluation.
4. :mod:`tasnsc.learning`: the numerics of the pattern models: ASNSC, GP flows, training data,
   pattern scoring, path roll-out, the constant-velocity mixture.
5. :mod:`tasnsc.predictors`: the predictor interface, the one registry, the built-in predictors
   and model files.

The public API is re-exported here, once. Module paths of releases before 0.3 (``tasnsc.scene``,
``tasnsc.models``, ``tasnsc.protocol`` ...) still import for one release, with a
``DeprecationWarning`` naming the new path (:mod:`tasnsc._compat`).
"""

from . import _compat
from .curbside.frame import CurbsideFrame
from .data.io import load_scene, save_scene
from .data.scene import Corner, Crossing, Scene, SceneError
from .evaluation.protocol import ProtocolConfig, entry_events, sliding_windows, split_tracks
from .predictors.base import MODEL_FORMAT, MODEL_VERSION, Prediction, Predictor
from .predictors.baselines import ConstantVelocity
from .predictors.knn import CurbsideKNN
from .predictors.patterns import ASNSC, TASNSC
from .predictors.persist import load_model

__version__ = "0.3.6"

__all__ = ["ASNSC", "MODEL_FORMAT", "MODEL_VERSION", "TASNSC", "ConstantVelocity", "Corner", "CurbsideKNN",
           "Crossing", "CurbsideFrame", "Prediction", "Predictor", "ProtocolConfig", "Scene", "SceneError",
           "entry_events", "load_model", "load_scene", "save_scene", "sliding_windows", "split_tracks",
           "__version__"]

_compat.install()
