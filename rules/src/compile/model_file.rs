//! `model "PATH"`: reading the model file a rule file names, relative to that rule file's folder as
//! an include is, and checking it by the engine's reader, each problem shown at the `model` line.

use std::path::{Path, PathBuf};

use crate::ast;
use crate::diagnostics::Diagnostic;
use crate::limits::MAX_MODEL_FILE_BYTES;
use crate::source::read_capped;

use super::*;

impl<'a> Compiler<'a> {
    /// Reads the model file `written` names (its span is the quoted path on the `model` line) and,
    /// with a vocabulary that reads model files, takes its parts or reports its problems. The file
    /// is read even without a vocabulary: the rule set carries its text to the engine and hashes it.
    pub(super) fn read_model_file(&mut self, written: &ast::Ident) {
        let span = written.span.clone();
        let from = self
            .loaded
            .sources
            .get(span.file)
            .map(|s| s.name.as_str())
            .unwrap_or("");
        let path = match Path::new(from).parent() {
            Some(d) if !d.as_os_str().is_empty() => d.join(&written.name),
            _ => PathBuf::from(&written.name),
        };
        let text = match read_capped(&path, MAX_MODEL_FILE_BYTES, "model file") {
            Ok(text) => text,
            Err(msg) => {
                self.err(
                    Diagnostic::error(
                        format!("cannot read model file `{}`: {msg}", written.name),
                        Some(span),
                    )
                    .with_note(format!("looked for {}", path.display())),
                );
                return;
            }
        };
        if let Some(read) = self.vocab.and_then(|v| v.read_model_file(&text)) {
            match read {
                Ok(parts) => self.parts = Some(Arc::new(parts)),
                Err(problems) => {
                    for p in problems {
                        let at = match p.line {
                            Some(line) => format!("at {}:{line}", path.display()),
                            None => format!("in {}", path.display()),
                        };
                        self.err(
                            Diagnostic::error(
                                format!("model file `{}`: {}", written.name, p.message),
                                Some(span.clone()),
                            )
                            .with_label("the model file named here")
                            .with_note(at)
                            .with_note("a model file is MJCF that follows the naming scheme of docs/sports.md"),
                        );
                    }
                }
            }
        }
        self.model_file = Some(ModelFile { path, text });
    }
}
