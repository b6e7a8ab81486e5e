"""A scenario run's video clips: the first replays each stage kept (`replays/NN_STAGE/index.json`),
rendered as short MP4s into `clips/` for the run's report.

`clips/NN_STAGE.mp4` is the stage's first replay, `clips/NN_STAGE-K.mp4` its K-th when more are asked
for. A clip shows at most `CLIP_STEPS` steps (10 s); a clip that exists is kept as it is, so
rendering again only adds what is missing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from piste.errors import ConfigError, PisteError
from piste.run_folder import RunFolder
from piste.words import plural

CLIP_STEPS = 200
CLIP_SIZE = (480, 360)


def stage_folders(run: Path) -> list[Path]:
    """The stages' replay folders, in stage order (final evaluations are not stages)."""
    root = RunFolder(run).replays
    if not root.is_dir():
        return []
    return sorted(p for p in root.iterdir() if p.is_dir() and p.name != "final" and (p / "index.json").is_file())


def clips_per_stage(run: Path) -> int:
    """The scenario's `[report] clips_per_stage` (1 when the run folder does not say)."""
    import tomllib

    try:
        data = tomllib.loads(RunFolder(run).scenario.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return 1
    n = data.get("report", {}).get("clips_per_stage", 1)
    return n if isinstance(n, int) and n >= 0 else 1


def _replays(folder: Path) -> list[dict[str, Any]]:
    try:
        index = json.loads((folder / "index.json").read_text())
        replays = index["replays"]
        assert isinstance(replays, list)
        return [r for r in replays if isinstance(r, dict) and isinstance(r.get("file"), str)]
    except (OSError, ValueError, KeyError, AssertionError) as e:
        raise ConfigError(f"{folder / 'index.json'}: not a replay index ({e})") from None


def render_clips(run: str | Path, per_stage: int | None = None) -> list[str]:
    """Renders the missing clips of a run folder; returns a line per clip (written, kept or failed).

    A replay or index that cannot be used (damaged, recorded with rules that changed since) is
    reported in its line and skipped, so one bad file does not cost the other clips.
    """
    from piste.media.video import render_replay

    run = Path(run)
    if not run.is_dir():
        raise ConfigError(f"{run}: no such run folder")
    n = clips_per_stage(run) if per_stage is None else per_stage
    from piste.extras import missing

    if n and stage_folders(run) and (line := missing("video")) is not None:
        return [f"could not render the clips: {line}"]  # one line for the run, not one per clip
    lines = []
    for folder in stage_folders(run):
        try:
            entries = _replays(folder)
        except ConfigError as e:
            lines.append(f"could not render the clips of {folder}: {e}")
            continue
        for k, entry in enumerate(entries[:n]):
            out = RunFolder(run).clips / (f"{folder.name}.mp4" if k == 0 else f"{folder.name}-{k + 1}.mp4")
            if out.exists():
                lines.append(f"kept {out}")
                continue
            out.parent.mkdir(exist_ok=True)
            try:
                r = render_replay(folder / entry["file"], out, size=CLIP_SIZE, max_steps=CLIP_STEPS)
            except PisteError as e:
                lines.append(f"could not render a clip of {folder / entry['file']}: {e}")
                continue
            lines.append(
                f"wrote {out} ({plural(r['frames'], 'frame')} of {entry['file']}, {plural(r['steps'], 'step')})"
            )
    return lines
