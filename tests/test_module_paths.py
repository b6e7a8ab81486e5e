"""The module paths of earlier versions are gone from the package; their one table serves only the
pickles of an old run folder resumed with --trust-folder (piste.training.trusted)."""

from __future__ import annotations

import importlib
import pickle

import pytest

from piste.training.trusted import OLD_NAMES, OLD_PATHS, _unpickle


@pytest.mark.parametrize("old", sorted(OLD_PATHS))
def test_an_old_module_path_no_longer_imports(old: str) -> None:
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(old)


def test_a_trusted_pickle_naming_an_old_path_loads_and_a_plain_one_does_not() -> None:
    from piste.training.runlock import RunFolderLocked

    # What a pickle written before the move holds: the class under its old module path (protocol 0
    # is text, so the path can be swapped in place).
    blob = pickle.dumps(RunFolderLocked, protocol=0).replace(b"piste.training.runlock", b"piste.runlock")
    assert b"piste.runlock" in blob
    assert _unpickle(blob) is RunFolderLocked
    with pytest.raises(ModuleNotFoundError):
        pickle.loads(blob)


@pytest.mark.parametrize(("module", "name"), sorted(OLD_NAMES))
def test_a_class_that_left_its_module_is_found_by_the_table(module: str, name: str) -> None:
    from piste.training.lr_schedule import LRSchedule

    blob = pickle.dumps(LRSchedule, protocol=0).replace(b"piste.training.lr_schedule", module.encode())
    assert _unpickle(blob) is LRSchedule


def test_the_envs_first_names_are_gone() -> None:
    import gymnasium as gym

    import piste

    assert not hasattr(piste, "FoilEnv") and "piste/Foil-v0" not in gym.registry
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("piste.sports")
