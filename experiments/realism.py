"""Realism report: simulated walkers against real recordings, feature by feature, pass or fail.

``tasnsc realism --sim SCENE --real SCENE [--real SCENE ...] --out DIR`` writes ``realism.json``,
``realism.md`` and ``realism.png`` (a histogram panel per distribution feature, one bar panel for
the shares and readability). Features (computed in :mod:`experiments.realism_features`), in the
curbside frame of the corner concerned:

- ``speed``: each track's median speed over its moving samples (m/s; moving: above ``MOVING_MPS``;
  speeds are displacements over a 1 s window).
- ``acceleration``: each track's median |d speed / dt| over its moving samples (m/s^2), the
  difference of the 1 s window speeds across a 1 s window (smoothed twice, so that 0.1 s tracking
  jitter does not dominate).
- ``heading_rate``: each track's median |d heading / dt| over its moving samples (deg/s), heading
  from the 1 s displacements, differenced across a 1 s window.
- ``curb_distance``: each track's median distance from the curb line while it walks along a
  sidewalk toward a corner (m; samples beyond the corner zone, up to ``SIDEWALK_REACH_M`` out and
  at most ``SIDEWALK_MAX_M`` from the curb).
- ``crosswalk_entry_offset``: where a walker steps onto a crosswalk, its distance from the
  crosswalk's centre line (m). Absolute, not signed: the sign depends on which way each map drew
  its centre line, so signed offsets of two sites are not comparable.
- ``corner_heading_change``: at each corner entry event, the turn from the observed heading to the
  5 s future displacement (deg, signed; mirrored for curb-2 approaches, so + is toward the block).
- ``wait_at_dont_walk``: time stood still (below ``MOVING_MPS``, within ``WAIT_NEAR_M`` of the entry
  point) in the 60 s before stepping onto a crosswalk, for entries whose walker arrived there (began
  its last still spell, or stepped on without one) while the crosswalk showed don't-walk: "red" or
  "yellow" (flashing don't-walk) (s).
- ``red_crossing_share``: over the entries onto crosswalks with a signal (and a known state), 1 when
  the signal showed "red" at the sample the walker stepped onto the crosswalk, else 0. Only "red"
  counts: stepping on during "yellow" (flashing don't-walk, the end of the walk phase) is not a red
  crossing.
- ``stop_share``: 1 for a track that stands still for at least ``STOP_S`` somewhere, else 0.
- ``readability_tau1``, ``readability_tau2``, ``readability_tau3``: the skill (%) of the classifier
  of :func:`experiments.learnability.decision_learnability` on the scene resampled at 0.1 s, tau =
  1, 2, 3 s before the decision: its lift over the commonest answer as a share of the largest lift
  the scene's manoeuvre mix allows (:func:`experiments.learnability.skill`; a lift in points is
  capped by 100 - commonest, so the lifts of scenes with different mixes are not comparable). The
  JSON row's ``detail`` keeps each scene's accuracy, commonest answer, lift and ``cues`` (the skill
  on the path's shape, the last position and the velocity alone). None when the scene has too few
  decision events.

Distances: Wasserstein-1 (``scipy.stats.wasserstein_distance``, in the feature's unit) between
distributions; the absolute difference between shares and between readability skills. Two scenes'
readabilities are compared at the smaller one's number of decision events: the other is read on
seeded random subsets of that many (the mean skill of ``MATCH_DRAWS`` draws;
:func:`experiments.realism_readability.readability_distance`; ``matched`` in the row says which
two scenes were compared (``scenes``), which was subsampled, to how many, and what it read): a
classifier fitted on a few dozen events reads less than one fitted on hundreds, so skills from
samples of different sizes would compare the sizes.

Pass or fail: the real spread of a feature is the largest distance between two real sites; the
feature passes when the simulation's largest distance to a real site is at most the real spread
(plus ``EPS``, for rounding). With one real site there is no spread: the feature passes when its
distance is at most the stated band ``SINGLE_SITE_BAND`` (speed 0.15 m/s, acceleration 0.1 m/s^2,
heading rate 5 deg/s, curb distance 0.5 m, crosswalk entry offset 0.5 m, corner heading change
8 deg, waiting at don't-walk 5 s, red-crossing share 0.08, stop share 0.1, readability 10 points of skill).
A real site without a value of a feature (too few events there), or with fewer than
``min_site_values`` values of a distribution or share (default ``MIN_SITE_VALUES`` = 10: the
Wasserstein distance or the share of 3 or 4 events says little about a site, and a spread between
two such sites is no tolerance), is left out of that feature (``sites_used`` lists the others; its
value is still shown): its spread is that of the remaining sites, or the stated band when one
remains. A feature without values on the simulated side or at every real site is not
evaluated (pass null). ``n_features`` counts the evaluated features, ``n_not_evaluated`` the others.

View (``view``): ``"full"`` (default) takes the simulated tracks whole; ``"real"`` first cuts each
simulated track to what the real sites' views would have recorded (:mod:`experiments.realism_view`:
the real tracks begin and end a few metres from a crosswalk, the simulated ones far up the arms),
so that both sides are measured on the same part of the walk. ``view`` in the JSON records the
mode and, for ``"real"``, the real start and end distances and how many simulated tracks were seen.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from tasnsc.data.scene import Scene

from .realism_features import (  # noqa: F401  (re-exported: the report's constants and per-scene values)
    DIST,
    FEATURES,
    MOVING_MPS,
    SCALAR,
    SHARE,
    SIDEWALK_MAX_M,
    SIDEWALK_REACH_M,
    STOP_S,
    WAIT_NEAR_M,
    scene_features,
    walker_statistics,
)
from .realism_readability import cues_markdown, matched_markdown, readability_distance
from .realism_view import VIEWS, real_view, through_view

OWN_FILES = ("realism.json", "realism.md", "realism.png", "report.html")
MIN_SITE_VALUES = 10  # a real site with fewer values of a distribution or share is left out of that feature
EPS = 1e-9  # a distance within this of the band passes (a scene against itself: 0 against 0)
SINGLE_SITE_BAND = {  # the stated band of each feature when there is one real site (feature's unit)
    "speed": 0.15, "acceleration": 0.1, "heading_rate": 5.0, "curb_distance": 0.5, "crosswalk_entry_offset": 0.5,
    "corner_heading_change": 8.0, "wait_at_dont_walk": 5.0, "red_crossing_share": 0.08, "stop_share": 0.1,
    "readability_tau1": 10.0, "readability_tau2": 10.0, "readability_tau3": 10.0,
}


def distance(name: str, a: np.ndarray, b: np.ndarray) -> float | None:
    """Feature ``name``'s distance between two scenes' values; None when either has none."""
    from scipy.stats import wasserstein_distance

    if len(a) == 0 or len(b) == 0:
        return None
    if FEATURES[name][0] == DIST:
        return float(wasserstein_distance(a, b))
    return float(abs(a.mean() - b.mean()))  # shares: difference of the shares; scalars: of the values


def _value(name: str, v: np.ndarray) -> float | None:
    if len(v) == 0:
        return None
    return float(np.median(v)) if FEATURES[name][0] == DIST else float(v.mean())


def _summary(v: np.ndarray) -> dict:
    if len(v) == 0:
        return {"n": 0}
    return {"n": int(len(v)), "mean": float(v.mean()), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90))}


def _site_names(reals: list[Scene]) -> list[str]:
    """The real scenes' names, made unique (a repeated name gets " (2)", ...; never "sim")."""
    seen: set[str] = {"sim"}
    out = []
    for x in reals:
        name, k = x.name, 1
        while name in seen:
            k += 1
            name = f"{x.name} ({k})"
        seen.add(name)
        out.append(name)
    return out


