"""The module paths of earlier versions import as the very modules they moved to."""

from __future__ import annotations

import importlib
import pickle
import subprocess
import sys

import pytest

from piste._aliases import OLD_PATHS


@pytest.mark.parametrize("old", sorted(OLD_PATHS))
def test_an_old_module_path_is_the_moved_module(old: str) -> None:
    assert importlib.import_module(old) is importlib.import_module(OLD_PATHS[old])


def test_old_paths_work_in_a_fresh_interpreter_in_every_import_form() -> None:
    code = (
        "from piste import vec_env, argtypes\n"
        "import piste.scenario as s\n"
        "from piste.runner import Runner\n"
        "import piste.envs.vector, piste.training.scenario, piste.training.runner\n"
        "assert vec_env is piste.envs.vector and s is piste.training.scenario\n"
        "assert Runner is piste.training.runner.Runner\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_a_pickle_naming_an_old_path_loads() -> None:
    from piste.errors import PisteError
    from piste.training.runlock import RunFolderLocked

    # what a pickle written before the move holds: the class under its old module path (protocol 0
    # is text, so the path can be swapped in place)
    blob = pickle.dumps(RunFolderLocked, protocol=0).replace(b"piste.training.runlock", b"piste.runlock")
    assert b"piste.runlock" in blob
    assert pickle.loads(blob) is RunFolderLocked and issubclass(RunFolderLocked, PisteError)


def test_a_name_that_never_existed_is_still_an_import_error() -> None:
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("piste.no_such_module")


def test_the_envs_first_names_make_the_same_env() -> None:
    import gymnasium as gym

    import piste

    assert piste.FoilEnv is piste.PisteEnv
    made = [gym.make(i, rules="epee", opponent="stationary") for i in (piste.ENV_ID, piste.FOIL_ENV_ID)]
    try:
        assert [type(e.unwrapped) for e in made] == [piste.PisteEnv, piste.PisteEnv]
        obs = [e.reset(seed=3)[0] for e in made]
        assert (obs[0] == obs[1]).all()
    finally:
        for e in made:
            e.close()
