//! The naming scheme of a model file (docs/sports.md), checked on the compiled model: each
//! player's elements under its prefix and inside its root body `<prefix>torso`, the same parts for
//! both players in the same order, player 1's root the mirror of player 0's, every actuator driving
//! its own player and bounded by its ctrlrange. Every problem is found in one pass, each naming its
//! element and, where the file's text shows it, its line. `piste.model_file` checks the same scheme
//! in Python and also compares every number of a part with its counterpart's.

use mujoco_rs::prelude::*;
use piste_rules::ModelProblem;

use crate::model::PREFIXES;

/// The part name of a player's root body.
pub const ROOT: &str = "torso";

/// How far a number of player 1's root may be from the mirror of player 0's.
const TOLERANCE: f64 = 1e-9;

/// The kinds of element the scheme names, with their MuJoCo object type.
const KINDS: [(&str, MjtObjBase); 5] = [
    ("body", MjtObjBase::mjOBJ_BODY),
    ("joint", MjtObjBase::mjOBJ_JOINT),
    ("geom", MjtObjBase::mjOBJ_GEOM),
    ("site", MjtObjBase::mjOBJ_SITE),
    ("actuator", MjtObjBase::mjOBJ_ACTUATOR),
];

/// A MuJoCo compile error as a problem, with the line MuJoCo names (`..., line 12, column 5`).
pub fn compile_problem(message: &str) -> ModelProblem {
    let line = message
        .split("line ")
        .nth(1)
        .and_then(|rest| rest.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok());
    ModelProblem {
        // MuJoCo's message spans lines ("...\nElement 'geom', line 17"); a diagnostic's is one.
        message: format!(
            "MuJoCo cannot compile it: {}",
            message.trim().lines().collect::<Vec<_>>().join(", ")
        ),
        line,
    }
}

/// The MJCF tags of an actuator.
const ACTUATOR_TAGS: [&str; 11] = [
    "general",
    "motor",
    "position",
    "velocity",
    "intvelocity",
    "damper",
    "cylinder",
    "muscle",
    "adhesion",
    "plugin",
    "dcmotor",
];

/// The 1-based line of `xml` where the element of `kind` named `name` is written, if it is found
/// (an element of another kind may have the same name: a motor is often named for its joint).
fn line_of(xml: &str, kind: &str, name: &str) -> Option<usize> {
    let tag_at = |at: usize| -> &str {
        let open = xml[..at].rfind('<').map_or(0, |i| i + 1);
        xml[open..at].split_whitespace().next().unwrap_or("")
    };
    let fits = |tag: &str| tag == kind || (kind == "actuator" && ACTUATOR_TAGS.contains(&tag));
    let mut found = None;
    for quoted in [format!("name=\"{name}\""), format!("name='{name}'")] {
        for (at, _) in xml.match_indices(quoted.as_str()) {
            if fits(tag_at(at)) {
                found = Some(found.map_or(at, |f: usize| f.min(at)));
            }
        }
    }
    found.map(|at| xml[..at].matches('\n').count() + 1)
}

/// The prefix's player index where `name` starts with a player's prefix.
fn prefix_of(name: &str) -> Option<usize> {
    PREFIXES.iter().position(|p| name.starts_with(p))
}

struct Model<'a> {
    m: &'a MjModel,
    /// Each body's player (`None`: the arena, the world body included).
    body_owner: Vec<Option<usize>>,
    /// Each player's root body, where it has one that is a child of the world.
    roots: [Option<usize>; 2],
}

