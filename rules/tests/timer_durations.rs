//! `start TIMER EXPR`: a duration computed once, when the timer starts, rounded to whole steps and
//! checked; a constant one out of range is refused when the file is checked.

mod common;
use common::*;

use piste_rules::{Agent, Event, NonFiniteKind, Referee, RuleSet};

/// A bout whose only way out is timer `t` expiring (or the clock at step 5000), with `start`'s
/// duration as given, run by an event `go` of either fencer.
fn file(start: &str) -> String {
    format!(
        "agents left, right\nmodel foil\nparam k = 2\nparam time_limit = 10\n\
         event go = when step > 100000\ntimer t\ntimer clock\npriority go > t > clock\n\
         at start do start clock 5000\n\
         initial state idle {{\n  on go do {start}\n  on t -> done\n  on clock -> done\n}}\n\
         terminal state done {{ winner none cause c outcome draw reward both 0 }}\n"
    )
}

fn compile(text: &str) -> RuleSet {
    RuleSet::from_str(text, "t.rules").unwrap_or_else(|d| panic!("{d}\n{text}"))
}

/// The step at which `t` expired, with `go` for `who` at step `at`.
fn expiry(start: &str, sets: &[(&str, f64)], at: u32, who: &str) -> Option<u32> {
    run(&compile(&file(start)), sets, &[(at, "go", who)]).decided_step
}

#[test]
fn a_duration_is_evaluated_once_when_the_timer_starts() {
    // Started at step 5 for 2 * 5 steps: it expires at 15, not at a later step's 2 * step.
    assert_eq!(expiry("start t step * 2", &[], 5, "left"), Some(15));
    assert_eq!(expiry("start t step * 2", &[], 7, "left"), Some(21));
    // Parameters and the match state: the fencer's score, a conditional.
    assert_eq!(expiry("start t time_limit * k", &[], 3, "left"), Some(23));
    assert_eq!(
        expiry("start t time_limit * k", &[("k", 4.0)], 3, "left"),
        Some(43)
    );
    assert_eq!(
        expiry("score self 3, start t 10 * score(self)", &[], 1, "right"),
        Some(31)
    );
    assert_eq!(
        expiry("start t if k > 1 then 4 else 40", &[], 1, "left"),
        Some(5)
    );
    // 0 expires on the next step, as for a number written out.
    assert_eq!(expiry("start t k - k", &[], 4, "left"), Some(5));
}

#[test]
fn a_computed_duration_is_rounded_to_whole_steps() {
    // time_limit / 4 = 2.5 rounds to 3; / 8 = 1.25 to 1; `// 1` rounds down.
    assert_eq!(expiry("start t time_limit / 4", &[], 10, "left"), Some(13));
    assert_eq!(expiry("start t time_limit / 8", &[], 10, "left"), Some(11));
    assert_eq!(
        expiry("start t time_limit / 4 // 1", &[], 10, "left"),
        Some(12)
    );
}

#[test]
fn a_drawn_duration_is_drawn_once_and_stays_inside_its_range() {
    let rules = compile(&file("start t 300 + random() * 200 // 1"));
    let go = Event {
        event: rules.event_by_name("go").unwrap(),
        agent: Agent::Left,
        substep: Event::END_OF_STEP,
    };
    let mut seen = Vec::new();
    for seed in 0..40 {
        let mut r = Referee::new(&rules, &rules.default_params());
        r.seed_draws(piste_rules::draw_key(seed, 0, 0));
        r.reset();
        r.step(&[go], None);
        assert_eq!(r.draw_count(), 1);
        let mut v = r.verdict();
        while !v.decided {
            v = r.step(&[], None);
        }
        // One draw in all: the timer runs without drawing again.
        assert_eq!(r.draw_count(), 1);
        let steps = v.decided_step.unwrap() - 1;
        assert!((300..500).contains(&steps), "seed {seed}: {steps}");
        seen.push(steps);
    }
    seen.sort_unstable();
    seen.dedup();
    assert!(seen.len() > 30, "the draws vary: {seen:?}");
}

#[test]
fn a_duration_out_of_range_on_a_step_is_a_fault_naming_the_timer_and_the_step() {
    for (start, value, agent) in [
        ("start t score(self) - 2", -2.0, Some(Agent::Right)),
        ("start t time_limit - 20", -10.0, Some(Agent::Right)),
        ("start t 1e10 * k", 2e10, Some(Agent::Right)),
    ] {
        let rules = compile(&file(start));
        let mut r = Referee::new(&rules, &rules.default_params());
        let go = Event {
            event: rules.event_by_name("go").unwrap(),
            agent: Agent::Right,
            substep: Event::END_OF_STEP,
        };
        r.step(&[], None);
        assert!(r.non_finite().is_none());
        r.step(&[], None);
        r.step(&[go], None);
        let nf = r
            .non_finite()
            .unwrap_or_else(|| panic!("{start}: not reported"));
        assert_eq!(
            (nf.kind, nf.what.as_str(), nf.step, nf.agent, nf.value),
            (
                NonFiniteKind::Duration,
                "the duration of timer `t`",
                3,
                agent,
                value
            ),
            "{start}"
        );
    }
    let rules = compile(&file("start t time_limit / (k - 2)"));
    let mut r = Referee::new(&rules, &rules.default_params());
    let go = Event {
        event: rules.event_by_name("go").unwrap(),
        agent: Agent::Left,
        substep: Event::END_OF_STEP,
    };
    r.step(&[go], None);
    let nf = r.non_finite().expect("inf");
    assert_eq!(
        nf.to_string(),
        "the duration of timer `t` is inf steps for left at step 1; a timer's duration must be a \
         finite number of steps from 0 to 1000000000"
    );
    // The same file with a divisor that is not 0 reports nothing (a negative control).
    let params = rules.resolve_params(&[("k".into(), 7.0)]).unwrap();
    let mut r = Referee::new(&rules, &params);
    r.step(&[go], None);
    assert!(r.non_finite().is_none(), "{:?}", r.non_finite());
}

#[test]
fn at_start_a_duration_belongs_to_no_fencer() {
    let text = "agents left, right\nmodel foil\nparam time_limit = 10\ntimer clock\npriority clock\n\
        at start do start clock time_limit - 11\n\
        initial state idle { on clock -> done }\n\
        terminal state done { winner none cause c outcome draw reward both 0 }\n";
    let rules = compile(text);
    let r = Referee::new(&rules, &rules.default_params());
    let nf = r.non_finite().expect("reported at the reset");
    assert_eq!((nf.step, nf.agent, nf.value), (0, None, -1.0));
    assert!(
        nf.to_string()
            .starts_with("the duration of timer `clock` is -1 steps at step 0;"),
        "{nf}"
    );
}

#[test]
fn a_number_or_a_parameter_stays_the_step_count_it_always_was() {
    // The compiled forms of the shipped sports do not change: their referees run the same steps.
    assert_eq!(expiry("start t 7", &[], 2, "left"), Some(9));
    assert_eq!(expiry("start t k", &[], 2, "left"), Some(4));
    let d = RuleSet::from_str(&file("start t time_limt"), "t.rules")
        .unwrap_err()
        .to_string();
    assert!(d.contains("unknown parameter `time_limt`"), "{d}");
}
