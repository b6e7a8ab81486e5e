"""The paper's results from piste's run folders: `piste results` (or `python -m studies.paper`) copies
each run's small artefacts into docs/results/, draws the curves in the paper's layout, formats Tables
2 and 3, and writes docs/results.md with a verdict per claim computed from documented criteria.

Modules: claims (the paper's statements, numbers and the checks that judge them), runs (reading a
run folder), manifest (which run produces which claim), collect (what is copied, what is hashed),
gifs (clips of characteristic matches), document (the markdown), build (all of it in order).
"""

from studies.paper.build import build

__all__ = ["build"]
