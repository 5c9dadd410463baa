# pre-commit install  (once; then on every commit)   pre-commit run --all-files  (by hand)
# Local hooks run the ruff and mypy of the dev extra (pip install -e '.[dev]'), so that the hooks,
# .ci/run and your editor agree on versions and on the settings in pyproject.toml.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: mypy
        name: mypy (tasnsc, scenarios)
        entry: mypy
        language: system
        types_or: [python, pyi]
        pass_filenames: false  # the files of [tool.mypy] in pyproject.toml, checked together
