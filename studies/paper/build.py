"""`piste results`: run folders -> docs/results/ (artefacts, figures, clips) and docs/results.md.

A claim is judged only from complete runs. A run that is missing or unfinished gives its claim an
explicit "not run" line (never a verdict from missing data); a claim with some settings run is
judged on the checks those settings allow and is at most partly reproduced.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from piste.errors import ConfigError, PisteIOError
from piste.files import sha256_file, write_atomically
from piste.run_folder import EVALUATIONS
from studies.paper import claims as C
from studies.paper.collect import collect, collect_evaluation
from studies.paper.learners import trained_differently
from studies.paper.manifest import Entry, first_names, load_manifest
from studies.paper.runs import Run, read_run
from studies.paper.stand_in import stand_in_problem


def _hours(s: float | None) -> str:
    return "-" if s is None else f"{s / 3600:.2f} h"


def _short(run: Run) -> str:
    """A panel's note on a run that is not complete."""
    if not run.data:
        return run.status
    return f"incomplete: {run.reached_steps / 1e6:.2f}M of {run.planned_steps / 1e6:.2f}M steps"


def _provenance(run: Run, setting: str | None) -> dict[str, Any]:
    wall = run.wall_seconds()
    ckpts = [
        {"file": e["file"], "stage": e.get("stage"), "sha256": e.get("sha256", "not recorded")}
        for e in run.final_checkpoints()
    ]
    return {
        "name": run.name,
        "setting": setting or "-",
        "status": run.status,
        "command": run.command,
        "commit": run.commit,
        "scenario_sha256": run.scenario_sha256,
        "checkpoints": ckpts,
        "steps": f"{run.reached_steps:,} of {run.planned_steps:,}" if run.data else "-",
        "wall": _hours(wall),
        "steps_per_s": f"{run.reached_steps / wall:.0f}" if wall else "-",
        "full_scale": run.full_scale,
        "steps_scale": run.steps_scale,
        "folder": run.shown or str(run.folder),
        "started": bool(run.data),
        "wall_s": wall or 0.0,
        "stands_for": run.stands_for,
        "periodic": run.periodic_note,
    }


def _periodic(kept: Path) -> str | None:
    """What the page says of a run's periodic evaluations when docs/results/<run>/ (`kept`) lacks the
    evaluations.csv that its artefacts.json lists; None when it has it or the run had none."""
    if (kept / EVALUATIONS).is_file():
        return None
    try:
        files = json.loads((kept / "artefacts.json").read_text(encoding="utf-8")).get("files", [])
    except (OSError, ValueError, AttributeError):
        return None
    if any(isinstance(f, dict) and f.get("file") == EVALUATIONS for f in files):
        # Only a page rebuilt from docs/results/ gets here: collect copies the file from a run folder.
        return f"`{EVALUATIONS}` (its periodic evaluations) not in the repository: its run folder is gone (artefacts.json keeps the sha256)"
    return None


def _average(figs: list[dict[str, float]]) -> dict[str, float]:
    return {k: sum(f[k] for f in figs) / len(figs) for k in figs[0]}


