"""Scenario files: the TOML that says everything a training or evaluation run does.

`load(path, seed=None, steps_scale=1.0)` parses a file with `tomllib`, checks it against the schema
below in one pass and returns a `Scenario` whose `data` has every default filled in. Every problem
(an unknown key with a did-you-mean suggestion, a wrong type, a missing rule file or checkpoint, a
stage that refers to a stage that does not exist or comes later) is collected, and one
`ScenarioError` lists them all with file, line and key path. `tomllib` reports no positions, so the
line of each key is found by `_Lines`, a small scanner of the (already valid) TOML text.

Every key is documented in docs/scenarios.md; `SCHEMA` below is the single source of the keys, their
types and their defaults.
"""

from __future__ import annotations

import bisect
import copy
import difflib
import hashlib
import itertools
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from piste.errors import ConfigError
from piste.players.resolve import BUILT_IN

# The algorithm and opponent lists live in their own modules; the names stay here for old imports.
from piste.training.algorithms import ALGORITHMS, NETWORKS, ON_POLICY  # noqa: F401 (old import paths)


def algorithm_class(name: str) -> Any:
    """The class of an algorithm named in [learner]: SB3's, or piste's own DAC."""
    if name == "DAC":
        from piste.dac import DAC

        return DAC
    import stable_baselines3 as sb3

    return getattr(sb3, name)


#: Hyperparameters that count steps: `--steps-scale` scales them with every other step count.
SCALED_HYPERPARAMETERS = ("n_steps", "learning_starts")  # batch_size: clamped to the rollout


class ScenarioError(ConfigError):
    """A scenario file with problems; the message lists every one, with file, line and key path."""

    def __init__(self, path: Path | str, problems: list[str]) -> None:
        self.path = str(path)
        self.problems = problems
        n = len(problems)
        head = f"{path}: {n} problem{'s' if n != 1 else ''}; nothing was run and nothing was written"
        super().__init__("\n".join([head, *(f"  {p}" for p in problems)]))


# ---- the schema ----------------------------------------------------------------------------------
# Each key: (type, default). Types: "str", "int", "float", "bool", "ints" (list of int), "strs",
# "params" (table of name -> number), "table" (free table), "opponent", or a tuple of allowed strings.
# A default of REQUIRED must be given; a default of None means "absent unless given".

REQUIRED = object()
#: Far above any real scenario (a few kilobytes, a few hundred keys): a file past them is refused
#: before it is parsed.
MAX_FILE_BYTES = 1 << 20
MAX_KEYS = 20_000