def _feature_row(name: str, s: dict[str, np.ndarray], ns: int, r: dict[str, dict[str, np.ndarray]],
                 nr: dict[str, int], min_site_values: int = MIN_SITE_VALUES, details: dict | None = None) -> dict:
    """Feature ``name``'s row of the report: ``s``, ``ns`` the simulation's values and count, ``r``, ``nr``
    the real sites' by site; a site with fewer than ``min_site_values`` values of a distribution or
    share is left out. ``details`` (by scene, ``"sim"`` and the sites): the readability details, whose
    classifier inputs compare two scenes' readabilities at matched event counts
    (:func:`experiments.realism_readability.readability_distance`; ``matched`` in the row)."""
    kind, unit, label, _ = FEATURES[name]
    sites = list(r)
    vals = {"sim": s, **r}
    matched: dict = {}

    def dist(a: str, b: str) -> float | None:
        if kind != SCALAR or details is None:
            return distance(name, vals[a][name], vals[b][name])
        def pick(x: str) -> tuple[float | None, dict]:
            return float(vals[x][name][0]) if len(vals[x][name]) else None, details[x].get(name, {})

        d, info = readability_distance(pick(a), pick(b))
        if info:
            matched[b if a == "sim" else f"{a} ~ {b}"] = {**info, "scenes": [a, b]}
        return d

    row: dict = {"unit": unit, "label": label, "kind": kind, "sim": _value(name, s[name]),
                 "real": {n: _value(name, v[name]) for n, v in r.items()},
                 "distance": {n: dist("sim", n) for n in sites}}
    # the sites with a value (a site with too few events has none) from enough values: the spread
    # between them, or with one such site the stated band
    enough = (lambda n: len(r[n][name]) >= min_site_values) if kind in (DIST, SHARE) else (lambda n: True)
    used = [n for n in sites if row["real"][n] is not None and enough(n)]
    pairs = [dist(a, b) for i, a in enumerate(used) for b in used[i + 1:]]
    known = [p for p in pairs if p is not None]
    row["real_spread"] = max(known) if len(used) > 1 and len(known) == len(pairs) else None
    row["band"] = "real spread" if len(used) > 1 else "stated"
    row["threshold"] = row["real_spread"] if len(used) > 1 else (SINGLE_SITE_BAND[name] if used else None)
    row["sites_used"] = used
    d = [row["distance"][n] for n in used]
    evaluated = bool(d) and None not in d and row["threshold"] is not None
    row["max_distance"] = max(d) if evaluated else None
    row["pass"] = bool(max(d) <= row["threshold"] + EPS) if evaluated else None
    row["n"] = {"sim": ns, **{n: nr[n] for n in sites}}
    if kind == DIST:
        row["summary"] = {"sim": _summary(s[name]), **{n: _summary(v[name]) for n, v in r.items()}}
    if matched:  # readability compared at matched event counts: which scene was subsampled, to how many
        row["matched"] = matched
    return row


