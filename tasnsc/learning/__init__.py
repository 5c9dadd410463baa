"""The numerics of the pattern models, as plain functions and small data classes: ASNSC
dictionary learning (:mod:`.asnsc`), GP flow fields (:mod:`.gp`), training trajectories and
windows (:mod:`.training`), pattern scoring (:mod:`.scoring`), the pattern fit (:mod:`.fitting`),
prediction in the learning frame (:mod:`.inference`), paths (:mod:`.rollout`, :mod:`.grouping`),
and the constant-velocity mixture (:mod:`.mixture`).

Imports: :mod:`tasnsc.curbside`, :mod:`tasnsc.data` and :mod:`tasnsc.evaluation` (the metrics'
spreads); never :mod:`tasnsc.predictors` (the estimators are thin shells over this).
"""
