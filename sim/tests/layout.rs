//! A sport's layout comes from its model: the observation and action sizes every buffer is sized
//! from, fencing's 60 and 10; a player made for another layout is refused when it is given a side.

mod common;

use std::sync::Arc;

use piste_rules::Agent;
use piste_sim::{
    Batch, BatchSpec, FENCING_ACTION_SIZE, FENCING_OBS_SIZE, Match, Player, Policy, Recorder,
    Replay, Rng, SimError, SportModel, resolve_policy,
};

#[test]
fn every_fencing_model_has_fencings_sizes() {
    for sport in ["foil", "epee", "sabre"] {
        let model = SportModel::load(sport).unwrap();
        assert_eq!((model.obs_size(), model.action_size()), (60, 10), "{sport}");
        assert_eq!(
            (model.obs_size(), model.action_size()),
            (FENCING_OBS_SIZE, FENCING_ACTION_SIZE)
        );
        let m = Match::new(common::spec(sport));
        assert_eq!(m.observation(Agent::Right).len(), 60);
        assert_eq!(m.controls()[1].len(), 10);
        let b = Batch::new(BatchSpec::new(
            common::spec(sport),
            [Player::External, Player::External],
        ))
        .unwrap();
        assert_eq!((b.obs_size(), b.action_size()), (60, 10));
    }
}

/// A policy that plays only a layout of other sizes, as a network exported for another sport does.
#[derive(Debug)]
struct OtherSizes;

impl Policy for OtherSizes {
    fn name(&self) -> &str {
        "other_sizes"
    }
    fn check_fits(&self, model: &SportModel) -> Result<(), SimError> {
        Err(SimError::PolicySizes {
            policy: self.name().to_string(),
            obs: 3,
            act: 1,
            sport: model.sport.clone(),
            sport_obs: model.obs_size(),
            sport_act: model.action_size(),
        })
    }
    fn act(&self, _: &[f32], _: &mut Rng, out: &mut [f64]) {
        out.fill(0.0);
    }
}

#[test]
fn a_player_of_another_layout_is_refused_with_both_sizes() {
    let other = Player::Policy(Arc::new(OtherSizes));
    let e = Batch::new(BatchSpec::new(
        common::spec("foil"),
        [Player::External, other.clone()],
    ))
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("3 observations and 1 controls")
            && e.contains("a foil player has 60 observations and 10 controls"),
        "{e}"
    );
    let mut b = Batch::new(BatchSpec::new(
        common::spec("foil"),
        [Player::External, Player::External],
    ))
    .unwrap();
    let e = b.set_player(0, Agent::Left, other).unwrap_err().to_string();
    assert!(e.contains("a foil player has 60"), "{e}");
    // The built-in opponents fit the fencers, but for sumo's pusher, written for the ant.
    for name in piste_sim::BUILT_IN_POLICIES {
        let p = resolve_policy(name).unwrap();
        let fits = p.check_fits(&SportModel::load("foil").unwrap());
        let set = b.set_player(0, Agent::Right, Player::Policy(p));
        if name == "pusher" {
            let e = set.unwrap_err().to_string();
            assert!(e.contains("plays the `ant` of sumo"), "{e}");
            assert!(fits.is_err());
        } else {
            fits.unwrap();
            set.unwrap();
        }
    }
}

#[test]
fn a_fencing_replay_records_no_action_size_and_reads_as_fencings() {
    let mut m = Match::new(common::spec("foil"));
    let mut rec = Recorder::start(&m, &common::sport_file("foil"), 10);
    let mut actions = common::Actions::new(1);
    for _ in 0..5 {
        let (l, r) = actions.next();
        m.step(&l, &r).unwrap();
        rec.record(&m);
    }
    let replay = rec.finish();
    assert_eq!(replay.header.action_size, 10);
    assert_eq!((replay.steps(), replay.row(4).len()), (5, 20));
    let bytes = replay.to_bytes();
    let text = String::from_utf8_lossy(&bytes);
    assert!(
        !text.contains("action_size"),
        "fencing's header is as before"
    );
    assert_eq!(Replay::from_bytes(&bytes).unwrap(), replay);
    // A header that names an action size outside what any model has is refused before reading.
    let mut bad = replay.clone();
    bad.header.action_size = 0;
    let e = Replay::from_bytes(&bad.to_bytes()).unwrap_err().to_string();
    assert!(e.contains("action size 0"), "{e}");
}
