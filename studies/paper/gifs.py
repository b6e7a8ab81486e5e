"""Short GIFs of characteristic matches for docs/results/: picked by outcome from the replays a run
kept (its final evaluations' `replays/final/NAME/index.json` and its stages' `replays/NN_STAGE/`), and
rendered by piste.media.video. Optional: without the video extra, or where MuJoCo's renderer cannot start,
the step is skipped with one line.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from piste.errors import PisteError
from piste.run_folder import RunFolder

CLIP_STEPS = 300  # 15 s at 20 frames per second: a match longer than that is cut before its end
CLIP_SIZE = (320, 240)

#: (clip name, what it shows, where its replays are: "final" (the Step 1 against Step 2 evaluation) or
#: "stage" (the self-play stages), outcome from A's view).
KINDS = (
    ("step2_attack", "a Step-2 attack: the Step-2 model touches the Step-1 model", "final", ("lose",)),
    ("step1_foul", "a Step-1 retreat ending in its foul", "final", ("foul_by_a",)),
    ("self_play_double", "a self-play double (both touch within the window)", "stage", ("draw",)),
)


def _indexes(run: Path, where: str, evaluation: str) -> list[Path]:
    if where == "final":
        return [p for p in [RunFolder(run).final_replays(evaluation) / "index.json"] if p.is_file()]
    root = RunFolder(run).replays
    return sorted(p for p in root.glob("*/index.json") if "self_play" in p.parent.name) if root.is_dir() else []


def pick(run: Path, where: str, evaluation: str, outcomes: tuple[str, ...]) -> tuple[Path, dict[str, Any]] | None:
    """The shortest kept replay whose outcome (from A's view) is one of `outcomes`."""
    found = []
    for index in _indexes(run, where, evaluation):
        try:
            entries = json.loads(index.read_text())["replays"]
        except (OSError, ValueError, KeyError):
            continue
        found += [
            (e.get("length") if isinstance(e.get("length"), int) else 1 << 30, str(index.parent / e["file"]), e)
            for e in entries
            if isinstance(e, dict) and e.get("outcome_for_a") in outcomes and isinstance(e.get("file"), str)
        ]
    if not found:
        return None
    _, path, entry = min(found, key=lambda x: (x[0], x[1]))
    return Path(path), entry


def render_characteristic_clips(run: Path, dest: Path, evaluation: str, *, stages_only: bool = False) -> list[str]:
    """Renders the clips of KINDS that the run's kept replays hold into `dest/clips/NAME.gif`, the
    final ones from its evaluation `evaluation` (A the Step-1 model, B the Step-2 model; none with
    `stages_only`, for a run with no such evaluation); returns one line per clip (written, none of
    that kind, or why not)."""
    from piste.extras import missing

    if (line := missing("video")) is not None:
        return [f"clips skipped: {line}"]
    from piste.media.video import render_replay

    lines = []
    for name, what, where, outcomes in KINDS:
        if stages_only and where != "stage":
            continue
        found = pick(run, where, evaluation, outcomes)
        if found is None:
            lines.append(f"no clip of {what}: none of the replays {run} kept ended that way")
            continue
        replay, entry = found
        out = dest / "clips" / f"{name}.gif"
        out.parent.mkdir(parents=True, exist_ok=True)
        try:
            r = render_replay(replay, out, size=CLIP_SIZE, max_steps=CLIP_STEPS, overwrite=True)
        except PisteError as e:
            lines.append(f"clips skipped: rendering {replay} failed ({e})")
            break  # the renderer is unavailable for all of them, as a rule; one line says so
        lines.append(f"wrote {out}: {what} ({r['frames']} frames of {replay.name}, {entry.get('length')} steps)")
    return lines
