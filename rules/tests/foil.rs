//! Foil's decisions, exactly as issue 3 lists them, at their boundaries.

mod common;
use common::*;

use piste_rules::{Agent, Event, Referee};

#[test]
fn a_touch_wins_and_the_episode_ends_extra_steps_later() {
    let o = run(&sport("foil"), &[], &[(10, "touch", "left")]);
    assert_eq!(o.state, "hit(left)");
    assert_eq!(o.winner, Some("left"));
    assert_eq!(o.cause.as_deref(), Some("touch"));
    assert_eq!((o.decided_step, o.end_step), (Some(10), Some(40)));
    assert_eq!(o.rewards, [10.0, -10.0]);
    assert_eq!(
        o.paid_at,
        vec![40],
        "the match reward is paid once, on the last step"
    );
}

#[test]
fn right_touch_wins_for_right() {
    let o = run(&sport("foil"), &[], &[(7, "touch", "right")]);
    assert_eq!((o.state.as_str(), o.winner), ("hit(right)", Some("right")));
    assert_eq!(o.rewards, [-10.0, 10.0]);
}

#[test]
fn counter_touch_on_the_windows_last_step_is_a_draw() {
    let o = run(
        &sport("foil"),
        &[],
        &[(10, "touch", "left"), (40, "touch", "right")],
    );
    assert_eq!(
        (o.state.as_str(), o.winner, o.cause.as_deref()),
        ("double", None, Some("double"))
    );
    assert_eq!((o.decided_step, o.end_step), (Some(10), Some(40)));
    assert_eq!(o.rewards, [0.0, 0.0]);
}

#[test]
fn counter_touch_one_step_after_the_window_is_ignored() {
    // With the defaults the window's end is also the episode's last step: step 41 never happens.
    let o = run(
        &sport("foil"),
        &[],
        &[(10, "touch", "left"), (41, "touch", "right")],
    );
    assert_eq!((o.state.as_str(), o.winner), ("hit(left)", Some("left")));
    assert_eq!(o.end_step, Some(40));
    // A shorter window inside the episode: the last counter step draws, one step later wins.
    let rules = sport("foil");
    let o = run(
        &rules,
        &[("counter_window", 5.0)],
        &[(10, "touch", "right"), (15, "touch", "left")],
    );
    assert_eq!(o.state, "double");
    let o = run(
        &rules,
        &[("counter_window", 5.0)],
        &[(10, "touch", "right"), (16, "touch", "left")],
    );
    assert_eq!(
        (o.state.as_str(), o.winner, o.rewards),
        ("hit(right)", Some("right"), [-10.0, 10.0])
    );
}

#[test]
fn a_window_longer_than_the_episode_stops_at_the_last_step() {
    let rules = sport("foil");
    let o = run(
        &rules,
        &[("counter_window", 50.0)],
        &[(10, "touch", "left"), (40, "touch", "right")],
    );
    assert_eq!(o.state, "double");
    let o = run(
        &rules,
        &[("counter_window", 50.0)],
        &[(10, "touch", "left"), (45, "touch", "right")],
    );
    assert_eq!(
        o.state, "hit(left)",
        "a counter after the episode's last step does not count"
    );
}

#[test]
fn both_touching_on_one_step_is_a_draw_in_either_order() {
    let rules = sport("foil");
    for events in [
        [(10, "touch", "left"), (10, "touch", "right")],
        [(10, "touch", "right"), (10, "touch", "left")],
    ] {
        let o = run(&rules, &[], &events);
        assert_eq!(
            (o.state.as_str(), o.winner, o.rewards),
            ("double", None, [0.0, 0.0])
        );
        assert_eq!((o.decided_step, o.end_step), (Some(10), Some(40)));
    }
}

#[test]
fn the_toucher_touching_again_changes_nothing() {
    let o = run(
        &sport("foil"),
        &[],
        &[
            (10, "touch", "left"),
            (12, "touch", "left"),
            (20, "out", "left"),
        ],
    );
    assert_eq!(o.state, "hit(left)");
}

#[test]
fn a_touch_at_590_is_still_pending_at_600_and_resolves_as_a_touch() {
    let rules = sport("foil");
    let o = run(&rules, &[], &[(590, "touch", "left")]);
    assert_eq!(
        (o.state.as_str(), o.winner, o.cause.as_deref()),
        ("hit(left)", Some("left"), Some("touch"))
    );
    assert_eq!((o.decided_step, o.end_step), (Some(590), Some(620)));
    assert_eq!(o.rewards, [10.0, -10.0]);
    // The counter-touch after the time limit still counts.
    let o = run(
        &rules,
        &[],
        &[(590, "touch", "left"), (615, "touch", "right")],
    );
    assert_eq!((o.state.as_str(), o.end_step), ("double", Some(620)));
}