def realism_report(sim: Scene, reals: list[Scene], *, min_site_values: int = MIN_SITE_VALUES,
                   view: str = "full") -> dict:
    """The report as a dict (the structure of ``realism.json``, plus ``_values``: every scene's
    feature values, for the figure); a real site with fewer than ``min_site_values`` values of a
    distribution or share feature is left out of it. ``view``: ``"full"`` compares the whole
    simulated tracks, ``"real"`` the simulated walkers as the real sites' views would have recorded
    them (:mod:`experiments.realism_view`; ``view`` in the JSON says how it was measured)."""
    if view not in VIEWS:
        raise ValueError(f"view: expected one of {', '.join(VIEWS)}, got {view!r}")
    seen = None
    if view == "real":
        rv = real_view(reals)
        n_all = len(sim.track_list)
        sim = through_view(sim, rv)
        seen = {"mode": "real", **rv.summary(), "sim_tracks_seen": len(sim.track_list), "sim_tracks": n_all}
    details: dict[str, dict] = {"sim": {}}
    s, ns = scene_features(sim, details=details["sim"])
    names = _site_names(reals)
    per = [scene_features(x, details=details.setdefault(n, {})) for n, x in zip(names, reals)]
    r = {n: f[0] for n, f in zip(names, per)}
    nr = {n: f[1] for n, f in zip(names, per)}
    features = {k: _feature_row(k, s, ns[k], r, {n: nr[n][k] for n in names}, min_site_values, details)
                for k in FEATURES}
    for k, row in features.items():
        if FEATURES[k][0] == SCALAR:  # readability: each scene's accuracy, commonest answer, lift and cues
            row["detail"] = {n: {f: v for f, v in d.get(k, {}).items() if not f.startswith("_")}
                             for n, d in details.items()}
    passes = [row["pass"] for row in features.values()]
    out = {"sim": sim.name, "real": names, "min_site_values": int(min_site_values),
           "view": seen or {"mode": "full"}, "features": features,
           "n_pass": sum(p is True for p in passes), "n_features": sum(p is not None for p in passes),
           "n_not_evaluated": sum(p is None for p in passes)}
    out["_values"] = {"sim": s, **{f"real:{n}": v for n, v in r.items()}}
    return out


def _f(v, unit: str = "") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{100 * v:.0f}%" if unit == "share" else f"{v:.2f}"


