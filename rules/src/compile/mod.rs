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

mod actions;
mod builtins;
mod contacts;
mod diag;
mod driver;
mod lets;
mod machine;
mod merge;
mod names;
mod priority;
mod terminal;
mod types;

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
    pub(super) fn new(loaded: &'a Loaded, diags: &'a mut Diagnostics) -> Compiler<'a> {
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
}
