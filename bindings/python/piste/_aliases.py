"""The module paths piste had before its modules moved into sub-packages: `import piste.vec_env`
still works and gives the very module `piste.envs.vector` (one object: its names, private ones
included, and monkeypatching behave as before; pickles naming an old path load)."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
from types import ModuleType

#: old path -> where the module lives now
OLD_PATHS = {
    "piste._config": "piste.arguments",
    "piste.env": "piste.envs.single",
    "piste.vec_env": "piste.envs.vector",
    "piste.shm": "piste.envs.shm",
    "piste.parallel": "piste.envs.parallel",
    "piste.arena": "piste.envs.arena",
    "piste.ownership": "piste.envs.ownership",
    "piste.python_opponent": "piste.players.python",
    "piste.opponents": "piste.players.resolve",
    "piste.checkpoint": "piste.players.actor",
    "piste.checkpoint_reader": "piste.players.checkpoint_reader",
    "piste.runner": "piste.training.runner",
    "piste.scenario": "piste.training.scenario",
    "piste.checkpoints": "piste.training.checkpoints",
    "piste.resume": "piste.training.resume",
    "piste.runlock": "piste.training.runlock",
    "piste.algorithms": "piste.training.algorithms",
    "piste.metrics": "piste.training.metrics",
    "piste.tournament": "piste.evaluation.tournament",
    "piste.render": "piste.envs.render",
    "piste.video": "piste.media.video",
    "piste.clips": "piste.media.clips",
    "piste.plots": "piste.media.plots",
    "piste.cli_media": "piste.cli.media",
    "piste.cli_scenarios": "piste.cli.scenarios",
    "piste.argtypes": "piste.cli.argtypes",
    "piste.grid_report": "piste.report.grid",
}


class _OldPathFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in OLD_PATHS:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(OLD_PATHS[spec.name])

    def exec_module(self, module: ModuleType) -> None:
        """The module was run under its own path already."""


def install() -> None:
    if not any(isinstance(f, _OldPathFinder) for f in sys.meta_path):
        sys.meta_path.append(_OldPathFinder())
