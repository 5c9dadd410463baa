"""Bring your own predictor: plugins by module path or entry point, listing, and a contract check.

A predictor is named in three ways wherever a command takes ``--model``:

- a built-in name (:mod:`tasnsc.predictors.registry`);
- ``module.path:ClassName``: any importable class following the predictor protocol
  (:class:`tasnsc.Predictor`; subclassing it is the easy way);
- ``path/to/file.py:ClassName``: the same class named by its file, from any folder (see
  :func:`module_spec`);
- the name of an entry point in the group ``tasnsc.predictors`` of an installed package
  (``[project.entry-points."tasnsc.predictors"] mymodel = "mypkg.models:MyPredictor"``).

Parameters come from ``--model-param name=value`` (alias ``--param``). Results name the plugin's
class and, where the module belongs to an installed distribution, its version.
"""

from __future__ import annotations

import importlib
import importlib.metadata as md
import inspect
import re
from pathlib import Path

from tasnsc.predictors import registry
from tasnsc.predictors.persist import ENTRY_POINT_GROUP


def _entry_points() -> dict:
    return {ep.name: ep for ep in md.entry_points(group=ENTRY_POINT_GROUP)}


def available_models() -> list[dict]:
    """Built-in and plugged-in models: ``[{name, kind, target}]``."""
    out = [{"name": m, "kind": "built-in", "target": "tasnsc"} for m in registry.names()]
    out += [{"name": n, "kind": "entry point", "target": ep.value} for n, ep in sorted(_entry_points().items())]
    return out


def _unknown(spec: str, why: str = "") -> ValueError:
    names = ", ".join(m["name"] for m in available_models())
    return ValueError(f"--model {spec!r}: {why + '; ' if why else ''}expected a model file, one of {names}, "
                      "module.path:ClassName or path/to/file.py:ClassName (see 'tasnsc models')")


def _import(spec: str, mod_name: str):
    """Import a plugin's module under the guard (time limit; exits, syntax and other errors named)."""
    from tasnsc.evaluation.gate import PluginError, guarded

    try:
        return guarded(f"plugin {spec}", f"importing module {mod_name!r}", importlib.import_module, mod_name)
    except PluginError as err:
        e = err.__cause__
        if isinstance(e, ImportError):
            hint = "" if is_file_spec(spec) else (f"; from another folder, name its file: "
                                                   f"path/to/{mod_name.replace('.', '/')}.py:{spec.partition(':')[2]}")
            raise _unknown(spec, f"cannot import module {mod_name!r} ({e}{hint})") from None
        if isinstance(e, SyntaxError):
            raise ValueError(f"plugin {spec}: module {mod_name!r} has a syntax error ({e.filename}, line {e.lineno}: "
                             f"{e.msg}); expected an importable Python module") from None
        raise


#: ``path/to/file.py:ClassName`` (the path may hold colons, as a Windows drive does)
_FILE_SPEC = re.compile(r"^(?P<path>.+\.py):(?P<cls>[A-Za-z_][\w.]*)$")


def is_file_spec(spec: str) -> bool:
    """Whether ``spec`` names a plugin by its file, ``path/to/file.py:ClassName``."""
    return bool(_FILE_SPEC.match(spec))


def _dotted_name(path: Path) -> tuple[str, Path]:
    """The module name of the file ``path`` and the folder it imports from: the file's own stem
    beside it, or, inside a package (folders holding ``__init__.py``), the dotted path from the
    outermost package, so that a file of ``examples/`` is ``examples.damped_velocity`` from
    wherever it is named (the name its model files record)."""
    parts, folder = [path.stem], path.parent
    while (folder / "__init__.py").is_file() and folder.parent != folder:
        parts.insert(0, folder.name)
        folder = folder.parent
    return ".".join(parts), folder


def module_spec(spec: str) -> str:
    """``spec`` with a plugin file (``path/to/file.py:ClassName``) turned into ``module.path:ClassName``,
    the folder it imports from appended to ``sys.path`` (so that this process and its workers
    import it by that name); any other spec unchanged. The file must exist, and its module name
    must not be taken by another module (ValueError naming both)."""
    m = _FILE_SPEC.match(spec)
    if not m:
        return spec
    import importlib.util
    import sys

    path = Path(m["path"]).expanduser()
    if not path.is_file():
        raise ValueError(f"plugin {spec}: no such file {str(path)!r}; expected path/to/file.py:ClassName "
                         "(or module.path:ClassName)")
    path = path.resolve()
    name, root = _dotted_name(path)
    if str(root) not in sys.path:
        sys.path.append(str(root))  # after everything installed: the file adds a module, replaces none
    try:
        found = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        found = None
    origin = Path(found.origin).resolve() if found is not None and found.origin else None
    if origin is not None and origin != path:
        raise ValueError(f"plugin {spec}: its module name {name!r} is taken by {origin}; rename the file (or its "
                         "package), or name the class as module.path:ClassName")
    return f"{name}:{m['cls']}"