impl Model<'_> {
    fn count(&self, kind: MjtObjBase) -> usize {
        let f = self.m.ffi();
        let n = match kind {
            MjtObjBase::mjOBJ_BODY => f.nbody,
            MjtObjBase::mjOBJ_JOINT => f.njnt,
            MjtObjBase::mjOBJ_GEOM => f.ngeom,
            MjtObjBase::mjOBJ_SITE => f.nsite,
            MjtObjBase::mjOBJ_ACTUATOR => f.nu,
            _ => 0,
        };
        n.max(0) as usize
    }

    fn name(&self, kind: MjtObjBase, i: usize) -> &str {
        self.m.id_to_name(kind, i).unwrap_or("")
    }

    /// The body an element is in (for a body, its parent; `None` for an actuator).
    fn body_of(&self, kind: MjtObjBase, i: usize) -> Option<usize> {
        let f = self.m.ffi();
        // SAFETY: i is below the kind's count, which sizes each of these arrays.
        unsafe {
            match kind {
                MjtObjBase::mjOBJ_BODY => Some(*f.body_parentid.add(i) as usize),
                MjtObjBase::mjOBJ_JOINT => Some(*f.jnt_bodyid.add(i) as usize),
                MjtObjBase::mjOBJ_GEOM => Some(*f.geom_bodyid.add(i) as usize),
                MjtObjBase::mjOBJ_SITE => Some(*f.site_bodyid.add(i) as usize),
                _ => None,
            }
        }
    }

    /// The bodies whose parts actuator `a` drives (a joint's, a site's, a body, a tendon's joints
    /// and sites).
    fn driven_bodies(&self, a: usize) -> Vec<usize> {
        let f = self.m.ffi();
        // SAFETY: a < nu; the transmission's id indexes the array of its kind, and a tendon's wraps
        // lie within its address range.
        unsafe {
            let trn = *f.actuator_trntype.add(a);
            let target = *f.actuator_trnid.add(2 * a) as usize;
            if trn == MjtTrn::mjTRN_JOINT as i32 || trn == MjtTrn::mjTRN_JOINTINPARENT as i32 {
                vec![*f.jnt_bodyid.add(target) as usize]
            } else if trn == MjtTrn::mjTRN_SITE as i32 {
                vec![*f.site_bodyid.add(target) as usize]
            } else if trn == MjtTrn::mjTRN_BODY as i32 {
                vec![target]
            } else if trn == MjtTrn::mjTRN_TENDON as i32 {
                let start = *f.tendon_adr.add(target) as usize;
                let n = *f.tendon_num.add(target) as usize;
                (start..start + n)
                    .filter_map(|w| {
                        let (kind, obj) = (*f.wrap_type.add(w), *f.wrap_objid.add(w) as usize);
                        if kind == MjtWrap::mjWRAP_JOINT as i32 {
                            Some(*f.jnt_bodyid.add(obj) as usize)
                        } else if kind == MjtWrap::mjWRAP_SITE as i32 {
                            Some(*f.site_bodyid.add(obj) as usize)
                        } else {
                            None
                        }
                    })
                    .collect()
            } else {
                Vec::new()
            }
        }
    }

    /// The player an element belongs to: its body's, or for an actuator, the one player whose
    /// parts it drives.
    fn owner(&self, kind: MjtObjBase, i: usize) -> Option<usize> {
        match kind {
            MjtObjBase::mjOBJ_BODY => self.body_owner[i],
            MjtObjBase::mjOBJ_ACTUATOR => {
                let mut owners: Vec<Option<usize>> = self
                    .driven_bodies(i)
                    .into_iter()
                    .map(|b| self.body_owner[b])
                    .collect();
                owners.dedup();
                match owners.as_slice() {
                    [one] => *one,
                    _ => None,
                }
            }
            _ => self.body_of(kind, i).and_then(|b| self.body_owner[b]),
        }
    }
}

