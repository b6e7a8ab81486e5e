//! `RuleSet::endings`: the endings a rule file's reachable terminal states can give, which decide the
//! rows of a sport's outcome tables (sumo's bouts have no fouls).

mod common;
use common::*;

use piste_rules::{Agent, Ending, Fouler, RuleSet};

#[test]
fn foil_can_end_every_way() {
    let e = sport("foil").endings();
    for want in [
        Ending::Win(Agent::Left),
        Ending::Win(Agent::Right),
        Ending::Draw,
        Ending::Foul(Fouler::One(Agent::Left)),
        Ending::Foul(Fouler::One(Agent::Right)),
        Ending::Foul(Fouler::Both),
        Ending::Timeout,
    ] {
        assert!(e.contains(&want), "{want:?} missing from {e:?}");
    }
    assert_eq!(e.len(), 7, "{e:?}");
}

#[test]
fn sumo_ends_in_a_win_or_a_draw() {
    let mut e = sport_in_vocabulary("sumo").endings();
    e.sort_by_key(|x| format!("{x:?}"));
    assert_eq!(
        e,
        [
            Ending::Draw,
            Ending::Win(Agent::Left),
            Ending::Win(Agent::Right)
        ]
    );
}

#[test]
fn a_named_winner_gives_only_that_players_win() {
    let text = "agents left, right\nmodel foil\nevent out = when step > 100000\ntimer clock\n\
                priority out > clock\nat start do start clock 100\n\
                initial state fencing {\n  on out -> over\n  on clock -> late\n}\n\
                terminal state over { winner left cause time outcome win reward both 0 }\n\
                terminal state late { winner none cause time outcome timeout reward both 0 }\n";
    let rules = RuleSet::from_str(text, "endings.rules").unwrap_or_else(|d| panic!("{d}"));
    assert_eq!(rules.endings(), [Ending::Win(Agent::Left), Ending::Timeout]);
}