#[test]
fn a_touch_on_the_time_limits_step_counts() {
    let o = run(&sport("foil"), &[], &[(600, "touch", "right")]);
    assert_eq!(
        (o.state.as_str(), o.decided_step, o.end_step),
        ("hit(right)", Some(600), Some(630))
    );
}

#[test]
fn timeout_is_decided_at_the_time_limit() {
    let o = run(&sport("foil"), &[], &[]);
    assert_eq!(
        (o.state.as_str(), o.winner, o.cause.as_deref()),
        ("timeout", None, Some("timeout"))
    );
    assert_eq!((o.decided_step, o.end_step), (Some(600), Some(630)));
    assert_eq!(o.rewards, [-5.0, -5.0]);
    assert_eq!(o.paid_at, vec![630]);
    // Nothing after the timeout changes it.
    let o = run(
        &sport("foil"),
        &[],
        &[(601, "touch", "left"), (610, "out", "right")],
    );
    assert_eq!(o.state, "timeout");
}

#[test]
fn out_is_a_foul_by_that_fencer() {
    let o = run(&sport("foil"), &[], &[(20, "out", "left")]);
    assert_eq!(
        (o.state.as_str(), o.winner, o.cause.as_deref()),
        ("foul(left)", None, Some("foul"))
    );
    assert_eq!(o.rewards, [-5.0, 5.0]);
    assert_eq!((o.decided_step, o.end_step), (Some(20), Some(50)));
    let o = run(&sport("foil"), &[], &[(20, "out", "right")]);
    assert_eq!((o.state.as_str(), o.rewards), ("foul(right)", [5.0, -5.0]));
}

#[test]
fn both_out_on_one_step_is_a_foul_by_both() {
    for events in [
        [(20, "out", "left"), (20, "out", "right")],
        [(20, "out", "right"), (20, "out", "left")],
    ] {
        let o = run(&sport("foil"), &[], &events);
        assert_eq!(
            (o.state.as_str(), o.winner, o.cause.as_deref()),
            ("double_foul", None, Some("double_foul"))
        );
        assert_eq!(o.rewards, [-5.0, -5.0]);
        assert_eq!(o.end_step, Some(50));
    }
    // One step apart: the first fencer's foul only.
    let o = run(
        &sport("foil"),
        &[],
        &[(20, "out", "left"), (21, "out", "right")],
    );
    assert_eq!(o.state, "foul(left)");
}

#[test]
fn touches_are_resolved_before_out_and_both_before_the_time_limit() {
    let rules = sport("foil");
    let o = run(&rules, &[], &[(20, "out", "left"), (20, "touch", "right")]);
    assert_eq!(o.state, "hit(right)");
    let o = run(&rules, &[], &[(20, "out", "right"), (20, "touch", "right")]);
    assert_eq!(o.state, "hit(right)");
    let o = run(&rules, &[], &[(600, "out", "left")]);
    assert_eq!(
        (o.state.as_str(), o.decided_step),
        ("foul(left)", Some(600))
    );
    let o = run(&rules, &[], &[(600, "out", "left"), (600, "touch", "left")]);
    assert_eq!(o.state, "hit(left)");
    // A foul, then a touch: the foul stands.
    let o = run(&rules, &[], &[(20, "out", "left"), (25, "touch", "left")]);
    assert_eq!(o.state, "foul(left)");
}

#[test]
fn parameter_overrides_change_the_decisions() {
    let rules = sport("foil");
    let o = run(
        &rules,
        &[("time_limit", 100.0), ("timeout_reward", -1.0)],
        &[],
    );
    assert_eq!(
        (o.decided_step, o.end_step, o.rewards),
        (Some(100), Some(130), [-1.0, -1.0])
    );
    let o = run(&rules, &[("extra_steps", 0.0)], &[(10, "touch", "left")]);
    assert_eq!((o.decided_step, o.end_step), (Some(10), Some(10)));
    let o = run(
        &rules,
        &[("counter_window", 0.0)],
        &[(10, "touch", "left"), (11, "touch", "right")],
    );
    assert_eq!(o.state, "hit(left)");
    let o = run(
        &rules,
        &[("win_reward", 3.0), ("lose_reward", -2.0)],
        &[(10, "touch", "right")],
    );
    assert_eq!(o.rewards, [-2.0, 3.0]);
    assert!(
        rules
            .resolve_params(&[("time_limt".into(), 5.0)])
            .unwrap_err()
            .to_string()
            .contains("did you mean `time_limit`")
    );
    assert!(rules.resolve_params(&[("time_limit".into(), 5.5)]).is_err());
    assert!(
        rules
            .resolve_params(&[("time_limit".into(), -1.0)])
            .is_err()
    );
    assert!(
        rules
            .resolve_params(&[("w_energy".into(), f64::NAN)])
            .is_err()
    );
}

