"""`piste results`: docs/results.md and docs/results/ from the run folders a results manifest names."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from piste.errors import PisteError

DEFAULT_MANIFEST = Path("docs/results/runs.toml")


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "results",
        help="the paper's figures, tables and verdicts from finished runs (docs/results.md)",
        description="Reads the run folders the manifest names, copies their small artefacts into DOCS/results/<run>/, "
        "draws the curves, formats Tables 2 and 3 and writes DOCS/results.md with a verdict per claim "
        "(or a line saying that its runs are missing or unfinished).",
    )
    _arguments(p)
    return p


def _arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--manifest",
        type=Path,
        default=DEFAULT_MANIFEST,
        help=f"which run folder produces which claim (default {DEFAULT_MANIFEST})",
    )
    p.add_argument(
        "--runs", type=Path, default=Path("runs"), help="the folder the manifest's run folders are relative to"
    )
    p.add_argument("--docs", type=Path, default=Path("docs"), help="where results.md and results/ are written")
    p.add_argument(
        "--clips",
        action="store_true",
        help="also render GIFs of characteristic matches (skipped with one line if rendering is unavailable)",
    )


def main(args: argparse.Namespace) -> int:
    from piste.results import build

    try:
        done = build(args.manifest, args.runs, args.docs, clips=args.clips)
    except PisteError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for line in done["lines"]:
        print(line)
    return 0


def standalone(argv: list[str] | None = None) -> int:
    """`python -m piste.results`: the same command without the `piste` front."""
    p = argparse.ArgumentParser(prog="python -m piste.results", description="docs/results.md from the run folders")
    _arguments(p)
    return main(p.parse_args(argv))