/// Every way a compiled model file breaks the naming scheme, each naming its element (with its
/// line in `xml` where it is found); empty when it follows the scheme.
pub fn problems(m: &MjModel, xml: &str) -> Vec<ModelProblem> {
    let f = m.ffi();
    let nbody = f.nbody.max(0) as usize;
    let mut out = Vec::new();
    // Each problem with the line of the element it names (`kind`, `name`; an empty name: none).
    let mut say = |message: String, kind: &str, name: &str| {
        out.push(ModelProblem {
            message,
            line: if name.is_empty() {
                None
            } else {
                line_of(xml, kind, name)
            },
        })
    };
    let body_name = |b: usize| m.id_to_name(MjtObjBase::mjOBJ_BODY, b).unwrap_or("");
    let mut roots = [None, None];
    for (p, prefix) in PREFIXES.iter().enumerate() {
        let root = format!("{prefix}{ROOT}");
        match m.name_to_id(MjtObjBase::mjOBJ_BODY, &root) {
            None => say(
                format!(
                    "player {} has no root body `{root}`: a player's root body is named `{prefix}{ROOT}`",
                    player(p)
                ),
                "body",
                "",
            ),
            // SAFETY: b < nbody.
            Some(b) => match unsafe { *f.body_parentid.add(b) } {
                0 => roots[p] = Some(b),
                parent => say(
                    format!(
                        "body `{root}` is inside body `{}`: a player's root body is a child of the world",
                        body_name(parent as usize)
                    ),
                    "body",
                    &root,
                ),
            },
        }
    }
    // SAFETY: b < nbody, and body_rootid holds body ids.
    let body_owner: Vec<Option<usize>> = (0..nbody)
        .map(|b| {
            let r = unsafe { *f.body_rootid.add(b) } as usize;
            roots.iter().position(|&x| x == Some(r)).filter(|_| b > 0)
        })
        .collect();
    let model = Model {
        m,
        body_owner,
        roots,
    };
    // Each player's parts of each kind, without the prefix, in model order, with their ids.
    let mut parts: Vec<[Vec<(String, usize)>; 2]> = vec![[Vec::new(), Vec::new()]; KINDS.len()];
    for (k, (kind, obj)) in KINDS.iter().enumerate() {
        for i in 0..model.count(*obj) {
            if *obj == MjtObjBase::mjOBJ_BODY && i == 0 {
                continue;
            }
            let name = model.name(*obj, i).to_string();
            let (owner, prefix) = (model.owner(*obj, i), prefix_of(&name));
            let place = match model.body_of(*obj, i) {
                Some(_) if *obj == MjtObjBase::mjOBJ_BODY => String::new(),
                Some(0) => " (in the world body)".to_string(),
                Some(b) => format!(" (in body `{}`)", body_name(b)),
                None => String::new(),
            };
            if name.is_empty() {
                say(
                    format!(
                        "{kind} #{i}{place} has no name: every {kind} of a model file is named"
                    ),
                    kind,
                    "",
                );
            } else if prefix.is_some_and(|p| model.roots[p].is_none()) {
                // A player without its root body has that one problem reported, not one per part.
            } else if *obj == MjtObjBase::mjOBJ_ACTUATOR && prefix.is_some() && owner != prefix {
                let driven: Vec<String> = model
                    .driven_bodies(i)
                    .into_iter()
                    .map(|b| format!("`{}`", body_name(b)))
                    .collect();
                let driven = if driven.is_empty() {
                    "nothing".to_string()
                } else {
                    driven.join(", ")
                };
                say(
                    format!(
                        "actuator `{name}` drives {driven}, not a part of {}: a player's actuators drive its own parts",
                        player(prefix.unwrap_or(0))
                    ),
                    "actuator",
                    &name,
                );
            } else if let Some(o) = owner
                && prefix != Some(o)
            {
                say(
                    format!(
                        "{kind} `{name}`{place} is part of {} but not named `{}...`",
                        player(o),
                        PREFIXES[o]
                    ),
                    kind,
                    &name,
                );
            } else if let (None, Some(p)) = (owner, prefix) {
                say(
                    format!(
                        "{kind} `{name}`{place} carries the prefix `{}` but is not inside body `{}{ROOT}`",
                        PREFIXES[p], PREFIXES[p]
                    ),
                    kind,
                    &name,
                );
            }
            if let Some(o) = owner
                && prefix == Some(o)
            {
                parts[k][o].push((name[PREFIXES[o].len()..].to_string(), i));
            }
        }
    }
    let actuators = &parts[KINDS.len() - 1];
    for p in 0..2 {
        if model.roots[p].is_some() && actuators[p].is_empty() {
            say(
                format!(
                    "player {} has no actuator: a player's actuators are its action",
                    player(p)
                ),
                "actuator",
                "",
            );
        }
        for (part, a) in &actuators[p] {
            // SAFETY: a < nu.
            if !unsafe { *f.actuator_ctrllimited.add(*a) } {
                let name = format!("{}{part}", PREFIXES[p]);
                say(
                    format!(
                        "actuator `{name}` has no ctrlrange: a player's action is bounded by its actuators' ctrlrange"
                    ),
                    "actuator",
                    &name,
                );
            }
        }
    }
    for (k, (kind, _)) in KINDS.iter().enumerate() {
        pairing(kind, &parts[k], &mut say);
    }
    if let [Some(l), Some(r)] = model.roots {
        mirror(m, l, r, &mut say);
    }
    out
}

