# Software for every rule when run with --use-conda: Python 3.11 plus this repository's package
# with the extras its commands use, [qc] and [sample] (pip resolves the pinned ranges in
# pyproject.toml).
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..[qc,sample]
