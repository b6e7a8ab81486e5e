"""`piste results`: docs/results.md and docs/results/ from the run folders a results manifest names.

The work is the paper's study, `studies/paper` in piste's repository: it is the project's, not the
library's, so the wheel does not carry it. Run from a checkout, the command loads it from there; from an
installed wheel it says so in one line.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

from piste.errors import ConfigError, PisteError

DEFAULT_MANIFEST = Path("docs/results/runs.toml")
#: The checkout this piste runs from, when it runs from one (bindings/python/piste/cli/results.py).
CHECKOUT = Path(__file__).resolve().parents[4]
NOT_IN_THE_WHEEL = (
    "piste results is not available from the wheel: it is the paper's study (studies/paper in piste's "
    "repository); run it from a checkout"
)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "results",
        help="the paper's figures, tables and verdicts from finished runs (docs/results.md; from a checkout)",
        description="Reads the run folders the manifest names, copies their small artefacts into DOCS/results/<run>/, "
        "draws the curves, formats Tables 2 and 3 and writes DOCS/results.md with a verdict per claim "
        "(or a line saying that its runs are missing or unfinished). The study lives in piste's repository "
        "(studies/paper): run it from a checkout.",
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
    p.add_argument(
        "--from-docs",
        action="store_true",
        help="rebuild the page and figures from what DOCS/results/ keeps of each run (no run folder needed; "
        "the artefact folders are left as they are)",
    )
    p.add_argument(
        "--missing-from-docs",
        action="store_true",
        help="read the runs found under RUNS as usual and take each run the manifest names but RUNS lacks "
        "from what DOCS/results/ keeps of it (its artefact folder left as it is): new runs join the page "
        "without the folders of the runs before them",
    )


def study(checkout: Path | None = None) -> ModuleType | None:
    """The paper's study (`studies.paper.build`) of the checkout piste runs from; None from a wheel."""
    checkout = CHECKOUT if checkout is None else checkout
    if "studies" not in sys.modules:
        init = checkout / "studies" / "__init__.py"
        # A checkout: this very package is its bindings/python/piste.
        if not init.is_file() or Path(__file__).resolve().parents[1] != checkout / "bindings" / "python" / "piste":
            return None
        spec = importlib.util.spec_from_file_location("studies", init, submodule_search_locations=[str(init.parent)])
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules["studies"] = module
        spec.loader.exec_module(module)
    return importlib.import_module("studies.paper.build")


def main(args: argparse.Namespace) -> int:
    build = study()
    if build is None:
        print(f"error: {NOT_IN_THE_WHEEL}", file=sys.stderr)
        return 1
    try:
        if args.from_docs and args.missing_from_docs:
            raise ConfigError(
                "--from-docs reads every run from DOCS/results/; --missing-from-docs only the absent ones: give one"
            )
        done = build.build(
            args.manifest,
            args.runs,
            args.docs,
            clips=args.clips,
            from_docs=args.from_docs,
            missing_from_docs=args.missing_from_docs,
        )
    except PisteError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    for line in done["lines"]:
        print(line)
    return 0


def standalone(argv: list[str] | None = None) -> int:
    """`python -m studies.paper` (from the checkout): the same command without the `piste` front."""
    p = argparse.ArgumentParser(prog="python -m studies.paper", description="docs/results.md from the run folders")
    _arguments(p)
    return main(p.parse_args(argv))