fn player(p: usize) -> &'static str {
    ["left", "right"][p]
}

/// Both players' parts of one kind: the same names, in the same order.
fn pairing(
    kind: &str,
    parts: &[Vec<(String, usize)>; 2],
    say: &mut impl FnMut(String, &str, &str),
) {
    let names = |p: usize| -> Vec<&str> { parts[p].iter().map(|(n, _)| n.as_str()).collect() };
    let (left, right) = (names(0), names(1));
    for (a, b, of, other) in [(0, 1, &left, &right), (1, 0, &right, &left)] {
        for n in of.iter().filter(|n| !other.contains(n)) {
            say(
                format!(
                    "{kind} `{}{n}` has no counterpart `{}{n}`",
                    PREFIXES[a], PREFIXES[b]
                ),
                kind,
                &format!("{}{n}", PREFIXES[a]),
            );
        }
    }
    let common = |of: &[&str], other: &[&str]| -> Vec<String> {
        of.iter()
            .filter(|n| other.contains(n))
            .map(|n| n.to_string())
            .collect()
    };
    let (cl, cr) = (common(&left, &right), common(&right, &left));
    if let Some((x, y)) = cl.iter().zip(&cr).find(|(x, y)| x != y) {
        say(
            format!(
                "the players' {kind}s are in different orders: `{}{x}` is matched by `{}{y}` (parts are paired by their place, so that one policy can play either side)",
                PREFIXES[0], PREFIXES[1]
            ),
            kind,
            &format!("{}{y}", PREFIXES[1]),
        );
    }
}

/// Player 1's root body is player 0's turned 180 degrees about the vertical axis through the
/// centre: (x, y, z) -> (-x, -y, z), its orientation the half turn about z times player 0's.
fn mirror(m: &MjModel, left: usize, right: usize, say: &mut impl FnMut(String, &str, &str)) {
    let f = m.ffi();
    // SAFETY: left, right < nbody; body_pos holds 3 and body_quat 4 numbers a body.
    let (lp, lq, rp, rq) = unsafe {
        let v = |p: *const f64, n: usize, b: usize| -> Vec<f64> {
            (0..n).map(|k| *p.add(n * b + k)).collect()
        };
        (
            v(f.body_pos, 3, left),
            v(f.body_quat, 4, left),
            v(f.body_pos, 3, right),
            v(f.body_quat, 4, right),
        )
    };
    let name = format!("{}{ROOT}", PREFIXES[1]);
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= TOLERANCE);
    let fmt = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{}", x + 0.0))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let pos = [-lp[0], -lp[1], lp[2]];
    if !close(&rp, &pos) {
        say(
            format!(
                "body `{name}` is at {}: the mirror of player 0's root is at {}",
                fmt(&rp),
                fmt(&pos)
            ),
            "body",
            &name,
        );
    }
    // (0, 0, 0, 1) * (w, x, y, z), the half turn about z first.
    let quat = [-lq[3], -lq[2], lq[1], lq[0]];
    let negated: Vec<f64> = quat.iter().map(|x| -x).collect();
    if !(close(&rq, &quat) || close(&rq, &negated)) {
        say(
            format!(
                "body `{name}` has quat {}: the mirror of player 0's root (turned 180 degrees about the vertical) has quat {}",
                fmt(&rq),
                fmt(&quat)
            ),
            "body",
            &name,
        );
    }
}
