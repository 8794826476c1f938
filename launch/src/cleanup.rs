//! Accounting for an instance's iceoryx2 resources: before launch (dead nodes of an earlier run)
//! and after stop (nothing of the instance may stay behind).

use std::path::{Path, PathBuf};

use anyhow::anyhow;
use iceoryx2::node::NodeView;
use iceoryx2::prelude::{ipc, CallbackProgression, Node, NodeState};
use predator_runtime::Instance;

/// What [`remove_dead_nodes`] found.
#[derive(Debug, Default)]
pub struct Stale {
    /// Dead nodes whose resources were removed.
    pub removed: usize,
    /// Pid of a live launcher of the instance, if there is one.
    pub alive_launcher: Option<u32>,
    /// Live nodes of the instance (launcher, stages, probes).
    pub alive: usize,
}

/// Removes the resources of the instance's dead nodes and reports live ones.
pub fn remove_dead_nodes(instance: &Instance) -> anyhow::Result<Stale> {
    let mut stale = Stale::default();
    let launcher = format!("{}/launcher", instance.name());
    Node::<ipc::Service>::list(instance.iox_config(), |state| {
        match state {
            NodeState::Alive(view) => {
                stale.alive += 1;
                if let Some(details) = view.details() {
                    if details.name().as_str() == launcher {
                        stale.alive_launcher = Some(details.process_id().value() as u32);
                    }
                }
            }
            NodeState::Dead(view) => {
                let removed = view.try_remove_stale_resources().is_ok();
                stale.removed += removed as usize;
            }
            _ => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| {
        anyhow!(
            "cannot list the iceoryx2 nodes of instance {}: {e:?}",
            instance.name()
        )
    })?;
    Ok(stale)
}

/// The instance's files in shared memory and in iceoryx2's folder.
pub fn instance_files(instance: &Instance) -> Vec<PathBuf> {
    let prefix = predator_messages::iceoryx2_prefix(instance.name());
    let root = PathBuf::from(instance.iox_config().global.root_path().to_string());
    let mut out = Vec::new();
    for dir in [Path::new("/dev/shm"), root.as_path()] {
        collect(dir, &prefix, &mut out, 0);
    }
    out.sort();
    out
}

fn collect(dir: &Path, prefix: &str, out: &mut Vec<PathBuf>, depth: usize) {
    let Ok(read) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in read.flatten() {
        let path = entry.path();
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if entry.file_name().to_string_lossy().starts_with(prefix) {
            out.push(path);
        } else if is_dir && depth < 3 {
            collect(&path, prefix, out, depth + 1);
        }
    }
}

/// After every node of the instance stopped: removes what dead nodes left, then the files that
/// only the instance's own (now gone) processes used. Files stay while another live process
/// (a probe) of the instance still holds them; those are returned.
pub fn finish(instance: &Instance) -> anyhow::Result<Vec<PathBuf>> {
    let stale = remove_dead_nodes(instance)?;
    let files = instance_files(instance);
    if stale.alive > 0 {
        return Ok(files);
    }
    // iceoryx2 keeps a few domain-wide management files after its last node is gone; with no
    // live node left in the instance's domain nobody can be using them.
    for f in &files {
        let _ = if f.is_dir() {
            std::fs::remove_dir_all(f)
        } else {
            std::fs::remove_file(f)
        };
    }
    Ok(instance_files(instance))
}
