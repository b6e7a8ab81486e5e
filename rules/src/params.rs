//! Named parameters with defaults, and their overrides (scenario files, `--set`, the APIs).

use std::sync::Arc;

use crate::diagnostics::Span;
use crate::error::RulesError;
use crate::limits::MAX_STEPS;

/// A parameter as the rule file declares it.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamDecl {
    /// Its name.
    pub name: String,
    /// Its default value.
    pub default: f64,
    /// Where it was declared (the declaration that counts, after overrides by including files).
    pub span: Span,
    /// Whether it is used as a step count (a timer duration, `end after`): then any value must be a
    /// whole number of steps from 0 to `MAX_STEPS`.
    pub counts_steps: bool,
}

/// Values for every parameter of one rule set, in file order. Names are resolved to indices once,
/// when the values are made; the referee reads them by index.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    names: Arc<[String]>,
    values: Vec<f64>,
}

impl Params {
    pub(crate) fn new(names: Arc<[String]>, values: Vec<f64>) -> Params {
        Params { names, values }
    }

    /// The value of parameter `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.values[i])
    }

    /// Every parameter and its value, in file order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, f64)> + '_ {
        self.names
            .iter()
            .map(String::as_str)
            .zip(self.values.iter().copied())
    }

    /// The values by index (the order of `RuleSet::params`).
    pub fn values(&self) -> &[f64] {
        &self.values
    }

    pub(crate) fn names(&self) -> &[String] {
        &self.names
    }
}

/// Checks one value for a parameter.
pub(crate) fn check_value(decl: &ParamDecl, value: f64) -> Result<(), RulesError> {
    if !value.is_finite() {
        return Err(RulesError::NonFiniteParam {
            name: decl.name.clone(),
            value,
        });
    }
    if decl.counts_steps && (value < 0.0 || value > f64::from(MAX_STEPS) || value.fract() != 0.0) {
        return Err(RulesError::StepCount {
            name: decl.name.clone(),
            value,
            max: MAX_STEPS,
        });
    }
    Ok(())
}

/// A parameter value as a step count. Values are checked when parameters are resolved; this only
/// guards against a `Params` made for another rule set.
pub(crate) fn steps_of(value: f64) -> u32 {
    if value.is_finite() && value > 0.0 {
        value.round().min(f64::from(MAX_STEPS)) as u32
    } else {
        0
    }
}

/// Parses a `NAME=VALUE` argument of `--set`.
pub fn parse_set(arg: &str) -> Result<(String, f64), RulesError> {
    let bad = |reason: &str| RulesError::BadSet {
        arg: arg.to_string(),
        reason: reason.to_string(),
    };
    let (name, value) = arg
        .split_once('=')
        .ok_or_else(|| bad("expected NAME=VALUE"))?;
    let name = name.trim();
    if name.is_empty() {
        return Err(bad("the parameter name is empty"));
    }
    let value = value.trim();
    let v: f64 = value
        .parse()
        .map_err(|_| bad(&format!("`{value}` is not a number")))?;
    if !v.is_finite() {
        return Err(bad(&format!("`{value}` is not a finite number")));
    }
    Ok((name.to_string(), v))
}
