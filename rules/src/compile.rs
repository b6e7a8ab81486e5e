//! Syntax trees to a `RuleSet`: merges the files (a later file overrides what it includes), resolves
//! every name, type-checks every expression and checks the state machine, collecting every problem
//! in one pass.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::Arc;

use crate::agent::Agent;
use crate::ast::{self, AgentRefKind, BinOp, Duration, ExprKind, Item, Trigger, UnOp, Who};
use crate::diagnostics::{Diagnostic, Diagnostics, Span};
use crate::expr::{ARef, F1, Len, Node, Op, Red, Ty};
use crate::limits::{MAX_EXPR_NODES, MAX_STEPS};
use crate::params::ParamDecl;
use crate::ruleset::*;
use crate::source::Loaded;
use crate::suggest::closest;

/// Geoms of one fencer in the models piste builds (`foil`, `epee`, `sabre`), without the fencer prefix.
pub const FENCER_GEOMS: &[&str] = &[
    "x_slide",
    "y_slide",
    "shoulder_pan",
    "shoulder_lift",
    "shoulder_turn",
    "upper_arm_roll",
    "upper_arm",
    "elbow_flex",
    "forearm_roll",
    "forearm",
    "wrist_flex",
    "sword_blade",
    "sword_tip",
    "sword_handle",
    "hat",
    "l_eye",
    "r_eye",
    "l_eye_pin",
    "r_eye_pin",
    "target0",
    "target1",
    "target2",
];

/// The sport models piste's engine builds; point names are checked against `FENCER_GEOMS` for these.
pub const KNOWN_MODELS: &[&str] = &["foil", "epee", "sabre"];

/// Names an expression may use without declaring them.
const BUILTIN_NAMES: &[&str] = &["step", "since_entry"];

/// Functions, for suggestions.
const FUNCTIONS: &[&str] = &[
    "exp",
    "abs",
    "sqrt",
    "log",
    "clip",
    "min",
    "max",
    "sum",
    "mean",
    "dist",
    "x",
    "y",
    "z",
    "action",
    "prev",
    "score",
    "running",
    "expired",
    "remaining",
    "recorded",
];

/// Deepest compiled expression (after `let`s are expanded); evaluation and drop recurse over it.
const MAX_COMPILED_DEPTH: usize = 512;

pub fn compile(loaded: Loaded) -> Result<RuleSet, Diagnostics> {
    let sources = Arc::new(loaded.sources.clone());
    let mut diags = Diagnostics {
        errors: loaded.errors.clone(),
        warnings: Vec::new(),
        sources: sources.clone(),
    };
    if diags.has_errors() {
        return Err(diags);
    }
    let mut c = Compiler::new(&loaded, &mut diags);
    let result = c.run();
    let Compiler { warnings, .. } = c;
    for w in warnings {
        diags.push(w);
    }
    // Files in load order, the root last: show the root's problems after its includes'.
    let order = loaded.order.clone();
    diags.sort(|f| order.iter().position(|&x| x == f).unwrap_or(usize::MAX));
    match result {
        Some(mut compiled) if !diags.has_errors() => {
            compiled.sources = sources;
            compiled.hash = loaded.hash();
            compiled.warnings = diags.warnings.clone();
            Ok(RuleSet {
                c: Arc::new(compiled),
            })
        }
        _ => Err(diags),
    }
}

/// Which expression context: what an expression may read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ctx {
    /// Event conditions, reward terms and `let`s: the bodies, the actions, `prev`.
    Measured,
    /// Guards and match rewards: scores, timers, the clock.
    Referee,
}

struct ExprEnv {
    ctx: Ctx,
    /// Whether `self` means a fencer here.
    me_ok: bool,
    /// Why not, for the error message.
    me_why: &'static str,
}

struct Compiler<'a> {
    loaded: &'a Loaded,
    diags: &'a mut Diagnostics,
    warnings: Vec<Diagnostic>,
    agents: [String; 2],
    model: String,
    model_known: bool,
    params: Vec<ParamDecl>,
    param_index: HashMap<String, usize>,
    lets: Vec<(ast::Ident, &'a ast::Expr)>,
    let_index: HashMap<String, usize>,
    let_cache: Vec<Option<Option<Node>>>,
    let_active: Vec<bool>,
    timers: Vec<String>,
    timer_index: HashMap<String, usize>,
    event_index: HashMap<String, usize>,
    points: Vec<String>,
    point_index: HashMap<String, u16>,
    prev_exprs: Vec<Node>,
    nodes: usize,
    node_budget_reported: bool,
    me_used: bool,
    /// A rule named a state that does not exist (reported), so the state graph is incomplete.
    unknown_target: bool,
}

/// A declaration that counts after overrides: which file and where in the merged order.
struct Merged<'a> {
    items: Vec<(usize, &'a Item)>,
}

