"""The paper's claims (section 5) as data: what it states, its numbers, and the checks that decide a
verdict from piste's runs, each with its tolerance written out (docs/results.md prints them).

A check reads summary figures of the training curves (`metrics.csv`'s rolling-window outcome
probabilities against the opponents of training, as the paper's Figs. 4-7 plot them), taken over
fractions of the planned training length so that a shortened run is judged on the same shape:

- final(o): the mean of o over the last 10% of training (the last 200k of 2M steps);
- early(o): the mean of o over the first 25% (the first 500k steps, the stage against the stationary opponent);
- mid(o): the mean of o over 25%-75% of training (mid-training);
- peak(o, a, b): the largest value of o between fractions a and b;
- swing(o): the mean absolute change of o from one metrics row to the next within 25%-75%;
- reach(o, x): the first fraction of training at which o reaches x (1.1 when it never does).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from studies.paper.runs import EITHER_FOUL

#: The page's two parts: the paper's text as piste's scenarios write it, then the reference code's
#: protocol (scenarios/authors/, studies/authors/), each claim judged by the same rules.
PAPER, AUTHORS = "paper", "authors"
SECTIONS = (PAPER, AUTHORS)

#: Tables 2 and 3: each cell of piste's table within this many percentage points of the paper's.
TABLE_TOLERANCE_PP = 10.0
#: A table whose episodes were fewer distinct matches than this cannot count as reproduced.
MIN_DISTINCT_MATCHES = 10

Stats = dict[str, dict[str, float]]  # setting -> figure name -> value (averaged over its seeds)


@dataclass(frozen=True)
class Check:
    """One testable statement: `test` gets the settings' figures and returns (passed, piste's figures as
    text), passed None when it cannot be judged; it is only called when every setting in `needs` has a
    complete run."""

    text: str
    criterion: str
    needs: tuple[str, ...]
    test: Callable[[Stats], tuple[bool | None, str]]
    figures: tuple[str, ...] = ()  # the figures it reads (of every setting in `needs`)
    open_rivals: bool = False  # it also reads every other setting that ran (at the same scale as `needs`)


@dataclass(frozen=True)
class CurveClaim:
    key: str
    title: str
    scenario: str
    statement: str
    settings: tuple[str, ...]
    label: Callable[[dict[str, Any]], str | None]  # a run's grid overrides -> its setting (None: not this claim's)
    checks: tuple[Check, ...] = field(default_factory=tuple)
    section: str = "paper"  # PAPER or AUTHORS (SECTIONS)


def _f(x: float) -> str:
    return f"{x:.2f}"


def _apart(x: float, y: float) -> tuple[str, str]:
    """x and y with two decimals, or as many more (up to four) as it takes to show that they differ:
    a comparison that passes must not print two equal numbers."""
    for d in (2, 3, 4):
        a, b = f"{x:.{d}f}", f"{y:.{d}f}"
        if a != b or x == y:
            break
    return a, b


def _ge(setting: str, fig: str, level: float, what: str) -> Check:
    return Check(
        f"{setting}: {what}",
        f"{fig} >= {level:.2f}",
        (setting,),
        lambda s: (s[setting][fig] >= level, f"{fig} = {_f(s[setting][fig])}"),
        (fig,),
    )


def _le(setting: str, fig: str, level: float, what: str) -> Check:
    return Check(
        f"{setting}: {what}",
        f"{fig} <= {level:.2f}",
        (setting,),
        lambda s: (s[setting][fig] <= level, f"{fig} = {_f(s[setting][fig])}"),
        (fig,),
    )


def _between(setting: str, fig: str, lo: float, hi: float, what: str) -> Check:
    return Check(
        f"{setting}: {what}",
        f"{lo:.2f} <= {fig} <= {hi:.2f}",
        (setting,),
        lambda s: (lo <= s[setting][fig] <= hi, f"{fig} = {_f(s[setting][fig])}"),
        (fig,),
    )


def _lower_than_others(setting: str, fig: str, others: tuple[str, ...], what: str) -> Check:
    def test(s: Stats) -> tuple[bool | None, str]:
        rivals = {o: s[o][fig] for o in others if o in s}
        shown = ", ".join(f"{k} {_f(v)}" for k, v in {setting: s[setting][fig], **rivals}.items())
        return all(s[setting][fig] < v for v in rivals.values()), f"{fig}: {shown}"

    # Needs only `setting` and at least one rival; the rivals not run are left out of the comparison.
    return Check(
        f"{setting}: {what}",
        f"{fig} lower than every other algorithm's that ran at the same scale",
        (setting,),
        lambda s: test(s) if any(o in s for o in others) else (None, "no other algorithm has a complete run"),
        (fig,),
        open_rivals=True,
    )


def _two(a: str, fa: str, op: str, b: str, fb: str, what: str, margin: float = 0.0) -> Check:
    def test(s: Stats) -> tuple[bool, str]:
        x, y = s[a][fa], s[b][fb]
        ok = x > y + margin if op == ">" else x >= y - margin
        shown_x, shown_y = _apart(x, y)
        return ok, f"{a} {fa} = {shown_x}, {b} {fb} = {shown_y}"

    whose = "" if a == b else f"{b}'s "
    rel = (f"> {whose}{fb}" + (f" + {margin:.2f}" if margin else "")) if op == ">" else f">= {whose}{fb} - {margin:.2f}"
    return Check(
        what,
        f"{fa} {rel}" if a == b else f"{a}'s {fa} {rel}",
        tuple(dict.fromkeys((a, b))),
        test,
        tuple(dict.fromkeys((fa, fb))),
    )


def _algorithm(o: dict[str, Any]) -> str | None:
    return o.get("learner.algorithm", "PPO")


_AUX = {(0, 0, 0): "match reward only", (None, 0, None): "w/o opponent penalty", (None, None, None): "all rewards"}


def _aux(o: dict[str, Any]) -> str | None:
    p = o.get("env.params", {})
    return _AUX.get((p.get("w_agent_near"), p.get("w_opponent_near"), p.get("w_energy")))


def _match_reward(o: dict[str, Any]) -> str | None:
    w = o.get("env.params", {}).get("win_reward", 10)
    return f"±{w:g}"


def _init(o: dict[str, Any]) -> str | None:
    r = o.get("env.random_init", 0.0)
    return "fixed start" if r == 0 else f"random U(-{r:g}, {r:g})"


ALGOS = ("PPO", "SAC", "A2C", "TD3", "DAC")
BAD = "lose+foul"  # the figure lose + foul_by_learner
#: The paper's curves count a foul by either fencer (studies.paper.runs.EITHER_FOUL); its foul claims are read so.
FOUL = f"final {EITHER_FOUL}"
AS_PAPER = "(a foul by either fencer, as the paper's curve counts it)"

CURVES: tuple[CurveClaim, ...] = (
    CurveClaim(
        "fig4",
        "Fig. 4: algorithms",
        "scenarios/paper/algorithms.toml",
        "PPO reaches a win probability near 100% against the opponents of training and is the most stable; "
        "TD3 also converges to about 100% but is unstable mid-training; SAC and DAC keep a foul probability "
        "around 20%; A2C keeps fouling and rarely touches.",
        ALGOS,
        _algorithm,
        (
            _ge("PPO", "final win", 0.90, "win probability near 100%"),
            _lower_than_others("PPO", f"mid {BAD}", ("SAC", "A2C", "TD3", "DAC"), "the most stable mid-training"),
            _ge("TD3", "final win", 0.90, "converges to about 100%"),
            _two("TD3", f"mid {BAD}", ">", "PPO", f"mid {BAD}", "TD3: less stable than PPO mid-training"),
            _between("SAC", FOUL, 0.10, 0.30, f"foul probability around 20%, not zero {AS_PAPER}"),
            _between("DAC", FOUL, 0.10, 0.30, f"foul probability around 20%, not zero {AS_PAPER}"),
            _ge("A2C", FOUL, 0.50, f"keeps fouling {AS_PAPER}"),
            _le("A2C", "final win", 0.20, "rarely touches"),
        ),
    ),
    CurveClaim(
        "fig5",
        "Fig. 5: auxiliary rewards",
        "scenarios/paper/auxiliary_rewards.toml",
        "With the match reward only, the agent pushes its opponent out rather than stabbing; without the "
        "opponent-near penalty it wins consistently late in training; with all rewards the win probability "
        "rises fast, then declines as draws approach 100%.",
        ("match reward only", "w/o opponent penalty", "all rewards"),
        _aux,
        (
            _two(
                "match reward only",
                "final foul by opponent",
                ">",
                "match reward only",
                "final win",
                "match reward only: pushes the opponent out (opponent fouls) more often than it touches",
            ),
            _ge("w/o opponent penalty", "final win", 0.80, "wins consistently late in training"),
            # Every run's win probability peaks near 1 against the stationary opponent, so "rises fast"
            # is read against Fig. 5's own baseline: sooner than with the match reward alone.
            _two(
                "match reward only",
                "reach win 0.5",
                ">",
                "all rewards",
                "reach win 0.5",
                "all rewards: the win probability rises fast (reaches 0.5 sooner than with the match reward only)",
            ),
            _ge("all rewards", "final draw", 0.80, "draws approach 100%"),
            _two(
                "all rewards",
                "peak win first half",
                ">",
                "all rewards",
                "final win",
                "all rewards: the win probability declines from its peak",
                margin=0.30,
            ),
        ),
    ),
    CurveClaim(
        "fig6",
        "Fig. 6: match-reward values",
        "scenarios/paper/match_rewards.toml",
        "±5 and ±20 rise more slowly than ±10 but reach a high win rate; ±2 starts high in the first 500k "
        "steps, then the foul probability goes to about 100%; none of these three variations draws "
        "consistently, unlike ±10.",
        ("±2", "±5", "±10", "±20"),
        _match_reward,
        (
            _ge("±5", "final win", 0.80, "reaches a high win rate"),
            _ge("±20", "final win", 0.80, "reaches a high win rate"),
            _two("±5", "reach win 0.5", ">", "±10", "reach win 0.5", "±5 rises more slowly than ±10"),
            _two("±20", "reach win 0.5", ">", "±10", "reach win 0.5", "±20 rises more slowly than ±10"),
            _ge("±2", "early win", 0.50, "win probability high in the first 500k steps"),
            _ge("±2", FOUL, 0.80, f"then the foul probability goes to about 100% {AS_PAPER}"),
            *(_le(s, "final draw", 0.50, "does not draw consistently") for s in ("±2", "±5", "±20")),
        ),
    ),
    CurveClaim(
        "fig7",
        "Fig. 7: random initialisation",
        "scenarios/paper/random_init.toml",
        "With U(-0.1, 0.1) on joint positions and velocities, training is unstable mid-training, then reaches "
        "a win probability as high as the fixed start.",
        ("fixed start", "random U(-0.1, 0.1)"),
        _init,
        (
            # Mid-training starts with the switch to self-play, where every run's win probability drops:
            # "unstable" is read against the fixed start's own curve.
            _two(
                "random U(-0.1, 0.1)",
                "mid win swing",
                ">",
                "fixed start",
                "mid win swing",
                "random start: unstable mid-training (its win probability swings more than the fixed start's)",
            ),
            _ge("random U(-0.1, 0.1)", "final win", 0.80, "reaches a high win probability"),
            _two(
                "random U(-0.1, 0.1)",
                "final win",
                ">=",
                "fixed start",
                "final win",
                "random start: as high as the fixed start",
                margin=0.10,
            ),
        ),
    ),
)


@dataclass(frozen=True)
class TableClaim:
    key: str
    title: str
    scenario: str
    statement: str
    #: (row label, {column: paper's percentage}) in the paper's layout.
    rows: tuple[tuple[str, dict[str, float | None]], ...]
    qualitative: str
    holds: Callable[[dict[str, dict[str, Any]]], bool]  # piste's rows (percentages) -> the qualitative claim
    protocol: str = ""  # how the paper's authors made the table, as far as their paper and code tell
    section: str = "paper"  # PAPER or AUTHORS (SECTIONS)
    layout: str = ""  # "table2" or "table3": which of the paper's tables its rows are (default: its key)

    @property
    def table(self) -> str:
        return self.layout or self.key


TABLE2 = TableClaim(
    "table2",
    "Table 2: w/o (1) against w/ (2) opponent penalty",
    "scenarios/paper/auxiliary_rewards.toml",
    "The model trained without the opponent-near penalty (1) against the one with all rewards (2), from (1)'s "
    "view: the model with the opponent penalty performs worse.",
    (
        (
            "w/o opponent penalty",
            {
                "win": 45.26,
                "lose": 17.08,
                "draw": 10.71,
                "foul by (1)": 2.17,
                "foul by (2)": 20.86,
                "foul by both": 2.65,
                "timeout": 1.27,
            },
        ),
    ),
    "(1) scores better than (2): (1)'s win + foul by (2) exceeds its lose + foul by (1)",
    lambda r: (
        r["w/o opponent penalty"]["win"] + r["w/o opponent penalty"]["foul by (2)"]
        > r["w/o opponent penalty"]["lose"] + r["w/o opponent penalty"]["foul by (1)"]
    ),
    protocol="The paper does not say how Table 2 was made, and its 1.27% timeouts do not fit the authors' "
    "test mode, whose episodes are cut after 500 steps (none can time out; see Table 3). piste's table takes "
    "the protocol closest to the paper's text: model (1) samples its actions (SB3's default `predict`), model "
    "(2) acts deterministically, both from the fixed start (`piste eval A B --sample a`).",
)

TABLE3 = TableClaim(
    "table3",
    "Table 3: Step 1 against Step 2",
    "scenarios/two_step.toml",
    "A Step-1 model against a Step-2 model, from Step 1's view: no clear difference with the normal scoring; "
    "counting a foul as a loss for the fouler, the Step-2 model is better.",
    (
        ("Normal", {"win": 38.31, "lose": 36.15, "draw": 3.69, "foul": 21.85, "timeout": 0.0}),
        ("Include foul in lose", {"win": 38.35, "lose": 57.96, "draw": 3.69, "foul": None, "timeout": 0.0}),
    ),
    "with a foul counted as a loss, Step 1 loses more often than it wins",
    lambda r: r["Include foul in lose"]["lose"] > r["Include foul in lose"]["win"],
    protocol="The authors' test mode (their main.py 271-274 and 367-394, fencer.py 613-617): one env; the "
    "Step-1 model samples its actions (SB3's default `predict`), the Step-2 model acts deterministically; "
    "their start noise is switched on (`enable_random=True`, with `-s2` from the env's 50k-th step): U(-0.5, "
    "0.5) on joint positions and U(-0.1, 0.1) on velocities added to the initial state in place at every "
    "reset, so the start drifts as a random walk across resets; episodes are cut after 500 steps, so none "
    "can time out (the table's 0.00%); the published code counts no outcomes, so how its counts were tallied "
    "is not known. `piste eval A B --sample a` samples as they do, but starts every episode from the fixed "
    "start: it does not follow their accumulating start noise.",
)

# The reference code's protocol (docs/results.md, "The authors' protocol"): the same claims, on
# scenarios/authors/ and on the reference env itself (studies/authors/reference_env.py).
AUTHORS_FIG4 = CurveClaim(
    "authors_fig4",
    "Fig. 4's PPO",
    "scenarios/authors/two_step.toml, its Step 1 (the stages step1_vs_stationary and step1_self_play)",
    "PPO reaches a win probability near 100% against the opponents of training.",
    ("PPO",),
    _algorithm,
    (_ge("PPO", "final win", 0.90, "win probability near 100%"),),
    section=AUTHORS,
)
CURVES = (*CURVES, AUTHORS_FIG4)

_REFERENCE_TEST = (
    "the reference's test mode as `piste eval STEP2 STEP1 --protocol reference` plays it "
    "(piste.evaluation.reference): one env; the Step-2 model, the agent, samples its actions and the Step-1 "
    "model acts deterministically; from the env's 50,000th step on, every episode start adds U(-0.5, 0.5) "
    "to the joint positions and U(-0.1, 0.1) to the velocities of the start before it, so the start drifts "
    "across resets; an episode is cut after 501 steps. The counts are read from the Step-1 model's view, "
    "as the paper's table is. Guesses, since the published code counts no outcome: an episode decided "
    "before the cut counts as decided, one undecided at the cut as a timeout; the Step-1 model is the final one."
)
AUTHORS_TABLE3 = replace(
    TABLE3,
    key="authors_table3",
    title="Table 3, by the reference's test protocol",
    scenario="scenarios/authors/two_step.toml",
    protocol="The paper's Table 3 came from the reference's test mode. piste's table here follows it: "
    + _REFERENCE_TEST,
    section=AUTHORS,
    layout="table3",
)
AUTHORS_TABLE3_SAMPLED = replace(
    AUTHORS_TABLE3,
    key="authors_table3_sampled",
    title="Table 3, by piste's sampled protocol",
    protocol="piste's sampled protocol on the reference code's training, to set beside the paper-text runs' "
    "Table 3: the Step-1 model samples its actions, the Step-2 model acts deterministically, every episode "
    "from the fixed start (`piste eval STEP1 STEP2 --sample a`: the run's evaluation step1_vs_step2_sampled).",
)
AUTHORS_ENV_TABLE3 = replace(
    AUTHORS_TABLE3,
    key="authors_env_table3",
    title="Table 3 on the reference env itself",
    scenario="studies/authors/reference_env.py (train twice, then test; the reference's files from a folder given to it)",
    protocol="The reference env's own train and test modes (studies/authors/reference_env.py loads its "
    "FencerEnv from a folder given on the command line; piste holds no copy): Step 1, then Step 2 against "
    "the final Step-1 model, then the test mode, the Step-2 model sampling against the deterministic Step-1 "
    "model with the env's own accumulating start noise, episodes cut after 501 steps. Outcomes are read from "
    "the env's game status (the reference counts none) and shown from the Step-1 model's view; an episode "
    "undecided at the cut counts as a timeout.",
)
AUTHORS_TABLE2 = replace(
    TABLE2,
    key="authors_table2",
    title="Table 2",
    scenario="scenarios/authors/auxiliary_rewards.toml",
    protocol=TABLE2.protocol.replace("piste's table takes", "piste's table on the reference code's training takes"),
    section=AUTHORS,
    layout="table2",
)
TABLES = (TABLE2, TABLE3, AUTHORS_TABLE3, AUTHORS_TABLE3_SAMPLED, AUTHORS_ENV_TABLE3, AUTHORS_TABLE2)


@dataclass(frozen=True)
class AttributionClaim:
    """Table 3 row by row, from the paper's text to the reference code's protocol one difference at a
    time: each row is the whole two-step pipeline with the differences above it and its own, and says
    whether Table 3's qualitative claim holds there (`table`'s `holds`)."""

    key: str
    title: str
    statement: str
    table: TableClaim
    rows: tuple[tuple[str, str], ...]  # (what the row adds, the file that trains it)
    section: str = AUTHORS


ATTRIBUTION = AttributionClaim(
    "authors_attribution",
    "Table 3, one difference at a time",
    "From the paper's text (scenarios/two_step.toml) to the reference code's protocol "
    "(scenarios/authors/two_step.toml), one difference at a time, each row the whole two-step pipeline at "
    "seed 0, Table 3 played by piste's sampled protocol (the Step-1 model samples, the Step-2 model acts "
    "deterministically, from the fixed start), from the Step-1 model's view.",
    TABLE3,
    (
        ("the paper's text", "scenarios/two_step.toml"),
        ("+ gated nearness terms", "studies/authors/attribution.toml, cell 0"),
        ("+ a foul or the time limit overriding a pending touch", "studies/authors/attribution.toml, cell 1"),
        ("+ Step 2 against the frozen Step-1 model", "studies/authors/attribution_frozen_step2.toml"),
        (
            "+ one env, the reference's networks, schedule and 2.1M steps",
            "studies/authors/attribution_one_env.toml",
        ),
        ("+ contacts read once per step (the reference code's protocol)", "scenarios/authors/two_step.toml"),
    ),
)
ATTRIBUTIONS = (ATTRIBUTION,)
CLAIM_KEYS = tuple(c.key for c in CURVES) + tuple(t.key for t in TABLES) + tuple(a.key for a in ATTRIBUTIONS)
#: Which claims a manifest entry may feed: a run's curves or one of its final evaluations, or an
#: evaluation file (a table made outside a run folder).
RUN_CLAIMS = (*(c.key for c in CURVES), "table3", "authors_table3_sampled", "authors_attribution")
EVALUATION_CLAIMS = tuple(t.key for t in TABLES) + ("authors_attribution",)


def swapped(r: dict[str, Any]) -> dict[str, Any]:
    """An evaluation JSON read from B's view: A and B, their wins and losses, their fouls exchanged
    (the reference's test mode plays the Step-2 model as its agent; Table 3 is from Step 1's view)."""
    out = json.loads(json.dumps(r))
    pairs = {"win": "lose", "lose": "win", "foul_by_a": "foul_by_b", "foul_by_b": "foul_by_a"}
    for part in ("counts", "foul_as_loss"):
        out[part] = {pairs.get(k, k): v for k, v in r[part].items()}
    for x, y in (("a", "b"), ("a_engine", "b_engine")):
        if x in r or y in r:
            out[x], out[y] = r.get(y), r.get(x)
    modes = r.get("modes")
    if isinstance(modes, dict):
        out["modes"] = {"a": modes.get("b"), "b": modes.get("a")}
    out["view"] = "b"
    return out


def table_rows(claim: TableClaim, r: dict[str, Any]) -> dict[str, dict[str, float | None]]:
    """piste's evaluation JSON (`piste eval --json`, `evaluation/NAME.json`) in the claim's layout, as
    percentages of its episodes."""
    n = max(1, int(r["episodes"]))
    c, f = r["counts"], r["foul_as_loss"]

    def p(x: int) -> float:
        return 100.0 * x / n

    if claim.table == "table2":
        return {
            "w/o opponent penalty": {
                "win": p(c["win"]),
                "lose": p(c["lose"]),
                "draw": p(c["draw"]),
                "foul by (1)": p(c["foul_by_a"]),
                "foul by (2)": p(c["foul_by_b"]),
                "foul by both": p(c["foul_by_both"]),
                "timeout": p(c["timeout"]),
            }
        }
    return {
        "Normal": {
            "win": p(c["win"]),
            "lose": p(c["lose"]),
            "draw": p(c["draw"]),
            "foul": p(c["foul_by_a"] + c["foul_by_b"] + c["foul_by_both"]),
            "timeout": p(c["timeout"]),
        },
        "Include foul in lose": {
            "win": p(f["win"]),
            "lose": p(f["lose"]),
            "draw": p(f["draw"]),
            "foul": None,
            "timeout": p(f["timeout"]),
        },
    }


def table_verdict(
    claim: TableClaim, rows: dict[str, dict[str, float | None]], distinct: int | None
) -> tuple[str, list[str]]:
    """(verdict, reasons): reproduced when the qualitative claim holds and every cell is within the
    tolerance; partly when the claim holds but a cell is further off (or too few distinct matches
    were measured); not reproduced when the claim fails."""
    reasons = []
    far = []
    for label, paper in claim.rows:
        for col, v in paper.items():
            mine = rows[label][col]
            if v is not None and mine is not None and abs(mine - v) > TABLE_TOLERANCE_PP:
                far.append(f"{label} {col}: {mine:.2f}% against {v:.2f}%")
    holds = claim.holds(rows)
    reasons.append(f"qualitative claim ({claim.qualitative}): {'holds' if holds else 'fails'}")
    reasons.append(
        f"cells further than {TABLE_TOLERANCE_PP:g} pp from the paper: " + ("; ".join(far) if far else "none")
    )
    if not holds:
        return "not reproduced", reasons
    if distinct is not None and distinct < MIN_DISTINCT_MATCHES:
        reasons.append(f"its episodes were only {distinct} distinct matches (fewer than {MIN_DISTINCT_MATCHES})")
        return "partly reproduced", reasons
    return ("partly reproduced" if far else "reproduced"), reasons
