"""The yardstick: the evaluation protocol (:mod:`.protocol`: corner events, sliding windows,
splits by track), the metrics (:mod:`.metrics`), intervals by track (:mod:`.intervals`) and
the evaluation of a fitted predictor on a scene (:mod:`.evaluate`).

Imports: :mod:`tasnsc.curbside` and :mod:`tasnsc.data`. A predictor is used only through its
``predict_batch`` (any object, plugins included), so nothing here imports :mod:`tasnsc.learning`
or :mod:`tasnsc.predictors`.
"""
