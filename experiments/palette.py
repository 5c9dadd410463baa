"""One colour per model in every figure.

- A registered model (:mod:`tasnsc.predictors.registry`) has a fixed colour: its entry in
  :data:`FIXED` (the colours the sweep plot has always used), else the first unused colour of
  :data:`SPARE` in registration order, so a new registry line gets a colour of its own without
  an edit here.
- Any other name (a plugin ``module.path:Class`` or an entry point) gets a colour of
  :data:`PLUGIN_COLOURS` (the ``tab20b`` colormap without its palest shade) picked by the CRC-32 of
  the name: the same in every run, process and machine (Python's ``hash`` of a string is salted
  per process), and never one of the registered models' colours. Two plugins may share one.
- A model file's stem as ``tasnsc robustness`` names it (``tasnsc-A-s0``) has the colour of the
  longest registered name it starts with followed by ``-`` (:func:`model_key`).

Series that are not models (simulated and real sites in the realism figure) take
:data:`SITE_COLOURS`, none of which is a model colour.
"""

from __future__ import annotations

import zlib

from tasnsc.predictors import registry

#: fixed colours of the built-in models (matplotlib's tab10 red, orange, purple, blue, green; 40% grey)
FIXED = {"tasnsc": "#d62728", "tasnsc-signal": "#ff7f0e", "tasnsc-paper": "#9467bd",
         "asnsc": "#1f77b4", "knn": "#2ca02c", "cv": "#666666"}
#: colours of registered models without a FIXED one, in registration order (the rest of tab10)
SPARE = ("#8c564b", "#e377c2", "#bcbd22", "#17becf")
#: plugins: tab20b without the palest shade of each of its five hues
PLUGIN_COLOURS = ("#393b79", "#5254a3", "#6b6ecf", "#637939", "#8ca252", "#b5cf6b", "#8c6d31", "#bd9e39",
                  "#e7ba52", "#843c39", "#ad494a", "#d6616b", "#7b4173", "#a55194", "#ce6dbd")
#: a series with no model (a planner that ignores the walkers)
NO_MODEL = "#bbbbbb"
#: the realism figure's series: the simulated scene first, then each real site
SITE_COLOURS = ("#222222", "#e69f00", "#56b4e9", "#009e73", "#cc79a7", "#f0e442")
#: legend labels of the built-in models (a name not here is labelled with itself)
LABELS = {"tasnsc": "TASNSC", "tasnsc-signal": "TASNSC + signal", "tasnsc-paper": "TASNSC as published",
          "asnsc": "ASNSC", "knn": "curbside kNN", "cv": "constant velocity"}


def registered_colours() -> dict[str, str]:
    """Every registered model's colour, by name, in registration order."""
    spare = [c for c in SPARE if c not in FIXED.values()]
    out = {}
    for name in registry.names():
        out[name] = FIXED[name] if name in FIXED else (spare.pop(0) if spare else _hashed(name))
    return out


def _hashed(name: str) -> str:
    return PLUGIN_COLOURS[zlib.crc32(name.encode("utf-8")) % len(PLUGIN_COLOURS)]


def model_key(name: str) -> str:
    """The registered name ``name`` stands for: itself, or the longest registered name it starts
    with followed by ``-`` (a model file's stem such as ``tasnsc-signal-A-s0``); else ``name``."""
    names = registry.names()
    if name in names:
        return name
    prefixes = [n for n in names if name.startswith(n + "-")]
    return max(prefixes, key=len) if prefixes else name


def model_colour(name: str) -> str:
    """The colour of model ``name`` (a registered name, a model file's stem, or a plugin), as ``#rrggbb``."""
    key = model_key(name)
    return registered_colours().get(key) or _hashed(key)


def legend_label(name: str) -> str:
    """A model's legend label: :data:`LABELS` for a built-in name, the name itself otherwise."""
    return LABELS.get(name, name)
