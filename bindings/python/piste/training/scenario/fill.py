"""A scenario's sections checked and completed: defaults, the rule file and its parameters (by building
a one-env engine), the learner's hyperparameters, the stages and their players, the evaluations."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from piste.errors import did_you_mean
from piste.training.algorithms import BY_NAME, NETWORKS
from piste.training.scenario.checker import Checker, table, tables
from piste.training.scenario.players import check_reference, find_file, opponent
from piste.training.scenario.schema import TOP, describe


def _resolve_rules(ck: Checker, env: dict[str, Any], base: Path) -> None:
    from piste.shipped import SPORTS, sport_path

    rules = env.get("rules", "foil")
    if rules in SPORTS:
        env["rules"] = str(sport_path(rules))
        return
    found = find_file(rules, base)
    if found is None:
        looked = f"looked in the scenario's folder {base} and in {Path.cwd()}"
        if Path(rules).suffix == ".rules" or "/" in rules:
            # A path is not a misspelt sport (`my_foil.rules` is nothing like `foil_cards`): say where it was sought.
            ck.add(("env", "rules"), f"rule file {rules!r} not found ({looked})")
        else:
            hint = did_you_mean(rules, SPORTS, cutoff=0.5)
            ck.add(
                ("env", "rules"),
                f"no sport {rules!r}{hint} (piste ships {', '.join(SPORTS)}); no rule file of that name either ({looked})",
            )
        return
    env["rules"] = str(found)


def _check_engine(ck: Checker, env: dict[str, Any]) -> str | None:
    """Builds a one-env engine to check the rule file and parameter overrides; returns the rules hash."""
    from piste import _native
    from piste.errors import PisteError

    if not Path(env.get("rules", "")).is_file():
        return None
    # The rule file's own problems first, shown whole (every diagnostic, caret and suggestion) under
    # `env.rules`: only what is left after it compiles is about the parameter overrides.
    _, diagnostics, code = _native.rules_check(env["rules"])
    if code != 0:
        shown = "\n".join("    " + line if line else "" for line in diagnostics.rstrip().splitlines())
        ck.add(("env", "rules"), f"the rule file {env['rules']} has errors:\n{shown}")
        return None
    # Each override checked alone first, so every bad one is listed (a misspelt name does not hide a
    # non-whole `time_limit` until it is fixed), each under its own key.
    bad = False
    for name, value in env.get("params", {}).items():
        try:
            _native.rules_params(env["rules"], [(name, value)])
        except (PisteError, ValueError, TypeError) as err:
            ck.add(("env", "params", name), " ".join(m.strip() for m in str(err).strip().splitlines()[:3]))
            bad = True
    if bad:
        return None
    try:
        e = _native.Engine(env["rules"], 1, 1, list(env.get("params", {}).items()), 0.0, "stationary", "stationary")
    except (PisteError, ValueError) as err:
        msg = str(err).strip().splitlines()
        path: tuple[str, ...] = ("env", "params")
        for name in env.get("params", {}):
            if f"`{name}`" in str(err) or f"'{name}'" in str(err) or f" {name}" in str(err):
                path = ("env", "params", name)
                break
        ck.add(path, " ".join(m.strip() for m in msg[:3]))
        return None
    return e.rules_hash


def _check_hyperparameters(ck: Checker, learner: dict[str, Any]) -> None:
    algo = learner.get("algorithm", "PPO")
    own = {
        "policy",
        "env",
        "learning_rate",
        "policy_kwargs",
        "seed",
        "device",
        "tensorboard_log",
        "verbose",
        "_init_setup_model",
    }
    known = [k for k in BY_NAME[algo].parameters() if k not in own]
    for k, v in learner.get("hyperparameters", {}).items():
        if k not in known:
            if k in own:
                ck.add(("learner", "hyperparameters", k), f"`{k}` is set by the runner or by a key of [learner]")
            else:
                ck.unknown(("learner", "hyperparameters", k), known)
        elif isinstance(v, dict):
            ck.add(("learner", "hyperparameters", k), f"expected a number, string or list, not {describe(v)}")


def _check_schedule(ck: Checker, learner: dict[str, Any]) -> None:
    """`piecewise` needs its points; the piecewise keys mean nothing with another schedule."""
    piecewise = ("lr_points", "lr_interpolation", "lr_every", "lr_horizon")
    if learner.get("lr_schedule") == "piecewise":
        if "lr_points" not in learner:
            ck.add(("learner", "lr_schedule"), "`piecewise` needs `lr_points = [[fraction, rate], ...]`")
        if learner.get("algorithm") == "DAC":
            ck.add(("learner", "lr_schedule"), "DAC's schedule is `constant` (its own two stages) or `linear`")
        return
    for k in piecewise:
        if k in learner:
            ck.add(("learner", k), f'`{k}` is read only with lr_schedule = "piecewise"')


#: The longest name a run folder's files are named by (a file name holds 255 bytes, and piste adds to it).
MAX_NAME = 100


def _name_problem(name: str) -> str | None:
    """The rule `name` breaks as a name of files and folders inside a run folder (None: it keeps
    them all): it stays one plain folder name, with no separator, `..`, control or bidi character."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        return "letters, digits, `_`, `-` and `.`"
    if set(name) == {"."}:
        return "not only dots"
    if len(name) > MAX_NAME:
        return f"at most {MAX_NAME} characters long"
    return None


