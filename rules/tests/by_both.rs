//! `on EVENT by both`: an event both fencers had on one step, offered once before either fencer's
//! own; and the warning for an event rule whose effect depends on which fencer the agent order
//! picks.

mod common;
use common::*;

use piste_rules::RuleSet;

/// A bout with cards: going out a second time concedes the match, as in the variant whose agent
/// order carded the left fencer when both went out; `extra` goes into state `fencing`, after the
/// rules for one fencer's `out`.
fn cards(extra: &str) -> String {
    format!(
        "agents left, right\nmodel foil\nvar cards(self) = 0\n\
         event out = when step > 100000\ntimer clock\npriority out > clock\n\
         at start do start clock 100\n\
         initial state fencing {{\n\
           on out if cards(self) >= 1 -> red_card(self)\n\
           on out do add cards(self) 1, on_guard\n{extra}\n\
           on clock -> over\n}}\n\
         terminal state red_card(self) {{ winner opponent cause card outcome win reward self -1, opponent 1 }}\n\
         terminal state over {{ winner none cause time outcome timeout reward both 0 }}\n"
    ) + if extra.contains("both_out") {
        "terminal state both_out { winner none cause card outcome foul by both reward both -1 }\n"
    } else {
        ""
    }
}

fn compile(text: &str) -> RuleSet {
    RuleSet::from_str(text, "both.rules").unwrap_or_else(|d| panic!("{d}\n{text}"))
}

fn warnings(text: &str) -> String {
    compile(text).warnings().to_string()
}

/// Both fencers out at steps 10 and 20: two cards each, so the second step decides.
const BOTH_TWICE: &[(u32, &str, &str)] = &[
    (10, "out", "left"),
    (10, "out", "right"),
    (20, "out", "right"),
    (20, "out", "left"),
];

#[test]
fn without_by_both_the_agent_order_decides_and_check_says_so() {
    let text = cards("");
    let o = run(&compile(&text), &[], BOTH_TWICE);
    // The left fencer's `out` is taken first: left is carded, whatever the step's events.
    assert_eq!(
        (o.state.as_str(), o.winner, o.decided_step),
        ("red_card(left)", Some("right"), Some(20))
    );
    let w = warnings(&text);
    assert!(
        w.contains(
            "warning: this `on out` rule of state `fencing` takes `left`'s `out` before `right`'s: \
             on a step where both have it, `right`'s meets no rule in `red_card`"
        ) && w.contains("--> both.rules:9:4")
            && w.contains("`-> red_card(self)` depends on which"),
        "{w}"
    );
}

#[test]
fn by_both_decides_a_step_where_both_fencers_have_the_event() {
    // Listed after the rules it settles: a step where both are out is offered to it first anyway.
    let text = cards("  on out by both if cards(left) >= 1 and cards(right) >= 1 -> both_out");
    let rules = compile(&text);
    let o = run(&rules, &[], BOTH_TWICE);
    assert_eq!((o.state.as_str(), o.decided_step), ("both_out", Some(20)));
    // Its guard fails on the first step (no cards yet): each fencer's own rule takes it, so both
    // get a card, and neither is carded out.
    let o = run(&rules, &[], &BOTH_TWICE[..2]);
    assert_eq!(
        (o.state.as_str(), o.on_guard_steps.as_slice()),
        ("over", &[10][..])
    );
    // One fencer alone: `by both` does not match, the fencer's own rule does.
    let o = run(
        &rules,
        &[],
        &[
            (10, "out", "left"),
            (10, "out", "right"),
            (20, "out", "right"),
        ],
    );
    assert_eq!(o.state, "red_card(right)");
    // A guarded `by both` may let such a step through to the fencers' own rules: still warned.
    assert!(
        warnings(&text).contains("takes `left`'s"),
        "{}",
        warnings(&text)
    );
    // An unguarded one decides every such step, so the order no longer can: no warning.
    let settled = cards("  on out by both -> both_out");
    assert_eq!(warnings(&settled), "");
    assert_eq!(
        run(&compile(&settled), &[], BOTH_TWICE).state,
        "both_out",
        "the first step already"
    );
}

#[test]
fn a_by_both_rule_is_taken_once_for_both_fencers() {
    // Its actions run once: one card each, not two.
    let text = cards("  on out by both do add cards(both) 1, on_guard");
    let rules = compile(&text);
    let o = run(&rules, &[], &[(10, "out", "left"), (10, "out", "right")]);
    assert_eq!(o.state, "over");
    let o = run(
        &rules,
        &[],
        &[
            (10, "out", "left"),
            (10, "out", "right"),
            (30, "out", "left"),
        ],
    );
    assert_eq!(o.state, "red_card(left)", "left had one card from step 10");
}

#[test]
fn by_both_in_a_per_fencer_state_means_the_same_step_for_both() {
    let text = "agents left, right\nmodel foil\n\
        event touch = when step > 100000\ntimer window\npriority touch > window\n\
        initial state idle { on touch do start window 5 -> pending(self) }\n\
        state pending(self) {\n\
          on touch by both -> double\n\
          on touch by opponent -> double\n\
          on touch by self -> hit(self)\n\
          on window -> hit(self)\n\
        }\n\
        terminal state hit(self) { winner self cause touch outcome win reward self 1, opponent -1 }\n\
        terminal state double { winner none cause double outcome draw reward both 0 }\n";
    let rules = compile(text);
    // Left alone at 1; at 3 both: the `by both` rule, although `by self` would take left's first.
    let o = run(
        &rules,
        &[],
        &[
            (1, "touch", "left"),
            (3, "touch", "left"),
            (3, "touch", "right"),
        ],
    );
    assert_eq!((o.state.as_str(), o.decided_step), ("double", Some(3)));
    // Without the opponent's touch at 3, left's own rule takes it.
    let o = run(&rules, &[], &[(1, "touch", "left"), (3, "touch", "left")]);
    assert_eq!((o.state.as_str(), o.decided_step), ("hit(left)", Some(3)));
}

#[test]
fn an_event_rule_whose_order_cannot_decide_is_not_warned_about() {
    for extra in [
        // The state entered takes the other fencer's event.
        "  on out if cards(self) >= 2 -> pending_card(self)",
        // The state stays: the same rule meets the other fencer's event.
        "  on out if cards(self) >= 2 do add cards(opponent) 1",
        // The same effect for either fencer; a fixed fencer.
        "  on out if cards(self) >= 2 -> over",
        "  on out by left if cards(left) >= 2 -> red_card(left)",
        // Exclusive: at most one fencer is recorded, at most one had its `out` first.
        "  on out if recorded(self) -> red_card(self)",
        "  on out if first(self) -> red_card(self)",
    ] {
        // The rule that warns, made to name a fixed fencer; a state for the first case.
        let mut text = cards(extra).replace(
            "on out if cards(self) >= 1 -> red_card(self)\n",
            "on out if cards(self) >= 9 -> red_card(left)\n",
        );
        if extra.contains("pending_card") {
            text += "state pending_card(self) { on out by opponent -> over\n on clock -> over }\n";
        }
        assert_eq!(warnings(&text), "", "{extra}");
    }
    // foil.rules settles its `out` in `foul(self)` (a negative control of the shipped sports).
    let w = sport("foil").warnings().to_string();
    assert!(!w.contains("takes `left`'s"), "{w}");
}
