//! Checking a rule file, as `piste rules check` does: it compiles, with its warnings and a summary of
//! what it defines, or every problem found.

use std::path::Path;

use crate::diagnostics::Diagnostics;
use crate::ruleset::RuleSet;
use crate::vocabulary::Vocabulary;

/// A rule file that compiles, with what checking it found.
#[derive(Debug, Clone)]
pub struct CheckReport {
    /// The compiled rule set.
    pub rules: RuleSet,
    /// Its warnings (the rule set is usable); empty for a clean file.
    pub warnings: Diagnostics,
}

impl CheckReport {
    /// The rule set described for a reader: its model, agents, events, timers, states, parameters
    /// and reward terms.
    pub fn summary(&self) -> String {
        self.rules.summary()
    }
}

/// Loads and checks the rule file at `path`: the compiled rule set and its warnings, or every error
/// and warning found. With a vocabulary (the engine's), the model's part names and contacts are
/// checked too.
pub fn check(path: &Path, vocab: Option<&Vocabulary>) -> Result<CheckReport, Diagnostics> {
    let rules = load(path, vocab)?;
    Ok(CheckReport {
        warnings: rules.warnings(),
        rules,
    })
}

/// The rule file at `path`, checked against `vocab` when one is given.
pub(crate) fn load(path: &Path, vocab: Option<&Vocabulary>) -> Result<RuleSet, Diagnostics> {
    match vocab {
        Some(v) => RuleSet::from_file_in(path, v),
        None => RuleSet::from_file(path),
    }
}
