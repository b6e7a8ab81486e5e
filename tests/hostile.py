"""The hostile-input suite's corpus and its worker. `tests/test_hostile.py` writes the corpus once,
then runs this file as one subprocess (one import of piste, 2 GB of data at most) that feeds every
bad input to every entry point in-process and writes what each did as JSON; the test asserts on it.

Run by hand: `python tests/hostile.py CORPUS_DIR RESULTS.json` (after `write_corpus(CORPUS_DIR)`).
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import os
import pickle
import random
import signal
import sys
import time
import traceback
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

CASE_SECONDS = 10


class _Payload:
    """Unpickling this writes a marker: proof that some loader ran code from the input."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "pwned"))


def write_corpus(folder: Path, marker: Path) -> dict[str, str]:
    """Bad inputs, each a file (or a path) in `folder`; returns name -> path."""
    folder.mkdir(parents=True, exist_ok=True)
    rng = random.Random(14)
    files: dict[str, bytes] = {
        "empty": b"",
        "binary": bytes(rng.randrange(256) for _ in range(4096)),
        "not_utf8": b"\xff\xfe[env]\nn_envs = 2\n",
        "nul_bytes": b"\x00" * 4096,
        "huge": b"# " + b"a" * (3 << 20) + b"\n",
        "deep_nesting": b"x = " + b"[" * 5000 + b"]" * 5000 + b"\n",
        "replay_magic_only": b"PISTERPL\x01\x00\x00\x00",
        "actor_magic_garbage": b"PISTEACT" + bytes(rng.randrange(256) for _ in range(256)),
        "huge_counts": b'[env]\nn_envs = 100000000000000000000000\nthreads = 100000\n[[stage]]\nname = "a"\n'
        b'steps = 100000000000000000000000000\nopponent = "stationary"\n',
        "wrong_types": b'[env]\nn_envs = "many"\nrandom_init = 1e300\n[[evaluation]]\nepisodes = 0\n',
        "json_garbage": b'[{"step": "x", "event": 5}]',
    }
    out = {}
    for name, body in files.items():
        p = folder / f"{name}.bad"
        p.write_bytes(body)
        out[name] = str(p)
    payload = base64.b64encode(pickle.dumps(_Payload(str(marker)))).decode()
    evil = folder / "pickle_payload.zip"
    with zipfile.ZipFile(evil, "w") as z:
        data = {
            "policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": payload},
            "observation_space": {":type:": "<class 'gymnasium.spaces.box.Box'>", ":serialized:": payload},
        }
        z.writestr("data", json.dumps(data))
        z.writestr("policy.pth", pickle.dumps(_Payload(str(marker))))
    out["pickle_payload_zip"] = str(evil)
    d = folder / "a_folder"
    d.mkdir(exist_ok=True)
    out["folder"] = str(d)
    out["missing"] = str(folder / "no_such_file.bad")
    return out


# Entry points: name -> a function of (input path, scratch folder) returning an exit code, or
# raising. CLI ones go through `piste.cli.main` in this process.


def _cli(argv: list[str]) -> int:
    from piste import cli

    try:
        return cli.main(argv)
    except SystemExit as e:  # argparse
        return int(e.code) if isinstance(e.code, int) else 2


def _entries() -> dict[str, Callable[[str, Path], object]]:
    import piste

    return {
        "rules check": lambda f, s: _cli(["rules", "check", f]),
        "rules run": lambda f, s: _cli(["rules", "run", f, "--events", f]),
        "simulate --rules": lambda f, s: _cli(["simulate", "--episodes", "1", "--rules", f]),
        "simulate --right": lambda f, s: _cli(["simulate", "--episodes", "1", "--right", f]),
        "run": lambda f, s: _cli(["run", f, "--out", str(s / "out"), "--no-progress"]),
        "eval": lambda f, s: _cli(["eval", f, "stationary", "--episodes", "2"]),
        "tournament": lambda f, s: _cli(["tournament", f, "stationary", "--episodes", "1", "--out", str(s / "out")]),
        "replay verify": lambda f, s: _cli(["replay", "verify", f]),
        "replay render": lambda f, s: _cli(["replay", "render", f, "--out", str(s / "out.mp4")]),
        "make_vec_env": lambda f, s: piste.make_vec_env(1, rules=f),
        "PisteEnv rules": lambda f, s: piste.PisteEnv(rules=f),
        "PisteEnv opponent": lambda f, s: piste.PisteEnv(opponent=f),
        "parallel_env": lambda f, s: piste.parallel_env(rules=f),
        "Arena": lambda f, s: piste.Arena(f),
        "connect": lambda f, s: piste.connect(Path(f).name, timeout=0.5),
    }


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _head_tail(text: str) -> str:
    return text if len(text) <= 8000 else text[:4000] + "\n...\n" + text[-4000:]


def run_all(corpus: dict[str, str], scratch_root: Path, only: str | None = None) -> list[dict]:
    from piste.errors import PisteError

    def alarm(_signum: int, _frame: object) -> None:
        raise TimeoutError(f"still running after {CASE_SECONDS} s")

    signal.signal(signal.SIGALRM, alarm)
    results = []
    for entry, fn in _entries().items():
        if only and entry != only:
            continue
        for case, path in corpus.items():
            scratch = scratch_root / f"{entry.replace(' ', '_')}-{case}"
            scratch.mkdir(parents=True)
            before = _files(scratch)
            out, err = io.StringIO(), io.StringIO()
            r: dict[str, Any] = {"entry": entry, "case": case, "input": path}
            value = None
            cwd = os.getcwd()
            t0 = time.monotonic()
            signal.alarm(CASE_SECONDS)
            try:
                os.chdir(scratch)
                with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                    value = fn(path, scratch)
                r["code"] = value if isinstance(value, int) else None
                r["returned"] = type(value).__name__
            except PisteError as e:
                r["exception"] = type(e).__name__
                r["piste_error"] = True
                r["message"] = str(e)
            except BaseException as e:  # noqa: BLE001 (a panic, a timeout, anything else is a failure)
                r["exception"] = type(e).__name__
                r["piste_error"] = False
                r["message"] = str(e)
                r["traceback"] = traceback.format_exc()
            finally:
                signal.alarm(0)
                os.chdir(cwd)
            r["seconds"] = round(time.monotonic() - t0, 2)
            # The head says what is wrong; the tail holds a traceback if there is one.
            r["stdout"], r["stderr"] = out.getvalue()[-4000:], _head_tail(err.getvalue())
            r["new_files"] = sorted(_files(scratch) - before)
            close = getattr(locals().get("value"), "close", None)
            if callable(close):
                with contextlib.suppress(Exception):
                    close()
            results.append(r)
    return results


if __name__ == "__main__":
    corpus = json.loads(Path(sys.argv[1]).read_text())
    results = run_all(corpus, Path(sys.argv[2]), sys.argv[4] if len(sys.argv) > 4 else None)
    import resource

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    Path(sys.argv[3]).write_text(json.dumps({"results": results, "peak_rss": peak}, indent=1))