def summary_line(rep: dict) -> str:
    """"k of m features pass", with the features not evaluated."""
    line = f"{rep['n_pass']} of {rep['n_features']} features pass"
    if rep["n_not_evaluated"]:
        line += f" ({rep['n_not_evaluated']} not evaluated: no values on one side)"
    return line


def to_markdown(rep: dict) -> str:
    reals = rep["real"]
    one = len(reals) == 1
    head = ["feature", "", "unit", f"sim {rep['sim']} (n)"] + [f"{n} (n)" for n in reals]
    head += [f"distance sim-{n}" for n in reals] + ["stated band" if one else "real spread", "result"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * len(head)) + "|"]
    for k, row in rep["features"].items():
        u = row["unit"]
        cells = [f"`{k}`", row["label"], u, f"{_f(row['sim'], u)} ({row['n']['sim']})"]
        cells += [f"{_f(row['real'][n], u)} ({row['n'][n]}"
                  + (", too few)" if row["real"][n] is not None and n not in row["sites_used"] else ")") for n in reals]
        cells += [_f(row["distance"][n]) + _matched_cell(row, n) for n in reals]
        if row["threshold"] is None:
            cells.append("–")
        elif one or row["band"] == "stated":
            cells.append(f"stated band {row['threshold']:g}" + ("" if one else f" ({', '.join(row['sites_used'])})"))
        else:
            pairs = [k for k in row.get("matched", {}) if " ~ " in k]
            cells.append(_f(row["real_spread"]) + (_matched_cell(row, pairs[0]) if len(pairs) == 1 else ""))
        cells.append({True: "PASS", False: "FAIL", None: "–"}[row["pass"]])
        lines.append("| " + " | ".join(cells) + " |")
    band = ("the stated band of the feature (one real site: no spread between sites)" if one else
            "the real spread (the largest distance between two real sites)")
    note = (f"\n{summary_line(rep)}.\n\nValues: median over walkers or events (distributions), the share, or the "
            "classifier skill in % (readability: its lift over the commonest answer as a share of the largest lift the "
            "scene's manoeuvre mix allows); n in brackets (readability: decision events). Distance: "
            "Wasserstein-1 in the feature's unit for distributions, the absolute difference for shares and "
            f"readability. A feature passes when its largest distance to a real site is within {band}; "
            f"a site without a value, or with fewer than {rep.get('min_site_values', MIN_SITE_VALUES)} values of a "
            "distribution or share, is left out of that feature (its value is still shown), and with one site left "
            "the stated band applies; – : not evaluated (no values on the simulated side or at any real site).\n")
    v = rep.get("view", {"mode": "full"})
    if v["mode"] == "real":
        note += (f"\nSimulated walkers seen through the real view ({v['sim_tracks_seen']} of {v['sim_tracks']} "
                 "tracks): each track cut to begin within a start distance and end within an end distance of a "
                 "crosswalk, "
                 f"drawn from the real tracks' own (median {v['start_m']['p50']:.1f} m and {v['end_m']['p50']:.1f} m "
                 f"from the nearest crosswalk centre line, {v['n_tracks']} tracks of {', '.join(v['sites'])}).\n")
    return "\n".join(lines) + "\n" + note + matched_markdown(rep) + cues_markdown(rep)


def _matched_cell(row: dict, site: str) -> str:
    """" (sim at 26 events: 79)" when the distance to ``site`` (or between the pair ``"a ~ b"``) read one
    side on subsets of the other's size: which side, how many events, its mean skill."""
    m = row.get("matched", {}).get(site)
    if not m or m.get("skill") is None:
        return ""
    a, b = m["scenes"]
    return f" ({a if m['subsampled'] == 'a' else b} at {m['n']} events: {m['skill']:.0f})"


