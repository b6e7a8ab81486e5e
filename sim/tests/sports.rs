//! Every shipped sport plays in the engine: foil's touch, an épée touch on the arm, a sabre cut with the
//! blade's side, and a bout that reaches 5 touches through the engine's on-guard resets.

mod common;

use std::sync::Arc;

use common::spec;
use mujoco_rs::prelude::*;
use piste_rules::Agent;
use piste_sim::{Arena, FENCING_ACTION_SIZE, Match, SportModel, built_in_policy};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

const ARM: [&str; 6] = [
    "upper_arm_roll",
    "upper_arm",
    "elbow_flex",
    "forearm_roll",
    "forearm",
    "wrist_flex",
];

fn geom_name(m: &MjModel, g: i32) -> String {
    m.id_to_name(MjtObjBase::mjOBJ_GEOM, g as usize)
        .unwrap_or("?")
        .to_string()
}

/// Searches (seeded) for a pose of the left fencer, the right one on guard, in which left's `part`
/// touches one of right's `targets` and touches nothing else (for the tip: not the torso, foil's target).
fn find_pose(model: &Arc<SportModel>, part: &str, targets: &[&str]) -> [f64; FENCING_ACTION_SIZE] {
    let mut arena = Arena::new(model.clone());
    let mut rng = Pcg64Mcg::seed_from_u64(17);
    let m = model.mj.clone();
    let weapon = [format!("left/{part}")];
    for _ in 0..200_000 {
        let mut q = [0.0; FENCING_ACTION_SIZE];
        for (i, joint) in piste_sim::JOINTS.iter().enumerate() {
            let j = m
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &format!("left/{joint}"))
                .unwrap();
            // SAFETY: j is a joint id of this model.
            let (lo, hi) = unsafe {
                (
                    *m.ffi().jnt_range.add(2 * j),
                    *m.ffi().jnt_range.add(2 * j + 1),
                )
            };
            q[i] = rng.random_range(lo..=hi);
        }
        q[1] = rng.random_range(0.0..=1.0);
        arena.set_joint_state(0, &q, &[0.0; FENCING_ACTION_SIZE]);
        let contacts: Vec<(String, String)> = arena
            .data()
            .contact()
            .iter()
            .map(|c| (geom_name(&m, c.geom1), geom_name(&m, c.geom2)))
            .map(|(a, b)| {
                if b.starts_with("left/") && !a.starts_with("left/") {
                    (b, a)
                } else {
                    (a, b)
                }
            })
            .filter(|(a, _)| weapon.contains(a))
            .collect();
        let wanted = |(a, b): &(String, String)| {
            a == &format!("left/{part}") && targets.iter().any(|t| b == &format!("right/{t}"))
        };
        if !contacts.is_empty() && contacts.iter().all(wanted) {
            return q;
        }
    }
    panic!("no pose found with left/{part} on {targets:?}");
}

/// Poses left, then steps once with zero controls; the verdict of that step.
fn touch_with_pose(sport: &str, q: &[f64; FENCING_ACTION_SIZE]) -> (Option<Agent>, Option<String>) {
    let mut m = Match::new(spec(sport));
    m.set_joint_state(Agent::Left, q, &[0.0; FENCING_ACTION_SIZE]);
    let v = m
        .step(&[0.0; FENCING_ACTION_SIZE], &[0.0; FENCING_ACTION_SIZE])
        .unwrap()
        .verdict;
    (
        v.winner,
        v.cause.map(|c| m.spec().rules().cause_name(c).to_string()),
    )
}

#[test]
fn foil_lunge_scores_against_a_stationary_opponent() {
    let mut m = Match::new(spec("foil"));
    let mut rng = piste_sim::episode_rng(0, 0, 0, piste_sim::RngStream::LeftPolicy);
    let lunge = built_in_policy("lunge").unwrap();
    let mut a = [0.0; FENCING_ACTION_SIZE];
    loop {
        let obs = m.observation(Agent::Left).to_vec();
        lunge.act(&obs, &mut rng, &mut a);
        let o = *m.step(&a, &[0.0; FENCING_ACTION_SIZE]).unwrap();
        if o.terminated() {
            assert_eq!(o.verdict.winner, Some(Agent::Left));
            assert_eq!(
                m.spec().rules().cause_name(o.verdict.cause.unwrap()),
                "touch"
            );
            assert_eq!(
                o.verdict.end_step,
                Some(o.verdict.decided_step.unwrap() + 30)
            );
            assert_eq!(o.verdict.match_reward, [10.0, -10.0]);
            break;
        }
    }
}

