//! What makes each shipped sport different from foil, and that every one passes `check`.

mod common;
use common::*;

use piste_rules::{Agent, Event, EventKind, Referee};

#[allow(clippy::type_complexity)]
fn contact_targets(
    rules: &piste_rules::RuleSet,
    event: &str,
) -> Vec<(Vec<String>, Vec<String>, Option<(String, String)>)> {
    let id = rules.event_by_name(event).unwrap();
    let names = |ids: &[piste_rules::PointId]| {
        ids.iter()
            .map(|p| rules.points()[usize::from(p.0)].clone())
            .collect::<Vec<_>>()
    };
    let one = |k: &EventKind| match k {
        EventKind::Contact {
            parts,
            targets,
            height_between,
        } => (
            names(parts),
            names(targets),
            height_between.map(|(a, b)| {
                (
                    rules.points()[usize::from(a.0)].clone(),
                    rules.points()[usize::from(b.0)].clone(),
                )
            }),
        ),
        other => panic!("not a contact: {other:?}"),
    };
    match &rules.events()[usize::from(id.0)].kind {
        EventKind::AnyOf(alts) => alts
            .iter()
            .map(|a| one(&rules.events()[usize::from(a.0)].kind))
            .collect(),
        k => vec![one(k)],
    }
}

#[test]
fn every_sport_passes_check() {
    for name in [
        "foil",
        "epee",
        "sabre",
        "foil_bout",
        "foil_right_of_way",
        "foil_cards",
        "foil_authors",
    ] {
        let report = piste_rules::check(&sport_path(name), Some(common::vocabulary()))
            .unwrap_or_else(|d| panic!("{name}: {d}"));
        assert!(
            report.warnings.warnings.is_empty(),
            "{name} has warnings: {}",
            report.warnings
        );
        let summary = report.summary();
        assert!(
            summary.contains("events")
                && summary.contains("parameters")
                && summary.contains("reward terms")
        );
    }
}

#[test]
fn models_agents_and_the_foil_contact() {
    for (name, model) in [
        ("foil", "foil"),
        ("epee", "epee"),
        ("sabre", "sabre"),
        ("foil_bout", "foil"),
    ] {
        let r = sport(name);
        assert_eq!(r.model(), model);
        assert_eq!(r.agent_names(), ["left", "right"]);
        assert_eq!(r.agent_by_name("right"), Some(Agent::Right));
    }
    let foil = contact_targets(&sport("foil"), "touch");
    assert_eq!(foil.len(), 1);
    assert_eq!(foil[0].0, ["sword_tip"]);
    assert_eq!(foil[0].1, ["shoulder_pan", "shoulder_lift"]);
    assert_eq!(foil[0].2, Some(("target0".into(), "target1".into())));
}

#[test]
fn epee_whole_body_point_only_and_a_one_step_double_window() {
    let rules = sport("epee");
    let c = contact_targets(&rules, "touch");
    assert_eq!(c[0].0, ["sword_tip"], "only the point scores in épée");
    for geom in ["y_slide", "hat", "forearm", "wrist_flex", "shoulder_pan"] {
        assert!(c[0].1.iter().any(|t| t == geom), "{geom} is épée target");
    }
    assert!(
        !c[0].1.iter().any(|t| t.starts_with("sword")),
        "the weapon is not target"
    );
    assert_eq!(c[0].2, None, "no height restriction");
    let o = run(
        &rules,
        &[],
        &[(10, "touch", "left"), (11, "touch", "right")],
    );
    assert_eq!(
        (o.state.as_str(), o.score, o.rewards),
        ("double", [1, 1], [0.0, 0.0]),
        "both touches count"
    );
    let o = run(
        &rules,
        &[],
        &[(10, "touch", "left"), (12, "touch", "right")],
    );
    assert_eq!(
        (o.state.as_str(), o.score, o.winner),
        ("hit(left)", [1, 0], Some("left"))
    );
    // Foul, timeout and the episode's end are foil's.
    let o = run(&rules, &[], &[]);
    assert_eq!((o.state.as_str(), o.end_step), ("timeout", Some(630)));
}

#[test]
fn sabre_above_the_waist_cuts_count_and_a_three_step_window() {
    let rules = sport("sabre");
    let c = contact_targets(&rules, "touch");
    assert_eq!(c.len(), 2);
    for alt in &c {
        assert!(
            alt.0.contains(&"sword_blade".to_string()),
            "cuts with the blade count in sabre"
        );
        assert!(
            !alt.1.iter().any(|t| t == "y_slide" || t == "x_slide"),
            "below the waist is off target"
        );
    }
    assert_eq!(c[0].2, Some(("target0".into(), "hat".into())));
    assert!(c[1].1.contains(&"forearm".to_string()) && c[1].1.contains(&"hat".to_string()));
    // The engine reports an alternative; the referee counts it as `touch`.
    let alt2 = rules.event_by_name("touch.2").unwrap();
    let mut r = Referee::new(&rules, &rules.default_params());
    let v = r.step(
        &[Event {
            event: alt2,
            agent: Agent::Right,
            substep: Event::END_OF_STEP,
        }],
        None,
    );
    assert_eq!(rules.state_name(v.state), "hit(right)");
    let o = run(
        &rules,
        &[],
        &[(10, "touch", "left"), (13, "touch", "right")],
    );
    assert_eq!(o.state, "double");
    let o = run(
        &rules,
        &[],
        &[(10, "touch", "left"), (14, "touch", "right")],
    );
    assert_eq!(o.state, "hit(left)");
}

