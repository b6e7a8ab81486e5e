//! Compiler-style diagnostics. Spans are byte ranges kept in the syntax tree; lines and columns are
//! computed only when a diagnostic is printed.

use std::fmt;
use std::ops::Range;
use std::sync::Arc;

/// One loaded rule file: the name it is shown under and its text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceFile {
    /// The path as the user gave it (or as an include resolved it), shown after `-->`.
    pub name: String,
    /// The file's text.
    pub text: String,
}

/// Where in which file: index into the rule set's source list and a byte range.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct Span {
    /// Index of the file in load order.
    pub file: usize,
    /// Byte range in that file.
    pub range: Range<usize>,
}

impl Span {
    /// A span in file `file` covering `range`.
    pub fn new(file: usize, range: Range<usize>) -> Span {
        Span { file, range }
    }
}

/// Error or warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// The rule set cannot be used.
    Error,
    /// Suspicious but usable.
    Warning,
}

/// One problem found in a rule file.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// The sentence shown after `error:`.
    pub message: String,
    /// Where; `None` for a problem of the whole rule set (say, no `model` anywhere).
    pub span: Option<Span>,
    /// Text shown after the carets (a suggestion such as "did you mean `pending`?").
    pub label: Option<String>,
    /// Extra lines shown as `= note: ...`.
    pub notes: Vec<String>,
}

impl Diagnostic {
    /// An error at `span`.
    pub fn error(message: impl Into<String>, span: Option<Span>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Error,
            message: message.into(),
            span,
            label: None,
            notes: Vec::new(),
        }
    }

    /// A warning at `span`.
    pub fn warning(message: impl Into<String>, span: Option<Span>) -> Diagnostic {
        Diagnostic {
            severity: Severity::Warning,
            message: message.into(),
            span,
            label: None,
            notes: Vec::new(),
        }
    }

    /// The same diagnostic with a label under the carets.
    pub fn with_label(mut self, label: impl Into<String>) -> Diagnostic {
        self.label = Some(label.into());
        self
    }

    /// The same diagnostic with a note line.
    pub fn with_note(mut self, note: impl Into<String>) -> Diagnostic {
        self.notes.push(note.into());
        self
    }
}

/// Every problem found in one pass over a rule set, with the sources needed to print them.
#[derive(Debug, Clone, Default)]
pub struct Diagnostics {
    /// Problems that stop the rule set from compiling.
    pub errors: Vec<Diagnostic>,
    /// Problems worth a look that do not stop it.
    pub warnings: Vec<Diagnostic>,
    /// The files the spans point into, in load order.
    pub sources: Arc<Vec<SourceFile>>,
}

impl Diagnostics {
    /// Adds a diagnostic to the list its severity belongs to.
    pub fn push(&mut self, d: Diagnostic) {
        match d.severity {
            Severity::Error => self.errors.push(d),
            Severity::Warning => self.warnings.push(d),
        }
    }

    /// Orders errors and warnings by file and position (problems of the whole rule set last), so
    /// that they read top to bottom.
    pub fn sort(&mut self, file_rank: impl Fn(usize) -> usize) {
        let key = |d: &Diagnostic| match &d.span {
            Some(s) => (0, file_rank(s.file), s.range.start),
            None => (1, 0, 0),
        };
        self.errors.sort_by_key(key);
        self.warnings.sort_by_key(key);
    }

    /// Whether any error was found.
    pub fn has_errors(&self) -> bool {
        !self.errors.is_empty()
    }

    /// Renders one diagnostic compiler-style.
    pub fn render(&self, d: &Diagnostic) -> String {
        let mut out = String::new();
        let kind = match d.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        out.push_str(&format!("{kind}: {}\n", d.message));
        let pad = match d
            .span
            .as_ref()
            .and_then(|s| self.sources.get(s.file).map(|f| (s, f)))
        {
            Some((span, file)) => render_snippet(&mut out, file, span, d.label.as_deref()),
            None => {
                if let Some(label) = &d.label {
                    out.push_str(&format!("  = {label}\n"));
                }
                " ".to_string()
            }
        };
        for note in &d.notes {
            out.push_str(&format!("{pad} = note: {note}\n"));
        }
        out
    }
}

/// Writes `--> FILE:LINE:COL`, the source line and the carets; returns the gutter's padding.
fn render_snippet(out: &mut String, file: &SourceFile, span: &Span, label: Option<&str>) -> String {
    let text = &file.text;
    let start = floor_char_boundary(text, span.range.start.min(text.len()));
    let end = floor_char_boundary(text, span.range.end.clamp(start, text.len()));
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line_no = text[..start].matches('\n').count() + 1;
    let col = text[line_start..start].chars().count() + 1;
    let gutter = line_no.to_string().len();
    let pad = " ".repeat(gutter);
    out.push_str(&format!("{pad}--> {}:{line_no}:{col}\n", file.name));
    out.push_str(&format!("{pad} |\n"));
    let line = text[line_start..line_end].trim_end_matches('\r');
    out.push_str(&format!("{line_no} | {line}\n"));
    // Keep tabs in the prefix so the carets line up under the span in any terminal.
    let prefix: String = text[line_start..start]
        .chars()
        .map(|c| if c == '\t' { '\t' } else { ' ' })
        .collect();
    let caret_end = end.min(line_end);
    let width = text[start..caret_end].chars().count().max(1);
    out.push_str(&format!("{pad} | {prefix}{}", "^".repeat(width)));
    if let Some(label) = label {
        out.push(' ');
        out.push_str(label);
    }
    out.push('\n');
    pad
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut first = true;
        for d in self.errors.iter().chain(&self.warnings) {
            if !first {
                writeln!(f)?;
            }
            first = false;
            f.write_str(&self.render(d))?;
        }
        if !self.errors.is_empty() {
            let n = self.errors.len();
            writeln!(f)?;
            writeln!(
                f,
                "error: the rule set has {n} error{}",
                if n == 1 { "" } else { "s" }
            )?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}
