//! A rule file's parameters as a match would play them: its declared defaults with a caller's
//! overrides applied, so two configurations can be compared by what they play rather than by how
//! they spell it (an override equal to the default changes nothing).

use std::path::PathBuf;

use piste_rules::RuleSet;
use pyo3::prelude::*;

use crate::errors::raise;

/// Every parameter of the rule file at `rules`, in declaration order, after `params` overrides it.
#[pyfunction]
fn rules_params(rules: PathBuf, params: Vec<(String, f64)>) -> PyResult<Vec<(String, f64)>> {
    let set = RuleSet::from_file_in(&rules, piste_sim::vocabulary())
        .map_err(|d| raise("RulesError", d.to_string()))?;
    let resolved = set
        .resolve_params(&params)
        .map_err(|e| raise("RulesError", e.to_string()))?;
    Ok(resolved.iter().map(|(n, v)| (n.to_string(), v)).collect())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rules_params, m)?)
}
