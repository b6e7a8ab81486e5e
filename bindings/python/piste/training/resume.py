"""What `piste run --resume` checks before it continues a run folder: the folder is one piste wrote
(run.json readable, of this format), the scenario given now means the same as the one the folder was
started with (compared key by key after every default is filled in, so `--seed`, `--steps-scale` or
an edited file are refused, naming each difference, while a moved file or a new comment is not). The
files a resume reads are the bytes its manifest vouches for (`piste.files.vouched_bytes`), and all of
them are read as data: nothing is unpickled (docs/checkpoints.md).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from piste.errors import ConfigError
from piste.run_folder import RunFolder

# Where the scenario file was read from says nothing about what the run does. A grid cell's overrides
# are compared where they apply (`env.rules` and the rest); their record keeps the scenario file's own
# spelling, whose file paths are relative to the scenario file, not to the run folder.
_IGNORED = {("run", "source"), ("run", "source_sha256"), ("run", "overrides")}


def read_run_json(out: Path, run_format: int, *older: int) -> dict[str, Any]:
    """run.json of a run folder, checked for the keys a resume reads (its format `run_format` or one of
    the `older` ones the caller handles)."""
    run_json = RunFolder(out).run_json
    if not run_json.exists():
        raise ConfigError(f"{out}: nothing to resume (no run.json)")
    try:
        saved = json.loads(run_json.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise ConfigError(f"{run_json}: not a run.json piste wrote ({e})") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("scenario"), dict):
        raise ConfigError(f"{run_json}: not a run.json piste wrote (no `scenario` table)")
    if saved.get("format") != run_format and saved.get("format") not in older:
        raise ConfigError(f"{run_json}: run format {saved.get('format')!r}; this piste resumes format {run_format}")
    return saved


def differences(
    now: Any,
    then: Any,
    *,
    ignored: frozenset[tuple] | set[tuple] = frozenset(),
    labels: tuple[str, str] = ("now", "in the run"),
    path: tuple = (),
) -> list[str]:
    """Every key path where `now` and `then` (JSON-like values) differ, as lines naming both values."""
    if path in ignored:
        return []
    a, b = labels
    if isinstance(now, dict) and isinstance(then, dict):
        out = []
        for k in list(now) + [k for k in then if k not in now]:
            if path + (k,) in ignored:
                continue
            if k not in then:
                out.append(f"{_fmt(path + (k,))} is {_short(now[k])} {a} and absent {b}")
            elif k not in now:
                out.append(f"{_fmt(path + (k,))} is absent {a} and {_short(then[k])} {b}")
            else:
                out += differences(now[k], then[k], ignored=ignored, labels=labels, path=path + (k,))
        return out
    if isinstance(now, list) and isinstance(then, list) and len(now) == len(then):
        return [
            d
            for i, (x, y) in enumerate(zip(now, then))
            for d in differences(x, y, ignored=ignored, labels=labels, path=path + (i,))
        ]
    if now != then or type(now) is not type(then):
        return [f"{_fmt(path)} is {_short(now)} {a}, {_short(then)} {b}"]
    return []


def _fmt(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _short(v: Any) -> str:
    text = json.dumps(v) if not isinstance(v, str) else repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _rules_hash(path: Path) -> str | None:
    from piste import _native

    try:
        return _native.Engine(str(path), 1, 1, [], 0.0, "stationary", "stationary").rules_hash
    except Exception:  # noqa: BLE001 (a file that does not compile is simply not the run's)
        return None


def recorded_rules(now_rules: str, then_rules: str, recorded: str) -> str | None:
    """A rule file whose hash is the run's recorded one, for a resume after the sport was edited: the
    file the run names, if it is still unchanged, else an earlier version piste ships of the sport now
    named (`history/<version>/` beside the shipped sports), as replays use. None when neither is."""
    from piste import _native

    then = Path(then_rules)
    if then.is_file() and then.suffix == ".rules" and _rules_hash(then) == recorded:
        return str(then)
    return _native.earlier_rules(now_rules, recorded)


def check_same_scenario(out: Path, now: dict[str, Any], then: dict[str, Any]) -> str | None:
    """Refuses a resume whose scenario (with its --seed, --steps-scale, --cell) differs from the run's.
    Returns the rule file the resumed run must read when it is not the recorded path (the run's rules
    found at another place), else None."""
    # The same JSON round trip run.json went through (tuples become lists).
    now = json.loads(json.dumps(now))
    now_env, then_env = now.get("env", {}), then.get("env", {})
    use = None
    if now_env.get("rules_sha256") and now_env.get("rules_sha256") == then_env.get("rules_sha256"):
        # The same rule file's bytes at another path (a moved checkout) is the same run.
        use = now_env["rules"]
    elif (
        then_env.get("rules_sha256")
        and isinstance(now_env.get("rules"), str)
        and isinstance(then_env.get("rules"), str)
    ):
        # The sport was edited since the run started: the run goes on with the rules it started with,
        # where piste still has them (the recorded file unchanged, or an earlier shipped version).
        use = recorded_rules(now_env["rules"], then_env["rules"], then_env["rules_sha256"])
    if use is not None:
        then = {**then, "env": {**then_env, "rules": now_env["rules"], "rules_sha256": now_env.get("rules_sha256")}}
    diffs = differences(now, then, ignored=_IGNORED)
    if diffs:
        listed = "; ".join(diffs[:8]) + (f"; and {len(diffs) - 8} more" if len(diffs) > 8 else "")
        raise ConfigError(
            f"{out}: --resume refused: the scenario given now differs from the one this run was started with "
            f"({RunFolder(out).run_json}): {listed}. Resume with the same scenario file, --seed, --steps-scale "
            "and --no-floor (or none), or start a new run in another --out"
        )
    return use