impl<'a> Compiler<'a> {
    fn new(loaded: &'a Loaded, diags: &'a mut Diagnostics) -> Compiler<'a> {
        Compiler {
            loaded,
            diags,
            warnings: Vec::new(),
            agents: [String::new(), String::new()],
            model: String::new(),
            model_known: false,
            params: Vec::new(),
            param_index: HashMap::new(),
            lets: Vec::new(),
            let_index: HashMap::new(),
            let_cache: Vec::new(),
            let_active: Vec::new(),
            timers: Vec::new(),
            timer_index: HashMap::new(),
            event_index: HashMap::new(),
            points: Vec::new(),
            point_index: HashMap::new(),
            prev_exprs: Vec::new(),
            nodes: 0,
            node_budget_reported: false,
            me_used: false,
            unknown_target: false,
        }
    }

    fn err(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn root_file(&self) -> usize {
        *self.loaded.order.last().unwrap_or(&0)
    }

    fn where_(&self, span: &Span) -> String {
        let Some(f) = self.loaded.sources.get(span.file) else {
            return String::new();
        };
        let start = span.range.start.min(f.text.len());
        let line = f.text[..start].matches('\n').count() + 1;
        let col = f.text[..start].rfind('\n').map_or(start, |i| start - i - 1) + 1;
        format!("{}:{line}:{col}", f.name)
    }

    fn text_of(&self, span: &Span) -> String {
        self.loaded
            .sources
            .get(span.file)
            .and_then(|f| f.text.get(span.range.clone()))
            .unwrap_or("")
            .to_string()
    }

    /// Merges the files: keyed declarations override by name (keeping the position of the first),
    /// singletons (`agents`, `model`, `priority`, `end after`, `at start`) take the last file's.
    fn merge(&mut self) -> Merged<'a> {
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
            let file_name = |f: usize| self.loaded.sources.get(f).map(|s| s.name.clone()).unwrap_or_default();
            self.warnings.push(
                Diagnostic::warning(
                    format!("{ns} `{name}` is defined by two included files, and the later one's counts"),
                    span,
                )
                .with_label(format!("this one, from {}", file_name(won)))
                .with_note(format!("{} defines it too; neither file includes the other", file_name(lost)))
                .with_note(format!("declare `{name}` in the including file to settle it")),
            );
        }
        for (single, span, lost, won) in single_clashes {
            if singles.get(single).is_some_and(|(last, _)| *last == won && won != root) {
                let file_name = |f: usize| self.loaded.sources.get(f).map(|s| s.name.clone()).unwrap_or_default();
                self.warnings.push(
                    Diagnostic::warning(format!("`{single}` is given by two included files, and the later one's counts"), Some(span))
                        .with_note(format!("{} gives it too; neither file includes the other", file_name(lost)))
                        .with_note(format!("give `{single}` in the including file to settle it")),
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

    fn run(&mut self) -> Option<Compiled> {
        let merged = self.merge();
        let items = &merged.items;

        // ---- agents and model ----
        let mut have_agents = false;
        let mut have_model = false;
        for (_, item) in items {
            match item {
                Item::Agents { names, .. } => {
                    have_agents = true;
                    if names[0].name == names[1].name {
                        self.err(
                            Diagnostic::error(
                                "the two agents need different names",
                                Some(names[1].span.clone()),
                            )
                            .with_label(format!("`{}` again", names[1].name)),
                        );
                    }
                    self.agents = [names[0].name.clone(), names[1].name.clone()];
                }
                Item::Model(m) => {
                    have_model = true;
                    self.model = m.name.clone();
                    self.model_known = KNOWN_MODELS.contains(&m.name.as_str());
                    if !self.model_known {
                        let mut d = Diagnostic::warning(
                            format!(
                                "model `{}` is not one piste builds; point names are not checked",
                                m.name
                            ),
                            Some(m.span.clone()),
                        );
                        if let Some(s) = closest(&m.name, KNOWN_MODELS.iter().copied()) {
                            d = d.with_label(format!("did you mean `{s}`?"));
                        }
                        self.warnings.push(d);
                    }
                }
                _ => {}
            }
        }
        let root = self.root_file();
        let root_span = Some(Span::new(root, 0..0));
        if !have_agents {
            self.err(
                Diagnostic::error("the rule set names no agents", root_span.clone())
                    .with_note("add a line such as `agents left, right`"),
            );
        }
        if !have_model {
            self.err(
                Diagnostic::error("the rule set names no model", root_span.clone())
                    .with_note("add a line such as `model foil`"),
            );
        }

        // ---- namespaces: params, lets, timers, events ----
        for (_, item) in items {
            match item {
                Item::Param { name, value, .. } => {
                    self.param_index
                        .insert(name.name.clone(), self.params.len());
                    self.params.push(ParamDecl {
                        name: name.name.clone(),
                        default: *value,
                        span: name.span.clone(),
                        counts_steps: false,
                    });
                }
                Item::Let { name, expr } => {
                    self.let_index.insert(name.name.clone(), self.lets.len());
                    self.lets.push((name.clone(), expr));
                }
                Item::Timer(name) => {
                    self.timer_index
                        .insert(name.name.clone(), self.timers.len());
                    self.timers.push(name.name.clone());
                }
                Item::Event { name, .. } => {
                    self.event_index
                        .insert(name.name.clone(), self.event_index.len());
                }
                _ => {}
            }
        }
        self.let_cache = vec![None; self.lets.len()];
        self.let_active = vec![false; self.lets.len()];
        self.check_name_clashes(items);

        // ---- events ----
        let mut events: Vec<EventDecl> = Vec::new();
        let mut alternatives: Vec<EventDecl> = Vec::new();
        let declared_events = self.event_index.len();
        for (_, item) in items {
            if let Item::Event { name, body } = item {
                let id = events.len();
                let kind = match body {
                    ast::EventBody::Condition(e) => {
                        let env = ExprEnv {
                            ctx: Ctx::Measured,
                            me_ok: true,
                            me_why: "",
                        };
                        let node = self.expr_of(e, &env, Ty::Bool, "an event condition");
                        let node = node.unwrap_or(Node {
                            ty: Ty::Bool,
                            op: Op::Const(0.0),
                        });
                        let uses_measure = node.uses_measure(&self.prev_exprs);
                        EventKind::Condition(Condition {
                            node,
                            uses_measure,
                            text: self.text_of(&e.span),
                        })
                    }
                    ast::EventBody::Contacts(alts) if alts.len() == 1 => self.contact(&alts[0]),
                    ast::EventBody::Contacts(alts) => {
                        let mut ids = Vec::new();
                        for (k, alt) in alts.iter().enumerate() {
                            let child = declared_events + alternatives.len();
                            ids.push(EventId(child as u16));
                            let kind = self.contact(alt);
                            alternatives.push(EventDecl {
                                name: format!("{}.{}", name.name, k + 1),
                                kind,
                                parent: Some(EventId(id as u16)),
                                span: Some(alt.span.clone()),
                            });
                        }
                        EventKind::AnyOf(ids)
                    }
                };
                events.push(EventDecl {
                    name: name.name.clone(),
                    kind,
                    parent: None,
                    span: Some(name.span.clone()),
                });
            }
        }
        events.extend(alternatives);
        if events.len() > usize::from(u16::MAX) {
            self.err(Diagnostic::error("too many events", root_span.clone()));
        }

        // ---- lets (checked even where unused) and reward terms ----
        for i in 0..self.lets.len() {
            self.let_node(i, None);
        }
        let mut terms = Vec::new();
        for (_, item) in items {
            if let Item::Term {
                penalty,
                name,
                weight,
                expr,
                span,
            } = item
            {
                let env = ExprEnv {
                    ctx: Ctx::Measured,
                    me_ok: true,
                    me_why: "",
                };
                let node = self.expr_of(expr, &env, Ty::Num, "a reward term");
                let weight_index = match self.param_index.get(&weight.name) {
                    Some(&i) => i,
                    None => {
                        self.unknown_param(weight);
                        0
                    }
                };
                terms.push(RewardTermDecl {
                    name: name.name.clone(),
                    weight: weight.name.clone(),
                    penalty: *penalty,
                    text: self.text_of(&expr.span),
                    weight_index,
                    expr: node.unwrap_or(Node {
                        ty: Ty::Num,
                        op: Op::Const(0.0),
                    }),
                    span: span.clone(),
                });
            }
        }

        // ---- singletons: at start, end after, priority ----
        let mut start_actions = Vec::new();
        let mut end_after = Dur::Steps(0);
        let mut priority_item = None;
        for (_, item) in items {
            match item {
                Item::Start { actions, .. } => {
                    start_actions =
                        self.actions(actions, false, "`at start` happens before any fencer acts");
                }
                Item::End { after, .. } => end_after = self.duration(after),
                Item::Priority { names, span } => priority_item = Some((names, span)),
                _ => {}
            }
        }
        let priority = self.priority(priority_item, &events, root_span.clone());

        // ---- states ----
        let (states, instances, causes, initial) = self.states(items, &events);

        if self.nodes > MAX_EXPR_NODES && !self.node_budget_reported {
            self.err(Diagnostic::error(
                format!("the rule set's expressions expand to more than {MAX_EXPR_NODES} nodes"),
                root_span,
            ));
        }
        let param_names: Arc<[String]> = self.params.iter().map(|p| p.name.clone()).collect();
        Some(Compiled {
            sources: Arc::new(Vec::new()),
            root_name: self
                .loaded
                .sources
                .get(root)
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            hash: [0; 32],
            agents: self.agents.clone(),
            model: self.model.clone(),
            params: self.params.clone(),
            param_names,
            points: self.points.clone(),
            events,
            timers: self.timers.clone(),
            terms,
            states,
            instances,
            causes,
            priority,
            start_actions,
            end_after,
            initial: initial?,
            prev_exprs: std::mem::take(&mut self.prev_exprs),
            warnings: Vec::new(),
        })
    }

    fn check_name_clashes(&mut self, items: &[(usize, &'a Item)]) {
        // Events and timers are both triggers (`on NAME`); parameters, lets, timers, agents and the
        // built-in names are all bare names in expressions.
        let mut spaces: HashMap<String, (&'static str, Span)> = HashMap::new();
        for (i, a) in self.agents.clone().iter().enumerate() {
            if !a.is_empty() {
                let span = items
                    .iter()
                    .find_map(|(_, it)| match it {
                        Item::Agents { names, .. } => Some(names[i].span.clone()),
                        _ => None,
                    })
                    .expect("agents were declared");
                spaces.insert(a.clone(), ("agent", span));
            }
        }
        for (_, item) in items {
            let (kind, id) = match item {
                Item::Param { name, .. } => ("parameter", name),
                Item::Let { name, .. } => ("let", name),
                Item::Timer(name) => ("timer", name),
                Item::Event { name, .. } => ("event", name),
                _ => continue,
            };
            if BUILTIN_NAMES.contains(&id.name.as_str()) && kind != "event" {
                self.err(Diagnostic::error(
                    format!("`{}` is a built-in name and cannot be a {kind}", id.name),
                    Some(id.span.clone()),
                ));
                continue;
            }
            if let Some((other, other_span)) = spaces.get(&id.name) {
                let note = format!("the {other} is declared at {}", self.where_(other_span));
                self.err(
                    Diagnostic::error(
                        format!(
                            "`{}` is both {} and {}",
                            id.name,
                            article(other),
                            article(kind)
                        ),
                        Some(id.span.clone()),
                    )
                    .with_note(note),
                );
                continue;
            }
            spaces.insert(id.name.clone(), (kind, id.span.clone()));
        }
    }

    // ---- points and contacts ----

    fn point(&mut self, id: &ast::Ident) -> u16 {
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

    fn owner(&mut self, r: &ast::AgentRef, want: AgentRefKind, what: &str) {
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

    fn contact(&mut self, alt: &ast::ContactAlt) -> EventKind {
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

    // ---- parameters, durations, actions ----

    fn unknown_param(&mut self, id: &ast::Ident) {
        let mut d = Diagnostic::error(
            format!("unknown parameter `{}`", id.name),
            Some(id.span.clone()),
        );
        if let Some(s) = closest(&id.name, self.param_index.keys().map(String::as_str)) {
            d = d.with_label(format!("did you mean `{s}`?"));
        }
        self.err(d);
    }

    fn duration(&mut self, d: &Duration) -> Dur {
        match d {
            Duration::Steps(n, span) => {
                if *n > u64::from(MAX_STEPS) {
                    self.err(Diagnostic::error(
                        format!("{n} steps is more than the {MAX_STEPS} a duration may have"),
                        Some(span.clone()),
                    ));
                    return Dur::Steps(0);
                }
                Dur::Steps(*n as u32)
            }
            Duration::Param(id) => match self.param_index.get(&id.name).copied() {
                Some(i) => {
                    let p = &mut self.params[i];
                    if !p.counts_steps {
                        p.counts_steps = true;
                        let v = p.default;
                        if v < 0.0 || v.fract() != 0.0 || v > f64::from(MAX_STEPS) {
                            let span = p.span.clone();
                            let name = p.name.clone();
                            self.err(
                                Diagnostic::error(
                                    format!(
                                        "parameter `{name}` counts steps, so its default must be a whole number from 0 to {MAX_STEPS}, not {v}"
                                    ),
                                    Some(span),
                                )
                                .with_note(format!("it is used as a step count at {}", self.where_(&id.span))),
                            );
                        }
                    }
                    Dur::Param(i)
                }
                None => {
                    self.unknown_param(id);
                    Dur::Steps(0)
                }
            },
        }
    }

    fn timer(&mut self, id: &ast::Ident) -> usize {
        match self.timer_index.get(&id.name) {
            Some(&t) => t,
            None => {
                let mut d = Diagnostic::error(
                    format!("unknown timer `{}`", id.name),
                    Some(id.span.clone()),
                );
                if let Some(s) = closest(&id.name, self.timer_index.keys().map(String::as_str)) {
                    d = d.with_label(format!("did you mean `{s}`?"));
                } else if self.timers.is_empty() {
                    d = d.with_note(format!("declare it with `timer {}`", id.name));
                }
                self.err(d);
                0
            }
        }
    }

    fn aref(&mut self, r: &ast::AgentRef, me_ok: bool, me_why: &str) -> ARef {
        match &r.kind {
            AgentRefKind::SelfAgent | AgentRefKind::Opponent => {
                if !me_ok {
                    let word = if r.kind == AgentRefKind::SelfAgent {
                        "self"
                    } else {
                        "opponent"
                    };
                    self.err(
                        Diagnostic::error(
                            format!("`{word}` means no fencer here"),
                            Some(r.span.clone()),
                        )
                        .with_note(me_why.to_string())
                        .with_note(format!(
                            "name a fencer instead: `{}` or `{}`",
                            self.agents[0], self.agents[1]
                        )),
                    );
                }
                self.me_used = true;
                if r.kind == AgentRefKind::SelfAgent {
                    ARef::Me
                } else {
                    ARef::Other
                }
            }
            AgentRefKind::Named(n) => match self.agents.iter().position(|a| a == n) {
                Some(i) => ARef::Fixed(Agent::from_index(i).expect("two agents")),
                None => {
                    let mut d =
                        Diagnostic::error(format!("unknown fencer `{n}`"), Some(r.span.clone()));
                    if let Some(s) = closest(n, self.agents.iter().map(String::as_str)) {
                        d = d.with_label(format!("did you mean `{s}`?"));
                    } else {
                        d = d.with_note(format!(
                            "the fencers are `self`, `opponent`, `{}` and `{}`",
                            self.agents[0], self.agents[1]
                        ));
                    }
                    self.err(d);
                    ARef::Fixed(Agent::Left)
                }
            },
        }
    }

    fn who(&mut self, w: &Who, me_ok: bool, me_why: &str) -> WhoC {
        match w {
            Who::Both(_) => WhoC::Both,
            Who::Agent(r) => WhoC::One(self.aref(r, me_ok, me_why)),
        }
    }

    fn actions(&mut self, actions: &[ast::Action], me_ok: bool, me_why: &str) -> Vec<CAction> {
        let mut out = Vec::new();
        for a in actions {
            out.push(match a {
                ast::Action::Start {
                    timer, duration, ..
                } => {
                    let t = self.timer(timer);
                    CAction::Start(t, self.duration(duration))
                }
                ast::Action::Stop { timer, .. } => CAction::Stop(self.timer(timer)),
                ast::Action::Score { who, amount, span } => {
                    if *amount > u64::from(u32::MAX) {
                        self.err(Diagnostic::error(
                            "a score step must fit in 32 bits",
                            Some(span.clone()),
                        ));
                    }
                    CAction::Score(
                        self.who(who, me_ok, me_why),
                        (*amount).min(u64::from(u32::MAX)) as u32,
                    )
                }
                ast::Action::Record { who, .. } => CAction::Record(self.aref(who, me_ok, me_why)),
                ast::Action::OnGuard(_) => CAction::OnGuard,
            });
        }
        out
    }

    // ---- priority ----

    fn priority(
        &mut self,
        item: Option<(&Vec<ast::Ident>, &Span)>,
        events: &[EventDecl],
        root_span: Option<Span>,
    ) -> Vec<Src> {
        let mut all: Vec<(String, Src)> = events
            .iter()
            .enumerate()
            .filter(|(_, e)| e.parent.is_none())
            .map(|(i, e)| (e.name.clone(), Src::Event(EventId(i as u16))))
            .collect();
        all.extend(
            self.timers
                .iter()
                .enumerate()
                .map(|(i, t)| (t.clone(), Src::Timer(i))),
        );
        let Some((names, span)) = item else {
            if all.len() > 1 {
                let list: Vec<String> = all.iter().map(|(n, _)| n.clone()).collect();
                self.err(
                    Diagnostic::error(
                        "the rule set has several events and timers but no `priority`",
                        root_span,
                    )
                    .with_note(format!(
                        "state the order in which one step applies them, e.g. `priority {}`",
                        list.join(" > ")
                    )),
                );
            }
            return all.into_iter().map(|(_, s)| s).collect();
        };
        let mut out = Vec::new();
        let mut seen = HashSet::new();
        for n in names {
            match all.iter().find(|(name, _)| name == &n.name) {
                Some((_, src)) => {
                    if !seen.insert(n.name.clone()) {
                        self.err(Diagnostic::error(
                            format!("`{}` appears twice in `priority`", n.name),
                            Some(n.span.clone()),
                        ));
                    } else {
                        out.push(*src);
                    }
                }
                None => {
                    let mut d = Diagnostic::error(
                        format!("unknown event or timer `{}` in `priority`", n.name),
                        Some(n.span.clone()),
                    );
                    if let Some(s) = closest(&n.name, all.iter().map(|(n, _)| n.as_str())) {
                        d = d.with_label(format!("did you mean `{s}`?"));
                    }
                    self.err(d);
                }
            }
        }
        let missing: Vec<String> = all
            .iter()
            .filter(|(n, _)| !seen.contains(n))
            .map(|(n, _)| format!("`{n}`"))
            .collect();
        // An event a file adds to an included sport whose `priority` it does not restate: the mistake
        // is in that file, so point at the event's declaration, with a note at the included line.
        let mut elsewhere = Vec::new();
        for e in events.iter().filter(|e| e.parent.is_none() && !seen.contains(&e.name)) {
            if let Some(at) = &e.span
                && at.file != span.file
            {
                elsewhere.push((e.name.clone(), at.clone()));
            }
        }
        for (name, at) in &elsewhere {
            let note = format!("the `priority` in effect is at {}", self.where_(span));
            self.err(
                Diagnostic::error(format!("event `{name}` has no place in `priority`"), Some(at.clone()))
                    .with_label("declared here")
                    .with_note(note)
                    .with_note(format!("restate it in this file with `{name}` in it, e.g. `priority {} > {name}`", names.iter().map(|n| n.name.as_str()).collect::<Vec<_>>().join(" > "))),
            );
        }
        let missing: Vec<String> =
            missing.into_iter().filter(|m| !elsewhere.iter().any(|(n, _)| format!("`{n}`") == *m)).collect();
        if !missing.is_empty() {
            self.err(
                Diagnostic::error(
                    format!("`priority` leaves out {}", missing.join(", ")),
                    Some(span.clone()),
                )
                .with_note("every event and timer must be placed, so that same-step order is never a guess"),
            );
        }
        out
    }

    // ---- states ----

    #[allow(clippy::type_complexity)]
    fn states(
        &mut self,
        items: &[(usize, &'a Item)],
        events: &[EventDecl],
    ) -> (Vec<CState>, Vec<StateInst>, Vec<String>, Option<StateId>) {
        let decls: Vec<(usize, &ast::StateDecl)> = items
            .iter()
            .filter_map(|(f, it)| match it {
                Item::State(s) => Some((*f, s)),
                _ => None,
            })
            .collect();
        let by_name: HashMap<&str, usize> = decls
            .iter()
            .enumerate()
            .map(|(i, (_, s))| (s.name.name.as_str(), i))
            .collect();
        let root = self.root_file();
        let file_rank = |f: usize| self.loaded.order.iter().position(|&x| x == f).unwrap_or(0);

        // The initial state: the one from the latest file that declares one.
        let initial_decl = decls
            .iter()
            .enumerate()
            .filter(|(_, (_, s))| s.initial)
            .max_by_key(|(_, (f, _))| file_rank(*f))
            .map(|(i, _)| i);
        if initial_decl.is_none() {
            self.err(
                Diagnostic::error(
                    "the rule set has no initial state",
                    Some(Span::new(root, 0..0)),
                )
                .with_note("mark one state `initial`, e.g. `initial state idle { ... }`"),
            );
        }

        // Instances and their ids.
        let mut states = Vec::new();
        let mut instances = Vec::new();
        let mut causes: Vec<String> = Vec::new();
        for (i, (f, s)) in decls.iter().enumerate() {
            let base = instances.len() as u16;
            if s.per_fencer {
                for a in Agent::BOTH {
                    let an = &self.agents[a.index()];
                    instances.push(StateInst {
                        name: format!("{}({an})", s.name.name),
                        decl: i,
                        owner: Some(a),
                    });
                }
            } else {
                instances.push(StateInst {
                    name: s.name.name.clone(),
                    decl: i,
                    owner: None,
                });
            }
            if s.per_fencer && s.initial && Some(i) == initial_decl {
                self.err(Diagnostic::error(
                    "the initial state cannot be a per-fencer state",
                    Some(s.name.span.clone()),
                ));
            }
            let cause = s
                .causes
                .first()
                .map(|c| match causes.iter().position(|x| x == &c.name) {
                    Some(k) => CauseId(k as u16),
                    None => {
                        causes.push(c.name.clone());
                        CauseId((causes.len() - 1) as u16)
                    }
                });
            states.push(CState {
                name: s.name.name.clone(),
                per_fencer: s.per_fencer,
                terminal: s.terminal,
                reachable: false,
                from_include: *f != root,
                base,
                winner: None,
                cause,
                outcome: None,
                rewards: None,
                rewards_relative: false,
                rules: Vec::new(),
                span: s.name.span.clone(),
            });
        }
        if instances.len() > usize::from(u16::MAX) {
            self.err(Diagnostic::error(
                "too many states",
                Some(Span::new(root, 0..0)),
            ));
        }

        // Outcomes, rewards and rules of each block.
        let files: Vec<usize> = decls.iter().map(|(f, _)| *f).collect();
        let f_of = |i: usize| &files[i];
        for (i, (_, s)) in decls.iter().enumerate() {
            let me_why_plain =
                "this state is not a per-fencer state; write it `state NAME(self)` to make it one";
            if s.terminal {
                match s.winners.len() {
                    0 => self.err(
                        Diagnostic::error(
                            format!("terminal state `{}` says no winner", s.name.name),
                            Some(s.name.span.clone()),
                        )
                        .with_note(
                            "add `winner self`, `winner opponent`, `winner none` or `winner NAME`",
                        ),
                    ),
                    1 => {}
                    _ => self.err(Diagnostic::error(
                        "`winner` is given twice",
                        Some(s.winners[1].1.clone()),
                    )),
                }
                if let Some((Some(w), _)) = s.winners.first() {
                    states[i].winner = Some(self.aref(w, s.per_fencer, me_why_plain));
                }
                match s.causes.len() {
                    0 => self.err(
                        Diagnostic::error(
                            format!("terminal state `{}` gives no cause", s.name.name),
                            Some(s.name.span.clone()),
                        )
                        .with_note("add a line such as `cause touch`"),
                    ),
                    1 => {}
                    _ => self.err(Diagnostic::error(
                        "`cause` is given twice",
                        Some(s.causes[1].span.clone()),
                    )),
                }
                states[i].outcome = self.outcome(s, *f_of(i), me_why_plain);
                if let Some((r, relative)) = self.rewards(s, me_why_plain) {
                    states[i].rewards = Some(r);
                    states[i].rewards_relative = relative;
                }
            } else {
                for (_, span) in &s.winners {
                    self.err(Diagnostic::error(
                        "only a terminal state has a winner",
                        Some(span.clone()),
                    ));
                }
                for c in &s.causes {
                    self.err(Diagnostic::error(
                        "only a terminal state has a cause",
                        Some(c.span.clone()),
                    ));
                }
                for (_, span) in &s.outcomes {
                    self.err(Diagnostic::error(
                        "only a terminal state has an outcome",
                        Some(span.clone()),
                    ));
                }
                for r in &s.rewards {
                    self.err(
                        Diagnostic::error("only a terminal state pays match rewards", Some(r.span.clone()))
                            .with_note("mark the state `terminal`, or pay shaped rewards with `bonus`/`penalty` terms"),
                    );
                }
            }
            let mut rules = Vec::new();
            for r in &s.rules {
                if let Some(cr) = self.rule(r, s, &by_name, &decls, events) {
                    rules.push(cr);
                }
            }
            states[i].rules = rules;
        }

        // Reachability from the initial state.
        if let Some(init) = initial_decl {
            let mut queue = VecDeque::from([init]);
            states[init].reachable = true;
            while let Some(i) = queue.pop_front() {
                let targets: Vec<usize> = states[i]
                    .rules
                    .iter()
                    .filter_map(|r| r.target.map(|t| t.decl))
                    .collect();
                for t in targets {
                    if !states[t].reachable {
                        states[t].reachable = true;
                        queue.push_back(t);
                    }
                }
            }
            for st in &states {
                // States of an included file may be left unused by a variant with its own machine.
                if !st.reachable && !st.from_include {
                    self.err(
                        Diagnostic::error(
                            format!("state `{}` can never be entered", st.name),
                            Some(st.span.clone()),
                        )
                        .with_note("no transition from the initial state leads here"),
                    );
                }
            }
        }
        self.check_every_state_can_end(&states);
        let initial = initial_decl.map(|i| StateId(states[i].base));
        (states, instances, causes, initial)
    }

    /// A terminal state's outcome: its own `outcome` line; else that of the state of the same name in
    /// an included file (a variant that redefines a shipped terminal state keeps its outcome); else
    /// one derived from its winner (a winner: `win`; `winner none`: `draw`), with a warning.
    fn outcome(&mut self, s: &ast::StateDecl, file: usize, me_why: &'static str) -> Option<COutcome> {
        if let Some((_, span)) = s.outcomes.get(1) {
            self.err(Diagnostic::error("`outcome` is given twice", Some(span.clone())));
        }
        let winner = s.winners.first().map(|(w, _)| w.is_some());
        let (kind, span) = match s.outcomes.first() {
            Some((k, span)) => (k.clone(), span.clone()),
            None => match self.included_outcome(&s.name.name, file) {
                Some(k) => (k, s.name.span.clone()),
                None => {
                    let (k, word) = match winner {
                        Some(true) => (ast::OutcomeKind::Win, "win"),
                        _ => (ast::OutcomeKind::Draw, "draw"),
                    };
                    if winner.is_some() {
                        self.warnings.push(
                            Diagnostic::warning(
                                format!("terminal state `{}` declares no outcome; it counts as `outcome {word}`, from its winner", s.name.name),
                                Some(s.name.span.clone()),
                            )
                            .with_note("say it: `outcome win`, `outcome draw`, `outcome foul` or `outcome timeout`"),
                        );
                    }
                    (k, s.name.span.clone())
                }
            },
        };
        match (&kind, winner) {
            (ast::OutcomeKind::Win, Some(false)) => {
                self.err(
                    Diagnostic::error("`outcome win` needs a winner, but this state says `winner none`", Some(span)).with_note("name the winner (`winner self`), or declare `outcome draw`, `outcome foul` or `outcome timeout`"),
                );
                return None;
            }
            (ast::OutcomeKind::Draw | ast::OutcomeKind::Timeout | ast::OutcomeKind::Foul(_), Some(true)) => {
                self.err(
                    Diagnostic::error("only `outcome win` has a winner; this state names one", Some(span)).with_note("write `winner none`, or declare `outcome win`"),
                );
                return None;
            }
            _ => {}
        }
        Some(match kind {
            ast::OutcomeKind::Win => COutcome::Win,
            ast::OutcomeKind::Draw => COutcome::Draw,
            ast::OutcomeKind::Timeout => COutcome::Timeout,
            ast::OutcomeKind::Foul(None) if s.per_fencer => COutcome::Foul(WhoC::One(ARef::Me)),
            ast::OutcomeKind::Foul(None) => COutcome::Foul(WhoC::Both),
            ast::OutcomeKind::Foul(Some(w)) => COutcome::Foul(self.who(&w, s.per_fencer, me_why)),
        })
    }

    /// The outcome declared by the latest other file's state named `name`, if any.
    fn included_outcome(&self, name: &str, file: usize) -> Option<ast::OutcomeKind> {
        let mut found = None;
        for &f in &self.loaded.order {
            if f == file {
                continue;
            }
            let Some(ast) = self.loaded.asts[f].as_ref() else { continue };
            for item in &ast.items {
                if let Item::State(st) = item
                    && st.name.name == name
                    && let Some((k, _)) = st.outcomes.first()
                {
                    found = Some(k.clone());
                }
            }
        }
        found
    }

    /// A reachable state from which no chain of transitions (on events, timers or `when`s, whichever
    /// may fire) leads to a terminal state would run its episode forever: the engine's step cap would
    /// end it, but the rule file is wrong, so say so. A walk backwards from the terminal states.
    fn check_every_state_can_end(&mut self, states: &[CState]) {
        if self.unknown_target {
            return; // the graph has a hole already reported; a dead end here would be its echo
        }
        let mut into: Vec<Vec<usize>> = vec![Vec::new(); states.len()];
        for (i, st) in states.iter().enumerate() {
            for r in &st.rules {
                if let Some(t) = r.target {
                    into[t.decl].push(i);
                }
            }
        }
        let mut can_end: Vec<bool> = states.iter().map(|s| s.terminal).collect();
        let mut queue: VecDeque<usize> = (0..states.len()).filter(|&i| can_end[i]).collect();
        while let Some(t) = queue.pop_front() {
            for &i in &into[t] {
                if !can_end[i] {
                    can_end[i] = true;
                    queue.push_back(i);
                }
            }
        }
        for (i, st) in states.iter().enumerate() {
            if st.reachable && !can_end[i] {
                self.err(
                    Diagnostic::error(format!("state `{}` can never end", st.name), Some(st.span.clone()))
                        .with_label("no transition from here leads to a terminal state")
                        .with_note("an episode that enters it would run until the engine's step cap; add a rule such as `on clock -> timeout`"),
                );
            }
        }
    }

    fn rewards(&mut self, s: &ast::StateDecl, me_why: &'static str) -> Option<([Node; 2], bool)> {
        if s.rewards.is_empty() {
            self.err(
                Diagnostic::error(format!("terminal state `{}` pays no match rewards", s.name.name), Some(s.name.span.clone()))
                    .with_note("add a line such as `reward self win_reward, opponent lose_reward` or `reward both 0`"),
            );
            return None;
        }
        let mut slots: [Option<Node>; 2] = [None, None];
        let mut complete = true;
        for r in &s.rewards {
            for (who, e) in &r.shares {
                let env = ExprEnv {
                    ctx: Ctx::Referee,
                    me_ok: s.per_fencer,
                    me_why,
                };
                let node = self.expr_of(e, &env, Ty::Num, "a match reward");
                let span = match who {
                    Who::Both(sp) => sp.clone(),
                    Who::Agent(a) => a.span.clone(),
                };
                let targets: Vec<usize> = match self.who(who, s.per_fencer, me_why) {
                    WhoC::Both => vec![0, 1],
                    // Relative to the state's fencer: slot 0 = self, 1 = opponent for per-fencer
                    // states; the referee maps them. For fixed agents the slot is the agent index.
                    WhoC::One(ARef::Me) => vec![0],
                    WhoC::One(ARef::Other) => vec![1],
                    WhoC::One(ARef::Fixed(a)) => vec![a.index()],
                };
                for t in targets {
                    if slots[t].is_some() {
                        self.err(Diagnostic::error(
                            "this fencer's reward is given twice",
                            Some(span.clone()),
                        ));
                        complete = false;
                    }
                    slots[t] = node.clone();
                }
                if node.is_none() {
                    complete = false;
                }
            }
        }
        // Mixing `self` with fixed names would make slot meaning ambiguous.
        let relative = s.rewards.iter().flat_map(|r| &r.shares).any(|(w, _)| {
            matches!(w, Who::Agent(a) if matches!(a.kind, AgentRefKind::SelfAgent | AgentRefKind::Opponent))
        });
        let fixed =
            s.rewards.iter().flat_map(|r| &r.shares).any(
                |(w, _)| matches!(w, Who::Agent(a) if matches!(a.kind, AgentRefKind::Named(_))),
            );
        if relative && fixed {
            self.err(Diagnostic::error(
                "name the fencers either as `self`/`opponent` or by name, not both",
                Some(s.rewards[0].span.clone()),
            ));
            return None;
        }
        let [a, b] = slots;
        match (a, b) {
            (Some(a), Some(b)) if complete => Some(([a, b], relative)),
            (a, _) => {
                if complete {
                    let missing = if a.is_none() {
                        "the first fencer (`self`)"
                    } else {
                        "the second fencer (`opponent`)"
                    };
                    let missing = if relative || !fixed {
                        missing.to_string()
                    } else {
                        format!(
                            "`{}`",
                            if a.is_none() {
                                &self.agents[0]
                            } else {
                                &self.agents[1]
                            }
                        )
                    };
                    self.err(Diagnostic::error(
                        format!(
                            "terminal state `{}` gives no match reward to {missing}",
                            s.name.name
                        ),
                        Some(s.rewards[0].span.clone()),
                    ));
                }
                None
            }
        }
    }

    fn rule(
        &mut self,
        r: &ast::Rule,
        s: &ast::StateDecl,
        by_name: &HashMap<&str, usize>,
        decls: &[(usize, &ast::StateDecl)],
        events: &[EventDecl],
    ) -> Option<CRule> {
        let mut cr = CRule {
            source: None,
            by: None,
            when: None,
            guard: None,
            actions: Vec::new(),
            target: None,
            for_each: false,
        };
        let (me_ok, me_why): (bool, &'static str) = match &r.trigger {
            Trigger::On { source, by } => {
                let src = if let Some(&e) = self.event_index.get(&source.name) {
                    Some(Src::Event(EventId(e as u16)))
                } else if let Some(&t) = self.timer_index.get(&source.name) {
                    Some(Src::Timer(t))
                } else {
                    let names = events
                        .iter()
                        .filter(|e| e.parent.is_none())
                        .map(|e| e.name.as_str())
                        .chain(self.timers.iter().map(String::as_str));
                    let mut d = Diagnostic::error(
                        format!("unknown event or timer `{}`", source.name),
                        Some(source.span.clone()),
                    );
                    if let Some(sug) = closest(&source.name, names) {
                        d = d.with_label(format!("did you mean `{sug}`?"));
                    }
                    self.err(d);
                    None
                };
                cr.source = src;
                let is_timer = matches!(src, Some(Src::Timer(_)));
                if let Some(b) = by {
                    if is_timer {
                        self.err(Diagnostic::error(
                            "a timer's expiry belongs to no fencer; drop `by`",
                            Some(b.span.clone()),
                        ));
                    } else if !s.per_fencer && !matches!(b.kind, AgentRefKind::Named(_)) {
                        self.err(
                            Diagnostic::error("`by self` or `by opponent` needs a per-fencer state", Some(b.span.clone()))
                                .with_note("in a plain state `self` already is the fencer of the event; name a fencer to filter"),
                        );
                    } else {
                        cr.by = Some(self.aref(b, true, ""));
                    }
                }
                if s.per_fencer {
                    (true, "")
                } else if is_timer {
                    (
                        false,
                        "a timer's expiry belongs to no fencer, and this state is not a per-fencer state",
                    )
                } else {
                    (true, "")
                }
            }
            Trigger::When(_) => (true, ""),
        };
        self.me_used = false;
        if let Trigger::When(e) = &r.trigger {
            let env = ExprEnv {
                ctx: Ctx::Referee,
                me_ok,
                me_why,
            };
            cr.when = self.expr_of(e, &env, Ty::Bool, "a `when` condition");
        }
        if let Some(g) = &r.guard {
            let env = ExprEnv {
                ctx: Ctx::Referee,
                me_ok,
                me_why,
            };
            cr.guard = self.expr_of(g, &env, Ty::Bool, "a guard");
        }
        cr.actions = self.actions(&r.actions, me_ok, me_why);
        if let Some(t) = &r.target {
            match by_name.get(t.state.name.as_str()) {
                None => {
                    self.unknown_target = true;
                    let mut d = Diagnostic::error(
                        format!("unknown state `{}`", t.state.name),
                        Some(t.state.span.clone()),
                    );
                    if let Some(sug) = closest(&t.state.name, by_name.keys().copied()) {
                        d = d.with_label(format!("did you mean `{sug}`?"));
                    }
                    self.err(d);
                }
                Some(&decl) => {
                    let target = decls[decl].1;
                    let arg = match (&t.arg, target.per_fencer) {
                        (Some(a), true) => Some(self.aref(a, me_ok, me_why)),
                        (None, true) => {
                            self.err(
                                Diagnostic::error(
                                    format!(
                                        "state `{}` is per fencer: say for whom",
                                        target.name.name
                                    ),
                                    Some(t.span.clone()),
                                )
                                .with_label(format!(
                                    "write `{}(self)` or `{}(opponent)`",
                                    target.name.name, target.name.name
                                )),
                            );
                            None
                        }
                        (Some(a), false) => {
                            self.err(Diagnostic::error(
                                format!(
                                    "state `{}` is not per fencer and takes no fencer",
                                    target.name.name
                                ),
                                Some(a.span.clone()),
                            ));
                            None
                        }
                        (None, false) => None,
                    };
                    if s.terminal && !target.terminal {
                        self.err(
                            Diagnostic::error(
                                format!("terminal state `{}` cannot lead to the non-terminal state `{}`", s.name.name, target.name.name),
                                Some(t.span.clone()),
                            )
                            .with_note("once decided, a match stays decided; only its outcome may still change"),
                        );
                    }
                    cr.target = Some(CTarget { decl, arg });
                }
            }
        }
        cr.for_each = matches!(r.trigger, Trigger::When(_)) && !s.per_fencer && self.me_used;
        Some(cr)
    }

    // ---- expressions ----

    fn expr_of(&mut self, e: &ast::Expr, env: &ExprEnv, want: Ty, what: &str) -> Option<Node> {
        let n = self.expr(e, env)?;
        if n.ty != want {
            self.err(
                Diagnostic::error(
                    format!(
                        "{what} must be {}, but this is {}",
                        want.describe(),
                        n.ty.describe()
                    ),
                    Some(e.span.clone()),
                )
                .with_label(n.ty.describe().to_string()),
            );
            return None;
        }
        if depth(&n) > MAX_COMPILED_DEPTH {
            self.err(Diagnostic::error(
                format!("this expression nests deeper than {MAX_COMPILED_DEPTH} levels once its `let`s are expanded"),
                Some(e.span.clone()),
            ));
            return None;
        }
        Some(n)
    }

    fn count(&mut self, n: usize) -> bool {
        self.nodes = self.nodes.saturating_add(n);
        self.nodes <= MAX_EXPR_NODES
    }

    fn let_node(&mut self, i: usize, use_span: Option<&Span>) -> Option<Node> {
        if let Some(done) = &self.let_cache[i] {
            return done.clone();
        }
        if !self.let_active[i] {
            self.expand_lets_used_by(i);
        }
        if self.let_active[i] {
            let (name, _) = &self.lets[i];
            let span = use_span.cloned().unwrap_or_else(|| name.span.clone());
            self.err(Diagnostic::error(
                format!(
                    "`let {}` refers to itself, directly or through other `let`s",
                    name.name
                ),
                Some(span),
            ));
            return None;
        }
        self.let_active[i] = true;
        let expr = self.lets[i].1;
        let env = ExprEnv {
            ctx: Ctx::Measured,
            me_ok: true,
            me_why: "",
        };
        let mut n = self.expr(expr, &env);
        self.let_active[i] = false;
        // Every `let` used inside was checked already, so this recursion is bounded by the parse-time
        // depth cap plus MAX_COMPILED_DEPTH.
        if let Some(node) = &n {
            let d = depth(node);
            if d > MAX_COMPILED_DEPTH {
                let (name, _) = &self.lets[i];
                let span = name.span.clone();
                self.err(Diagnostic::error(
                    format!("`let {}` nests deeper than {MAX_COMPILED_DEPTH} levels once the `let`s it uses are expanded", name.name),
                    Some(span),
                ));
                n = None;
            }
        }
        self.let_cache[i] = Some(n.clone());
        n
    }

    /// Compiles every `let` that `let i` uses, directly or not, dependencies first, with an explicit
    /// stack: a chain of thousands of `let`s, each using the one before, would otherwise recurse once
    /// per link through `expr` and `let_node` and overflow the stack. Afterwards compiling `let i`
    /// finds each `let` it names already compiled (or on the stack: a cycle, reported there).
    fn expand_lets_used_by(&mut self, i: usize) {
        let mut stack: Vec<(usize, Vec<usize>, usize)> = Vec::new();
        let deps = self.lets_named_in(self.lets[i].1);
        self.let_active[i] = true;
        stack.push((i, deps, 0));
        while let Some((j, deps, k)) = stack.last_mut() {
            if let Some(&d) = deps.get(*k) {
                *k += 1;
                if self.let_cache[d].is_none() && !self.let_active[d] {
                    let dd = self.lets_named_in(self.lets[d].1);
                    self.let_active[d] = true;
                    stack.push((d, dd, 0));
                }
                continue;
            }
            let j = *j;
            stack.pop();
            self.let_active[j] = false;
            if j != i {
                self.let_node(j, None);
            }
        }
    }

    /// The `let`s an expression names, in the order the compiler meets them, each once.
    fn lets_named_in(&self, e: &ast::Expr) -> Vec<usize> {
        fn walk(c: &Compiler<'_>, e: &ast::Expr, out: &mut Vec<usize>) {
            match &e.kind {
                ExprKind::Name(n) => {
                    if matches!(n.as_str(), "step" | "since_entry") || c.param_index.contains_key(n) {
                        return;
                    }
                    if let Some(&i) = c.let_index.get(n)
                        && !out.contains(&i)
                    {
                        out.push(i);
                    }
                }
                ExprKind::Unary(_, x) => walk(c, x, out),
                ExprKind::Binary(_, l, r) => {
                    walk(c, l, out);
                    walk(c, r, out);
                }
                ExprKind::Call { args, .. } => args.iter().for_each(|a| walk(c, a, out)),
                ExprKind::Number(_) | ExprKind::Agent(_) | ExprKind::Point(_) => {}
            }
        }
        // The parser caps an expression's depth (limits::MAX_EXPR_DEPTH), so this walk is shallow.
        let mut out = Vec::new();
        walk(self, e, &mut out);
        out
    }

    fn expr(&mut self, e: &ast::Expr, env: &ExprEnv) -> Option<Node> {
        if !self.count(1) {
            if !self.node_budget_reported {
                self.node_budget_reported = true;
                self.err(Diagnostic::error(
                    format!(
                        "the rule set's expressions expand to more than {MAX_EXPR_NODES} nodes"
                    ),
                    Some(e.span.clone()),
                ));
            }
            return None;
        }
        let span = &e.span;
        match &e.kind {
            ExprKind::Number(v) => Some(Node {
                ty: Ty::Num,
                op: Op::Const(*v),
            }),
            ExprKind::Name(n) => self.name(n, span, env),
            ExprKind::Agent(kind) => {
                let r = ast::AgentRef {
                    kind: kind.clone(),
                    span: span.clone(),
                };
                let a = self.aref(&r, env.me_ok, env.me_why);
                Some(Node {
                    ty: Ty::Agent,
                    op: agent_marker(a),
                })
            }
            ExprKind::Point(g) => {
                if env.ctx == Ctx::Referee {
                    self.no_bodies(span, "a point");
                    return None;
                }
                let owner = self.aref(&g.owner, env.me_ok, env.me_why);
                let ids: Vec<u16> = g.names.iter().map(|n| self.point(n)).collect();
                if g.set {
                    Some(Node {
                        ty: Ty::Points(ids.len()),
                        op: Op::PointSet(owner, ids),
                    })
                } else {
                    Some(Node {
                        ty: Ty::Point,
                        op: Op::Point(owner, ids[0]),
                    })
                }
            }
            ExprKind::Unary(op, x) => {
                let x = self.expr(x, env)?;
                match op {
                    UnOp::Neg => match x.ty {
                        Ty::Num | Ty::Nums(_) => Some(Node {
                            ty: x.ty,
                            op: Op::Neg(Box::new(x)),
                        }),
                        t => self
                            .type_err(span, format!("`-` needs a number, found {}", t.describe())),
                    },
                    UnOp::Not => match x.ty {
                        Ty::Bool => Some(Node {
                            ty: Ty::Bool,
                            op: Op::Not(Box::new(x)),
                        }),
                        t => self.type_err(
                            span,
                            format!("`not` needs a truth value, found {}", t.describe()),
                        ),
                    },
                }
            }
            ExprKind::Binary(op, l, r) => {
                let l = self.expr(l, env);
                let r = self.expr(r, env);
                let (l, r) = (l?, r?);
                self.binary(*op, l, r, span)
            }
            ExprKind::Call { name, args } => self.call(name, args, span, env),
        }
    }

    fn type_err(&mut self, span: &Span, msg: String) -> Option<Node> {
        self.err(Diagnostic::error(
            format!("type error: {msg}"),
            Some(span.clone()),
        ));
        None
    }

    fn no_bodies(&mut self, span: &Span, what: &str) {
        self.err(
            Diagnostic::error(
                format!("{what} reads the bodies, which a guard or a match reward cannot see"),
                Some(span.clone()),
            )
            .with_note("measure bodies in an `event NAME = when ...` or a `bonus`/`penalty` term"),
        );
    }

    fn name(&mut self, n: &str, span: &Span, env: &ExprEnv) -> Option<Node> {
        match n {
            "step" => {
                return Some(Node {
                    ty: Ty::Num,
                    op: Op::Step,
                });
            }
            "since_entry" => {
                if env.ctx == Ctx::Measured {
                    self.err(
                        Diagnostic::error("`since_entry` is a property of the match state, which only guards can read", Some(span.clone())),
                    );
                    return None;
                }
                return Some(Node {
                    ty: Ty::Num,
                    op: Op::SinceEntry,
                });
            }
            _ => {}
        }
        if let Some(&i) = self.param_index.get(n) {
            return Some(Node {
                ty: Ty::Num,
                op: Op::Param(i),
            });
        }
        if let Some(&i) = self.let_index.get(n) {
            if env.ctx == Ctx::Referee {
                self.err(
                    Diagnostic::error(format!("`{n}` is a `let` over the bodies, which a guard or a match reward cannot see"), Some(span.clone())),
                );
                return None;
            }
            let node = self.let_node(i, Some(span))?;
            if !self.count(size(&node)) {
                return None;
            }
            return Some(node);
        }
        if let Some(&t) = self.timer_index.get(n) {
            return Some(Node {
                ty: Ty::Timer,
                op: Op::Running(t),
            });
        }
        if let Some(i) = self.agents.iter().position(|a| a == n) {
            return Some(Node {
                ty: Ty::Agent,
                op: agent_marker(ARef::Fixed(Agent::from_index(i).expect("two agents"))),
            });
        }
        let mut candidates: Vec<&str> = self.param_index.keys().map(String::as_str).collect();
        candidates.extend(self.let_index.keys().map(String::as_str));
        candidates.extend(BUILTIN_NAMES.iter().copied());
        let mut d = Diagnostic::error(format!("unknown name `{n}`"), Some(span.clone()));
        if let Some(s) = closest(n, candidates) {
            d = d.with_label(format!("did you mean `{s}`?"));
        } else {
            d = d.with_note("a bare name is a parameter, a `let`, `step` or `since_entry`");
        }
        self.err(d);
        None
    }

    fn binary(&mut self, op: BinOp, l: Node, r: Node, span: &Span) -> Option<Node> {
        let sym = op.symbol();
        match op {
            BinOp::And | BinOp::Or => {
                if l.ty != Ty::Bool || r.ty != Ty::Bool {
                    let bad = if l.ty != Ty::Bool { l.ty } else { r.ty };
                    return self.type_err(
                        span,
                        format!("`{sym}` joins truth values, found {}", bad.describe()),
                    );
                }
                Some(Node {
                    ty: Ty::Bool,
                    op: Op::Bin(op, Box::new(l), Box::new(r)),
                })
            }
            BinOp::Lt | BinOp::Le | BinOp::Gt | BinOp::Ge | BinOp::Eq | BinOp::Ne => {
                if l.ty != Ty::Num || r.ty != Ty::Num {
                    let bad = if l.ty != Ty::Num { l.ty } else { r.ty };
                    return self.type_err(
                        span,
                        format!("`{sym}` compares numbers, found {}", bad.describe()),
                    );
                }
                Some(Node {
                    ty: Ty::Bool,
                    op: Op::Bin(op, Box::new(l), Box::new(r)),
                })
            }
            _ => {
                let ty = match (l.ty, r.ty) {
                    (Ty::Num, Ty::Num) => Ty::Num,
                    (Ty::Nums(n), Ty::Num) | (Ty::Num, Ty::Nums(n)) => Ty::Nums(n),
                    (Ty::Nums(Len::Fixed(a)), Ty::Nums(Len::Fixed(b))) if a == b => {
                        Ty::Nums(Len::Fixed(a))
                    }
                    (Ty::Nums(_), Ty::Nums(_)) => {
                        return self.type_err(
                            span,
                            format!(
                                "`{sym}` between two lists needs both of the same fixed length"
                            ),
                        );
                    }
                    (Ty::Point | Ty::Points(_), _) | (_, Ty::Point | Ty::Points(_)) => {
                        return self.type_err(
                            span,
                            format!("points have no `{sym}`; use dist(), x(), y() or z()"),
                        );
                    }
                    (a, b) => {
                        let bad = if matches!(a, Ty::Num | Ty::Nums(_)) {
                            b
                        } else {
                            a
                        };
                        return self.type_err(
                            span,
                            format!("`{sym}` needs numbers, found {}", bad.describe()),
                        );
                    }
                };
                Some(Node {
                    ty,
                    op: Op::Bin(op, Box::new(l), Box::new(r)),
                })
            }
        }
    }

    fn call(
        &mut self,
        name: &ast::Ident,
        args: &[ast::Expr],
        span: &Span,
        env: &ExprEnv,
    ) -> Option<Node> {
        let f = name.name.as_str();
        let measured_only = matches!(f, "dist" | "x" | "y" | "z" | "action" | "prev");
        let referee_only = matches!(
            f,
            "score" | "running" | "expired" | "remaining" | "recorded"
        );
        if !FUNCTIONS.contains(&f) {
            let mut d =
                Diagnostic::error(format!("unknown function `{f}`"), Some(name.span.clone()));
            if let Some(s) = closest(f, FUNCTIONS.iter().copied()) {
                d = d.with_label(format!("did you mean `{s}`?"));
            }
            self.err(d);
            return None;
        }
        if measured_only && env.ctx == Ctx::Referee {
            self.no_bodies(span, &format!("`{f}`"));
            return None;
        }
        if referee_only && env.ctx == Ctx::Measured {
            self.err(Diagnostic::error(
                format!(
                    "`{f}` reads the match state, which only guards and match rewards can read"
                ),
                Some(span.clone()),
            ));
            return None;
        }
        let arity = |c: &mut Self, lo: usize, hi: usize| -> bool {
            if args.len() < lo || args.len() > hi {
                let want = if lo == hi {
                    format!("{lo}")
                } else if hi == usize::MAX {
                    format!("at least {lo}")
                } else {
                    format!("{lo} or {hi}")
                };
                c.err(Diagnostic::error(
                    format!(
                        "`{f}` takes {want} argument{}, found {}",
                        if hi == 1 { "" } else { "s" },
                        args.len()
                    ),
                    Some(span.clone()),
                ));
                false
            } else {
                true
            }
        };
        match f {
            "exp" | "abs" | "sqrt" | "log" => {
                if !arity(self, 1, 1) {
                    return None;
                }
                let x = self.expr(&args[0], env)?;
                let g = match f {
                    "exp" => F1::Exp,
                    "abs" => F1::Abs,
                    "sqrt" => F1::Sqrt,
                    _ => F1::Log,
                };
                match x.ty {
                    Ty::Num | Ty::Nums(_) => Some(Node {
                        ty: x.ty,
                        op: Op::F1(g, Box::new(x)),
                    }),
                    t => self.type_err(
                        &args[0].span,
                        format!("`{f}` needs a number, found {}", t.describe()),
                    ),
                }
            }
            "clip" => {
                if !arity(self, 3, 3) {
                    return None;
                }
                let x = self.expr(&args[0], env);
                let lo = self.expr(&args[1], env);
                let hi = self.expr(&args[2], env);
                let (x, lo, hi) = (x?, lo?, hi?);
                if !matches!(x.ty, Ty::Num | Ty::Nums(_)) {
                    return self.type_err(
                        &args[0].span,
                        format!("`clip` limits a number, found {}", x.ty.describe()),
                    );
                }
                if lo.ty != Ty::Num || hi.ty != Ty::Num {
                    return self.type_err(span, "`clip`'s bounds must be numbers".to_string());
                }
                Some(Node {
                    ty: x.ty,
                    op: Op::Clip(Box::new(x), Box::new(lo), Box::new(hi)),
                })
            }
            "min" | "max" | "sum" | "mean" => {
                if !arity(self, 1, usize::MAX) {
                    return None;
                }
                let mut nodes = Vec::new();
                let mut ok = true;
                for a in args {
                    match self.expr(a, env) {
                        Some(n) => nodes.push((n, a.span.clone())),
                        None => ok = false,
                    }
                }
                if !ok {
                    return None;
                }
                let all_points = nodes
                    .iter()
                    .all(|(n, _)| matches!(n.ty, Ty::Point | Ty::Points(_)));
                if f == "mean" && all_points {
                    return Some(Node {
                        ty: Ty::Point,
                        op: Op::Centroid(nodes.into_iter().map(|(n, _)| n).collect()),
                    });
                }
                for (n, sp) in &nodes {
                    if !matches!(n.ty, Ty::Num | Ty::Nums(_)) {
                        let hint = if matches!(n.ty, Ty::Point | Ty::Points(_)) {
                            "; `mean` of points only gives their centre"
                        } else {
                            ""
                        };
                        return self.type_err(
                            sp,
                            format!(
                                "`{f}` takes numbers or lists of numbers, found {}{hint}",
                                n.ty.describe()
                            ),
                        );
                    }
                }
                let red = match f {
                    "min" => Red::Min,
                    "max" => Red::Max,
                    "sum" => Red::Sum,
                    _ => Red::Mean,
                };
                Some(Node {
                    ty: Ty::Num,
                    op: Op::Reduce(red, nodes.into_iter().map(|(n, _)| n).collect()),
                })
            }
            "dist" => {
                if !arity(self, 2, 2) {
                    return None;
                }
                let a = self.expr(&args[0], env);
                let b = self.expr(&args[1], env);
                let (a, b) = (a?, b?);
                let ty = match (a.ty, b.ty) {
                    (Ty::Point, Ty::Point) => Ty::Num,
                    (Ty::Point, Ty::Points(n)) | (Ty::Points(n), Ty::Point) => {
                        Ty::Nums(Len::Fixed(n))
                    }
                    (Ty::Points(n), Ty::Points(m)) if n == m => Ty::Nums(Len::Fixed(n)),
                    (Ty::Points(_), Ty::Points(_)) => {
                        return self.type_err(
                            span,
                            "`dist` between two point sets needs sets of the same size".to_string(),
                        );
                    }
                    (x, y) => {
                        let bad = if matches!(x, Ty::Point | Ty::Points(_)) {
                            y
                        } else {
                            x
                        };
                        return self.type_err(
                            span,
                            format!("`dist` measures between points, found {}", bad.describe()),
                        );
                    }
                };
                Some(Node {
                    ty,
                    op: Op::Dist(Box::new(a), Box::new(b)),
                })
            }
            "x" | "y" | "z" => {
                if !arity(self, 1, 1) {
                    return None;
                }
                let p = self.expr(&args[0], env)?;
                let axis = match f {
                    "x" => 0,
                    "y" => 1,
                    _ => 2,
                };
                let ty = match p.ty {
                    Ty::Point => Ty::Num,
                    Ty::Points(n) => Ty::Nums(Len::Fixed(n)),
                    t => {
                        return self.type_err(
                            &args[0].span,
                            format!("`{f}` takes a point, found {}", t.describe()),
                        );
                    }
                };
                Some(Node {
                    ty,
                    op: Op::Coord(axis, Box::new(p)),
                })
            }
            "action" => {
                if !arity(self, 1, 2) {
                    return None;
                }
                let a = self.agent_arg(&args[0], env)?;
                if args.len() == 1 {
                    return Some(Node {
                        ty: Ty::Nums(Len::Dynamic),
                        op: Op::Action(a),
                    });
                }
                match &args[1].kind {
                    ExprKind::Number(v) if *v >= 0.0 && v.fract() == 0.0 && *v < 1e6 => {
                        Some(Node { ty: Ty::Num, op: Op::ActionAt(a, *v as usize) })
                    }
                    _ => self.type_err(&args[1].span, "`action`'s index must be a whole number written out (0 for the first control)".to_string()),
                }
            }
            "prev" => {
                if !arity(self, 1, 1) {
                    return None;
                }
                let x = self.expr(&args[0], env)?;
                if x.ty != Ty::Num {
                    return self.type_err(
                        &args[0].span,
                        format!("`prev` remembers a number, found {}", x.ty.describe()),
                    );
                }
                let slot = self.prev_exprs.len();
                self.prev_exprs.push(x);
                Some(Node {
                    ty: Ty::Num,
                    op: Op::Prev(slot),
                })
            }
            "score" | "recorded" => {
                if !arity(self, 1, 1) {
                    return None;
                }
                let a = self.agent_arg(&args[0], env)?;
                if f == "score" {
                    Some(Node {
                        ty: Ty::Num,
                        op: Op::Score(a),
                    })
                } else {
                    Some(Node {
                        ty: Ty::Bool,
                        op: Op::Recorded(a),
                    })
                }
            }
            "running" | "expired" | "remaining" => {
                if !arity(self, 1, 1) {
                    return None;
                }
                let t = match &args[0].kind {
                    ExprKind::Name(n) => {
                        let id = ast::Ident {
                            name: n.clone(),
                            span: args[0].span.clone(),
                        };
                        self.timer(&id)
                    }
                    _ => {
                        return self.type_err(&args[0].span, format!("`{f}` takes a timer's name"));
                    }
                };
                Some(match f {
                    "running" => Node {
                        ty: Ty::Bool,
                        op: Op::Running(t),
                    },
                    "expired" => Node {
                        ty: Ty::Bool,
                        op: Op::Expired(t),
                    },
                    _ => Node {
                        ty: Ty::Num,
                        op: Op::Remaining(t),
                    },
                })
            }
            _ => None,
        }
    }

    fn agent_arg(&mut self, e: &ast::Expr, env: &ExprEnv) -> Option<ARef> {
        let n = self.expr(e, env)?;
        match (n.ty, &n.op) {
            (Ty::Agent, Op::Score(a)) => Some(*a),
            (t, _) => self
                .type_err(
                    &e.span,
                    format!(
                        "expected a fencer (`self`, `opponent` or a name), found {}",
                        t.describe()
                    ),
                )
                .map(|_| ARef::Me),
        }
    }
}

/// A fencer as an argument: carried in a `Score` op, read back by `agent_arg`.
fn agent_marker(a: ARef) -> Op {
    Op::Score(a)
}

fn article(word: &str) -> String {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        format!("an {word}")
    } else {
        format!("a {word}")
    }
}

fn single_span(item: &Item) -> Span {
    match item {
        Item::Agents { span, .. }
        | Item::Priority { span, .. }
        | Item::End { span, .. }
        | Item::Start { span, .. } => span.clone(),
        Item::Model(m) => m.span.clone(),
        _ => Span::new(0, 0..0),
    }
}

fn children(n: &Node) -> Vec<&Node> {
    match &n.op {
        Op::Neg(x) | Op::Not(x) | Op::F1(_, x) | Op::Coord(_, x) => vec![x],
        Op::Bin(_, a, b) | Op::Dist(a, b) => vec![a, b],
        Op::Clip(a, b, c) => vec![a, b, c],
        Op::Reduce(_, v) | Op::Centroid(v) => v.iter().collect(),
        _ => Vec::new(),
    }
}

fn depth(n: &Node) -> usize {
    1 + children(n).into_iter().map(depth).max().unwrap_or(0)
}

fn size(n: &Node) -> usize {
    1 + children(n).into_iter().map(size).sum::<usize>()
}
