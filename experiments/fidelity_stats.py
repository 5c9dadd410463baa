"""The statistics of the fidelity study: scores by track, their bootstrap, rank correlations.

Every score is a mean over test samples (decision events), and samples of one walker are not
independent, so every interval here resamples whole test tracks (as
:mod:`tasnsc.evaluation.intervals` does). All models of one side are scored on the same test
tracks, so one draw of tracks serves every model of that side: the differences between two
models are paired. The two sides are resampled independently of each other.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy import stats

#: the measures a fidelity study can rank by: the decision block's per-sample key -> (label, higher is better)
MEASURES = {"manoeuvre_accuracy": ("manoeuvre accuracy %", True), "min_fde_6": ("minFDE of 6, m", False),
            "fde": ("FDE, m", False), "nll_5s": ("NLL at 5 s", False)}
#: bootstrap draws behind every interval
N_BOOT = 1000
#: the coverage of every interval
LEVEL = 0.95


def track_sums(per_model: dict[str, tuple[list, list]]) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Per model ``name -> (values, track ids)``: the union of track ids and, per track (rows) and
    model (columns), the sum and the count of the model's finite values there."""
    ids = sorted({str(t) for _, tracks in per_model.values() for t in tracks})
    pos = {t: i for i, t in enumerate(ids)}
    sums = np.zeros((len(ids), len(per_model)))
    counts = np.zeros((len(ids), len(per_model)))
    for j, (vals, tracks) in enumerate(per_model.values()):
        v = np.array([np.nan if x is None else x for x in vals], float)
        t = np.array([pos[str(x)] for x in tracks], int)
        ok = np.isfinite(v)
        np.add.at(sums[:, j], t[ok], v[ok])
        np.add.at(counts[:, j], t[ok], 1.0)
    return ids, sums, counts


def mean_scores(sums: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Each model's mean over all its samples (NaN for a model with none)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return sums.sum(axis=0) / counts.sum(axis=0)


def boot_means(sums: np.ndarray, counts: np.ndarray, *, n_boot: int = N_BOOT, seed: int = 0) -> np.ndarray:
    """``(n_boot, models)`` means under a bootstrap over tracks (the rows of ``sums``), one draw of
    tracks for all models."""
    n = sums.shape[0]
    if n == 0:
        return np.full((n_boot, sums.shape[1]), np.nan)
    draw = np.random.default_rng(seed).integers(0, n, size=(n_boot, n))
    w = np.zeros((n_boot, n))
    np.add.at(w, (np.repeat(np.arange(n_boot), n), draw.ravel()), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (w @ sums) / (w @ counts)


def interval(draws: np.ndarray) -> list[float | None]:
    """The percentile interval of ``draws`` (NaN draws left out; None when there are none)."""
    d = np.asarray(draws, float)
    d = d[np.isfinite(d)]
    if not len(d):
        return [None, None]
    lo, hi = np.percentile(d, [100 * (1 - LEVEL) / 2, 100 * (1 + LEVEL) / 2])
    return [float(lo), float(hi)]


def ranks(scores: np.ndarray, higher_is_better: bool) -> np.ndarray:
    """Rank 1 for the best score (ties share the mean rank)."""
    return stats.rankdata(-scores if higher_is_better else scores)


def _spearman_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Spearman's rho of each row pair of ``a`` and ``b`` (NaN where a row is constant)."""
    ra, rb = stats.rankdata(a, axis=1), stats.rankdata(b, axis=1)
    ra -= ra.mean(axis=1, keepdims=True)
    rb -= rb.mean(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (ra * rb).sum(axis=1) / np.sqrt((ra ** 2).sum(axis=1) * (rb ** 2).sum(axis=1))


def correlations(sim: np.ndarray, real: np.ndarray, sim_boot: np.ndarray, real_boot: np.ndarray) -> dict:
    """Spearman's rho and Kendall's tau-b of the models' sim and real scores, each with its
    bootstrap interval (the replicates of both sides paired draw by draw; a replicate in which a
    side's scores are all equal gives no correlation and is left out)."""
    if len(sim) < 2:
        return {"spearman": None, "spearman_ci": [None, None], "kendall": None, "kendall_ci": [None, None]}
    rho = _spearman_rows(sim[None], real[None])[0]
    tau = stats.kendalltau(sim, real).statistic if np.ptp(sim) > 0 and np.ptp(real) > 0 else np.nan
    ok = np.isfinite(sim_boot).all(axis=1) & np.isfinite(real_boot).all(axis=1)
    rho_b = _spearman_rows(sim_boot[ok], real_boot[ok])
    tau_b = np.array([stats.kendalltau(a, b).statistic if np.ptp(a) > 0 and np.ptp(b) > 0 else np.nan
                      for a, b in zip(sim_boot[ok], real_boot[ok])])

    def num(x):
        return float(x) if np.isfinite(x) else None

    return {"spearman": num(rho), "spearman_ci": interval(rho_b), "kendall": num(tau), "kendall_ci": interval(tau_b)}


def pair_verdicts(names: list[str], sim_boot: np.ndarray, real_boot: np.ndarray, sim: np.ndarray,
                  real: np.ndarray, higher_is_better: bool) -> list[dict]:
    """Each pair of models: the paired difference of their scores on each side with its interval,
    and a verdict. ``agree``: both intervals exclude 0 with the same sign; ``misranked``: both
    exclude 0 with opposite signs; ``tied``: at least one side cannot tell the two apart."""
    out = []
    for i, j in itertools.combinations(range(len(names)), 2):
        s_ci, r_ci = interval(sim_boot[:, i] - sim_boot[:, j]), interval(real_boot[:, i] - real_boot[:, j])

        def sign(ci):
            if ci[0] is None:
                return 0
            return 1 if ci[0] > 0 else (-1 if ci[1] < 0 else 0)

        s, r = sign(s_ci), sign(r_ci)
        verdict = "tied" if s == 0 or r == 0 else ("agree" if s == r else "misranked")
        better = names[i] if (sim[i] > sim[j]) == higher_is_better else names[j]
        out.append({"a": names[i], "b": names[j], "sim_diff": float(sim[i] - sim[j]), "sim_diff_ci": s_ci,
                    "real_diff": float(real[i] - real[j]), "real_diff_ci": r_ci, "verdict": verdict,
                    "better_in_sim": better})
    return out