#[test]
fn bout_scores_after_the_window_and_resumes_on_guard() {
    let rules = sport("foil_bout");
    let o = run(&rules, &[("time_limit", 200.0)], &[(10, "touch", "left")]);
    assert_eq!(
        o.on_guard_steps,
        vec![40],
        "back on guard when the counter window closes"
    );
    assert_eq!(
        (o.state.as_str(), o.winner, o.cause.as_deref()),
        ("won_on_time(left)", Some("left"), Some("time_limit"))
    );
    assert_eq!(
        (o.score, o.decided_step, o.end_step),
        ([1, 0], Some(200), Some(200))
    );
    assert_eq!(o.rewards, [10.0, -10.0]);
}

#[test]
fn bout_ends_at_five_touches() {
    let rules = sport("foil_bout");
    let evs: Vec<(u32, &str, &str)> = [10, 100, 200, 300, 400]
        .iter()
        .map(|s| (*s, "touch", "right"))
        .collect();
    let o = run(&rules, &[], &evs);
    assert_eq!(
        (o.state.as_str(), o.cause.as_deref()),
        ("won(right)", Some("touches"))
    );
    assert_eq!(
        (o.score, o.decided_step, o.end_step),
        ([0, 5], Some(430), Some(430))
    );
    assert_eq!(o.on_guard_steps, vec![40, 130, 230, 330, 430]);
    assert_eq!(o.rewards, [-10.0, 10.0]);
    assert_eq!(o.paid_at, vec![430]);
}

#[test]
fn bout_doubles_score_for_both_and_a_double_at_four_all_is_level() {
    let rules = sport("foil_bout");
    let o = run(
        &rules,
        &[("time_limit", 100.0)],
        &[(10, "touch", "left"), (25, "touch", "right")],
    );
    assert_eq!(o.on_guard_steps, vec![25]);
    assert_eq!((o.score, o.state.as_str()), ([1, 1], "level_on_time"));
    let mut evs = Vec::new();
    for k in 0..4 {
        evs.push((10 + 100 * k, "touch", "left"));
        evs.push((20 + 100 * k, "touch", "right"));
    }
    evs.push((500, "touch", "left"));
    evs.push((500, "touch", "right"));
    let o = run(&rules, &[], &evs);
    assert_eq!(
        (o.score, o.state.as_str(), o.winner),
        ([5, 5], "level", None)
    );
}

#[test]
fn bout_out_gives_a_penalty_touch_and_the_time_limit_waits_for_a_pending_touch() {
    let rules = sport("foil_bout");
    let o = run(&rules, &[("time_limit", 100.0)], &[(10, "out", "left")]);
    assert_eq!(
        (o.score, o.on_guard_steps.clone(), o.state.as_str()),
        ([0, 1], vec![10], "won_on_time(right)")
    );
    let o = run(&rules, &[("time_limit", 100.0)], &[(90, "touch", "left")]);
    assert_eq!(
        (o.state.as_str(), o.decided_step, o.score),
        ("won_on_time(left)", Some(120), [1, 0])
    );
    let o = run(&rules, &[], &[]);
    assert_eq!(
        (o.state.as_str(), o.decided_step, o.rewards),
        ("level_on_time", Some(3600), [0.0, 0.0])
    );
    let o = run(&rules, &[("touches_to_win", 1.0)], &[(10, "touch", "left")]);
    assert_eq!((o.state.as_str(), o.decided_step), ("won(left)", Some(40)));
}

#[test]
fn the_worked_example_of_docs_rules_md_compiles_and_behaves_as_described() {
    let doc =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/rules.md")).unwrap();
    let start = doc.find("## A worked example").unwrap();
    let block = &doc[start..];
    let code_start = block.find("```\n").unwrap() + 4;
    let code_end = code_start + block[code_start..].find("```").unwrap();
    let rules = piste_rules::RuleSet::from_str(&block[code_start..code_end], "docs/rules.md")
        .unwrap_or_else(|d| panic!("the worked example does not compile:\n{d}"));
    let o = run(
        &rules,
        &[],
        &[(10, "touch", "left"), (40, "touch", "right")],
    );
    assert_eq!((o.state.as_str(), o.end_step), ("double", Some(40)));
    let o = run(&rules, &[], &[(10, "touch", "left")]);
    assert_eq!((o.state.as_str(), o.rewards), ("hit(left)", [10.0, -10.0]));
}