SCHEMA: dict[str, dict[str, tuple[Any, Any]]] = {
    "scenario": {
        "name": ("str", None),  # default: the file's stem
        "description": ("str", ""),
        "reproduces": ("str", ""),
        "seed": ("int", 0),
    },
    "env": {
        "rules": ("str", "foil"),
        "params": ("params", {}),
        "n_envs": ("int", 8),
        "threads": ("int", 1),
        "backend": (("inproc", "shm"), "inproc"),
        "random_init": ("float", 0.0),
        "max_episode_steps": ("int", 0),
    },
    "learner": {
        "algorithm": (ALGORITHMS, "PPO"),
        "device": (("cpu", "cuda", "auto"), "cpu"),
        "policy_net": ("ints", None),  # default: Table 1 for the algorithm
        "value_net": ("ints", None),
        "activation": (("tanh", "relu"), None),
        "learning_rate": ("float", None),
        "lr_schedule": (("constant", "linear"), "constant"),
        "lr_final": ("float", 0.0),
        "hyperparameters": ("table", {}),
    },
    "metrics": {
        "window": ("int", 100),
        "every": ("int", 10_000),
    },
    "report": {
        # Replays recorded at each stage's end (learner against the stage's opponent), and of the
        # first matches of each half of every final evaluation; 0: none. Not scaled by --steps-scale.
        "replays_per_stage": ("int", 2),
        # Video clips rendered from a stage's replays (at most replays_per_stage; default 1, 0 when
        # replays_per_stage is 0).
        "clips_per_stage": ("int", 1),
    },
    "stage": {
        "name": ("str", REQUIRED),
        "steps": ("int", REQUIRED),
        "opponent": ("opponent", REQUIRED),
        "learner": (("continue", "fresh"), "continue"),
        "checkpoint_every": ("int", 0),
        "eval_every": ("int", 0),
        "eval_episodes": ("int", 100),
        "eval_against": ("strs", ["stationary"]),
    },
    "evaluation": {
        "name": ("str", None),
        "a": ("str", "learner"),
        "b": ("str", "stationary"),
        "episodes": ("int", 200),
        "seed": ("int", None),  # default: the scenario's seed
        # Who samples its actions from its policy's distribution (absent: "none", both deterministic).
        "sample": (("none", "a", "b", "both"), None),
    },
    "cross_evaluation": {
        "name": ("str", None),
        "a": ("int", REQUIRED),
        "b": ("int", REQUIRED),
        "episodes": ("int", 200),
        "sample": (("none", "a", "b", "both"), None),
    },
}
TOP = {
    "scenario": "table",
    "env": "table",
    "learner": "table",
    "metrics": "table",
    "report": "table",
    "stage": "list",
    "evaluation": "list",
    "cross_evaluation": "list",
    "grid": "grid",
}
OPPONENT_KEYS = {"kind": None, "refresh_every": 100_000, "start": "learner", "members": None}
MEMBER_KEYS = ("opponent", "weight")
#: Step counts that `--steps-scale` multiplies (episode counts too).
SCALED = {
    "stage": ("steps", "checkpoint_every", "eval_every", "eval_episodes"),
    "evaluation": ("episodes",),
    "cross_evaluation": ("episodes",),
    "metrics": ("every", "window"),
}


@dataclass
class Scenario:
    """A checked scenario: `data` holds every key with its default filled in (one grid cell)."""

    path: Path
    data: dict[str, Any]
    cells: list[dict[str, Any]] = field(default_factory=list)  # the grid's overrides, one per cell
    cell: int | None = None

    @property
    def name(self) -> str:
        return self.data["scenario"]["name"]

    @property
    def seed(self) -> int:
        return self.data["scenario"]["seed"]

    @property
    def stages(self) -> list[dict[str, Any]]:
        return self.data["stage"]


# ---- line numbers ---------------------------------------------------------------------------------


