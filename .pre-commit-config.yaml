# Local hooks: the same ruff and mypy that .ci/run uses, from the project's own environment
# (pip install -e ".[lint]"; then pre-commit install).
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check --fix
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format
        language: system
        types: [python]
      - id: mypy
        name: mypy (package)
        entry: mypy
        language: system
        pass_filenames: false
        files: ^cicrl_bench/
