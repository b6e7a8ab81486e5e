//! Loading a rule file and its includes: size caps, UTF-8, include resolution relative to the
//! including file, cycle detection, and the source hash.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use crate::ast::{FileAst, Item};
use crate::diagnostics::{Diagnostic, SourceFile, Span};
use crate::limits::{MAX_FILE_BYTES, MAX_FILES, MAX_INCLUDE_DEPTH, MAX_TOTAL_BYTES};
use crate::parser::parse_file;

/// Every file of a rule set, parsed, in load order: each file's includes come before it, so a later
/// file's declarations override an earlier file's (a variant overrides what it includes).
#[derive(Debug, Default)]
pub struct Loaded {
    /// The files' names and texts, in load order (the index is `Span::file`).
    pub sources: Vec<SourceFile>,
    /// The parsed files, by the same index (`None` where reading or parsing failed).
    pub asts: Vec<Option<FileAst>>,
    /// Load order of the files whose declarations count: includes first, the root last.
    pub order: Vec<usize>,
    /// Problems found while loading.
    pub errors: Vec<Diagnostic>,
    total_bytes: usize,
    /// Canonical paths of the files loaded, by index (for de-duplication and cycles).
    keys: Vec<Option<PathBuf>>,
    /// The files each file includes directly, by index.
    pub includes: Vec<Vec<usize>>,
}

/// Where the root text comes from.
pub enum Root<'a> {
    /// A file on disk.
    File(&'a Path),
    /// Text handed over directly, shown under `name`.
    Text { text: &'a str, name: &'a str },
}

/// Loads the root and, depth first, everything it includes.
pub fn load(root: Root<'_>) -> Loaded {
    let mut l = Loaded::default();
    match root {
        Root::File(path) => {
            let name = path.display().to_string();
            match read_file(path) {
                Ok(text) => {
                    let key = std::fs::canonicalize(path).ok();
                    l.add(
                        name,
                        text,
                        key,
                        path.parent().map(Path::to_path_buf),
                        &mut Vec::new(),
                        None,
                    );
                }
                Err(msg) => {
                    l.sources.push(SourceFile {
                        name: name.clone(),
                        text: String::new(),
                    });
                    l.asts.push(None);
                    l.keys.push(None);
                    l.errors.push(Diagnostic::error(
                        format!("cannot read `{name}`: {msg}"),
                        None,
                    ));
                }
            }
        }
        Root::Text { text, name } => {
            if text.len() > MAX_FILE_BYTES {
                l.sources.push(SourceFile {
                    name: name.to_string(),
                    text: String::new(),
                });
                l.asts.push(None);
                l.keys.push(None);
                l.errors.push(too_big(name, text.len() as u64));
                return l;
            }
            let dir = Path::new(name).parent().map(Path::to_path_buf);
            l.add(
                name.to_string(),
                text.to_string(),
                None,
                dir,
                &mut Vec::new(),
                None,
            );
        }
    }
    l
}

fn too_big(name: &str, len: u64) -> Diagnostic {
    Diagnostic::error(
        format!("`{name}` is {len} bytes, more than the {MAX_FILE_BYTES} a rule file may have"),
        None,
    )
}

/// Why a rule file could not be read (the sentence ends "cannot read `x`: ..." in a diagnostic).
#[derive(Debug, thiserror::Error)]
pub(crate) enum ReadError {
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error("it is a directory")]
    Directory,
    /// A device or a pipe (`/dev/stdin`, a FIFO), which could block or never end.
    #[error("it is not a regular file")]
    NotRegular,
    #[error("it is {len} bytes, more than the {max} a {what} may have")]
    TooLarge {
        len: u64,
        max: usize,
        what: &'static str,
    },
    /// `at` is the offset of the first byte that is not UTF-8.
    #[error("it is not valid UTF-8 (the first bad byte is at offset {at})")]
    NotUtf8 { at: usize },
}

/// Reads a rule file with the size cap checked before reading, and UTF-8 checked after.
fn read_file(path: &Path) -> Result<String, ReadError> {
    read_capped(path, MAX_FILE_BYTES, "rule file")
}

/// Reads a text file of at most `max` bytes (`what` names the kind of file in the error).
pub(crate) fn read_capped(
    path: &Path,
    max: usize,
    what: &'static str,
) -> Result<String, ReadError> {
    use std::io::Read;
    let meta = std::fs::metadata(path)?;
    if meta.is_dir() {
        return Err(ReadError::Directory);
    }
    if !meta.is_file() {
        return Err(ReadError::NotRegular);
    }
    let f = std::fs::File::open(path)?;
    // Read at most one byte past the cap: the metadata length of a pipe or a growing file can lie.
    let mut bytes = Vec::new();
    f.take(max as u64 + 1).read_to_end(&mut bytes)?;
    if bytes.len() > max {
        return Err(ReadError::TooLarge {
            len: meta.len().max(bytes.len() as u64),
            max,
            what,
        });
    }
    String::from_utf8(bytes).map_err(|e| ReadError::NotUtf8 {
        at: e.utf8_error().valid_up_to(),
    })
}

