//! Merging the loaded files into the declarations that count: a later file overrides what it
//! includes, and two sibling includes that define one name are warned about.

use std::collections::HashMap;

use crate::ast::Item;
use crate::diagnostics::{Diagnostic, Span};

use super::*;

impl<'a> Compiler<'a> {
    /// Merges the files: keyed declarations override by name (keeping the position of the first),
    /// singletons (`agents`, `model`, `priority`, `end after`, `at start`) take the last file's.
    pub(super) fn merge(&mut self) -> Merged<'a> {
        let mut keyed: Vec<(usize, &'a Item)> = Vec::new();
        let mut pos: HashMap<(&'static str, String), usize> = HashMap::new();
        let mut singles: HashMap<&'static str, (usize, &'a Item)> = HashMap::new();
        let mut singles_order: Vec<&'static str> = Vec::new();
        let mut initial_seen: HashMap<usize, Span> = HashMap::new();
        // Overrides between two files neither of which includes the other (two sibling includes):
        // (index in `keyed`, namespace, name, the file overridden, the file that won).
        let mut sibling_clashes: Vec<(usize, &'static str, String, usize, usize)> = Vec::new();
        let mut single_clashes: Vec<(&'static str, Span, usize, usize)> = Vec::new();
        for &file in &self.loaded.order {
            let Some(ast) = self.loaded.asts[file].as_ref() else {
                continue;
            };
            let mut seen_here: HashMap<(&'static str, String), Span> = HashMap::new();
            let mut singles_here: HashMap<&'static str, Span> = HashMap::new();
            for item in &ast.items {
                if let Some((ns, id)) = item.key() {
                    let k = (ns, id.name.clone());
                    if let Some(first) = seen_here.get(&k) {
                        let note = format!("first declared at {}", self.where_(first));
                        self.err(
                            Diagnostic::error(
                                format!("duplicate {ns} `{}`", id.name),
                                Some(id.span.clone()),
                            )
                            .with_label("declared twice in this file")
                            .with_note(note),
                        );
                        continue;
                    }
                    seen_here.insert(k.clone(), id.span.clone());
                    match pos.get(&k) {
                        Some(&i) => {
                            let (before, _) = keyed[i];
                            if !self.loaded.reaches(file, before) {
                                sibling_clashes.push((i, ns, id.name.clone(), before, file));
                            }
                            keyed[i] = (file, item);
                        }
                        None => {
                            pos.insert(k, keyed.len());
                            keyed.push((file, item));
                        }
                    }
                    if let Item::State(s) = item
                        && s.initial
                    {
                        if let Some(first) = initial_seen.get(&file) {
                            let note =
                                format!("the other initial state is at {}", self.where_(first));
                            self.err(
                                Diagnostic::error(
                                    "two initial states in one file",
                                    Some(s.name.span.clone()),
                                )
                                .with_note(note),
                            );
                        }
                        initial_seen.insert(file, s.name.span.clone());
                    }
                    continue;
                }
                let single = match item {
                    Item::Agents { .. } => "agents",
                    Item::Model(_) => "model",
                    Item::Priority { .. } => "priority",
                    Item::End { .. } => "end after",
                    Item::Contacts { .. } => "contacts",
                    Item::StartTurn { .. } => "start turn",
                    Item::StartNoise { .. } => "start velocity noise",
                    Item::Start { .. } => "at start",
                    _ => continue,
                };
                let span = single_span(item);
                if let Some(first) = singles_here.get(single) {
                    let note = format!("first given at {}", self.where_(first));
                    self.err(
                        Diagnostic::error(format!("`{single}` is given twice"), Some(span))
                            .with_note(note),
                    );
                    continue;
                }
                singles_here.insert(single, span.clone());
                if !singles.contains_key(single) {
                    singles_order.push(single);
                }
                if let Some(&(before, _)) = singles.get(single)
                    && !self.loaded.reaches(file, before)
                {
                    single_clashes.push((single, span, before, file));
                }
                singles.insert(single, (file, item));
            }
        }
        // Two included files that define one name, settled by neither the including file nor an
        // include between them: the later include wins, which is rarely what was meant.
        let root = self.root_file();
        for (i, ns, name, lost, won) in sibling_clashes {
            let (last, item) = keyed[i];
            if last == root || last != won {
                continue;
            }
            let span = item.key().map(|(_, id)| id.span.clone());
            let file_name = |f: usize| {
                self.loaded
                    .sources
                    .get(f)
                    .map(|s| s.name.clone())
                    .unwrap_or_default()
            };
            self.warnings.push(
                Diagnostic::warning(
                    format!(
                        "{ns} `{name}` is defined by two included files, and the later one's counts"
                    ),
                    span,
                )
                .with_label(format!("this one, from {}", file_name(won)))
                .with_note(format!(
                    "{} defines it too; neither file includes the other",
                    file_name(lost)
                ))
                .with_note(format!(
                    "declare `{name}` in the including file to settle it"
                )),
            );
        }
        for (single, span, lost, won) in single_clashes {
            if singles
                .get(single)
                .is_some_and(|(last, _)| *last == won && won != root)
            {
                let file_name = |f: usize| {
                    self.loaded
                        .sources
                        .get(f)
                        .map(|s| s.name.clone())
                        .unwrap_or_default()
                };
                self.warnings.push(
                    Diagnostic::warning(
                        format!(
                            "`{single}` is given by two included files, and the later one's counts"
                        ),
                        Some(span),
                    )
                    .with_note(format!(
                        "{} gives it too; neither file includes the other",
                        file_name(lost)
                    ))
                    .with_note(format!(
                        "give `{single}` in the including file to settle it"
                    )),
                );
            }
        }
        // A later file's `initial` replaces an included one: keep only the initial flag of the last
        // file that declares one (handled in `states`).
        let mut items = keyed;
        for s in singles_order {
            items.push(singles[s]);
        }
        Merged { items }
    }
}

pub(super) fn single_span(item: &Item) -> Span {
    match item {
        Item::Agents { span, .. }
        | Item::Priority { span, .. }
        | Item::End { span, .. }
        | Item::Contacts { span, .. }
        | Item::StartTurn { span, .. }
        | Item::StartNoise { span, .. }
        | Item::Start { span, .. } => span.clone(),
        Item::Model(m) => m.name.span.clone(),
        _ => Span::new(0, 0..0),
    }
}
