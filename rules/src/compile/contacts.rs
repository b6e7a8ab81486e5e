//! Points and contact events: every geom a rule file names, checked against the model's vocabulary.

use std::collections::HashSet;

use crate::ast::{self, AgentRefKind};
use crate::diagnostics::{Diagnostic, Span};
use crate::suggest::closest;

use super::*;

impl<'a> Compiler<'a> {
    pub(super) fn point(&mut self, id: &ast::Ident) -> u16 {
        if let Some(&p) = self.point_index.get(&id.name) {
            return p;
        }
        if let Some(parts) = self.parts.clone()
            && !parts.is_point(&id.name)
        {
            // A model that offers only geoms (fencing's) says so in those words.
            let kinds = if parts.bodies.is_empty() && parts.sites.is_empty() {
                "geom"
            } else {
                "geom, site or body"
            };
            let mut d = Diagnostic::error(
                format!(
                    "unknown point `{}`: the {} model has no such {kinds}",
                    id.name, self.model
                ),
                Some(id.span.clone()),
            );
            if let Some(s) = closest(&id.name, parts.point_names()) {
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
                    "a contact event fires for the player whose parts touch the opponent's geoms",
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
            .map(|n| self.contact_point(n))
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
                self.check_arena_parts(&alt.parts.names, names);
                EventKind::ArenaContact {
                    parts,
                    arena: names.iter().map(|n| n.name.clone()).collect(),
                }
            }
            ast::ContactTarget::Points(g) => {
                self.owner(&g.owner, AgentRefKind::Opponent, "the targets of a contact");
                dup_check(self, &g.names);
                let targets = g.names.iter().map(|n| self.contact_point(n)).collect();
                self.check_touches(&alt.parts.names, &g.names);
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

    /// A point a contact names: MuJoCo reports contacts between geoms, so a body or site of the
    /// model is refused here, in words, rather than when the engine binds the event.
    fn contact_point(&mut self, id: &ast::Ident) -> PointId {
        if let Some(parts) = self.parts.clone()
            && !parts.fencer.contains(&id.name)
            && parts.is_point(&id.name)
        {
            let kind = if parts.sites.contains(&id.name) {
                "site"
            } else {
                "body"
            };
            self.err(
                Diagnostic::error(
                    format!(
                        "`{}` is a {kind} of the {} model, not a geom: a contact is between geoms",
                        id.name, self.model
                    ),
                    Some(id.span.clone()),
                )
                .with_note("a body or site can be measured (`z(self.NAME)`), not touched"),
            );
        }
        PointId(self.point(id))
    }

    /// Each arena part a contact names must be one of the model's, and some part must be able to
    /// touch it.
    fn check_arena_parts(&mut self, fencer: &[ast::Ident], arena: &[ast::Ident]) {
        let Some(model) = self.parts.clone() else {
            return;
        };
        for a in arena {
            if !model.arena.contains(&a.name) {
                let list: Vec<String> = model.arena.iter().map(|n| format!("`{n}`")).collect();
                let mut d = Diagnostic::error(
                    format!(
                        "unknown arena part `{}`: the {} model's arena has {}",
                        a.name,
                        self.model,
                        list.join(", ")
                    ),
                    Some(a.span.clone()),
                );
                // `rail` is too far from `rail_left` for an edit-distance guess, but is what it starts.
                let starting: Vec<String> = model
                    .arena
                    .iter()
                    .filter(|n| n.starts_with(&a.name))
                    .map(|n| format!("`{n}`"))
                    .collect();
                if let Some(s) = closest(&a.name, model.arena.iter().map(String::as_str)) {
                    d = d.with_label(format!("did you mean `{s}`?"));
                } else if !starting.is_empty() {
                    d = d.with_label(format!("did you mean {}?", starting.join(" or ")));
                }
                self.err(d);
                continue;
            }
            let known = fencer.iter().filter(|p| model.fencer.contains(&p.name));
            if known.clone().next().is_some()
                && !known
                    .clone()
                    .any(|p| model.can_touch_arena(&p.name, &a.name))
            {
                let names: Vec<&str> = known.map(|p| p.name.as_str()).collect();
                let w = self.never_fires(&a.span, &names, &format!("arena.{}", a.name));
                self.contact_warnings.push(w);
            }
        }
    }

    /// A target no listed part can touch in the model (no contact pair, no matching collision bits)
    /// makes that part of the event one that never fires: say so, at the target.
    fn check_touches(&mut self, parts: &[ast::Ident], targets: &[ast::Ident]) {
        let Some(model) = self.parts.clone() else {
            return;
        };
        let parts: Vec<&str> = parts
            .iter()
            .map(|p| p.name.as_str())
            .filter(|p| model.fencer.iter().any(|f| f == p))
            .collect();
        if parts.is_empty() {
            return;
        }
        let never: Vec<&ast::Ident> = targets
            .iter()
            .filter(|t| {
                model.fencer.contains(&t.name) && !parts.iter().any(|p| model.can_touch(p, &t.name))
            })
            .collect();
        if let Some(first) = never.first() {
            let names: Vec<&str> = never.iter().map(|t| t.name.as_str()).collect();
            let target = if names.len() == 1 {
                format!("opponent.{}", names[0])
            } else {
                format!("opponent.{{{}}}", names.join(", "))
            };
            let w = self.never_fires(&first.span, &parts, &target);
            self.contact_warnings.push(w);
        }
    }

    fn never_fires(&self, at: &Span, parts: &[&str], target: &str) -> Diagnostic {
        let parts = if parts.len() == 1 {
            format!("self.{}", parts[0])
        } else {
            format!("self.{{{}}}", parts.join(", "))
        };
        Diagnostic::warning(
            format!("the {} model never reports a contact between `{parts}` and `{target}`", self.model),
            Some(at.clone()),
        )
        .with_label(if target.contains('{') { "these contacts never fire" } else { "this contact never fires" })
        .with_note("the model has no contact pair or collision bits for them; an event made only of such contacts never happens")
    }
}