class _Lines:
    """The line of every key path in a TOML text (which tomllib has already found valid).

    Paths are tuples: ("stage", 1, "opponent", "members", 0, "weight"). A path it did not record
    resolves to its nearest recorded ancestor."""

    _KEY = re.compile(
        r'\s*((?:[A-Za-z0-9_-]+|"[^"]*"|\'[^\']*\')(?:\s*\.\s*(?:[A-Za-z0-9_-]+|"[^"]*"|\'[^\']*\'))*)\s*='
    )

    def __init__(self, text: str) -> None:
        self.text = text
        self.lines: dict[tuple, int] = {}
        self._counts: dict[tuple, int] = {}
        self._pos = 0
        self._starts = [0] + [m.end() for m in re.finditer("\n", text)]
        try:
            self._scan()
        except (IndexError, ValueError, RecursionError):
            pass  # positions are a courtesy; the data came from tomllib

    def line(self, path: tuple) -> int | None:
        p = tuple(path)
        while p:
            if p in self.lines:
                return self.lines[p]
            p = p[:-1]
        return None

    def _lineno(self, pos: int) -> int:
        # A binary search over the line starts: counting newlines from the start for every key made
        # a file of many keys quadratic.
        return bisect.bisect_right(self._starts, pos)

    @staticmethod
    def _split_key(raw: str) -> tuple:
        parts = re.findall(r'"([^"]*)"|\'([^\']*)\'|([A-Za-z0-9_-]+)', raw)
        return tuple(a or b or c for a, b, c in parts)

    def _scan(self) -> None:
        t = self.text
        table: tuple = ()
        while self._pos < len(t):
            self._skip_space(newlines=True)
            if self._pos >= len(t):
                break
            c = t[self._pos]
            if c == "#":
                self._skip_comment()
            elif t.startswith("[[", self._pos):
                end = t.index("]]", self._pos)
                key = self._split_key(t[self._pos + 2 : end])
                i = self._counts.get(key, 0)
                self._counts[key] = i + 1
                table = key + (i,)
                self.lines.setdefault(key, self._lineno(self._pos))
                self.lines[table] = self._lineno(self._pos)
                self._pos = end + 2
            elif c == "[":
                end = t.index("]", self._pos)
                table = self._split_key(t[self._pos + 1 : end])
                self.lines[table] = self._lineno(self._pos)
                self._pos = end + 1
            else:
                self._key_value(table)

    def _skip_space(self, newlines: bool) -> None:
        t = self.text
        while self._pos < len(t) and (t[self._pos] in " \t\r" or (newlines and t[self._pos] == "\n")):
            self._pos += 1

    def _skip_comment(self) -> None:
        end = self.text.find("\n", self._pos)
        self._pos = len(self.text) if end < 0 else end

    def _skip_blank(self) -> None:
        while True:
            self._skip_space(newlines=True)
            if self._pos < len(self.text) and self.text[self._pos] == "#":
                self._skip_comment()
            else:
                return

    def _key_value(self, prefix: tuple) -> None:
        m = self._KEY.match(self.text, self._pos)
        if not m:
            raise ValueError("not a key")
        path = prefix + self._split_key(m.group(1))
        self.lines[path] = self._lineno(self._pos + len(m.group(0)) - len(m.group(0).lstrip()))
        self._pos = m.end()
        self._skip_space(newlines=False)
        self._value(path)

    def _value(self, path: tuple) -> None:
        t = self.text
        c = t[self._pos]
        if c == "[":
            self._pos += 1
            i = 0
            while True:
                self._skip_blank()
                if t[self._pos] == "]":
                    self._pos += 1
                    return
                self.lines[path + (i,)] = self._lineno(self._pos)
                self._value(path + (i,))
                i += 1
                self._skip_blank()
                if t[self._pos] == ",":
                    self._pos += 1
        elif c == "{":
            self._pos += 1
            while True:
                self._skip_space(newlines=False)
                if t[self._pos] == "}":
                    self._pos += 1
                    return
                self._key_value(path)
                self._skip_space(newlines=False)
                if t[self._pos] == ",":
                    self._pos += 1
        elif t.startswith('"""', self._pos) or t.startswith("'''", self._pos):
            q = t[self._pos : self._pos + 3]
            self._pos = t.index(q, self._pos + 3) + 3
            while self._pos < len(t) and t[self._pos] == q[0]:
                self._pos += 1
        elif c == '"':
            i = self._pos + 1
            while t[i] != '"':
                i += 2 if t[i] == "\\" else 1
            self._pos = i + 1
        elif c == "'":
            self._pos = t.index("'", self._pos + 1) + 1
        else:
            m = re.compile(r"[^,\]\}\n#]*").match(t, self._pos)
            assert m is not None  # the pattern matches the empty string
            self._pos = m.end()


# ---- checking ------------------------------------------------------------------------------------


