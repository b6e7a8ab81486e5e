//! The actor file's bytes (docs/checkpoints.md): the magic tag, the versions, the caps checked before
//! anything is allocated, the bounds-checked reader every section is read with, and the parts every
//! version shares (the file read under its cap, the header, the metadata block).

use std::io::Read as _;
use std::path::Path;

use crate::error::{ActorFormatError, ActorFormatError as F, SimError};

/// The first 8 bytes of every actor file.
pub const MAGIC: &[u8; 8] = b"PISTEACT";
/// The format version the exporter writes; this reader also reads versions 1 and 2 (see the module docs).
pub const FORMAT_VERSION: u32 = 4;
/// The versions this reader reads as one network (`Actor`).
pub const READ_VERSIONS: [u32; 3] = [1, 2, 4];
/// The actor format version of options files (`OptionsActor`).
pub const OPTIONS_FORMAT_VERSION: u32 = 3;
/// The file name suffix the exporter writes (any file starting with `MAGIC` loads as well).
pub const SUFFIX: &str = ".piste-actor";

/// Caps on what a file may declare, checked before anything is allocated.
pub const MAX_FILE_BYTES: u64 = 256 << 20;
pub const MAX_METADATA_BYTES: usize = 64 << 10;
pub const MAX_WIDTH: usize = 8192;
pub const MAX_OPS: usize = 64;
pub const MAX_PARAMETERS: usize = 32 << 20;
/// At most this many options in an options file.
pub const MAX_OPTIONS: usize = 64;

/// The SHA-256 of the body that ends every file.
pub(crate) const CHECKSUM_BYTES: usize = 32;

/// An actor file's bytes, refused unread where it is not a regular file or exceeds `MAX_FILE_BYTES`:
/// every problem is a `SimError` naming the file.
pub(crate) fn read_file(path: &Path) -> Result<Vec<u8>, SimError> {
    let io = |e: std::io::Error| SimError::Io {
        path: path.display().to_string(),
        source: e,
    };
    let err = |source: F| SimError::Actor {
        path: path.display().to_string(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(err(F::NotAFile));
    }
    if meta.len() > MAX_FILE_BYTES {
        return Err(err(F::TooLarge {
            len: meta.len(),
            max: MAX_FILE_BYTES,
        }));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(io)?;
    Ok(bytes)
}

/// The first `N` bytes of `path` where it is a regular file of at least that many.
fn head<const N: usize>(path: &Path) -> Option<[u8; N]> {
    let mut head = [0u8; N];
    (path.is_file()
        && std::fs::File::open(path)
            .and_then(|mut f| f.read_exact(&mut head))
            .is_ok())
    .then_some(head)
}

/// Whether `path` is a regular file that starts with the actor magic tag (reads 8 bytes at most).
pub fn has_magic(path: &Path) -> bool {
    head::<8>(path).is_some_and(|h| &h == MAGIC)
}

/// Whether `path` is a regular file starting with the actor magic tag and the options version
/// (reads 12 bytes).
pub fn is_options_file(path: &Path) -> bool {
    head::<12>(path).is_some_and(|h| {
        &h[..8] == MAGIC && u32::from_le_bytes([h[8], h[9], h[10], h[11]]) == OPTIONS_FORMAT_VERSION
    })
}

/// Bounds-checked little-endian reads; every error names what was being read and where.
pub(crate) struct Reader<'a> {
    pub(crate) bytes: &'a [u8],
    pub(crate) at: usize,
}

impl<'a> Reader<'a> {
    /// A reader after the magic tag, which `bytes` must start with (else `NotAnActor`, with `hint`
    /// saying how to make a file), and its format version.
    pub(crate) fn after_magic(
        bytes: &'a [u8],
        hint: &'static str,
    ) -> Result<(Reader<'a>, u32), ActorFormatError> {
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(F::NotAnActor { hint });
        }
        let mut r = Reader {
            bytes,
            at: MAGIC.len(),
        };
        let version = r.u32("the format version")?;
        Ok((r, version))
    }
    /// The provenance block: its length (at most `MAX_METADATA_BYTES`), then a JSON object.
    pub(crate) fn metadata(
        &mut self,
    ) -> Result<serde_json::Map<String, serde_json::Value>, ActorFormatError> {
        let meta_len = self.u32("the metadata length")? as usize;
        if meta_len > MAX_METADATA_BYTES {
            return Err(F::MetadataTooLarge {
                len: meta_len,
                max: MAX_METADATA_BYTES,
            });
        }
        match serde_json::from_slice::<serde_json::Value>(self.take(meta_len, "the metadata")?) {
            Ok(serde_json::Value::Object(m)) => Ok(m),
            Ok(_) => Err(F::MetadataNotObject),
            Err(e) => Err(F::MetadataJson(e)),
        }
    }
    pub(crate) fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], ActorFormatError> {
        let end = self
            .at
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| F::Truncated {
                field: what.to_string(),
                len: self.bytes.len(),
                n,
                at: self.at,
            })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    pub(crate) fn u8(&mut self, what: &str) -> Result<u8, ActorFormatError> {
        Ok(self.take(1, what)?[0])
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, ActorFormatError> {
        let b = self.take(4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// A layer or vector size: 1 to MAX_WIDTH.
    pub(crate) fn dim(&mut self, what: &str) -> Result<usize, ActorFormatError> {
        let at = self.at;
        let n = self.u32(what)? as usize;
        if n == 0 || n > MAX_WIDTH {
            return Err(F::OutOfRange {
                field: what.to_string(),
                found: n,
                at,
                max: MAX_WIDTH,
            });
        }
        Ok(n)
    }
    pub(crate) fn f32(&mut self, what: &str) -> Result<f64, ActorFormatError> {
        let at = self.at;
        let b = self.take(4, what)?;
        let v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        if !v.is_finite() {
            return Err(F::NotFinite {
                field: what.to_string(),
                found: v,
                at,
            });
        }
        Ok(f64::from(v))
    }
    pub(crate) fn f32s(&mut self, n: usize, what: &str) -> Result<Vec<f64>, ActorFormatError> {
        Ok(self
            .f32s_exact(n, what)?
            .into_iter()
            .map(f64::from)
            .collect())
    }
    pub(crate) fn f32s_exact(
        &mut self,
        n: usize,
        what: &str,
    ) -> Result<Vec<f32>, ActorFormatError> {
        let at = self.at;
        let bytes = self.take(n * 4, what)?;
        let mut v = Vec::with_capacity(n);
        for (i, c) in bytes.chunks_exact(4).enumerate() {
            let x = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
            if !x.is_finite() {
                return Err(F::NotFiniteValue {
                    field: what.to_string(),
                    index: i,
                    found: x,
                    at: at + 4 * i,
                });
            }
            v.push(x);
        }
        Ok(v)
    }
}
