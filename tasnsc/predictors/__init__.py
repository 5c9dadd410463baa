"""Predictors: the interface every predictor meets (:mod:`.base`), the one registry of built-ins
(:mod:`.registry`), model files (:mod:`.persist`), and the built-in predictors: constant
velocity (:mod:`.baselines`), the curbside kNN peer (:mod:`.knn`), the pattern estimators ASNSC
and TASNSC (:mod:`.patterns`), and the calibration of a fitted model on a target site
(:mod:`.calibration`).

Imports: every other subpackage of tasnsc; nothing in tasnsc imports this one but the package's
own ``__init__``.
"""