def judge_curves(claim: C.CurveClaim, runs: list[Run]) -> dict[str, Any]:
    """The claim's checks on its complete runs (each setting's figures averaged over its seeds)."""
    by_setting: dict[str, list[Run]] = {}
    for r in runs:
        label = claim.label(r.overrides) if r.data else None
        by_setting.setdefault(label or "?", []).append(r)
    done = {s: [r for r in rs if r.complete] for s, rs in by_setting.items() if any(r.complete for r in rs)}
    stats = {s: _average([r.figures() for r in rs]) for s, rs in done.items()}
    # Rows behind each figure, over the setting's seeds; a setting is at full scale when all its runs are.
    behind = {s: {k: sum(r.figure_rows()[k] for r in rs) for k in stats[s]} for s, rs in done.items()}
    full = {s: all(r.full_scale for r in rs) for s, rs in done.items()}
    missing = [s for s in claim.settings if s not in stats]
    checks = []
    for ch in claim.checks:
        short = [s for s in ch.needs if s in full and not full[s]]
        if any(s not in stats for s in ch.needs):
            result, shown = "not run", "needs a complete run of " + ", ".join(s for s in ch.needs if s not in stats)
        elif short and any(f.startswith("final ") for f in ch.figures):
            result = "not judged"
            shown = f"{', '.join(short)}: shortened; where a shortened run's training ends is not where a full-scale one's would"
        elif short and len(short) < len(ch.needs):
            result = "not judged"
            shown = f"{', '.join(short)}: shortened, {', '.join(s for s in ch.needs if full[s])}: full scale; a shortened run is not a comparator for a full-scale one"
        else:
            # A check's optional rivals (PPO against every other algorithm) are only those of the same scale.
            scale = full[ch.needs[0]]
            ok, shown = ch.test({s: v for s, v in stats.items() if full[s] == scale})
            left_out = [s for s in claim.settings if s in full and full[s] != scale and s not in ch.needs]
            if ch.open_rivals and left_out:
                shown += f" ({', '.join(left_out)} left out: {'shortened' if scale else 'full scale'})"
            result = "cannot judge" if ok is None else ("pass" if ok else "fail")
            if any(math.isnan(stats[s].get(f, math.nan)) for s in ch.needs for f in ch.figures):
                result, shown = "cannot judge", shown + " (no episode had finished in that part of training)"
            single = [f"{s} {f}" for s in ch.needs for f in ch.figures if behind[s].get(f) == 1]
            if result in ("pass", "fail") and single:
                shown += f" (rests on a single metrics row: {', '.join(single)})"
        checks.append({"text": ch.text, "criterion": ch.criterion, "result": result, "piste": shown})
    judged = [c for c in checks if c["result"] in ("pass", "fail")]
    passed = sum(c["result"] == "pass" for c in judged)
    if not judged:
        verdict = None
    elif passed == len(judged) and len(judged) == len(checks):
        verdict = "reproduced"
    else:
        verdict = "partly reproduced" if passed else "not reproduced"
    panels = []
    for s in claim.settings:
        runs_of: list[Run | None] = list(by_setting.get(s, [])) or [None]
        for one in runs_of:
            title = s if one is None else f"{s}: {one.name}" + ("" if one.complete else f"\n{_short(one)}")
            panels.append((title, one.rows if one is not None else []))
    return {
        "checks": checks,
        "verdict": verdict,
        "missing": missing,
        "passed": passed,
        "judged": len(judged),
        "not_judged": sum(c["result"] == "not judged" for c in checks),
        "panels": panels,
        "runs": [_provenance(r, claim.label(r.overrides) if r.data else None) for r in runs],
    }


def _eval_facts(r: dict[str, Any]) -> dict[str, Any]:
    modes = r.get("modes")
    if isinstance(modes, dict):  # `piste eval --sample`: who drew its actions from its policy's distribution
        mode = f"A {modes.get('a', 'deterministic')}, B {modes.get('b', 'deterministic')}"
        mode += "".join(f" ({x})" for x in r.get("mode_notes", []) if isinstance(x, str))
    else:
        mode = "deterministic (the evaluation predates sampled actions: both players act on their policy's mean)"
    distinct = r.get("distinct_matches")
    drift, r0 = r.get("drift"), r.get("random_init", 0.0)
    if isinstance(drift, dict):  # the reference protocol's start, which accumulates over resets
        noise = (
            f"U(-{drift.get('qpos')}, {drift.get('qpos')}) on joint positions and U(-{drift.get('qvel')}, "
            f"{drift.get('qvel')}) on velocities added to the start at every reset from the env's "
            f"{drift.get('after_steps'):,}th step on, accumulating"
        )
    elif r0:
        noise = f"U(-{r0:g}, {r0:g}) on joint positions and velocities"
    else:
        noise = "none (the fixed start)"
    faults = r.get("counts", {}).get("physics_fault", 0)
    return {
        "episodes": r["episodes"],
        "seed": r.get("seed"),
        "random_init": r0,
        "start_noise": noise,
        "physics_faults": faults if isinstance(faults, int) else 0,
        "mode": mode,
        "distinct": distinct if isinstance(distinct, int) else None,
        "a": r.get("a"),
        "b": r.get("b"),
    }


