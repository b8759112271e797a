# pre-commit install: the checks of .ci/run that take seconds, on the files of each commit.
repos:
  - repo: https://github.com/pre-commit/pre-commit-hooks
    rev: v4.6.0
    hooks:
      - id: check-toml
      - id: check-yaml
      - id: end-of-file-fixer
        exclude: ^(benchmarks|scripts)/.*\.txt$
      - id: check-merge-conflict
  - repo: local  # the ruff and mypy of the environment (the test extra), so a commit is checked as .ci/run checks
    hooks:
      - id: ruff
        name: ruff check
        entry: ruff check --force-exclude
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format
        entry: ruff format --force-exclude
        language: system
        types: [python]
      - id: mypy
        name: mypy (public API)
        entry: mypy
        language: system
        pass_filenames: false
        types: [python]