def _fmt(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


class _Checker:
    def __init__(self, path: Path, lines: _Lines) -> None:
        self.path = path
        self.lines = lines
        self.problems: list[tuple[int, str]] = []

    def add(self, key_path: tuple, message: str, line_path: tuple | None = None) -> None:
        line = self.lines.line(line_path if line_path is not None else key_path)
        where = f"{self.path}:{line}" if line else f"{self.path}"
        self.problems.append((line or 0, f"{where}: {_fmt(key_path)}: {message}"))

    def unknown(self, key_path: tuple, known: list[str]) -> None:
        key = str(key_path[-1])
        near = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
        hint = f"; did you mean `{near[0]}`?" if near else f" (known keys: {', '.join(sorted(known))})"
        self.add(key_path, f"unknown key `{key}`{hint}")

    def value(self, key_path: tuple, kind: Any, v: Any) -> Any:
        """`v` checked against `kind`; returns it (converted) or None after recording a problem."""

        def bad(expected: str) -> None:
            self.add(key_path, f"expected {expected}, not {_describe(v)}")

        if isinstance(kind, tuple):
            if not isinstance(v, str):
                return bad(f"one of {', '.join(map(repr, kind))}")
            if v not in kind:
                near = difflib.get_close_matches(v, kind, n=1, cutoff=0.5)
                hint = f"; did you mean {near[0]!r}?" if near else ""
                self.add(key_path, f"{v!r} is not one of {', '.join(map(repr, kind))}{hint}")
                return None
            return v
        if kind == "str":
            return v if isinstance(v, str) else bad("a string")
        if kind == "bool":
            return v if isinstance(v, bool) else bad("true or false")
        if kind == "int":
            if isinstance(v, bool) or not isinstance(v, int):
                return bad("a whole number")
            if v < 0:
                self.add(key_path, f"expected a number >= 0, not {v}")
                return None
            return v
        if kind == "float":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                return bad("a finite number")
            return float(v)
        if kind == "ints":
            if not isinstance(v, list) or not all(isinstance(x, int) and not isinstance(x, bool) and x > 0 for x in v):
                return bad("a list of layer widths (whole numbers >= 1)")
            return v
        if kind == "strs":
            if isinstance(v, str):
                v = [v]
            if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
                return bad("a list of strings")
            return v
        if kind == "params":
            if not isinstance(v, dict):
                return bad("a table of parameter = number")
            out = {}
            for k, x in v.items():
                if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
                    self.add(key_path + (k,), f"expected a finite number, not {_describe(x)}")
                else:
                    out[k] = float(x)
            return out
        if kind == "table":
            return v if isinstance(v, dict) else bad("a table")
        raise AssertionError(kind)


def _describe(v: Any) -> str:
    kind = {
        bool: "a boolean",
        int: "a whole number",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
    }.get(type(v), type(v).__name__)
    text = repr(v)
    return f"{kind} ({text if len(text) < 40 else text[:37] + '...'})"


def _table(ck: _Checker, section: str, raw: Any, path: tuple) -> dict[str, Any]:
    schema = SCHEMA[section]
    if not isinstance(raw, dict):
        ck.add(path, f"expected a table, not {_describe(raw)}")
        raw = {}
    out: dict[str, Any] = {}
    for k, v in raw.items():
        if k not in schema:
            ck.unknown(path + (k,), list(schema))
            continue
        kind = schema[k][0]
        if kind == "opponent":
            out[k] = v  # checked once every stage is known
            continue
        got = ck.value(path + (k,), kind, v)
        if got is not None:
            out[k] = got
    for k, (_kind, default) in schema.items():
        if k in out:
            continue
        if default is REQUIRED:
            if k not in raw:
                ck.add(path, f"missing key `{k}`")
        elif default is not None:
            out[k] = copy.deepcopy(default)
    return out


def _list(ck: _Checker, section: str, raw: Any, path: tuple) -> list[dict[str, Any]]:
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list):
        ck.add(path, f"expected a list of tables ([[{section}]]), not {_describe(raw)}")
        return []
    return [_table(ck, section, r, path + (i,)) for i, r in enumerate(raw)]


def _find_file(ref: str, base: Path) -> Path | None:
    p = Path(ref).expanduser()
    for cand in [p] if p.is_absolute() else [base / p, Path.cwd() / p]:
        if cand.is_file():
            return cand.resolve()
    return None


def _looks_like_path(ref: str) -> bool:
    return "/" in ref or ref.endswith((".zip", ".piste-actor"))


