"""What `piste run --resume` checks before it continues a run folder: the folder is one piste wrote
(run.json readable, of this format), the scenario given now means the same as the one the folder was
started with (compared key by key after every default is filled in, so `--seed`, `--steps-scale` or
an edited file are refused, naming each difference, while a moved file or a new comment is not), and
the files it will unpickle are the ones its manifest vouches for (sha256 checked on the very bytes
that are loaded).
"""

from __future__ import annotations

import glob
import io
import json
import os
from pathlib import Path
from typing import Any

from piste.checkpoints import sha256_bytes
from piste.errors import ConfigError, PisteIOError

# Where the scenario file was read from says nothing about what the run does.
_IGNORED = {("run", "source"), ("run", "source_sha256")}


def read_run_json(out: Path, run_format: int) -> dict[str, Any]:
    """run.json of a run folder, checked for the keys a resume reads."""
    run_json = out / "run.json"
    if not run_json.exists():
        raise ConfigError(f"{out}: nothing to resume (no run.json)")
    try:
        saved = json.loads(run_json.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as e:
        raise ConfigError(f"{run_json}: not a run.json piste wrote ({e})") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("scenario"), dict):
        raise ConfigError(f"{run_json}: not a run.json piste wrote (no `scenario` table)")
    if saved.get("format") != run_format:
        raise ConfigError(f"{run_json}: run format {saved.get('format')!r}; this piste resumes format {run_format}")
    return saved


def _differences(now: Any, then: Any, path: tuple = ()) -> list[str]:
    if path in _IGNORED:
        return []
    if isinstance(now, dict) and isinstance(then, dict):
        out = []
        for k in list(now) + [k for k in then if k not in now]:
            if k not in then:
                out.append(f"{_fmt(path + (k,))} is {_short(now[k])} now and absent in the run")
            elif k not in now:
                out.append(f"{_fmt(path + (k,))} is absent now and {_short(then[k])} in the run")
            else:
                out += _differences(now[k], then[k], path + (k,))
        return out
    if isinstance(now, list) and isinstance(then, list) and len(now) == len(then):
        return [d for i, (a, b) in enumerate(zip(now, then)) for d in _differences(a, b, path + (i,))]
    if now != then or type(now) is not type(then):
        return [f"{_fmt(path)} is {_short(now)} now, {_short(then)} in the run"]
    return []


def _fmt(path: tuple) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out


def _short(v: Any) -> str:
    text = json.dumps(v) if not isinstance(v, str) else repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def check_same_scenario(out: Path, now: dict[str, Any], then: dict[str, Any]) -> None:
    """Refuses a resume whose scenario (with its --seed, --steps-scale, --cell) differs from the run's."""
    # The same JSON round trip run.json went through (tuples become lists).
    now = json.loads(json.dumps(now))
    if now.get("env", {}).get("rules_sha256") and now["env"].get("rules_sha256") == then.get("env", {}).get("rules_sha256"):
        # The same rule file's bytes at another path (a moved checkout) is the same run.
        then = {**then, "env": {**then["env"], "rules": now["env"]["rules"]}}
    diffs = _differences(now, then)
    if diffs:
        listed = "; ".join(diffs[:8]) + (f"; and {len(diffs) - 8} more" if len(diffs) > 8 else "")
        raise ConfigError(
            f"{out}: --resume refused: the scenario given now differs from the one this run was started with "
            f"({out / 'run.json'}): {listed}. Resume with the same scenario file, --seed and --steps-scale, "
            "or start a new run in another --out"
        )


def vouched_bytes(path: Path, sha256: str | None, what: str) -> bytes:
    """The bytes of `path` when their sha256 is the one recorded for it; else PisteIOError. Loaders
    that unpickle (SB3's, the state file's) read only these bytes, never the path again."""
    if not sha256:
        raise PisteIOError(f"{path}: no sha256 is recorded for this {what}; piste loads it only when its run's manifest vouches for it")
    try:
        data = path.read_bytes()
    except OSError as e:
        raise PisteIOError(f"{path}: {e.strerror or e}") from None
    if sha256_bytes(data) != sha256:
        raise PisteIOError(f"{path}: this {what} is not the file the run's manifest recorded (its sha256 differs); "
                           "piste will not load it")
    return data


def vouched_stream(path: Path, sha256: str | None, what: str) -> io.BytesIO:
    return io.BytesIO(vouched_bytes(path, sha256, what))


def remove_leftovers(folder: Path) -> list[str]:
    """Removes the temporary files an atomic write killed mid-way leaves (`.NAME.*.tmp`); a resume
    starts by clearing them. Returns what it removed."""
    removed = []
    for p in glob.glob(str(folder / ".*.tmp")):
        try:
            os.unlink(p)
            removed.append(p)
        except OSError:
            pass
    return removed
