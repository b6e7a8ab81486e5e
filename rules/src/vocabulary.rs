//! What a sport model offers a rule file: the parts of a fencer, the parts of the arena, and which
//! of them can touch. The engine that builds the models (piste-sim) derives it from its MJCF and hands
//! it to checking; this crate knows no model by itself.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// One model's parts, by the names a rule file writes.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ModelParts {
    /// The geoms of one fencer, without the fencer's prefix, in the model's order.
    pub fencer: Vec<String>,
    /// The geoms of the arena itself (the floor, the rails).
    pub arena: Vec<String>,
    /// `[part, target]`: a part of one fencer that the model lets touch a geom of the other fencer.
    pub fencer_contacts: Vec<[String; 2]>,
    /// `[part, arena part]`: a part of a fencer that the model lets touch a geom of the arena.
    pub arena_contacts: Vec<[String; 2]>,
    /// The bodies of one player, without its prefix, in the model's order: points a rule file may
    /// measure (`z(self.torso)`) but not contacts, which are between geoms. A model file's, read by
    /// its naming scheme; empty for fencing, whose points are its geoms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<String>,
    /// The sites of one player, without its prefix, as `bodies` are.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sites: Vec<String>,
}

impl ModelParts {
    /// Whether a rule file may name `name` as a player's point: one of its geoms, sites or bodies.
    pub fn is_point(&self, name: &str) -> bool {
        [&self.fencer, &self.sites, &self.bodies]
            .iter()
            .any(|names| names.iter().any(|n| n == name))
    }

    /// Every name `is_point` accepts, geoms first (a suggestion's candidates).
    pub fn point_names(&self) -> impl Iterator<Item = &str> {
        self.fencer
            .iter()
            .chain(&self.sites)
            .chain(&self.bodies)
            .map(String::as_str)
    }

    /// Whether the model can report a contact between `part` of one fencer and `target` of the other.
    pub fn can_touch(&self, part: &str, target: &str) -> bool {
        self.fencer_contacts
            .iter()
            .any(|[p, t]| p == part && t == target)
    }

    /// Whether the model can report a contact between `part` of a fencer and `arena` of the arena.
    pub fn can_touch_arena(&self, part: &str, arena: &str) -> bool {
        self.arena_contacts
            .iter()
            .any(|[p, a]| p == part && a == arena)
    }
}

/// Every model an engine builds, by the name a rule file's `model` line gives.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Vocabulary {
    models: BTreeMap<String, ModelParts>,
}

impl Vocabulary {
    /// A vocabulary of no models.
    pub fn new() -> Vocabulary {
        Vocabulary::default()
    }

    /// The same with model `name` added (or replaced).
    pub fn with_model(mut self, name: impl Into<String>, parts: ModelParts) -> Vocabulary {
        self.models.insert(name.into(), parts);
        self
    }

    /// The parts of model `name`.
    pub fn model(&self, name: &str) -> Option<&ModelParts> {
        self.models.get(name)
    }

    /// The models' names, sorted.
    pub fn model_names(&self) -> impl Iterator<Item = &str> {
        self.models.keys().map(String::as_str)
    }

    /// As JSON (a snapshot a test can compare).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a vocabulary is plain data") + "\n"
    }

    /// From `to_json`'s text.
    pub fn from_json(text: &str) -> Result<Vocabulary, serde_json::Error> {
        serde_json::from_str(text)
    }
}