def check_reference(
    ck: _Checker, ref: Any, path: tuple, earlier: list[str], later: list[str], base: Path, allow_self: bool
) -> Any:
    """A reference to a player: a built-in opponent, `stage:NAME` (that stage's final checkpoint),
    `learner` (the learner now), `self`, or a checkpoint file. Returns it resolved, or None."""
    if not isinstance(ref, str):
        ck.add(path, f"expected a player reference (a string), not {_describe(ref)}")
        return None
    if ref in BUILT_IN or ref == "learner" or (allow_self and ref == "self"):
        return ref
    if ref.startswith("stage:"):
        name = ref[len("stage:") :]
        if name in earlier:
            return ref
        if name in later:
            ck.add(path, f"stage `{name}` has not run yet at this point; a stage can only use stages before it")
        else:
            near = difflib.get_close_matches(name, earlier + later, n=1, cutoff=0.5)
            hint = (
                f"; did you mean `stage:{near[0]}`?"
                if near
                else (f" (stages: {', '.join(earlier + later)})" if earlier + later else "")
            )
            ck.add(path, f"no stage named `{name}`{hint}")
        return None
    if _looks_like_path(ref):
        found = _find_file(ref, base)
        if found is None:
            ck.add(path, f"checkpoint file {ref!r} not found (looked beside the scenario file and in {Path.cwd()})")
            return None
        return str(found)
    known = list(BUILT_IN) + ["learner"] + (["self"] if allow_self else [])
    near = difflib.get_close_matches(ref, known, n=1, cutoff=0.5)
    hint = f"; did you mean {near[0]!r}?" if near else ""
    ck.add(
        path,
        f"unknown player {ref!r}{hint} (a built-in opponent {', '.join(BUILT_IN)}, `stage:NAME`, "
        f"`learner`, `self`, or a checkpoint file)",
    )
    return None


def _opponent(ck: _Checker, raw: Any, path: tuple, earlier: list[str], later: list[str], base: Path) -> Any:
    if isinstance(raw, str):
        if raw == "self":
            return {"kind": "self", "refresh_every": OPPONENT_KEYS["refresh_every"], "start": "learner"}
        ref = check_reference(ck, raw, path, earlier, later, base, allow_self=False)
        if ref == "learner":
            ck.add(path, "the learner cannot be its own fixed opponent; use `self` for self-play")
            return None
        return ref
    if not isinstance(raw, dict):
        ck.add(path, f"expected a player reference or a table with `kind`, not {_describe(raw)}")
        return None
    for k in raw:
        if k not in OPPONENT_KEYS:
            ck.unknown(path + (k,), list(OPPONENT_KEYS))
    kind = raw.get("kind")
    if kind not in ("self", "pool"):
        ck.add(path + ("kind",), f'expected `kind = "self"` or `kind = "pool"`, not {_describe(kind)}')
        return None
    if kind == "self":
        for k in ("members",):
            if k in raw:
                ck.add(path + (k,), '`members` belongs to `kind = "pool"`')
        every = ck.value(path + ("refresh_every",), "int", raw.get("refresh_every", OPPONENT_KEYS["refresh_every"]))
        if every == 0:
            ck.add(path + ("refresh_every",), "expected a number of steps >= 1")
        start = check_reference(ck, raw.get("start", "learner"), path + ("start",), earlier, later, base, False)
        return {"kind": "self", "refresh_every": every, "start": start}
    for k in ("refresh_every", "start"):
        if k in raw:
            ck.add(path + (k,), f'`{k}` belongs to `kind = "self"`')
    members = raw.get("members")
    if not isinstance(members, list) or not members:
        ck.add(path + ("members",), 'a pool needs `members = [{ opponent = "...", weight = 1.0 }, ...]`')
        return None
    out = []
    for i, m in enumerate(members):
        mp = path + ("members", i)
        if not isinstance(m, dict):
            ck.add(mp, f"expected a table {{ opponent = ..., weight = ... }}, not {_describe(m)}")
            continue
        for k in m:
            if k not in MEMBER_KEYS:
                ck.unknown(mp + (k,), list(MEMBER_KEYS))
        ref = check_reference(ck, m.get("opponent"), mp + ("opponent",), earlier, later, base, False)
        w = ck.value(mp + ("weight",), "float", m.get("weight", 1.0))
        if w is not None and w <= 0:
            ck.add(mp + ("weight",), f"expected a weight > 0, not {w}")
        if ref == "learner":
            ck.add(mp + ("opponent",), "a pool member is a fixed player, not `learner`")
        out.append({"opponent": ref, "weight": w})
    return {"kind": "pool", "members": out}


