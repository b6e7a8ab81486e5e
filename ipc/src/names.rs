//! Where an engine's shared-memory files live and what its services and nodes are called.
//!
//! Every engine gets its own iceoryx2 file prefix, `piste_<NAME>_`: its services, nodes and
//! segments are separate files from any other engine's, so two engines with different names never
//! see each other, and `ls /dev/shm/piste_<NAME>_*` shows exactly one engine's segments.

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use crate::error::IpcError;

/// The longest engine name: iceoryx2 file names (prefix + hash + suffix) must fit 255 bytes.
pub const MAX_NAME_LEN: usize = 64;

/// Checks an engine name: 1 to 64 ASCII letters, digits, `-` or `_`.
pub fn check_name(name: &str) -> Result<(), IpcError> {
    let ok = !name.is_empty()
        && name.len() <= MAX_NAME_LEN
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if ok {
        Ok(())
    } else {
        Err(IpcError::Name {
            name: name.chars().take(80).collect(),
            why: format!("an engine name is 1 to {MAX_NAME_LEN} ASCII letters, digits, '-' or '_'"),
        })
    }
}

/// The iceoryx2 configuration of engine `name` (its file prefix); everything else is iceoryx2's default.
pub fn config(name: &str) -> Result<Config, IpcError> {
    check_name(name)?;
    let mut c = Config::default();
    let prefix = format!("piste_{name}_");
    c.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| IpcError::Name {
        name: name.into(),
        why: format!("{e:?}"),
    })?;
    Ok(c)
}

/// The file prefix of engine `name`'s shared-memory segments in /dev/shm.
pub fn file_prefix(name: &str) -> String {
    format!("piste_{name}_")
}

pub const ENGINE_NODE: &str = "piste-engine";
pub const ENGINE_WAKE: &str = "piste/engine/wake";

pub fn learner_node(side: &str) -> String {
    format!("piste-learner-{side}")
}

pub fn request_service(side: &str) -> String {
    format!("piste/{side}/request")
}

pub fn reply_service(side: &str) -> String {
    format!("piste/{side}/reply")
}

pub fn wake_service(side: &str) -> String {
    format!("piste/{side}/wake")
}

pub(crate) fn service_name(s: &str) -> Result<ServiceName, IpcError> {
    ServiceName::new(s).map_err(|e| IpcError::Iceoryx {
        what: format!("service name {s}"),
        message: format!("{e:?}"),
    })
}

pub(crate) fn node_name(s: &str) -> Result<NodeName, IpcError> {
    NodeName::new(s).map_err(|e| IpcError::Iceoryx {
        what: format!("node name {s}"),
        message: format!("{e:?}"),
    })
}

/// Where iceoryx2 keeps shared-memory segments on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// iceoryx2 creates one small management segment per file prefix readable and writable by every
/// user (`*.global_mgmt`, mode 0666, so that users can share an instance). A piste engine is
/// reachable only by its user: this takes group and other permission bits off it.
pub fn restrict_global_segment(name: &str) {
    use std::os::unix::fs::PermissionsExt;
    for p in global_segments(name) {
        let _ = std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600));
    }
}

/// Removes the management segment of engine `name` once no node of that name is left alive
/// (iceoryx2 leaves it behind; a later engine would recreate it).
pub fn remove_global_segment_if_unused(name: &str) {
    let Ok(config) = config(name) else { return };
    let mut alive = 0;
    let _ = Node::<ipc::Service>::list(&config, |s| {
        if matches!(s, NodeState::Alive(_)) {
            alive += 1;
        }
        CallbackProgression::Continue
    });
    if alive == 0 {
        for p in global_segments(name) {
            let _ = std::fs::remove_file(p);
        }
    }
}

fn global_segments(name: &str) -> Vec<std::path::PathBuf> {
    let prefix = file_prefix(name);
    let Ok(dir) = std::fs::read_dir(SHM_DIR) else {
        return Vec::new();
    };
    dir.filter_map(|e| e.ok())
        .filter(|e| {
            let n = e.file_name();
            let n = n.to_string_lossy();
            n.starts_with(&prefix) && n.ends_with(".global_mgmt")
        })
        .map(|e| e.path())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_checked() {
        assert!(check_name("a-b_9").is_ok());
        for bad in ["", "a/b", "a b", "..", "é", &"x".repeat(65)] {
            assert!(check_name(bad).is_err(), "{bad:?}");
        }
    }
}