def resolve_class(spec: str):
    """The class named by ``module.path:ClassName``, ``path/to/file.py:ClassName`` or an entry point name."""
    eps = _entry_points()
    if ":" not in spec and spec in eps:
        spec = eps[spec].value
    if ":" not in spec:
        raise _unknown(spec)
    mod_name, _, cls_name = module_spec(spec).partition(":")
    import os
    import sys

    if os.getcwd() not in sys.path and "" not in sys.path:  # as `python -m` would: modules beside you import
        sys.path.insert(0, os.getcwd())
    mod = _import(spec, mod_name)
    cls = mod
    for part in cls_name.split("."):
        cls = getattr(cls, part, None)
        if cls is None:
            raise _unknown(spec, f"module {mod_name!r} has no {cls_name!r}")
    if not inspect.isclass(cls):
        raise _unknown(spec, f"{spec!r} is not a class")
    missing = [a for a in ("fit", "predict_batch") if not callable(getattr(cls, a, None))]
    if missing:
        raise ValueError(f"plugin {spec}: has no {', '.join(missing)}; a predictor needs fit(scenes) -> self and "
                         "predict_batch(obs_list, corners, signals) -> list[Prediction] (see tasnsc.Predictor)")
    return cls


def make_plugin(spec: str, seed: int = 0, params: dict | None = None):
    """An unfitted instance of a plugin class, with ``params`` (and ``seed`` if it takes one)."""
    cls = resolve_class(spec)
    kw = dict(params or {})
    from tasnsc.evaluation.gate import PluginError, guarded

    try:
        sig = inspect.signature(cls)
    except (TypeError, ValueError):
        sig = None
    if sig is not None and "seed" in sig.parameters and "seed" not in kw:
        kw["seed"] = seed
    try:
        return guarded(f"plugin {spec}", "construction", cls, **kw)
    except PluginError as err:
        if isinstance(err.__cause__, TypeError):
            raise ValueError(f"plugin {spec}: cannot be made with parameters {kw} ({err.__cause__})") from None
        raise


def is_builtin(spec: str) -> bool:
    return spec in registry.names()


def can_save(model) -> bool:
    """Whether a model can go into a model file: subclasses of :class:`tasnsc.Predictor` (a class
    with learned state overrides ``_state`` / ``_set_state``; ``check-predictor`` tests the round
    trip). Anything else is trained in the process that uses it and not cached."""
    from tasnsc import Predictor

    return isinstance(model, Predictor)


def describe(model) -> dict:
    """Name, class path and version of a predictor, for result files."""
    cls = type(model)
    module = cls.__module__
    top = module.split(".")[0]
    version = None
    try:
        dists = md.packages_distributions().get(top, [])
        if dists:
            version = md.version(dists[0])
    except Exception:  # noqa: BLE001 - metadata is best effort
        version = None
    return {"name": getattr(model, "name", cls.__name__), "class": f"{module}:{cls.__qualname__}",
            "version": version if version is not None else getattr(model, "__version__", None)}


def read_model_file(path, plugin: str | None = None):
    """:func:`tasnsc.predictors.persist.read_model` of ``path``, with ``plugin`` (``module.path:Class``
    or an entry point name, as the user gave it; None for a built-in's file) as the class a plugin's
    file must hold: a model file never makes tasnsc import a module it names."""
    from tasnsc.predictors.persist import check_model_file, read_model

    if str(path).endswith(".py"):
        raise ValueError(f"{path}: a Python file, not a model file; to use a predictor class it defines, name the "
                         f"class: {path}:ClassName")
    cls = None if plugin is None or is_builtin(plugin) else resolve_class(plugin)
    if cls is not None:
        held = str(check_model_file(path).get("class_path") or "")
        if not held or held.startswith("tasnsc."):
            raise ValueError(f"{path}: the file holds a built-in model ({held or 'no class path'}); expected a "
                             f"{plugin} model (the plugin given); drop --plugin for a built-in's file")
    return read_model(path, plugin=cls)
