"""What the pattern functions read: the settings of a fit and of a prediction (the estimator's
parameters, by name) and the learned state a prediction needs.

The estimators (:mod:`tasnsc.predictors.patterns`) keep their scikit-learn parameters and learned
attributes; each call builds these small records from them (:meth:`FitSettings.of`,
:meth:`PredictSettings.of`) and passes them to the plain functions of :mod:`.fitting`,
:mod:`.inference` and :mod:`.rollout`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # types only: this module imports nothing of the library at run time
    from .flow_grid import FlowGrid
    from .gp import FlowFieldStack
    from .rollout import ExemplarBank
    from .scoring import PositionDensity


@cache
def _names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in fields(cls))


def _of(cls, obj: Any):
    """An instance of the dataclass ``cls`` from the attributes of ``obj`` of its fields' names."""
    return cls(**{name: getattr(obj, name) for name in _names(cls)})


@dataclass(frozen=True)
class FitSettings:
    """The parameters a pattern fit reads (see :class:`tasnsc.TASNSC` for each)."""

    n_atoms: int
    lam: float
    cell: float
    blur: float
    min_support: int
    min_run_s: float
    max_points: int
    gp_optimise: bool
    gp_noise_floor: float
    density_bandwidth: float
    density_cell: float
    path_mode: str
    exemplar_k: int
    exemplar_max: int
    exemplar_align: str
    keep_stationary: bool | None
    use_signal: bool
    use_curb_distance: bool
    horizon_s: float
    dt: float
    max_iter: int
    seed: int

    @classmethod
    def of(cls, obj: Any) -> FitSettings:
        """The settings of ``obj`` (an estimator), read attribute by attribute."""
        return _of(cls, obj)


@dataclass(frozen=True)
class PredictSettings:
    """The parameters a prediction reads (see :class:`tasnsc.TASNSC` for each)."""

    dt: float
    horizon_s: float
    use_signal: bool
    use_curb_distance: bool
    likelihood_weight: float
    lik_stride_s: float
    density_stride_s: float
    coverage: bool
    coverage_log_density: float
    coverage_mass: float
    max_paths: int
    min_weight: float
    keep_speed: bool
    support_threshold: float

    @classmethod
    def of(cls, obj: Any) -> PredictSettings:
        """The settings of ``obj`` (an estimator), read attribute by attribute."""
        return _of(cls, obj)

    @property
    def steps(self) -> int:
        """Steps of a predicted path: ``horizon_s / dt``, rounded."""
        return int(round(self.horizon_s / self.dt))


@dataclass
class PatternModel:
    """The learned state a prediction reads: GP flows (``fields``), their tabulated mean flow
    (``table``, None: exact flows), position densities, log priors ``(P,)``, exemplar paths,
    each pattern's successors, and the region of interest ``roi`` (m) outside which a walker
    falls back (None: no region, the scene frame).
    """

    fields: FlowFieldStack
    table: FlowGrid | None
    density: PositionDensity | None
    log_prior: np.ndarray
    exemplars: ExemplarBank | None
    successors: list
    roi: tuple[float, float] | None
