"""One exception root: every piste error is a piste.PisteError, and the kinds also derive from the
built-in exception a user would catch."""

import piste


def test_exception_hierarchy() -> None:
    for cls in (piste.RulesError, piste.ActionError, piste.ReplayError, piste.ConfigError):
        assert issubclass(cls, piste.PisteError)
        assert issubclass(cls, ValueError)
    assert issubclass(piste.PisteIOError, piste.PisteError)
    assert issubclass(piste.PisteIOError, OSError)
    assert issubclass(piste.PisteError, Exception)


def test_unknown_sport_is_a_config_error() -> None:
    try:
        piste.sport_path("curling")
    except piste.ConfigError as e:
        assert "foil" in str(e)
    else:
        raise AssertionError("no error")


def test_versions() -> None:
    assert piste.MUJOCO_VERSION == "3.17.0"
    assert piste.__version__
