"""Realism report: simulated walkers against real recordings, statistic by statistic.

``tasnsc realism --sim SCENE --real SCENE [--real SCENE ...] --out DIR`` writes ``realism.json``,
``realism.md`` and ``realism.png`` (both histograms of every statistic in one panel). Each
statistic is a distribution over walkers or events, compared with the Wasserstein-1 distance
(``scipy.stats.wasserstein_distance``, in the statistic's unit); the distance between the real
scenes is given beside it as the scale of real-world variation.

Statistics, all in the curbside frame of the corner concerned:

- ``speed``: each track's median speed over its moving samples (m/s; moving: above ``MOVING_MPS``).
- ``lateral_offset``: each track's median distance from the curb line while it walks along a
  sidewalk toward a corner (m; samples beyond the corner zone, up to ``SIDEWALK_REACH_M`` out and
  at most ``SIDEWALK_MAX_M`` from the curb).
- ``heading_change``: at each corner entry event, the turn from the observed heading to the
  5 s future displacement (deg, signed; mirrored for curb-2 approaches, so + is toward the block).
- ``crosswalk_entry``: where a walker steps onto a crosswalk, its signed offset from the
  crosswalk's centre line (m).
- ``red_wait``: time stood still (below ``MOVING_MPS``, within ``WAIT_NEAR_M`` of the entry point)
  in the 60 s before stepping onto a crosswalk, for entries whose walker arrived there (began its
  last still spell, or stepped on without one) while the crosswalk showed don't-walk (s).
- ``stop_share``: 1 for a track that stands still for at least ``STOP_S`` somewhere, else 0; the
  distance between two shares is their difference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tasnsc.data.motion import MOVING_SPEED
from tasnsc.data.scene import Scene
from tasnsc.evaluation.protocol import entry_events

MOVING_MPS = MOVING_SPEED  # below this a walker stands still (the predictors' threshold)
STOP_S = 1.0  # a stop lasts at least this long
SPEED_WINDOW_S = 1.0  # speeds are displacements over this window
WAIT_NEAR_M = 6.0  # a walker waits for the signal within this distance of where it steps onto the crosswalk
SIDEWALK_REACH_M = 25.0
SIDEWALK_MAX_M = 6.0
OWN_FILES = ("realism.json", "realism.md", "realism.png")

STATS = {  # name: (unit, label, histogram range)
    "speed": ("m/s", "walking speed (track median)", (0.0, 2.5)),
    "lateral_offset": ("m", "distance from the curb on the sidewalk", (0.0, SIDEWALK_MAX_M)),
    "heading_change": ("deg", "heading change through the corner (5 s)", (-180.0, 180.0)),
    "crosswalk_entry": ("m", "crosswalk entry: offset from its centre line", (-5.0, 5.0)),
    "red_wait": ("s", "waiting time at don't-walk", (0.0, 60.0)),
    "stop_share": ("share", "walkers who stop (>= 1 s)", (0.0, 1.0)),
}


def _speeds(scene: Scene):
    """Per track: (track, speed per sample (n,), dt per sample). The speed is the displacement over
    ``SPEED_WINDOW_S`` centred on the sample: JuPedSim's walkers in a waiting set jitter in place
    (0.1 s steps at full speed, position sd about 7 cm), which a step-to-step speed counts as walking."""
    for tr in scene.track_list:
        if len(tr.t) < 3:
            continue
        dt = np.r_[np.diff(tr.t), tr.t[-1] - tr.t[-2]]
        a = np.searchsorted(tr.t, tr.t - SPEED_WINDOW_S / 2)
        b = np.minimum(np.searchsorted(tr.t, tr.t + SPEED_WINDOW_S / 2, side="right") - 1, len(tr.t) - 1)
        span = np.maximum(tr.t[b] - tr.t[a], 1e-9)
        v = np.linalg.norm(tr.xy[b] - tr.xy[a], axis=1) / span
        yield tr, v, dt


def _longest_still(v: np.ndarray, dt: np.ndarray) -> float:
    still = v < MOVING_MPS
    best = run = 0.0
    for s, d in zip(still, dt):
        run = run + d if s else 0.0
        best = max(best, run)
    return best


def walker_statistics(scene: Scene) -> dict[str, np.ndarray]:
    """The statistics of one scene, each an array of values (see the module docstring)."""
    from shapely import contains_xy
    from shapely.geometry import LineString, Polygon

    out = {k: [] for k in STATS}
    corners = scene.corners
    for tr, v, dt in _speeds(scene):
        moving = v >= MOVING_MPS
        if moving.sum() >= 5:
            out["speed"].append(float(np.median(v[moving])))
        out["stop_share"].append(float(_longest_still(v, dt) >= STOP_S))
        lat = []
        for c in corners:
            q = c.frame.to_curb(tr.xy)
            s = np.sin(np.radians(c.frame.angle_deg))
            for along, across in ((0, 1), (1, 0)):  # along curb 1 (distance from it: y' sin a), then curb 2
                d = q[:, across] * s
                on = (q[:, along] > c.zone) & (q[:, along] < c.zone + SIDEWALK_REACH_M) & (d > 0) & (d < SIDEWALK_MAX_M)
                on &= moving
                if on.sum() >= 10:
                    lat.append(float(np.median(d[on])))
        if lat:
            out["lateral_offset"].append(float(np.median(lat)))
        for x in scene.crossings:
            line = np.asarray(x.centreline, float)
            poly = Polygon(x.polygon) if x.polygon is not None else LineString(line).buffer(2.0, cap_style="flat")
            inside = contains_xy(poly, tr.xy[:, 0], tr.xy[:, 1])
            for i in np.flatnonzero(inside[1:] & ~inside[:-1]) + 1:
                a, b = line[0], line[-1]
                u = (b - a) / np.linalg.norm(b - a)
                out["crosswalk_entry"].append(float((tr.xy[i] - a) @ np.array([-u[1], u[0]])))
                if x.signal is None:
                    continue
                j0 = int(np.searchsorted(tr.t, tr.t[i] - 60.0))
                near = np.linalg.norm(tr.xy[j0:i] - tr.xy[i], axis=1) < WAIT_NEAR_M
                still = (v[j0:i] < MOVING_MPS) & near
                if still.any():  # arrival: the start of the last still spell near the kerb
                    k = int(np.flatnonzero(still)[-1])
                    while k > 0 and still[k - 1]:
                        k -= 1
                    wait, t_arrive = float(dt[j0:i][k:][still[k:]].sum()), float(tr.t[j0 + k])
                else:
                    wait, t_arrive = 0.0, float(tr.t[i])
                state = scene.signal_state(x.signal, t_arrive) if len(scene.signals) else None
                if state in ("red", "yellow"):
                    out["red_wait"].append(wait)
    events, _ = entry_events(scene)
    from experiments.learnability import approach_curb

    for e in events:
        c = scene.corner(e.corner_id)
        q_obs = c.frame.to_curb(e.obs)
        fut = c.frame.to_curb(np.vstack([e.obs[-1:], e.future]))
        a = q_obs[-1] - q_obs[max(0, len(q_obs) - 11)]
        b = fut[-1] - fut[0]
        if np.hypot(*b) < 1.0 or np.hypot(*a) < 1e-6:
            continue  # the walker waits: no heading
        if approach_curb(scene, e) == 2:
            a, b = a[::-1], b[::-1]
        ang = np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b))
        out["heading_change"].append(float(ang))
    return {k: np.asarray(v, float) for k, v in out.items()}


def _distance(name: str, a: np.ndarray, b: np.ndarray) -> float:
    from scipy.stats import wasserstein_distance

    if len(a) == 0 or len(b) == 0:
        return float("nan")
    if name == "stop_share":
        return float(abs(a.mean() - b.mean()))
    return float(wasserstein_distance(a, b))


def _summary(v: np.ndarray) -> dict:
    if len(v) == 0:
        return {"n": 0}
    return {"n": int(len(v)), "mean": float(v.mean()), "median": float(np.median(v)),
            "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90))}


def realism_report(sim: Scene, reals: list[Scene]) -> dict:
    s = walker_statistics(sim)
    r = {x.name: walker_statistics(x) for x in reals}
    out = {"sim": sim.name, "real": [x.name for x in reals], "stats": {}}
    for k, (unit, label, _) in STATS.items():
        row = {"unit": unit, "label": label, "sim": _summary(s[k]), "real": {n: _summary(v[k]) for n, v in r.items()},
               "w1": {n: _distance(k, s[k], v[k]) for n, v in r.items()}}
        names = list(r)
        row["w1_between_real"] = {f"{a}-{b}": _distance(k, r[a][k], r[b][k])
                                  for i, a in enumerate(names) for b in names[i + 1:]}
        out["stats"][k] = row
    out["_values"] = {"sim": s, **{f"real:{n}": v for n, v in r.items()}}
    return out


def to_markdown(rep: dict) -> str:
    reals = rep["real"]
    head = ["statistic", "unit", f"sim {rep['sim']}: median (n)"]
    head += [f"{n}: median (n)" for n in reals] + [f"W1 sim-{n}" for n in reals]
    if len(reals) > 1:
        head += ["W1 between real"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(["---"] * len(head)) + "|"]

    def med(d):
        return "– (0)" if d["n"] == 0 else f"{d['median']:.2f} ({d['n']})"

    for k, row in rep["stats"].items():
        cells = [row["label"], row["unit"], med(row["sim"]) if k != "stop_share" else _share(row["sim"])]
        cells += [med(row["real"][n]) if k != "stop_share" else _share(row["real"][n]) for n in reals]
        cells += [_f(row["w1"][n]) for n in reals]
        if len(reals) > 1:
            cells.append(", ".join(_f(v) for v in row["w1_between_real"].values()))
        lines.append("| " + " | ".join(cells) + " |")
    note = ("\nW1: Wasserstein-1 distance between the two distributions, in the statistic's unit (for the share "
            "of walkers who stop: the difference of the shares). Median over walkers or events; n in brackets.\n")
    return "\n".join(lines) + "\n" + note


def _share(d: dict) -> str:
    return "– (0)" if d["n"] == 0 else f"{100 * d['mean']:.0f}% ({d['n']})"


def _f(v: float) -> str:
    return "–" if not np.isfinite(v) else f"{v:.2f}"


def realism_figure(rep: dict, path: Path) -> Path:
    from .plots import _mpl

    plt = _mpl()
    fig, axes = plt.subplots(2, 3, figsize=(14, 7.5))
    vals = rep["_values"]
    colours = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd"]
    for ax, (k, (unit, label, rng)) in zip(axes.ravel(), STATS.items()):
        bins = np.linspace(*rng, 2 + 1 if k == "stop_share" else 25)
        for (name, v), col in zip(vals.items(), colours):
            v = v[k]
            if len(v) == 0:
                continue
            ax.hist(np.clip(v, *rng), bins=bins, density=True, histtype="step", lw=1.8, color=col,
                    label=f"{name.replace('real:', '')} (n={len(v)})")
        ax.set_title(label, fontsize=10)
        ax.set_xlabel(unit)
        ax.legend(fontsize=7)
    fig.suptitle(f"simulated {rep['sim']} against " + ", ".join(rep["real"]), fontsize=11)
    fig.tight_layout()
    from .plots import save_figure

    save_figure(fig, path)
    plt.close(fig)
    return path


def check_out(out: Path, force: bool) -> Path:
    """``out`` may be new, or hold only this report's own files (replaced); anything else needs ``force``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: a file is in the way; expected a folder")
    if out.is_dir() and not force:
        foreign = sorted(p.name for p in out.iterdir() if p.name not in OWN_FILES)
        if foreign:
            raise ValueError(f"--out {out}: holds files this report did not write ({', '.join(foreign[:3])}); "
                             f"choose an empty folder or pass --force (those files are kept, "
                             f"{', '.join(OWN_FILES)} replaced)")
    return out


def write_report(sim: Scene, reals: list[Scene], out: Path, *, force: bool = False) -> dict:
    from .io import write_json_atomic, write_text_atomic

    out = check_out(out, force)
    rep = realism_report(sim, reals)
    out.mkdir(parents=True, exist_ok=True)
    realism_figure(rep, out / "realism.png")
    body = {k: v for k, v in rep.items() if k != "_values"}
    write_json_atomic(out / "realism.json", body)
    write_text_atomic(out / "realism.md", f"# Realism: {rep['sim']} against {', '.join(rep['real'])}\n\n"
                      + to_markdown(rep) + "\n![histograms](realism.png)\n")
    return body
