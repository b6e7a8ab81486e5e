//! The rule file's events bound to the model: every name resolved to an id once, when a match is built.
//! Contacts become events after every physics substep through a table indexed by geom pair, so the
//! step loop never compares names.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use piste_rules::{Agent, Event, EventId, EventKind, Measure, PointId, RuleSet};

use crate::error::SimError;
use crate::layout::{Layout, PointRef};
use crate::model::SportModel;

/// Which events fired this step, per fencer (bit i: event i), and the substep in which each first
/// did (what `first(...)` in a rule file compares).
#[derive(Debug, Clone, Copy)]
pub struct Seen {
    bits: [u64; 2],
    first: [[u8; 64]; 2],
}

#[derive(Debug, Clone)]
struct Candidate {
    event: u16,
    attacker: Agent,
    /// The defender's two points whose heights bound the contact point, if the event restricts height.
    height: Option<(PointRef, PointRef)>,
}

/// A rule set's events and points resolved against one model.
#[derive(Debug)]
pub struct EventBinding {
    n_events: usize,
    /// Per PointId, the point of each fencer.
    points: Vec<[PointRef; 2]>,
    ngeom: usize,
    /// For geom pair (g1, g2): the range of `candidates` to check (start, end).
    pair_index: Vec<(u32, u32)>,
    candidates: Vec<Candidate>,
    model: Arc<MjModel>,
    warnings: Vec<String>,
}

impl EventBinding {
    /// Resolves every point and contact of `rules` in `model`; a missing name is an error here.
    pub fn bind(rules: &RuleSet, model: &SportModel) -> Result<EventBinding, SimError> {
        let m = &model.mj;
        let events = rules.events();
        if events.len() > 64 {
            return Err(SimError::TooManyEvents {
                declared: events.len(),
                max: 64,
            });
        }
        let unbound = |place: &str, name: &str| {
            let known = geom_names(m);
            let hint = closest(name, &known)
                .map(|s| format!("; did you mean `{s}`?"))
                .unwrap_or_default();
            SimError::UnboundName {
                place: place.to_string(),
                name: name.to_string(),
                sport: model.sport.clone(),
                hint,
            }
        };
        let mut points = Vec::with_capacity(rules.points().len());
        for name in rules.points() {
            let resolve =
                |agent| Layout::point(m, agent, name).ok_or_else(|| unbound("the rule file", name));
            points.push([resolve(0)?, resolve(1)?]);
        }
        let ngeom = m.ffi().ngeom as usize;
        let mut per_pair: Vec<Vec<Candidate>> = vec![Vec::new(); ngeom * ngeom];
        let mut never = Vec::new();
        for (e, decl) in events.iter().enumerate() {
            if let EventKind::ArenaContact { parts, arena } = &decl.kind {
                // A fencer's part against a geom of the arena itself (the floor, a rail).
                for attacker in Agent::BOTH {
                    for name in arena {
                        let g2 = m
                            .name_to_id(MjtObjBase::mjOBJ_GEOM, name)
                            .ok_or_else(|| unbound(&format!("event `{}`", decl.name), name))?;
                        for part in parts {
                            let PointRef::Geom(g1) = points[part.0 as usize][attacker.index()]
                            else {
                                return Err(unbound(
                                    &format!("event `{}` (a contact needs geoms)", decl.name),
                                    &rules.points()[part.0 as usize],
                                ));
                            };
                            let c = Candidate {
                                event: e as u16,
                                attacker,
                                height: None,
                            };
                            per_pair[g1 * ngeom + g2].push(c.clone());
                            per_pair[g2 * ngeom + g1].push(c);
                        }
                    }
                }
                continue;
            }
            let EventKind::Contact {
                parts,
                targets,
                height_between,
            } = &decl.kind
            else {
                continue;
            };
            for attacker in Agent::BOTH {
                let defender = attacker.opponent();
                let geom = |p: &PointId, owner: Agent| match points[p.0 as usize][owner.index()] {
                    PointRef::Geom(g) => Ok(g),
                    _ => Err(unbound(
                        &format!("event `{}` (a contact needs geoms)", decl.name),
                        &rules.points()[p.0 as usize],
                    )),
                };
                let height = height_between.as_ref().map(|(lo, hi)| {
                    (
                        points[lo.0 as usize][defender.index()],
                        points[hi.0 as usize][defender.index()],
                    )
                });
                for part in parts {
                    let g1 = geom(part, attacker)?;
                    for target in targets {
                        let g2 = geom(target, defender)?;
                        if attacker == Agent::Left && !can_collide(m, g1, g2) {
                            let (p, t) = (
                                &rules.points()[part.0 as usize],
                                &rules.points()[target.0 as usize],
                            );
                            never.push(format!("event `{}`: the `{}` model has no contact between `{p}` and `{t}`, so that contact never fires", decl.name, model.sport));
                        }
                        let c = Candidate {
                            event: e as u16,
                            attacker,
                            height,
                        };
                        per_pair[g1 * ngeom + g2].push(c.clone());
                        per_pair[g2 * ngeom + g1].push(c);
                    }
                }
            }
        }
        let mut pair_index = Vec::with_capacity(ngeom * ngeom);
        let mut candidates = Vec::new();
        for list in per_pair {
            let start = candidates.len() as u32;
            candidates.extend(list);
            pair_index.push((start, candidates.len() as u32));
        }
        Ok(EventBinding {
            n_events: events.len(),
            points,
            ngeom,
            pair_index,
            candidates,
            model: m.clone(),
            warnings: never,
        })
    }