#[test]
fn epee_counts_a_touch_on_the_arm_that_foil_does_not() {
    let model = SportModel::load("epee").unwrap();
    let q = find_pose(&model, "sword_tip", &ARM);
    assert_eq!(
        touch_with_pose("epee", &q),
        (Some(Agent::Left), Some("touch".into()))
    );
    assert_eq!(
        touch_with_pose("foil", &q).0,
        None,
        "foil's target is the torso only"
    );
}

#[test]
fn sabre_counts_a_cut_with_the_blade_side() {
    let model = SportModel::load("sabre").unwrap();
    let mut targets = ARM.to_vec();
    targets.push("hat");
    let q = find_pose(&model, "sword_blade", &targets);
    assert_eq!(
        touch_with_pose("sabre", &q),
        (Some(Agent::Left), Some("touch".into()))
    );
    assert_eq!(
        touch_with_pose("foil", &q).0,
        None,
        "in foil the blade's side scores nothing"
    );
    assert_eq!(
        touch_with_pose("epee", &q).0,
        None,
        "in épée only the point scores"
    );
}

#[test]
fn a_bout_reaches_five_touches_with_on_guard_resets_in_between() {
    let mut m = Match::new(spec("foil_bout"));
    let mut rng = piste_sim::episode_rng(0, 0, 0, piste_sim::RngStream::LeftPolicy);
    let lunge = built_in_policy("lunge").unwrap();
    let mut a = [0.0; FENCING_ACTION_SIZE];
    let mut resets = 0;
    let mut last_score = [0, 0];
    for _ in 0..5000 {
        let obs = m.observation(Agent::Left).to_vec();
        lunge.act(&obs, &mut rng, &mut a);
        let o = *m.step(&a, &[0.0; FENCING_ACTION_SIZE]).unwrap();
        if o.verdict.on_guard && !o.terminated() {
            resets += 1;
            // The engine put both fencers back on guard: every joint at 0 again.
            for agent in Agent::BOTH {
                assert!(
                    m.arena()
                        .joint_positions(agent.index())
                        .iter()
                        .all(|x| *x == 0.0)
                );
            }
        }
        assert!(o.verdict.score[0] >= last_score[0]);
        last_score = o.verdict.score;
        if o.terminated() {
            assert_eq!(o.verdict.winner, Some(Agent::Left));
            assert_eq!(o.verdict.score, [5, 0]);
            assert_eq!(resets, 4, "on guard after each of the first four touches");
            assert_eq!(o.verdict.match_reward, [10.0, -10.0]);
            return;
        }
    }
    panic!("the bout did not end; score {last_score:?}");
}

#[test]
fn every_contact_the_shipped_sports_count_can_happen_in_their_models() {
    for sport in ["foil", "epee", "sabre", "foil_bout"] {
        let spec = spec(sport);
        assert!(
            spec.binding().warnings().is_empty(),
            "{sport}: {:?}",
            spec.binding().warnings()
        );
    }
}

#[test]
fn a_contact_the_model_cannot_produce_is_reported() {
    // Foil's model has no pair between the tip and the arm: épée's target list on foil's model.
    let text = std::fs::read_to_string(common::sport_file("epee"))
        .unwrap()
        .replace("model epee", "model foil");
    let dir = std::env::temp_dir().join(format!("piste-pairs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(common::sport_file("foil"), dir.join("foil.rules")).unwrap();
    std::fs::write(dir.join("epee_on_foil.rules"), text).unwrap();
    let rules = Arc::new(
        piste_rules::RuleSet::from_file(dir.join("epee_on_foil.rules"))
            .unwrap_or_else(|d| panic!("{d}")),
    );
    let params = rules.default_params();
    let spec = piste_sim::MatchSpec::new(rules, params, 0.0).unwrap();
    let w = spec.binding().warnings();
    assert!(
        w.iter().any(|w| w.contains("`sword_tip` and `forearm`")),
        "{w:?}"
    );
}