def judge_table(
    claim: C.TableClaim, sources: list[tuple[str, dict[str, Any] | None, str, dict[str, Any]]]
) -> dict[str, Any]:
    """sources: (name, evaluation JSON or None, status, provenance). The counts of every complete
    source are pooled into one table for the verdict; each source's own table is shown too."""
    shown, pooled = [], None
    for name, r, status, prov in sources:
        if r is None:
            shown.append({"name": name, "status": status, "prov": prov, "rows": None, "facts": None})
            continue
        shown.append(
            {"name": name, "status": status, "prov": prov, "rows": C.table_rows(claim, r), "facts": _eval_facts(r)}
        )
        if pooled is None:
            pooled = json.loads(json.dumps(r))
            pooled["distinct_matches"] = r.get("distinct_matches")
        else:
            pooled["episodes"] += r["episodes"]
            for part in ("counts", "foul_as_loss"):
                for k, v in r[part].items():
                    pooled[part][k] = pooled[part].get(k, 0) + v
            d = r.get("distinct_matches")
            pooled["distinct_matches"] = (
                pooled["distinct_matches"] + d
                if isinstance(d, int) and isinstance(pooled["distinct_matches"], int)
                else None
            )
    verdict: str | None = None
    reasons: list[str] = []
    rows = None
    if pooled is not None:
        rows = C.table_rows(claim, pooled)
        distinct = pooled.get("distinct_matches")
        verdict, reasons = C.table_verdict(claim, rows, distinct if isinstance(distinct, int) else None)
        if not isinstance(distinct, int):
            reasons.append("distinct matches: not recorded by the evaluation, so not checked")
    return {
        "sources": shown,
        "verdict": verdict,
        "reasons": reasons,
        "pooled": rows,
        "pooled_episodes": pooled["episodes"] if pooled else 0,
    }


Source = tuple[str, dict[str, Any] | None, str, dict[str, Any]]


def _table_sources(
    entries: list[Entry],
    runs: dict[str, Run],
    out: Path,
    collect_from: Callable[[Entry], Path | None],
    kept_as: dict[Path, str],
) -> list[Source]:
    """(name, evaluation JSON or None, status, provenance) of each entry: an evaluation file, or a
    complete run's final evaluation; read from B's view where the entry says `view = "b"`. An
    evaluation file is copied into docs/results/ from the runs root `collect_from` gives (None: the copy
    there is kept as it is), once, under the first entry's name that names it (`kept_as`)."""
    sources: list[Source] = []
    for e in entries:
        if e.kind == "evaluation":
            if not e.path.is_file():
                sources.append((e.name, None, f"not run: {e.shown} does not exist", {}))
                continue
            try:
                r = json.loads(e.path.read_text(encoding="utf-8"))
                r["counts"], r["foul_as_loss"], int(r["episodes"])
            except (OSError, ValueError, KeyError, TypeError) as err:
                sources.append((e.name, None, f"unreadable: {e.path} ({err})", {}))
                continue
            # The committed copy is the one a reader can hash: its sha256, not the run folder's.
            first = kept_as.get(e.path, e.name)
            copy = out / first / e.path.name
            root = collect_from(e)
            if root is not None:
                copy = collect_evaluation(e.path, out / first, root)
                r = json.loads(copy.read_text(encoding="utf-8"))  # the page names what the copy does
            commit = r.get("commit")
            prov = {
                "command": e.command or "not stated in the manifest",
                "file": e.shown,
                "sha256": sha256_file(copy),
                "eval_commit": commit if isinstance(commit, str) else "not recorded in the evaluation",
            }
            sources.append((e.name, C.swapped(r) if e.view == "b" else r, "complete", prov))
            continue
        run = runs[e.name]
        r = run.evaluations.get(e.evaluation or "") if run.complete else None
        status = run.status if r is not None or not run.complete else f"incomplete: no evaluation {e.evaluation!r}"
        if r is not None and e.view == "b":
            r = C.swapped(r)
        sources.append((e.name, r, status, _provenance(run, None) if run.data else {}))
    return sources


def judge_attribution(claim: C.AttributionClaim, sources: dict[int, Source]) -> dict[str, Any]:
    """Each row's Table 3 (from its source, `sources[row]`) and whether the table's qualitative claim
    holds there; the verdict names the rows where it changes from the row before."""
    rows = []
    for i, (label, trained_by) in enumerate(claim.rows):
        src = sources.get(i)
        r = src[1] if src is not None else None
        table = C.table_rows(claim.table, r) if r is not None else None
        rows.append(
            {
                "label": label,
                "trained_by": trained_by,
                "name": src[0] if src is not None else None,
                "status": src[2] if src is not None else "not run: the manifest names no source for this row",
                "prov": src[3] if src is not None else {},
                "facts": _eval_facts(r) if r is not None else None,
                "table": table,
                "holds": claim.table.holds(table) if table is not None else None,
            }
        )
    done = [x for x in rows if x["holds"] is not None]
    changes = [
        f"{b['label']} (the claim {'holds' if b['holds'] else 'fails'} there and {'held' if a['holds'] else 'failed'} on the row before)"
        for a, b in zip(rows, rows[1:])
        if a["holds"] is not None and b["holds"] is not None and a["holds"] != b["holds"]
    ]
    verdict = None
    if done:
        held = [str(x["label"]) for x in done if x["holds"]]
        verdict = (
            f"the claim holds on {len(held)} of {len(done)} rows run"
            + (f" ({', '.join(held)})" if held else "")
            + (
                "; it changes at " + "; ".join(changes)
                if changes
                else "; it holds on some rows run and fails on others, but the rows between them have not run, "
                "so which difference changes it is not measured yet"
                if len({x["holds"] for x in done}) > 1
                else "; no difference run changes it"
                if len(done) > 1
                else "; no other row has run, so no difference is measured yet"
            )
        )
    return {"rows": rows, "verdict": verdict, "run": len(done)}