def _shown(name: str) -> str:
    return repr(name) if len(name) <= 40 else repr(name[:40]) + f"... ({len(name)} characters)"


def check_name(ck: Checker, path: tuple, name: str, what: str) -> None:
    why = _name_problem(name)
    if why is not None:
        ck.add(path, f"{what} is {why}; not {_shown(name)}")


def fill(ck: Checker, raw: dict[str, Any], path: Path, seed: int | None) -> dict[str, Any]:
    base = path.parent
    data: dict[str, Any] = {}
    for k in raw:
        if k not in TOP:
            ck.unknown((k,), list(TOP))
    for section, kind in TOP.items():
        if kind == "table":
            data[section] = table(ck, section, raw.get(section, {}), (section,))
        elif kind == "list":
            data[section] = tables(ck, section, raw.get(section, []), (section,))
    sc = data["scenario"]
    if "name" in sc:
        check_name(ck, ("scenario", "name"), sc["name"], "a scenario name (it names the run folder)")
    elif _name_problem(path.stem):
        why = _name_problem(path.stem)
        ck.add(
            ("scenario", "name"),
            f"the scenario is named by its file, {_shown(path.stem)}, and a scenario name (it names the "
            f'run folder) is {why}: give one with [scenario] name = "..."',
            (),
        )
    sc.setdefault("name", path.stem)
    if seed is not None:
        sc["seed"] = seed
    learner = data["learner"]
    pi, vf, act, lr = NETWORKS[learner.get("algorithm", "PPO")]
    learner.setdefault("policy_net", pi)
    learner.setdefault("value_net", vf)
    learner.setdefault("activation", act)
    learner.setdefault("learning_rate", lr)
    _check_hyperparameters(ck, learner)
    _check_schedule(ck, learner)
    report = data["report"]
    raw_report = raw.get("report", {}) if isinstance(raw.get("report", {}), dict) else {}
    replays, clips = report.get("replays_per_stage"), report.get("clips_per_stage")
    if isinstance(replays, int) and isinstance(clips, int) and clips > replays:
        if "clips_per_stage" in raw_report:
            ck.add(
                ("report", "clips_per_stage"),
                f"{clips} clips per stage, but only {replays} replays per stage to "
                "render them from (report.replays_per_stage)",
            )
        else:
            report["clips_per_stage"] = replays  # the default follows replays_per_stage down to 0
    env = data["env"]
    for k in ("n_envs", "threads"):
        if env.get(k) == 0:
            ck.add(("env", k), "expected a number >= 1")
    _resolve_rules(ck, env, base)
    rules_hash = _check_engine(ck, env)
    if rules_hash:
        env["rules_sha256"] = rules_hash
    stages = data["stage"]
    if not stages:
        ck.add(("stage",), "a scenario needs at least one [[stage]]", ())
    names = [s.get("name") for s in stages]
    for i, s in enumerate(stages):
        sp = ("stage", i)
        name = s.get("name")
        if name is not None:
            check_name(ck, sp + ("name",), name, "a stage name")
        if name is not None and names.index(name) != i:
            ck.add(sp + ("name",), f"two stages are named `{name}`")
        if s.get("steps") == 0:
            ck.add(sp + ("steps",), "expected a number of steps >= 1")
        if i == 0:
            s["learner"] = "fresh"
        earlier = [n for n in names[:i] if isinstance(n, str)]
        later = [n for n in names[i:] if isinstance(n, str)]
        if "opponent" in s:
            s["opponent"] = opponent(ck, s["opponent"], sp + ("opponent",), earlier, later, base)
        s["eval_against"] = [
            r
            for j, a in enumerate(s.get("eval_against", []))
            if (r := check_reference(ck, a, sp + ("eval_against", j), earlier, later, base, False))
        ]
    all_stages = [n for n in names if isinstance(n, str)]
    for i, ev in enumerate(data["evaluation"]):
        if "name" in ev:
            check_name(ck, ("evaluation", i, "name"), ev["name"], "an evaluation's name")
        ev.setdefault("name", f"evaluation_{i}")
        ev.setdefault("seed", sc["seed"])
        for side in ("a", "b"):
            got = check_reference(ck, ev.get(side), ("evaluation", i, side), all_stages, [], base, False)
            if got is not None:
                ev[side] = got
    data["grid"] = raw.get("grid", {})
    return data