#[test]
fn stepping_after_the_end_changes_nothing_and_reset_starts_over() {
    let rules = sport("foil");
    let mut r = Referee::new(&rules, &rules.default_params());
    let touch = Event {
        event: rules.event_by_name("touch").unwrap(),
        agent: Agent::Left,
        substep: Event::END_OF_STEP,
    };
    let mut v = r.step(&[touch], None);
    assert!(v.decided && !v.done);
    while !v.done {
        v = r.step(&[], None);
    }
    assert_eq!(v.step, 31);
    let mut h1 = std::collections::hash_map::DefaultHasher::new();
    r.hash_state(&mut h1);
    let after = r.step(
        &[Event {
            agent: Agent::Right,
            ..touch
        }],
        None,
    );
    assert_eq!(after, v);
    let mut h2 = std::collections::hash_map::DefaultHasher::new();
    r.hash_state(&mut h2);
    use std::hash::Hasher;
    assert_eq!(h1.finish(), h2.finish());
    r.reset();
    let v0 = r.verdict();
    assert_eq!((v0.step, v0.decided, v0.done), (0, false, false));
    assert_eq!(rules.state_name(v0.state), "idle");
    assert_eq!(r.step(&[], None).step, 1);
}

/// An independent reading of the foil rules, to compare against on random scripts.
fn oracle(
    events: &[(u32, &str, &str)],
    cw: u32,
    tl: u32,
    extra: u32,
) -> (String, Option<u32>, Option<u32>) {
    let at = |s: u32, e: &str, a: &str| events.contains(&(s, e, a));
    let mut state: Option<String> = None;
    let mut decided = None;
    let mut end = None;
    let mut s = 0;
    loop {
        s += 1;
        match &state {
            None => {
                let (tl_, tr) = (at(s, "touch", "left"), at(s, "touch", "right"));
                let (ol, or) = (at(s, "out", "left"), at(s, "out", "right"));
                state = if tl_ && tr {
                    Some("double".into())
                } else if tl_ {
                    Some("hit(left)".into())
                } else if tr {
                    Some("hit(right)".into())
                } else if ol && or {
                    Some("double_foul".into())
                } else if ol {
                    Some("foul(left)".into())
                } else if or {
                    Some("foul(right)".into())
                } else if s == tl {
                    Some("timeout".into())
                } else {
                    None
                };
                if state.is_some() {
                    decided = Some(s);
                    end = Some(s + extra);
                }
            }
            Some(st) => {
                let d = decided.unwrap();
                let counter = match st.as_str() {
                    "hit(left)" => at(s, "touch", "right"),
                    "hit(right)" => at(s, "touch", "left"),
                    _ => false,
                };
                if counter && s - d <= cw {
                    state = Some("double".into());
                }
            }
        }
        if end.is_some_and(|e| s >= e) {
            return (state.unwrap(), decided, end);
        }
    }
}

#[test]
fn random_scripts_agree_with_an_independent_reading_of_the_rules() {
    let rules = sport("foil");
    let mut seed: u64 = 0x9e3779b97f4a7c15;
    let mut next = move |n: u64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed % n
    };
    for _ in 0..400 {
        let cw = next(40) as u32;
        let tl = 1 + next(120) as u32;
        let extra = next(40) as u32;
        let n = next(6);
        let mut evs: Vec<(u32, &str, &str)> = (0..n)
            .map(|_| {
                let e = if next(3) == 0 { "out" } else { "touch" };
                let a = if next(2) == 0 { "left" } else { "right" };
                (1 + next(tl as u64 + 40) as u32, e, a)
            })
            .collect();
        evs.sort_by_key(|e| e.0);
        let sets = [
            ("counter_window", f64::from(cw)),
            ("time_limit", f64::from(tl)),
            ("extra_steps", f64::from(extra)),
        ];
        let o = run(&rules, &sets, &evs);
        let (state, decided, end) = oracle(&evs, cw, tl, extra);
        assert_eq!(
            (o.state.clone(), o.decided_step, o.end_step),
            (state, decided, end),
            "{sets:?} {evs:?}"
        );
    }
}