#: The notes on the authors' code as a whole (notes/authors.md): one section before the claims.
AUTHORS = "authors"


def _notes(folder: Path) -> dict[str, str]:
    """The researchers' explanations of each claim's differences (`notes/KEY.md` beside the manifest),
    written by hand: the verdicts are computed, the reasons for a difference are not."""
    out = {}
    for key in (*C.CLAIM_KEYS, AUTHORS):
        f = folder / f"{key}.md"
        if f.is_file():
            try:
                out[key] = f.read_text(encoding="utf-8").strip()
            except (OSError, UnicodeDecodeError) as e:
                raise ConfigError(f"{f}: cannot read the notes ({e})") from None
    return out


def build(
    manifest: Path,
    runs_root: Path,
    docs: Path,
    *,
    clips: bool = False,
    from_docs: bool = False,
    missing_from_docs: bool = False,
) -> dict[str, Any]:
    """Writes docs/results/<run>/ for every run of the manifest, the figures, docs/results.md;
    returns what it did (lines to print and the claims' verdicts). With `from_docs`, the runs are
    what docs/results/ keeps of them (studies.paper.committed) and the artefact folders are left as
    they are: only the figures and the page are written. With `missing_from_docs`, only the entries
    whose run folder (or evaluation file) is missing under `runs_root` are read so, and their artefact
    folders left as they are: a new run joins the page without the folders of the runs before it."""
    if from_docs or missing_from_docs:
        import tempfile

        from studies.paper.committed import runs_from_docs

        with tempfile.TemporaryDirectory(prefix="piste-results-") as tmp:
            if from_docs:
                runs_from_docs(manifest, docs / "results", Path(tmp))
                return _build(manifest, Path(tmp), docs, clips=False, keep=True)
            absent = {e.name for e in load_manifest(manifest, runs_root) if not e.path.exists()}
            runs_from_docs(manifest, docs / "results", Path(tmp), only=absent)
            return _build(manifest, runs_root, docs, clips=clips, keep=False, from_docs=(Path(tmp), absent))
    return _build(manifest, runs_root, docs, clips=clips, keep=False)


