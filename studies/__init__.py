"""The project's studies: work done with piste rather than piste itself, run from a checkout of the
repository and not part of the wheel. `studies.paper` turns the run folders of the paper's experiments
into docs/results.md (`piste results`, or `python -m studies.paper` from the checkout); `studies/authors`
holds the files of the study of the paper's reference code (scenarios, rule files, and a script run by
its path)."""
