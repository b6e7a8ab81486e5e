//! What the engine does with a rule file that misbehaves at run time. The hard episode cap: a rule
//! file whose terminal state is reachable on paper but never entered (here a `when` that is never
//! true) still ends every episode, truncated, with cause `step_cap`, in a single match and in a
//! batch. A shaped term that comes out infinite is an error naming the term and the step.

mod common;

use std::sync::Arc;

use common::spec;
use piste_rules::RuleSet;
use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, Fault, Match, MatchSpec, Outputs, Player,
    STEP_CAP_FACTOR,
};

fn never_ends() -> MatchSpec {
    let text = "agents left, right\nmodel foil\n\
        event touch = contact self.sword_tip -> opponent.target0\npriority touch\n\
        initial state idle { when step < 0 -> end }\n\
        terminal state end { winner none cause c reward both 0 }\n";
    let rules = Arc::new(RuleSet::from_str(text, "never.rules").unwrap_or_else(|d| panic!("{d}")));
    let params = rules.default_params();
    MatchSpec::new(rules, params, 0.0).unwrap()
}

#[test]
fn the_default_cap_is_a_hundred_time_limits() {
    assert_eq!(spec("foil").step_cap(), 600 * STEP_CAP_FACTOR);
    assert_eq!(
        never_ends().step_cap(),
        600 * STEP_CAP_FACTOR,
        "600 steps where the rules name no time_limit"
    );
    assert_eq!(never_ends().time_limit(), piste_sim::DEFAULT_TIME_LIMIT);
}

/// A spec is only made through its checks: the builder refuses a `random_init` that `new` refuses,
/// and its defaults are the documented ones (foil's `time_limit` is 600 steps, the 15-touch bout's 3600).
#[test]
fn the_builder_checks_random_init_and_has_the_documented_defaults() {
    let foil = spec("foil");
    let b = MatchSpec::builder(foil.rules().clone(), foil.params().clone());
    for bad in [-1.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(
                b.clone().random_init(bad).build(),
                Err(piste_sim::SimError::RandomInit { .. })
            ),
            "random_init {bad} was accepted"
        );
    }
    let d = b.clone().build().unwrap();
    assert_eq!(d.random_init(), 0.0);
    assert_eq!(d.time_limit(), 600.0);
    assert_eq!(d.step_cap(), 600 * STEP_CAP_FACTOR);
    assert_eq!(b.clone().step_cap(0).build().unwrap().step_cap(), 1);
    let bout = spec("foil_bout");
    assert_eq!(
        bout.time_limit(),
        3600.0,
        "the time limit is the rules' own"
    );
}

#[test]
fn an_episode_the_rules_never_end_is_cut_at_the_cap() {
    let mut m = Match::new(never_ends().with_step_cap(40));
    let zero = [0.0; FENCING_ACTION_SIZE];
    for step in 1..=40 {
        let o = *m.step(&zero, &zero).unwrap();
        assert_eq!(o.truncated(), step == 40, "step {step}");
        assert_eq!(o.terminated(), step == 40, "step {step}");
    }
    assert_eq!(m.outcome().fault, Some(Fault::StepCap));
    assert!(!m.outcome().verdict.done, "the rules did not end it");
    assert!(m.step(&zero, &zero).is_err(), "the episode is over");
}

#[test]
fn a_batch_reports_the_cap_as_truncated_with_cause_step_cap() {
    let spec = never_ends().with_step_cap(25);
    let players = [Player::External, Player::External];
    let mut batch = Batch::new(BatchSpec::new(spec, players).auto_reset(true)).unwrap();
    let n = 1;
    let (mut obs, mut final_obs) = (
        vec![0f32; n * 2 * piste_sim::FENCING_OBS_SIZE],
        vec![0f32; n * 2 * piste_sim::FENCING_OBS_SIZE],
    );
    let (mut rewards, mut terms) = (vec![0f32; n * 2], vec![0f32; 0]);
    let (mut terminated, mut truncated) = (vec![0u8; n], vec![0u8; n]);
    let mut info = vec![EnvInfo::default(); n];
    batch.reset(3, &mut obs).unwrap();
    let mut actions = vec![0.0; n * 2 * FENCING_ACTION_SIZE];
    for step in 1..=25 {
        let mut out = Outputs {
            obs: &mut obs,
            final_obs: &mut final_obs,
            rewards: &mut rewards,
            terms: &mut terms,
            terminated: &mut terminated,
            truncated: &mut truncated,
            info: &mut info,
        };
        batch.step(&mut actions, &mut out).unwrap();
        assert_eq!(
            (terminated[0], truncated[0]),
            (0, u8::from(step == 25)),
            "step {step}"
        );
    }
    assert_eq!(info[0].cause, -3);
}

fn infinite_bonus() -> MatchSpec {
    let text = format!(
        "include \"{}\"\nparam w = 1\nbonus inv weight w = 1 / (x(self.shoulder_pan) - x(self.shoulder_pan))\n",
        common::sport_file("foil")
    );
    let rules = Arc::new(RuleSet::from_str(&text, "inv.rules").unwrap_or_else(|d| panic!("{d}")));
    let params = rules.default_params();
    MatchSpec::new(rules, params, 0.0).unwrap()
}

#[test]
fn an_infinite_term_is_an_error_naming_it_and_its_step() {
    let mut m = Match::new(infinite_bonus());
    let zero = [0.0; FENCING_ACTION_SIZE];
    let e = m.step(&zero, &zero).unwrap_err().to_string();
    assert!(
        e.contains("inv.rules") && e.contains("reward term `inv`") && e.contains("at step 1"),
        "{e}"
    );
    // The same actions under the shipped sport step fine (a negative control).
    let mut m = Match::new(spec("foil"));
    m.step(&zero, &zero).unwrap();
}

#[test]
fn a_batch_reports_an_infinite_term_as_an_error() {
    let players = [Player::External, Player::External];
    let mut batch = Batch::new(
        BatchSpec::new(infinite_bonus(), players)
            .n_envs(2)
            .auto_reset(true),
    )
    .unwrap();
    let n = 2;
    let (mut obs, mut final_obs) = (
        vec![0f32; n * 2 * piste_sim::FENCING_OBS_SIZE],
        vec![0f32; n * 2 * piste_sim::FENCING_OBS_SIZE],
    );
    let (mut rewards, mut terms) = (vec![0f32; n * 2], vec![0f32; n * 2 * batch.n_terms()]);
    let (mut terminated, mut truncated) = (vec![0u8; n], vec![0u8; n]);
    let mut info = vec![EnvInfo::default(); n];
    batch.reset(3, &mut obs).unwrap();
    let mut actions = vec![0.0; n * 2 * FENCING_ACTION_SIZE];
    let mut out = Outputs {
        obs: &mut obs,
        final_obs: &mut final_obs,
        rewards: &mut rewards,
        terms: &mut terms,
        terminated: &mut terminated,
        truncated: &mut truncated,
        info: &mut info,
    };
    let e = batch.step(&mut actions, &mut out).unwrap_err().to_string();
    assert!(
        e.contains("(env 0)") && e.contains("reward term `inv`") && e.contains("at step 1"),
        "{e}"
    );
}
