# pre-commit (https://pre-commit.com): `pre-commit install` once, then ruff and mypy run before each commit.
# Local hooks with the tools already installed by `python3 -m pip install '.[test]'`, so nothing is fetched.
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff check
        entry: python3 -m ruff check --force-exclude  # pyproject's extend-exclude holds for named files too
        language: system
        types: [python]
      - id: mypy
        name: mypy
        entry: python3 -m mypy  # the packages come from pyproject's [tool.mypy], not from the staged files
        language: system
        types: [python]
        pass_filenames: false