def _resolve_rules(ck: _Checker, env: dict[str, Any], base: Path) -> None:
    from piste.sports import SPORTS, sport_path

    rules = env.get("rules", "foil")
    if rules in SPORTS:
        env["rules"] = str(sport_path(rules))
        return
    found = _find_file(rules, base)
    if found is None:
        near = difflib.get_close_matches(rules, list(SPORTS), n=1, cutoff=0.5)
        hint = f"; did you mean {near[0]!r}?" if near else f" (or a sport: {', '.join(SPORTS)})"
        ck.add(("env", "rules"), f"rule file {rules!r} not found{hint}")
        return
    env["rules"] = str(found)


def _check_engine(ck: _Checker, env: dict[str, Any]) -> str | None:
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


def _check_hyperparameters(ck: _Checker, learner: dict[str, Any]) -> None:
    import inspect

    algo = learner.get("algorithm", "PPO")
    sig = inspect.signature(algorithm_class(algo).__init__)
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
    known = [k for k in sig.parameters if k not in own and k not in ("self",)]
    for k, v in learner.get("hyperparameters", {}).items():
        if k not in known:
            if k in own:
                ck.add(("learner", "hyperparameters", k), f"`{k}` is set by the runner or by a key of [learner]")
            else:
                ck.unknown(("learner", "hyperparameters", k), known)
        elif isinstance(v, dict):
            ck.add(("learner", "hyperparameters", k), f"expected a number, string or list, not {_describe(v)}")


def _fill(ck: _Checker, raw: dict[str, Any], path: Path, seed: int | None) -> dict[str, Any]:
    base = path.parent
    data: dict[str, Any] = {}
    for k in raw:
        if k not in TOP:
            ck.unknown((k,), list(TOP))
    for section, kind in TOP.items():
        if kind == "table":
            data[section] = _table(ck, section, raw.get(section, {}), (section,))
        elif kind == "list":
            data[section] = _list(ck, section, raw.get(section, []), (section,))
    sc = data["scenario"]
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
        if name is not None and not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
            ck.add(sp + ("name",), f"a stage name is letters, digits, `_`, `-` and `.`; not {name!r}")
        if name is not None and names.index(name) != i:
            ck.add(sp + ("name",), f"two stages are named `{name}`")
        if s.get("steps") == 0:
            ck.add(sp + ("steps",), "expected a number of steps >= 1")
        if i == 0:
            s["learner"] = "fresh"
        earlier = [n for n in names[:i] if isinstance(n, str)]
        later = [n for n in names[i:] if isinstance(n, str)]
        if "opponent" in s:
            s["opponent"] = _opponent(ck, s["opponent"], sp + ("opponent",), earlier, later, base)
        s["eval_against"] = [
            r
            for j, a in enumerate(s.get("eval_against", []))
            if (r := check_reference(ck, a, sp + ("eval_against", j), earlier, later, base, False))
        ]
    all_stages = [n for n in names if isinstance(n, str)]
    for i, ev in enumerate(data["evaluation"]):
        ev.setdefault("name", f"evaluation_{i}")
        ev.setdefault("seed", sc["seed"])
        for side in ("a", "b"):
            got = check_reference(ck, ev.get(side), ("evaluation", i, side), all_stages, [], base, False)
            if got is not None:
                ev[side] = got
    data["grid"] = raw.get("grid", {})
    return data


def _set_path(data: dict[str, Any], key: str, value: Any) -> None:
    """Sets `a.b.c` (or `stage.0.steps`) in `data`; a table value merges into the table there."""
    parts = key.split(".")
    node: Any = data
    for p in parts[:-1]:
        if isinstance(node, list):
            node = node[int(p)]
        else:
            node = node.setdefault(p, {})
    last = parts[-1]
    if isinstance(node, list):
        node[int(last)] = value
    elif isinstance(value, dict) and isinstance(node.get(last), dict):
        node[last] = {**node[last], **value}
    else:
        node[last] = value


