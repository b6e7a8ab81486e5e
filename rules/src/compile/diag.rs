//! Diagnostics helpers: positions and source text for notes, and the messages several phases share.

use crate::diagnostics::{Diagnostic, Span};
use crate::expr::Node;

use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    pub(super) fn root_file(&self) -> usize {
        *self.loaded.order.last().unwrap_or(&0)
    }

    pub(super) fn where_(&self, span: &Span) -> String {
        let Some(f) = self.loaded.sources.get(span.file) else {
            return String::new();
        };
        let start = span.range.start.min(f.text.len());
        let line = f.text[..start].matches('\n').count() + 1;
        let col = f.text[..start].rfind('\n').map_or(start, |i| start - i - 1) + 1;
        format!("{}:{line}:{col}", f.name)
    }

    pub(super) fn text_of(&self, span: &Span) -> String {
        self.loaded
            .sources
            .get(span.file)
            .and_then(|f| f.text.get(span.range.clone()))
            .unwrap_or("")
            .to_string()
    }

    pub(super) fn type_err(&mut self, span: &Span, msg: String) -> Option<Node> {
        self.err(Diagnostic::error(
            format!("type error: {msg}"),
            Some(span.clone()),
        ));
        None
    }

    pub(super) fn no_bodies(&mut self, span: &Span, what: &str) {
        self.err(
            Diagnostic::error(
                format!("{what} reads the bodies, which a guard or a match reward cannot see"),
                Some(span.clone()),
            )
            .with_note("measure bodies in an `event NAME = when ...` or a `bonus`/`penalty` term"),
        );
    }
}

pub(super) fn article(word: &str) -> String {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        format!("an {word}")
    } else {
        format!("a {word}")
    }
}
