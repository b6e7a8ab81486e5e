"""Scenario files: the TOML that says everything a training or evaluation run does.

`load(path, seed=None, steps_scale=1.0)` parses a file with `tomllib`, checks it against the schema in
one pass and returns a `Scenario` whose `data` has every default filled in. Every problem (an unknown
key with a did-you-mean suggestion, a wrong type, a missing rule file or checkpoint, a stage that
refers to a stage that does not exist or comes later) is collected, and one `ScenarioError` lists them
all with file, line and key path.

The modules, one concept each: `schema` (every key, its kind and default: the single source;
docs/scenarios.md documents each), `positions` (the line of each key), `checker` (problems and tables
of keys), `players` (references to opponents and checkpoints), `fill` (the sections completed and the
rule file checked by a one-env engine), `grid` (the cells of a grid), `reader` (reading, bounds,
scaling) and `write` (the resolved scenario as TOML).
"""

from piste.training.scenario.error import ScenarioError
from piste.training.scenario.players import check_reference
from piste.training.scenario.positions import KeyLines
from piste.training.scenario.reader import Scenario, load
from piste.training.scenario.schema import (
    MAX_FILE_BYTES,
    MAX_KEYS,
    REQUIRED,
    SCALED_HYPERPARAMETERS,
    SCHEMA,
    Key,
)
from piste.training.scenario.write import dumps

__all__ = [
    "MAX_FILE_BYTES",
    "MAX_KEYS",
    "REQUIRED",
    "SCALED_HYPERPARAMETERS",
    "SCHEMA",
    "Key",
    "KeyLines",
    "Scenario",
    "ScenarioError",
    "check_reference",
    "dumps",
    "load",
]
