//! Where each key of a TOML text is, for the scenario checker's messages (`file:line: ...`). The
//! `toml` crate's span-keeping parser does the reading, so no hand-written scanner has to agree with
//! the TOML grammar.

use pyo3::prelude::*;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// One step of a key path: a table key or an array index.
#[derive(IntoPyObject)]
enum Step {
    Key(String),
    Index(usize),
}

struct Lines {
    /// The byte offset where each line after the first starts.
    starts: Vec<usize>,
    out: Vec<(Vec<Step>, usize)>,
}

impl Lines {
    /// The 1-based line of a byte offset.
    fn line(&self, offset: usize) -> usize {
        1 + self.starts.partition_point(|&s| s <= offset)
    }

    fn table(&mut self, table: &DeTable<'_>, steps: &mut Vec<Step>) {
        for (key, value) in table {
            steps.push(Step::Key(key.get_ref().to_string()));
            let at = self.line(key.span().start);
            self.record(steps, at);
            self.value(value, steps);
            steps.pop();
        }
    }

    fn value(&mut self, value: &Spanned<DeValue<'_>>, steps: &mut Vec<Step>) {
        match value.get_ref() {
            DeValue::Table(t) => self.table(t, steps),
            DeValue::Array(items) => {
                for (i, item) in items.iter().enumerate() {
                    steps.push(Step::Index(i));
                    let at = self.line(item.span().start);
                    self.record(steps, at);
                    self.value(item, steps);
                    steps.pop();
                }
            }
            _ => {}
        }
    }

    fn record(&mut self, steps: &[Step], line: usize) {
        let copy = steps
            .iter()
            .map(|s| match s {
                Step::Key(k) => Step::Key(k.clone()),
                Step::Index(i) => Step::Index(*i),
            })
            .collect();
        self.out.push((copy, line));
    }
}

/// Every key path of a TOML text with the 1-based line it is written on: `(("stage", 1, "steps"),
/// 12)`. An array element is recorded at the line of its value (for an array of tables, its header).
/// A text that is not TOML gives no positions (the caller has its own parser's error for it).
#[pyfunction]
fn toml_key_lines(text: &str) -> Vec<(Vec<Step>, usize)> {
    let Ok(root) = DeTable::parse(text) else {
        return Vec::new();
    };
    let mut lines = Lines {
        starts: text.match_indices('\n').map(|(i, _)| i + 1).collect(),
        out: Vec::new(),
    };
    lines.table(root.get_ref(), &mut Vec::new());
    lines.out
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(toml_key_lines, m)?)
}