def _grid_cells(ck: _Checker, grid: Any) -> list[dict[str, Any]]:
    if not grid:
        return [{}]
    if not isinstance(grid, dict):
        ck.add(("grid",), f"expected a table of key path = [values], not {_describe(grid)}")
        return [{}]
    axes = []
    for key, values in grid.items():
        head = key.split(".")[0]
        if head not in TOP or head == "grid":
            ck.unknown(("grid", key), [f"{s}.{k}" for s in SCHEMA for k in SCHEMA[s]])
            continue
        parts = key.split(".")
        if head in SCHEMA and TOP[head] == "table" and len(parts) > 1 and parts[1] not in SCHEMA[head]:
            ck.unknown(("grid", key), [f"{head}.{k}" for k in SCHEMA[head]])
            continue
        if not isinstance(values, list) or not values:
            ck.add(("grid", key), f"expected a non-empty list of values, not {_describe(values)}")
            continue
        axes.append([(key, v) for v in values])
    from piste.limits import MAX_CELLS

    n = math.prod(len(a) for a in axes)
    if n > MAX_CELLS:
        # Counted before the cells are made: a product of a few long axes exhausts memory.
        ck.add(("grid",), f"the grid has {n} cells; the limit is {MAX_CELLS}")
        return [{}]
    return [dict(c) for c in itertools.product(*axes)] if axes else [{}]


def load(
    path: str | os.PathLike[str], *, seed: int | None = None, steps_scale: float = 1.0, cell: int | None = None
) -> Scenario:
    """Reads and checks a scenario file; raises `ScenarioError` listing every problem.

    Args:
        path: the TOML file.
        seed: overrides `scenario.seed`.
        steps_scale: multiplies every step and episode count (never below 1).
        cell: which grid cell (default the first; `Scenario.cells` lists them all).
    """
    p = Path(path)
    if p.is_dir():
        raise ScenarioError(p, [f"{p}: a folder, not a scenario file"])
    try:
        with open(p, "rb") as f:
            body = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise ScenarioError(p, [f"{p}: cannot read it: {e.strerror or e}"]) from None
    if len(body) > MAX_FILE_BYTES:
        raise ScenarioError(p, [f"{p}: larger than the limit of {MAX_FILE_BYTES} bytes for a scenario file"])
    try:
        text = body.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(p, [f"{p}: not UTF-8 text: {e}"]) from None
    keys = text.count("=")
    if keys > MAX_KEYS:
        raise ScenarioError(p, [f"{p}: {keys} `=` signs; the limit is {MAX_KEYS} keys in a scenario file"])
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        m = re.search(r"line (\d+)", str(e))
        raise ScenarioError(p, [f"{p}:{m.group(1) if m else '?'}: not valid TOML: {e}"]) from None
    except RecursionError:
        raise ScenarioError(p, [f"{p}: tables or arrays nested too deeply to read"]) from None
    if not (steps_scale > 0 and math.isfinite(steps_scale)):
        raise ScenarioError(p, [f"--steps-scale must be a finite number > 0, not {steps_scale}"])
    try:
        return _check(p, text, raw, seed, steps_scale, cell)
    except RecursionError:
        # Values nested deeper than Python's stack (tomllib itself reads a few hundred levels).
        raise ScenarioError(p, [f"{p}: tables or arrays nested too deeply to check"]) from None