    /// Contacts the rules count that the model can never produce (no contact pair, no matching
    /// contype/conaffinity): a rule file naming a geom its sport's model does not let collide.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    pub fn empty_seen(&self) -> Seen {
        Seen {
            bits: [0; 2],
            first: [[Event::END_OF_STEP; 64]; 2],
        }
    }

    /// Marks the contact events of the contacts MuJoCo found in the last substep, `substep` (from
    /// 0) of the step, keeping the substep of each event's first contact.
    pub fn scan_contacts(&self, d: &MjData<Arc<MjModel>>, substep: u8, seen: &mut Seen) {
        for c in d.contact() {
            let (g1, g2) = (c.geom1 as usize, c.geom2 as usize);
            if g1 >= self.ngeom || g2 >= self.ngeom {
                continue;
            }
            let (start, end) = self.pair_index[g1 * self.ngeom + g2];
            for cand in &self.candidates[start as usize..end as usize] {
                if let Some((lo, hi)) = cand.height {
                    let (a, b) = (point_pos(d, lo)[2], point_pos(d, hi)[2]);
                    let z = c.pos[2];
                    if z < a.min(b) || z > a.max(b) {
                        continue;
                    }
                }
                let k = cand.attacker.index();
                if seen.bits[k] & (1 << cand.event) == 0 {
                    seen.bits[k] |= 1 << cand.event;
                    seen.first[k][usize::from(cand.event)] = substep;
                }
            }
        }
    }

    /// The step's events in a fixed order (event id, then fencer), each with the substep of its first
    /// contact; the referee orders them by priority.
    pub fn events_into(&self, seen: &Seen, out: &mut Vec<Event>) {
        for e in 0..self.n_events {
            for agent in Agent::BOTH {
                if seen.bits[agent.index()] & (1 << e) != 0 {
                    out.push(Event {
                        event: EventId(e as u16),
                        agent,
                        substep: seen.first[agent.index()][e],
                    });
                }
            }
        }
    }

    /// The model this binding was resolved in.
    pub fn model(&self) -> &Arc<MjModel> {
        &self.model
    }
}

/// The known name nearest to `name` by edit distance, if it is close enough to be a likely typo.
fn closest<'a>(name: &str, known: &'a [String]) -> Option<&'a str> {
    piste_rules::closest(name, known.iter().map(String::as_str))
}

/// Whether MuJoCo can report a contact between two geoms: an explicit pair, or compatible collision
/// bits (contype of one against conaffinity of the other) on different bodies.
pub(crate) fn can_collide(m: &MjModel, g1: usize, g2: usize) -> bool {
    let f = m.ffi();
    // SAFETY: g1, g2 and the pair indices are within this model's arrays.
    unsafe {
        for p in 0..f.npair as usize {
            let (a, b) = (*f.pair_geom1.add(p) as usize, *f.pair_geom2.add(p) as usize);
            if (a, b) == (g1, g2) || (a, b) == (g2, g1) {
                return true;
            }
        }
        let bits = (*f.geom_contype.add(g1) & *f.geom_conaffinity.add(g2))
            | (*f.geom_contype.add(g2) & *f.geom_conaffinity.add(g1));
        bits != 0 && *f.geom_bodyid.add(g1) != *f.geom_bodyid.add(g2)
    }
}

fn geom_names(m: &MjModel) -> Vec<String> {
    let mut names: Vec<String> = (0..m.ffi().ngeom as usize)
        .filter_map(|g| m.id_to_name(MjtObjBase::mjOBJ_GEOM, g))
        .filter_map(|n| n.split_once('/').map(|(_, rest)| rest.to_string()))
        .collect();
    names.sort();
    names.dedup();
    names
}

/// World position of a resolved point, from the data's current kinematics.
pub fn point_pos(d: &MjData<Arc<MjModel>>, p: PointRef) -> [f64; 3] {
    match p {
        PointRef::Geom(g) => d.geom_xpos()[g],
        PointRef::Site(s) => d.site_xpos()[s],
        PointRef::Body(b) => d.xpos()[b],
    }
}

/// What the referee measures at the end of a step: points of either fencer and the applied controls.
pub struct Measurements<'a> {
    binding: &'a EventBinding,
    data: &'a MjData<Arc<MjModel>>,
    controls: &'a [Vec<f64>; 2],
}

impl<'a> Measurements<'a> {
    pub fn new(
        binding: &'a EventBinding,
        data: &'a MjData<Arc<MjModel>>,
        controls: &'a [Vec<f64>; 2],
    ) -> Self {
        Measurements {
            binding,
            data,
            controls,
        }
    }
}

impl Measure for Measurements<'_> {
    fn point(&self, owner: Agent, p: PointId) -> [f64; 3] {
        point_pos(self.data, self.binding.points[p.0 as usize][owner.index()])
    }

    fn action(&self, agent: Agent) -> &[f64] {
        &self.controls[agent.index()]
    }
}
