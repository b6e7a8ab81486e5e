//! The API the engine relies on: thread-safety, the interface's shapes, and a step that allocates
//! nothing.

mod common;
use common::*;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use piste_rules::{Agent, Event, EventId, Params, Referee, RuleSet, Verdict};

/// Counts allocations made by the current thread while `COUNTING` is set.
struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(|c| c.get()) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn assert_traits() {
    fn send_sync<T: Send + Sync + Clone + std::fmt::Debug>() {}
    fn send<T: Send + Clone>() {}
    fn copy<T: Copy + std::fmt::Debug + PartialEq>() {}
    send_sync::<RuleSet>();
    send::<Referee>();
    copy::<Verdict>();
    copy::<Event>();
    fn params<T: Clone + std::fmt::Debug + PartialEq>() {}
    params::<Params>();
}

#[test]
fn the_types_have_the_traits_the_engine_needs() {
    assert_traits();
    assert_eq!(Agent::Left.index(), 0);
    assert_eq!(Agent::Right.opponent(), Agent::Left);
    assert_eq!(Agent::BOTH, [Agent::Left, Agent::Right]);
}

#[test]
fn a_step_allocates_nothing() {
    for sport_name in ["foil", "sabre", "foil_bout"] {
        let rules = sport(sport_name);
        let m = FixedMeasure::new(&rules);
        let mut r = Referee::new(&rules, &rules.default_params());
        let touch = Event {
            event: rules.event_by_name("touch").unwrap(),
            agent: Agent::Left,
            substep: Event::END_OF_STEP,
        };
        let events = [touch];
        ALLOCS.store(0, Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        for i in 0..200 {
            let evs: &[Event] = if i % 50 == 3 { &events } else { &[] };
            r.step(evs, Some(&m));
        }
        COUNTING.with(|c| c.set(false));
        assert_eq!(
            ALLOCS.load(Ordering::Relaxed),
            0,
            "{sport_name}: step allocated"
        );
    }
}

#[test]
fn params_iterate_in_file_order_and_resolve_by_name() {
    let rules = sport("foil");
    let p = rules.default_params();
    let names: Vec<&str> = p.iter().map(|(n, _)| n).collect();
    assert_eq!(&names[..3], ["counter_window", "time_limit", "extra_steps"]);
    assert_eq!(names.len(), 12);
    assert_eq!(p.get("w_energy"), Some(0.02));
    assert_eq!(rules.params()[0].name, "counter_window");
    assert_eq!(rules.params()[0].default, 30.0);
    let q = rules
        .resolve_params(&[("w_energy".into(), 0.5), ("w_energy".into(), 0.25)])
        .unwrap();
    assert_eq!(q.get("w_energy"), Some(0.25), "a later override wins");
    // Params of another rule set are matched by name.
    let bout = sport("foil_bout");
    let bp = bout.resolve_params(&[("time_limit".into(), 77.0)]).unwrap();
    let r = Referee::new(&rules, &bp);
    let i = rules
        .params()
        .iter()
        .position(|d| d.name == "time_limit")
        .unwrap();
    assert_eq!(r.param_values()[i], 77.0);
}

#[test]
fn points_events_and_hashes() {
    let rules = sport("foil");
    for p in [
        "sword_tip",
        "shoulder_pan",
        "shoulder_lift",
        "target0",
        "target1",
        "target2",
    ] {
        assert!(rules.points().iter().any(|x| x == p), "{p}");
    }
    assert_eq!(rules.event_by_name("touch"), Some(EventId(0)));
    assert_eq!(rules.events()[1].name, "out");
    assert_eq!(rules.source_hash(), sport("foil").source_hash());
    assert_ne!(rules.source_hash(), sport("epee").source_hash());
    let text = std::fs::read_to_string(sport_path("foil")).unwrap();
    let same = RuleSet::from_str(&text, "elsewhere/foil.rules").unwrap();
    assert_eq!(
        same.source_hash(),
        rules.source_hash(),
        "the hash covers contents, not paths"
    );
    let edited = RuleSet::from_str(
        &text.replace("param w_energy        = 0.02", "param w_energy = 0.02"),
        "x.rules",
    )
    .unwrap();
    assert_ne!(edited.source_hash(), rules.source_hash());
}

#[test]
fn unknown_event_ids_and_repeated_events_are_harmless() {
    let rules = sport("foil");
    let mut r = Referee::new(&rules, &rules.default_params());
    let bogus = Event {
        event: EventId(999),
        agent: Agent::Right,
        substep: Event::END_OF_STEP,
    };
    let touch = Event {
        event: EventId(0),
        agent: Agent::Left,
        substep: Event::END_OF_STEP,
    };
    let v = r.step(&[bogus, touch, touch, touch], None);
    assert_eq!(rules.state_name(v.state), "hit(left)");
}
