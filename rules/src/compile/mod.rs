//! Syntax trees to a `RuleSet`: merges the files (a later file overrides what it includes), resolves
//! every name, type-checks every expression and checks the state machine, collecting every problem
//! in one pass.

use std::collections::HashMap;
use std::sync::Arc;

use crate::ast::{self, Item};
use crate::diagnostics::{Diagnostic, Diagnostics};
use crate::expr::Node;
use crate::params::ParamDecl;
use crate::ruleset::*;
use crate::source::Loaded;
use crate::vocabulary::{ModelParts, Vocabulary};

mod actions;
mod asymmetry;
mod builtins;
mod contacts;
mod diag;
mod driver;
mod lets;
mod machine;
mod merge;
mod model_file;
mod names;
mod priority;
mod terminal;
mod types;
mod vars;

pub(crate) use actions::steps_in_range;

const MAX_COMPILED_DEPTH: usize = 512;

/// Compiles loaded files; with a vocabulary, every point, arena part and contact is checked against the
/// model the file names.
pub fn compile(loaded: Loaded, vocab: Option<&Vocabulary>) -> Result<RuleSet, Diagnostics> {
    let sources = Arc::new(loaded.sources.clone());
    let mut diags = Diagnostics {
        errors: loaded.errors.clone(),
        warnings: Vec::new(),
        sources: sources.clone(),
    };
    if diags.has_errors() {
        return Err(diags);
    }
    let mut c = Compiler::new(&loaded, vocab, &mut diags);
    let result = c.run();
    let Compiler {
        warnings,
        contact_warnings,
        ..
    } = c;
    for w in &contact_warnings {
        diags.push(w.clone());
    }
    for w in warnings {
        diags.push(w);
    }
    // Files in load order, the root last: show the root's problems after its includes'.
    let order = loaded.order.clone();
    diags.sort(|f| order.iter().position(|&x| x == f).unwrap_or(usize::MAX));
    match result {
        Some(mut compiled) if !diags.has_errors() => {
            compiled.sources = sources;
            compiled.hash = loaded.hash(compiled.model_file.as_ref().map(|f| f.text.as_str()));
            compiled.warnings = diags.warnings.clone();
            compiled.contact_warnings = contact_warnings;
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
    /// The models an engine builds, if the caller gave them.
    vocab: Option<&'a Vocabulary>,
    /// Contacts the model never reports (kept apart so that engine builds can repeat them).
    contact_warnings: Vec<Diagnostic>,
    /// The parts of the model the file names, if the vocabulary has it (or read its model file).
    parts: Option<Arc<ModelParts>>,
    /// The model file a `model "PATH"` line names, once read.
    model_file: Option<ModelFile>,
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
    prev_offsets: Vec<usize>,
    prev_len: usize,
    vars: Vec<VarDecl>,
    var_index: HashMap<String, usize>,
    draws: bool,
    /// Whether an expression reads the order of a step's events (`first`), and whether the rule
    /// being compiled has an event whose order it could read.
    reads_order: bool,
    order_ok: bool,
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
    pub(super) fn new(
        loaded: &'a Loaded,
        vocab: Option<&'a Vocabulary>,
        diags: &'a mut Diagnostics,
    ) -> Compiler<'a> {
        Compiler {
            loaded,
            diags,
            warnings: Vec::new(),
            agents: [String::new(), String::new()],
            model: String::new(),
            vocab,
            parts: None,
            model_file: None,
            contact_warnings: Vec::new(),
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
            prev_offsets: Vec::new(),
            prev_len: 0,
            vars: Vec::new(),
            var_index: HashMap::new(),
            draws: false,
            reads_order: false,
            order_ok: false,
            nodes: 0,
            node_budget_reported: false,
            me_used: false,
            unknown_target: false,
        }
    }
}
