//! Running a rule set's referee alone on scripted events (`piste rules run`), to see what a sequence
//! of touches and fouls decides without any physics.

mod events;
mod report;
mod run;

pub use events::{EventProblem, EventsError, Script, ScriptedEvent};
pub use run::{ScriptError, ScriptRun, VarValues, run_script, run_script_file};
