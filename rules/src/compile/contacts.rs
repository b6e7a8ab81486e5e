//! Points and contact events: every geom a rule file names, checked against the model's vocabulary.

use std::collections::HashSet;

use crate::ast::{self, AgentRefKind};
use crate::diagnostics::Diagnostic;
use crate::suggest::closest;

use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn point(&mut self, id: &ast::Ident) -> u16 {
        if let Some(&p) = self.point_index.get(&id.name) {
            return p;
        }
        if self.model_known && !FENCER_GEOMS.contains(&id.name.as_str()) {
            let mut d = Diagnostic::error(
                format!(
                    "unknown point `{}`: the {} model has no such geom",
                    id.name, self.model
                ),
                Some(id.span.clone()),
            );
            if let Some(s) = closest(&id.name, FENCER_GEOMS.iter().copied()) {
                d = d.with_label(format!("did you mean `{s}`?"));
            }
            self.err(d);
        }
        let p = self.points.len().min(usize::from(u16::MAX)) as u16;
        self.points.push(id.name.clone());
        self.point_index.insert(id.name.clone(), p);
        p
    }

    pub(super) fn owner(&mut self, r: &ast::AgentRef, want: AgentRefKind, what: &str) {
        if r.kind != want {
            let want_s = if want == AgentRefKind::SelfAgent {
                "self"
            } else {
                "opponent"
            };
            self.err(
                Diagnostic::error(
                    format!("{what} must belong to `{want_s}`"),
                    Some(r.span.clone()),
                )
                .with_label(format!("write `{want_s}` here"))
                .with_note(
                    "a contact event fires for the fencer whose parts touch the opponent's geoms",
                ),
            );
        }
    }

    pub(super) fn contact(&mut self, alt: &ast::ContactAlt) -> EventKind {
        self.owner(
            &alt.parts.owner,
            AgentRefKind::SelfAgent,
            "the parts of a contact",
        );
        let parts: Vec<PointId> = alt
            .parts
            .names
            .iter()
            .map(|n| PointId(self.point(n)))
            .collect();
        let dup_check = |c: &mut Self, names: &[ast::Ident]| {
            let mut seen = HashSet::new();
            for n in names {
                if !seen.insert(n.name.as_str()) {
                    c.err(Diagnostic::error(
                        format!("`{}` is listed twice", n.name),
                        Some(n.span.clone()),
                    ));
                }
            }
        };
        dup_check(self, &alt.parts.names);
        match &alt.targets {
            ast::ContactTarget::Arena(names, _) => {
                dup_check(self, names);
                if let Some((lo, _)) = &alt.height {
                    self.err(Diagnostic::error(
                        "a contact with the arena cannot have a height restriction",
                        Some(lo.name.span.clone()),
                    ));
                }
                EventKind::ArenaContact {
                    parts,
                    arena: names.iter().map(|n| n.name.clone()).collect(),
                }
            }
            ast::ContactTarget::Points(g) => {
                self.owner(&g.owner, AgentRefKind::Opponent, "the targets of a contact");
                dup_check(self, &g.names);
                let targets = g.names.iter().map(|n| PointId(self.point(n))).collect();
                let height_between = alt.height.as_ref().map(|(lo, hi)| {
                    self.owner(
                        &lo.owner,
                        AgentRefKind::Opponent,
                        "a height reference point",
                    );
                    self.owner(
                        &hi.owner,
                        AgentRefKind::Opponent,
                        "a height reference point",
                    );
                    (PointId(self.point(&lo.name)), PointId(self.point(&hi.name)))
                });
                EventKind::Contact {
                    parts,
                    targets,
                    height_between,
                }
            }
        }
    }
}
