//! What a sport model offers a rule file: the parts of a fencer, the parts of the arena, and which
//! of them can touch. The engine that builds the models (piste-sim) derives it from its MJCF and hands
//! it to checking; this crate knows no model by itself.

use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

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

/// One thing wrong with a model file a rule file names: it does not compile, or it breaks the
/// naming scheme (docs/sports.md). `line` is the line of the model file it is on, where known.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelProblem {
    /// The sentence, naming the element (`body \`right/arm\` is part of right but not named ...`).
    pub message: String,
    /// 1-based line in the model file.
    pub line: Option<usize>,
}

/// How an engine reads a model file's text into its parts, or every problem it finds.
pub type ReadModelFile = dyn Fn(&str) -> Result<ModelParts, Vec<ModelProblem>> + Send + Sync;

/// The engine's reader of model files, kept apart so that a vocabulary stays plain data to compare
/// and serialize (two vocabularies are equal by their named models alone).
#[derive(Clone, Default)]
struct FileReader(Option<Arc<ReadModelFile>>);

impl fmt::Debug for FileReader {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() {
            "FileReader(..)"
        } else {
            "None"
        })
    }
}

impl PartialEq for FileReader {
    fn eq(&self, _: &FileReader) -> bool {
        true
    }
}

impl Eq for FileReader {}

/// Every model an engine builds, by the name a rule file's `model` line gives, and how it reads a
/// model file that a `model "PATH"` line names.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Vocabulary {
    models: BTreeMap<String, ModelParts>,
    #[serde(skip)]
    files: FileReader,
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

    /// The same with a reader of model files: a rule file's `model "PATH"` is checked by what it
    /// returns (the parts, or every problem, each shown at the `model` line).
    pub fn with_model_files(
        mut self,
        read: impl Fn(&str) -> Result<ModelParts, Vec<ModelProblem>> + Send + Sync + 'static,
    ) -> Vocabulary {
        self.files = FileReader(Some(Arc::new(read)));
        self
    }

    /// A model file's parts by the engine's reader (`None`: this vocabulary reads no model files).
    pub fn read_model_file(&self, text: &str) -> Option<Result<ModelParts, Vec<ModelProblem>>> {
        self.files.0.as_ref().map(|read| read(text))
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
