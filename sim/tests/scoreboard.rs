//! The scoring box follows the referee: a touch lights its fencer's light and holds it, a foul lights
//! the fouler's, and the board names the state, the clock and the score.

mod common;

use std::sync::Arc;

use common::{spec, sport_file};
use piste_rules::{Agent, RuleSet};
use piste_sim::{
    Board, FENCING_ACTION_SIZE, Match, MatchSpec, SCOREBOARD_HOLD_STEPS, Scoreboard,
    built_in_policy,
};

/// Plays left's lunge against a stationary right fencer; the board after the reset and every step.
fn lunge_boards(m: &mut Match, max_steps: usize) -> Vec<Board> {
    let mut rng = piste_sim::episode_rng(0, 0, 0, piste_sim::RngStream::LeftPolicy);
    let lunge = built_in_policy("lunge").unwrap();
    let mut sb = Scoreboard::default();
    let mut boards = vec![sb.read(m)];
    let mut a = [0.0; FENCING_ACTION_SIZE];
    for _ in 0..max_steps {
        let obs = m.observation(Agent::Left).to_vec();
        lunge.act(&obs, &mut rng, &mut a);
        let o = *m.step(&a, &[0.0; FENCING_ACTION_SIZE]).unwrap();
        boards.push(sb.read(m));
        if o.terminated() {
            break;
        }
    }
    boards
}

#[test]
fn a_foil_touch_lights_the_scorer_and_holds_to_the_end() {
    let mut m = Match::new(spec("foil"));
    let boards = lunge_boards(&mut m, 1000);
    let last = boards.last().unwrap();
    assert!(last.done);
    let touched = boards
        .iter()
        .position(|b| b.touch[0])
        .expect("left's light came on");
    assert!(touched > 0);
    assert_eq!(boards[touched].score, [1, 0]);
    assert_eq!(boards[touched].state, "hit(left)");
    for b in &boards[..touched] {
        assert_eq!(
            (b.touch, b.foul, b.decided, b.state.as_str()),
            ([false; 2], [false; 2], false, "idle")
        );
        assert_eq!(b.cause, None);
    }
    for b in &boards[touched..] {
        assert_eq!(
            (b.touch, b.foul),
            ([true, false], [false; 2]),
            "the light holds while decided, at step {}",
            b.step
        );
        assert_eq!(
            (b.winner, b.cause.as_deref()),
            (Some(Agent::Left), Some("touch"))
        );
    }
    assert_eq!(last.step as usize, boards.len() - 1);
    assert_eq!(
        last.step,
        boards[touched].step + 30,
        "foil's 30 extra steps"
    );
    assert!(
        (last.seconds - 0.05 * f64::from(last.step)).abs() < 1e-12,
        "0.05 s a step"
    );
}

/// Foil with `out` redefined so that only the left fencer (on the negative side) is ever out.
fn left_goes_out() -> MatchSpec {
    let text = format!(
        "include \"{}\"\nevent out = when x(self.shoulder_pan) < 0\n",
        sport_file("foil")
    );
    let dir = std::env::temp_dir().join(format!("piste-scoreboard-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("left_out.rules");
    std::fs::write(&path, text).unwrap();
    let rules = Arc::new(RuleSet::from_file(&path).unwrap_or_else(|d| panic!("{d}")));
    let params = rules.default_params();
    MatchSpec::new(rules, params, 0.0).unwrap()
}

#[test]
fn a_foul_lights_the_fouler_only() {
    let mut m = Match::new(left_goes_out());
    let boards = lunge_boards(&mut m, 100);
    let d = boards
        .iter()
        .position(|b| b.decided)
        .expect("left goes out");
    assert!(
        boards[..d]
            .iter()
            .all(|b| b.foul == [false; 2] && b.touch == [false; 2])
    );
    let b = &boards[d];
    assert_eq!(
        (b.state.as_str(), b.cause.as_deref(), b.winner),
        ("foul(left)", Some("foul"), None)
    );
    assert!(
        boards[d..]
            .iter()
            .all(|b| b.foul == [true, false] && b.touch == [false; 2])
    );
    assert!(boards.last().unwrap().done);
}

#[test]
fn a_bout_touch_holds_its_light_then_clears_while_fencing_goes_on() {
    let mut m = Match::new(spec("foil_bout"));
    let boards = lunge_boards(&mut m, 5000);
    let first = boards.iter().position(|b| b.touch[0]).expect("left scores");
    let scored = boards[first].score;
    assert_eq!(scored, [1, 0]);
    assert_eq!(
        boards[first].state, "fencing",
        "scored and back on guard in one step"
    );
    let hold = SCOREBOARD_HOLD_STEPS as usize;
    assert!(
        boards[first..=first + hold]
            .iter()
            .all(|b| b.score == scored),
        "the next touch comes later"
    );
    assert!(
        boards[first..first + hold].iter().all(|b| b.touch[0]),
        "held for {SCOREBOARD_HOLD_STEPS} steps"
    );
    assert!(!boards[first + hold].touch[0], "then off");
    assert_eq!(boards.last().unwrap().score, [5, 0]);
    assert!(boards.last().unwrap().touch[0]);
}

#[test]
fn a_new_episode_puts_every_light_out() {
    let mut m = Match::new(spec("foil"));
    let mut sb = Scoreboard::default();
    sb.read(&m);
    let mut rng = piste_sim::episode_rng(0, 0, 0, piste_sim::RngStream::LeftPolicy);
    let lunge = built_in_policy("lunge").unwrap();
    let mut a = [0.0; FENCING_ACTION_SIZE];
    while !m.outcome().terminated() {
        let obs = m.observation(Agent::Left).to_vec();
        lunge.act(&obs, &mut rng, &mut a);
        m.step(&a, &[0.0; FENCING_ACTION_SIZE]).unwrap();
        sb.read(&m);
    }
    assert_eq!(sb.read(&m).touch, [true, false]);
    m.reset_episode(0, 0, 1);
    let b = sb.read(&m);
    assert_eq!(
        (b.step, b.touch, b.foul, b.score, b.state.as_str()),
        (0, [false; 2], [false; 2], [0, 0], "idle")
    );
}
