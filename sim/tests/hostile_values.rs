//! Values past what the engine can represent are refused with an error that says what and where:
//! start noise too wide for a finite uniform draw, and an in-engine player whose action is NaN
//! (named as the player's fault, not the rules').

mod common;

use std::sync::Arc;

use piste_sim::{
    Batch, BatchSpec, EnvInfo, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, MAX_RANDOM_INIT, MatchSpec,
    Outputs, Player, Policy, PolicyState, Rng, SimError,
};

#[test]
fn start_noise_past_the_limit_is_refused_not_a_panic() {
    let rules = common::rules("foil");
    let params = rules.resolve_params(&[]).unwrap();
    for r in [1e308, f64::MAX, MAX_RANDOM_INIT * 1.01] {
        let e = MatchSpec::new(rules.clone(), params.clone(), r).unwrap_err();
        assert!(matches!(e, SimError::RandomInit { .. }), "{e}");
        assert!(e.to_string().contains("from 0 to 100"), "{e}");
    }
    // The limit itself plays.
    let spec = MatchSpec::new(rules, params, MAX_RANDOM_INIT).unwrap();
    let mut m = piste_sim::Match::new(spec);
    m.reset_episode(1, 0, 0);
    m.step(&[0.0; FENCING_ACTION_SIZE], &[0.0; FENCING_ACTION_SIZE])
        .unwrap();
}

/// A player that plays still, then outputs NaN from step `from` on.
#[derive(Debug)]
struct NanAfter {
    from: usize,
}

impl Policy for NanAfter {
    fn name(&self) -> &str {
        "nan_after.piste-actor"
    }
    fn act(&self, _: &[f32], _: &mut Rng, out: &mut [f64]) {
        out.fill(0.0);
    }
    fn state_size(&self) -> usize {
        1
    }
    fn reset(&self, _: &[f32], state: &mut PolicyState) {
        state.slot[0] = 0.0;
    }
    fn act_one(&self, _: &[f32], state: &mut PolicyState, out: &mut [f64]) {
        state.slot[0] += 1.0;
        out.fill(0.0);
        if state.slot[0] as usize >= self.from {
            out[3] = f64::NAN;
        }
    }
}

#[test]
fn a_nan_action_of_an_in_engine_player_names_the_player() {
    for threads in [1, 2] {
        let n = 3;
        let mut b = Batch::new(
            BatchSpec::new(
                common::spec("foil"),
                [
                    Player::External,
                    Player::Policy(Arc::new(NanAfter { from: 5 })),
                ],
            )
            .n_envs(n)
            .threads(threads),
        )
        .unwrap();
        let terms = b.n_terms();
        let (mut obs, mut fin) = (
            vec![0f32; n * 2 * FENCING_OBS_SIZE],
            vec![0f32; n * 2 * FENCING_OBS_SIZE],
        );
        let (mut rew, mut tr) = (vec![0f32; n * 2], vec![0f32; n * 2 * terms]);
        let (mut te, mut tu) = (vec![0u8; n], vec![0u8; n]);
        let mut info = vec![EnvInfo::default(); n];
        let mut actions = vec![0f64; n * 2 * FENCING_ACTION_SIZE];
        b.reset(3, &mut obs).unwrap();
        let mut result = Ok(());
        let mut steps = 0;
        while result.is_ok() && steps < 10 {
            let mut out = Outputs {
                obs: &mut obs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tu,
                final_obs: &mut fin,
                terms: &mut tr,
                info: &mut info,
            };
            result = b.step(&mut actions, &mut out);
            steps += 1;
        }
        let e = result.expect_err("the NaN is refused");
        assert_eq!(steps, 5, "the first NaN step fails");
        assert!(matches!(e, SimError::PlayerActionNotFinite { .. }), "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("nan_after.piste-actor")
                && msg.contains("right")
                && msg.contains("at step 5"),
            "{msg}"
        );
        assert!(!msg.contains("rules") && !msg.contains("reward"), "{msg}");
    }
}
