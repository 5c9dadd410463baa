"""Predictors with one interface (see :mod:`tasnsc.predictor`); this module is their index.

- :class:`ConstantVelocity` (:mod:`tasnsc.baselines`)
- :class:`ASNSC`, :class:`TASNSC` (:mod:`tasnsc.patterns`): training data in :mod:`tasnsc.training`,
  pattern scoring in :mod:`tasnsc.scoring`, path generation in :mod:`tasnsc.rollout`
- :class:`CurbsideKNN` (:mod:`tasnsc.knn`)
- persistence: :meth:`Predictor.save` and :func:`load_model` (:mod:`tasnsc.predictor`)
"""

from .baselines import ConstantVelocity
from .knn import CurbsideKNN
from .patterns import ASNSC, TASNSC
from .predictor import MODEL_FORMAT, MODEL_VERSION, Prediction, Predictor, load_model

__all__ = ["ASNSC", "TASNSC", "ConstantVelocity", "CurbsideKNN", "MODEL_FORMAT", "MODEL_VERSION", "Prediction",
           "Predictor", "load_model"]
