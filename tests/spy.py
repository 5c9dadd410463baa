"""A model file whose header names a module that records being imported: the tests that model
files import nothing they name (tests/test_plugins.py, tests/test_model_file_imports.py)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def spy_model_file(folder: Path, module: str) -> tuple[Path, Path]:
    """Write ``folder/module.py`` (its import writes ``folder/imported``; class ``Spy``, a
    constant-velocity predictor) and a model file whose header names ``module:Spy``; returns
    (model file, marker). Put ``folder`` on sys.path to make the module importable."""
    from experiments.models import make_model

    marker = folder / "imported"
    (folder / f"{module}.py").write_text(
        "import pathlib\n"
        f"pathlib.Path({str(marker)!r}).write_text('yes')\n"
        "from tasnsc import ConstantVelocity\n"
        "class Spy(ConstantVelocity):\n"
        "    pass\n")
    src = folder / "cv.npz"
    make_model("cv").fit().save(src)
    with np.load(src) as z:
        header = json.loads(str(z["__header__"]))
    header.update({"class": "Spy", "class_path": f"{module}:Spy"})
    bad = folder / "spy.npz"
    np.savez(bad, __header__=np.array(json.dumps(header)))
    return bad, marker
