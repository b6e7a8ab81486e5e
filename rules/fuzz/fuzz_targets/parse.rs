//! Any text given to the rule compiler must come back as a rule set or as diagnostics: no panic, no
//! hang, no stack overflow. A rule set that compiles is also summarised and refereed for a few steps
//! with every event firing, and its diagnostics are rendered otherwise.
#![no_main]

use libfuzzer_sys::fuzz_target;
use piste_rules::{Agent, Event, EventId, Referee, RuleSet};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // Includes resolve relative to this name; keep them inside a folder that does not exist.
    match RuleSet::from_str(text, "/nonexistent-piste-fuzz/fuzz.rules") {
        Ok(rules) => {
            let _ = rules.summary();
            let mut r = Referee::new(&rules, &rules.default_params());
            let all: Vec<Event> = (0..rules.events().len())
                .flat_map(|i| {
                    // Times that differ by event and fencer, so that `first(...)` sees both answers.
                    Agent::BOTH.map(|agent| Event {
                        event: EventId(i as u16),
                        agent,
                        substep: ((i + agent.index()) % 5) as u8,
                    })
                })
                .collect();
            for step in 0..64 {
                let evs = if step % 3 == 0 { &all[..] } else { &[][..] };
                if r.step(evs, None).done {
                    break;
                }
            }
        }
        Err(d) => {
            let _ = d.to_string();
        }
    }
});