def _build(
    manifest: Path,
    live_root: Path,
    docs: Path,
    *,
    clips: bool,
    keep: bool,
    from_docs: tuple[Path, set[str]] | None = None,
) -> dict[str, Any]:
    """`from_docs`: (a runs root laid out from docs/results/, the entries read from it, whose artefact
    folders are kept as they are); every other entry is read under `live_root` (kept when `keep`)."""
    from piste.media.plots import plot_outcome_panels
    from studies.paper.document import render

    docs_root, docs_names = from_docs if from_docs is not None else (live_root, set())
    entries = [
        replace(e, path=docs_root / e.path.relative_to(live_root)) if e.name in docs_names else e
        for e in load_manifest(manifest, live_root)
    ]

    def collect_from(e: Entry) -> Path | None:
        """The runs root to copy an entry's artefacts from; None when docs/results/ keeps them as they are."""
        return None if keep or e.name in docs_names else live_root

    notes = _notes(manifest.parent / "notes")  # read before anything is written
    out = docs / "results"
    lines: list[str] = []
    runs: dict[str, Run] = {}
    collected: dict[Path, str] = {}  # run folder -> the entry whose name its artefacts are under
    for e in entries:
        if e.kind != "run":
            continue
        run = read_run(e.name, e.path, e.claim)
        if e.stages is not None:
            run.restrict(e.stages)
        run.shown = e.shown
        run.runs_root = str((docs_root if e.name in docs_names else live_root).resolve())
        runs[e.name] = run
        if run.data and e.stands_for is not None and e.cell is not None:
            problem, run.setting_overrides = stand_in_problem(run.scenario, e.stands_for, e.cell)
            if problem:
                run.status = f"cannot stand for {e.stands_for} cell {e.cell}: {problem}"
            else:
                run.stands_for = f"{e.stands_for} cell {e.cell}"
        first = collected.setdefault(e.path, e.name)
        kept = out / first
        if run.data and first != e.name:
            # One run serving several claims keeps one artefact folder, under its first name.
            lines.append(f"{e.name}: {run.status}; the run of {first} (artefacts in {out / first})")
        elif run.data:
            root = collect_from(e)
            if root is not None:
                # The artefact folder is the whole run's, whichever entry names it first: read as some
                # of its stages (Fig. 4's PPO, a two-step run's Step 1), it would keep only their model.
                whole = run if run.stages is None else read_run(e.name, e.path, e.claim)
                collect(whole, out / e.name, root)
            lines.append(f"{e.name}: {run.status}; artefacts in {out / e.name}")
        else:
            lines.append(f"{e.name}: {run.status} ({e.path})")
        if clips and run.complete and first == e.name and e.claim in ("table3", "fig4") and collect_from(e):
            from studies.paper.gifs import render_characteristic_clips

            # Fig. 4's runs have no Step 1 against Step 2 evaluation: their self-play stage's doubles only.
            made = render_characteristic_clips(
                run.folder, out / e.name, e.evaluation or "", stages_only=e.claim != "table3"
            )
            lines += [f"{e.name}: {x}" for x in made]
        run.periodic_note = _periodic(kept) if run.data else None
    context: dict[str, Any] = {
        "curves": [],
        "tables": [],
        "tolerance": C.TABLE_TOLERANCE_PP,
        "min_distinct": C.MIN_DISTINCT_MATCHES,
        "manifest": str(manifest),
        "authors": notes.get(AUTHORS),
    }
    for claim in C.CURVES:
        mine = [runs[e.name] for e in entries if e.kind == "run" and e.claim == claim.key]
        j = judge_curves(claim, mine)
        png = out / f"{claim.key}.png"
        plot_outcome_panels(j["panels"], png, claim.title)
        clip_files = sorted(
            p.relative_to(docs).as_posix() for r in mine for p in (out / r.name / "clips").glob("*.gif")
        )
        context["curves"].append(
            {
                "learners": trained_differently(mine, list({r.folder: r for r in runs.values()}.values())),
                "claim": claim,
                "figure": png.relative_to(docs).as_posix(),
                "clips": clip_files,
                "notes": notes.get(claim.key),
                **j,
            }
        )
    kept_as = first_names(entries)
    for table_claim in C.TABLES:
        sources = _table_sources([e for e in entries if e.claim == table_claim.key], runs, out, collect_from, kept_as)
        context["tables"].append(
            {
                "claim": table_claim,
                "figure": None,
                "notes": notes.get(table_claim.key),
                **judge_table(table_claim, sources),
            }
        )
        if table_claim.key == "table3":
            context["tables"][-1]["clips"] = sorted(
                p.relative_to(docs).as_posix()
                for e in entries
                if e.claim == "table3"
                for p in (out / e.name / "clips").glob("*.gif")
            )
    context["attributions"] = []
    for att in C.ATTRIBUTIONS:
        rows_of = [e for e in entries if e.claim == att.key]
        found = _table_sources(rows_of, runs, out, collect_from, kept_as)
        j = judge_attribution(att, {e.row: src for e, src in zip(rows_of, found) if e.row is not None})
        context["attributions"].append({"claim": att, "notes": notes.get(att.key), **j})
    started = [runs[name] for name in collected.values() if runs[name].data]  # a run serving two claims counts once
    context["compute"] = {
        "runs": len(started),
        "complete": sum(r.complete for r in started),
        "hours": sum(r.wall_seconds() or 0.0 for r in started) / 3600,
        "steps": sum(r.reached_steps for r in started),
    }
    text = render(context)
    try:
        write_atomically(docs / "results.md", text.encode("utf-8"))
    except OSError as e:
        raise PisteIOError(f"{docs / 'results.md'}: cannot write it ({e.strerror or e})") from None
    verdicts = {c["claim"].key: c["verdict"] for c in context["curves"] + context["tables"] + context["attributions"]}
    for k, v in verdicts.items():
        lines.append(f"{k}: {'Verdict: ' + v if v else 'not run (no verdict)'}")
    lines.append(f"wrote {docs / 'results.md'}")
    return {"lines": lines, "verdicts": verdicts}
