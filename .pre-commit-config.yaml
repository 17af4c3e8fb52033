# `pre-commit install` once (pre-commit from PyPI); the hooks run the venv's own tools,
# the same versions ./test.sh runs, so nothing is downloaded.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (the core)
        entry: .venv/bin/mypy
        language: system
        pass_filenames: false
        types: [python]