def _check(p: Path, text: str, raw: dict[str, Any], seed: int | None, steps_scale: float, cell: int | None) -> Scenario:
    lines = _Lines(text)
    ck = _Checker(p, lines)
    cells = _grid_cells(ck, raw.get("grid"))
    if ck.problems:
        raise ScenarioError(p, [m for _, m in sorted(ck.problems, key=lambda x: x[0])])
    index = 0 if cell is None else cell
    if not 0 <= index < len(cells):
        raise ScenarioError(p, [f"{p}: grid cell {index} does not exist (the grid has {len(cells)} cells)"])
    problems: list[tuple[int, str]] = []
    data = None
    # Every cell is checked, so a value that is wrong in one cell only is found too.
    for i, overrides in enumerate(cells):
        cell_raw = copy.deepcopy(raw)
        cell_raw.pop("grid", None)
        for key, value in overrides.items():
            try:
                _set_path(cell_raw, key, value)
            except (IndexError, ValueError, TypeError, AttributeError):
                ck.add(("grid", key), "this key path does not exist in the scenario")
        cck = _Checker(p, lines)
        d = _fill(cck, cell_raw, p, seed)
        for line, msg in cck.problems:
            if overrides:
                msg += f" (grid cell {i})"
            if (line, msg.replace(f" (grid cell {i})", "")) not in [
                (a, b.split(" (grid cell")[0]) for a, b in problems
            ]:
                problems.append((line, msg))
        if i == index:
            data = d
    problems += ck.problems
    cross = _list(ck, "cross_evaluation", raw.get("cross_evaluation", []), ("cross_evaluation",))
    for i, cx in enumerate(cross):
        for side in ("a", "b"):
            if side in cx and cx[side] >= len(cells):
                ck.add(
                    ("cross_evaluation", i, side), f"grid cell {cx[side]} does not exist (the grid has {len(cells)})"
                )
        cx.setdefault("name", f"cross_{i}")
    problems += [x for x in ck.problems if x not in problems]
    if problems:
        raise ScenarioError(p, [m for _, m in sorted(problems, key=lambda x: x[0])])
    assert data is not None
    data["cross_evaluation"] = cross
    _scale(data, steps_scale)
    # Bounds after scaling: --steps-scale can carry a count past its ceiling.
    from piste.limits import check_scenario

    bck = _Checker(p, lines)
    check_scenario(data, bck.add, len(cells))
    if bck.problems:
        suffix = f" (with --steps-scale {steps_scale})" if steps_scale != 1.0 else ""
        raise ScenarioError(p, [m + suffix for _, m in sorted(bck.problems, key=lambda x: x[0])])
    data["run"] = {
        "steps_scale": steps_scale,
        "cell": index,
        "cells": len(cells),
        "overrides": {k: v for k, v in cells[index].items()},
        "source": str(p.resolve()),
        "source_sha256": hashlib.sha256(text.encode()).hexdigest(),
    }
    return Scenario(path=p, data=data, cells=cells, cell=index)


def _scale(data: dict[str, Any], f: float) -> None:
    if f == 1.0:
        return

    def s(v: int) -> int:
        return 0 if v == 0 else max(1, round(v * f))

    for section, keys in SCALED.items():
        items = data[section] if isinstance(data[section], list) else [data[section]]
        for item in items:
            for k in keys:
                if k in item:
                    item[k] = s(item[k])
        for item in items if section == "stage" else []:
            opp = item.get("opponent")
            if isinstance(opp, dict) and opp.get("kind") == "self":
                opp["refresh_every"] = s(opp["refresh_every"])
    hp = data["learner"]["hyperparameters"]
    for k in SCALED_HYPERPARAMETERS:
        if isinstance(hp.get(k), int) and not isinstance(hp.get(k), bool):
            hp[k] = max(2 if k != "learning_starts" else 0, round(hp[k] * f))


# ---- writing the resolved scenario -----------------------------------------------------------------


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("inf" if v > 0 else "-inf") if not math.isnan(v) else "nan"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    if v is None:
        return '""'
    raise TypeError(type(v))


def _toml_key(k: str) -> str:
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _toml_value(k)


def dumps(data: dict[str, Any]) -> str:
    """The resolved scenario as TOML (every default filled in), loadable by `load`'s parser."""
    out = ["# The resolved scenario: every key with its value in this run (written by `piste run`).", ""]
    for section, value in data.items():
        if isinstance(value, dict):
            scalars = {k: v for k, v in value.items()}
            out.append(f"[{section}]")
            for k, v in scalars.items():
                out.append(f"{_toml_key(k)} = {_toml_value(v)}")
            out.append("")
        elif isinstance(value, list):
            for item in value:
                out.append(f"[[{section}]]")
                for k, v in item.items():
                    if v is not None:
                        out.append(f"{_toml_key(k)} = {_toml_value(v)}")
                out.append("")
    return "\n".join(out)