def realism_figure(rep: dict, path: Path) -> Path:
    """A histogram panel per distribution feature (density, n of each site in the panel's title)
    and a bar panel of the shares and readability skills; one legend of the sites below them."""
    from .palette import SITE_COLOURS
    from .plots import _mpl, figure, outside_legend, save_figure

    plt = _mpl()
    dists = [k for k, f in FEATURES.items() if f[0] == DIST]
    bars = [k for k, f in FEATURES.items() if f[0] != DIST]
    ncol = 4
    nrow = -(-(len(dists) + 1) // ncol)
    fig, axes = figure(nrow, ncol, figsize=(4.2 * ncol, 3.8 * nrow + 0.4))
    axes = axes.ravel()
    vals = rep["_values"]
    colours = dict(zip(vals, SITE_COLOURS * (1 + len(vals) // len(SITE_COLOURS))))
    names = {name: f"simulated ({rep['sim']})" if name == "sim" else name.replace("real:", "") for name in vals}
    for ax, k in zip(axes, dists):
        _, unit, label, rng = FEATURES[k]
        assert rng is not None  # every distribution has a histogram range
        lo, hi = rng
        bins = np.linspace(lo, hi, 25)
        ns = []
        for name, v in vals.items():
            v = v[k]
            ns.append(f"{name.replace('real:', '')} {len(v)}")
            if len(v) == 0:
                continue
            ax.hist(np.clip(v, lo, hi), bins=bins, density=True, histtype="step", lw=3.0 if name == "sim" else 1.6,
                    color=colours[name], label=names[name])
        ax.set_title(f"{label} [{_verdict(rep, k)}]\nn: " + ", ".join(ns), fontsize=8.5)
        ax.set_xlabel(unit)
        ax.set_ylabel(f"density (per {unit})")
    ax = axes[len(dists)]
    width = 0.8 / max(1, len(vals))
    x = np.arange(len(bars))
    for j, (name, v) in enumerate(vals.items()):
        h = [(100 if FEATURES[k][0] == SHARE else 1) * v[k].mean() if len(v[k]) else np.nan
             for k in bars]  # shares and skills as %
        ax.bar(x + (j - (len(vals) - 1) / 2) * width, h, width, color=colours[name], label=names[name])
    marked = False  # readability: the simulation read at each site's number of events, over that site's bar
    for j, name in enumerate(vals):
        site = name.replace("real:", "")
        for i, k in enumerate(bars):
            m = rep["features"][k].get("matched", {}).get(site) if name != "sim" else None
            if m and m.get("skill") is not None and m.get("subsampled") == "a":
                ax.errorbar(x[i] + (j - (len(vals) - 1) / 2) * width, m["skill"], yerr=m["sd"], fmt="D", ms=4,
                            color="black", capsize=2, lw=1,
                            label=None if marked else "simulated, read at the site's number of events (sd)")
                marked = True
    ax.set_xticks(x, [f"{k.replace('_share', '').replace('readability_', 'read ').replace('_', ' ')}"
                      .replace(" ", "\n") + f"\n[{_verdict(rep, k)}]" for k in bars], fontsize=7)
    ax.set_xlabel("feature [result]")
    ax.set_ylabel("% (shares; readability: skill)")
    ax.set_title("shares and readability", fontsize=8.5)
    for ax in axes[len(dists) + 1:]:
        ax.set_visible(False)
    outside_legend(fig, axes)
    seen = " (through the real view)" if rep.get("view", {}).get("mode") == "real" else ""
    fig.suptitle(f"simulated {rep['sim']}{seen} against " + ", ".join(rep["real"]) + f": {summary_line(rep)}",
                 fontsize=11)
    save_figure(fig, path)
    plt.close(fig)
    return path


def _verdict(rep: dict, k: str) -> str:
    return {True: "pass", False: "FAIL", None: "–"}[rep["features"][k]["pass"]]


def write_report(sim: Scene, reals: list[Scene], out: Path, *, force: bool = False,
                 min_site_values: int = MIN_SITE_VALUES, view: str = "full") -> dict:
    """Write ``realism.json`` (strict JSON), ``realism.md`` and ``realism.png`` into ``out``; return
    the JSON's content."""
    import time

    from .io import write_json_atomic, write_text_atomic
    from .outputs import check_out_dir, output_dir
    from .report import write_report as write_html
    from .study import timing, versions

    t0 = time.time()
    check_out_dir(out, "realism", force=force)  # before any work (rules: experiments.outputs)
    rep = realism_report(sim, reals, min_site_values=min_site_values, view=view)
    body = {k: v for k, v in rep.items() if k != "_values"}
    with output_dir(out, "realism", force=force) as out:
        realism_figure(rep, out / "realism.png")
        body["provenance"] = {"versions": versions(), **timing(t0)}  # what report.html shows at its top
        write_json_atomic(out / "realism.json", body)
        write_text_atomic(out / "realism.md", f"# Realism: {rep['sim']} against {', '.join(rep['real'])}\n\n"
                          + to_markdown(rep) + "\n![histograms](realism.png)\n")
        write_html(out, "realism")
    return body