impl Loaded {
    /// Parses `text` as file number `sources.len()` and loads its includes; `stack` holds the indices
    /// of the files that include this one (to detect cycles).
    fn add(
        &mut self,
        name: String,
        text: String,
        key: Option<PathBuf>,
        dir: Option<PathBuf>,
        stack: &mut Vec<usize>,
        _from: Option<&Span>,
    ) -> usize {
        let index = self.sources.len();
        self.total_bytes += text.len();
        let parsed = parse_file(&text, index);
        self.sources.push(SourceFile { name, text });
        self.keys.push(key);
        self.includes.push(Vec::new());
        if let Some(&parent) = stack.last() {
            self.includes[parent].push(index);
        }
        let ast = match parsed {
            Ok(ast) => ast,
            Err(d) => {
                self.errors.push(d);
                self.asts.push(None);
                self.order.push(index);
                return index;
            }
        };
        let includes: Vec<(String, Span)> = ast
            .items
            .iter()
            .filter_map(|i| match i {
                Item::Include { path, span } => Some((path.clone(), span.clone())),
                _ => None,
            })
            .collect();
        self.asts.push(Some(ast));
        stack.push(index);
        for (rel, span) in includes {
            self.include(&rel, &span, dir.as_deref(), stack);
        }
        stack.pop();
        self.order.push(index);
        index
    }

    fn include(&mut self, rel: &str, span: &Span, dir: Option<&Path>, stack: &mut Vec<usize>) {
        if stack.len() >= MAX_INCLUDE_DEPTH {
            self.errors.push(Diagnostic::error(
                format!("includes nest deeper than {MAX_INCLUDE_DEPTH} files"),
                Some(span.clone()),
            ));
            return;
        }
        let path = match dir {
            Some(d) if !d.as_os_str().is_empty() => d.join(rel),
            _ => PathBuf::from(rel),
        };
        let key = std::fs::canonicalize(&path).ok();
        if let Some(k) = &key
            && let Some(pos) = self.keys.iter().position(|x| x.as_ref() == Some(k))
        {
            if stack.contains(&pos) {
                self.errors.push(
                    Diagnostic::error(
                        format!("include cycle: `{rel}` includes this file again"),
                        Some(span.clone()),
                    )
                    .with_label("this include closes the cycle"),
                );
            }
            // Already loaded (a diamond): its declarations count once, where they were first loaded.
            if let Some(&parent) = stack.last() {
                self.includes[parent].push(pos);
            }
            return;
        }
        if self.sources.len() >= MAX_FILES {
            self.errors.push(Diagnostic::error(
                format!("the rule set loads more than {MAX_FILES} files"),
                Some(span.clone()),
            ));
            return;
        }
        match read_file(&path) {
            Ok(text) => {
                if self.total_bytes + text.len() > MAX_TOTAL_BYTES {
                    self.errors.push(Diagnostic::error(
                        format!("the rule set's files add up to more than {MAX_TOTAL_BYTES} bytes"),
                        Some(span.clone()),
                    ));
                    return;
                }
                let sub_dir = path.parent().map(Path::to_path_buf);
                self.add(
                    path.display().to_string(),
                    text,
                    key,
                    sub_dir,
                    stack,
                    Some(span),
                );
            }
            Err(msg) => self.errors.push(
                Diagnostic::error(format!("cannot include `{rel}`: {msg}"), Some(span.clone()))
                    .with_note(format!("looked for {}", path.display())),
            ),
        }
    }

    /// Whether file `a` includes file `b`, directly or through other files.
    pub fn reaches(&self, a: usize, b: usize) -> bool {
        let mut seen = vec![false; self.includes.len()];
        let mut stack = vec![a];
        while let Some(f) = stack.pop() {
            for &g in self.includes.get(f).into_iter().flatten() {
                if g == b {
                    return true;
                }
                if !seen[g] {
                    seen[g] = true;
                    stack.push(g);
                }
            }
        }
        false
    }

    /// SHA-256 over every loaded file in load order, each as its byte length (u64, little endian)
    /// and its bytes, then the same for the model file a `model "PATH"` line names (none for a
    /// model piste builds, so those files keep their hashes). Names are left out so that moving a
    /// folder keeps the hash.
    pub fn hash(&self, model_file: Option<&str>) -> [u8; 32] {
        let mut h = Sha256::new();
        let texts = self.order.iter().map(|&i| self.sources[i].text.as_str());
        for text in texts.chain(model_file) {
            h.update((text.len() as u64).to_le_bytes());
            h.update(text.as_bytes());
        }
        h.finalize().into()
    }
}
