//! Which instances run on this machine: each launcher leaves a small file while it runs, so
//! `predator status` without `--name` finds the one instance there is.

use std::path::PathBuf;

use anyhow::bail;
use serde::{Deserialize, Serialize};

use crate::process;

/// What a running launcher records about itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Entry {
    /// The instance name.
    pub name: String,
    /// The launcher's pid.
    pub pid: u32,
    /// The launch config it runs.
    pub config: String,
    /// The iceoryx2 config file the instance starts from, if any (control commands and probes
    /// must use the same one).
    pub iceoryx2_config: Option<String>,
    /// Its controllers' DDS domains and `cmd_vel` topics (none in records of older launchers).
    #[serde(default)]
    pub robot_links: Vec<crate::ros_domain::RobotLink>,
}

impl Entry {
    /// What the shared-robot rule needs of each of `entries`.
    pub fn links_of(entries: &[Entry]) -> Vec<crate::ros_domain::RunningLinks<'_>> {
        entries
            .iter()
            .map(|e| crate::ros_domain::RunningLinks {
                instance: &e.name,
                links: &e.robot_links,
            })
            .collect()
    }
}

/// The folder of the records: `$XDG_RUNTIME_DIR/predator`, else `/tmp/predator-<uid>`.
pub fn dir() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) => PathBuf::from(d).join("predator"),
        None => {
            std::env::temp_dir().join(format!("predator-{}", rustix::process::getuid().as_raw()))
        }
    }
}

/// Records `entry`; the record goes away with [`Registration`]'s drop.
pub fn register(entry: &Entry) -> anyhow::Result<Registration> {
    register_in(&dir(), entry)
}

/// [`register`] into the folder `dir`. The record is written beside its place and renamed
/// into it, so a reader (every control command reads the folder) sees the whole record or
/// none: a half-written one would read as corrupt and be removed as stale.
fn register_in(dir: &std::path::Path, entry: &Entry) -> anyhow::Result<Registration> {
    std::fs::create_dir_all(dir)?;
    let path = dir.join(format!("{}.json", entry.name));
    let partial = dir.join(format!(
        ".{}.json.{}.partial",
        entry.name,
        std::process::id()
    ));
    std::fs::write(&partial, serde_json::to_vec(entry)?)?;
    std::fs::rename(&partial, &path)?;
    Ok(Registration { path })
}

/// Records the entry `make` builds from the running instances (other than `name` itself), if it
/// builds one, holding the registry's lock from the look to the record, so that of two launchers
/// starting at once the second sees the first.
pub fn register_checked(
    name: &str,
    make: impl FnOnce(&[Entry]) -> anyhow::Result<Entry>,
) -> anyhow::Result<(Registration, Entry)> {
    let dir = dir();
    std::fs::create_dir_all(&dir)?;
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(lock_path(&dir))?;
    lock.lock()?;
    let others: Vec<Entry> = running().into_iter().filter(|e| e.name != name).collect();
    let entry = make(&others)?;
    let registration = register(&entry)?;
    lock.unlock()?;
    Ok((registration, entry))
}

/// The registry's lock file, beside its folder (`/tmp/predator-1000.lock`), so that nothing
/// that reads the folder's records mistakes it for one.
fn lock_path(dir: &std::path::Path) -> PathBuf {
    let mut name = dir.file_name().unwrap_or_default().to_os_string();
    name.push(".lock");
    dir.with_file_name(name)
}

/// Removes its record when dropped.
pub struct Registration {
    path: PathBuf,
}

impl Drop for Registration {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The instances whose launcher is alive (records of dead launchers are removed).
pub fn running() -> Vec<Entry> {
    running_in(&dir())
}

/// [`running`] from the folder `dir`; only complete records (`NAME.json`) count.
fn running_in(dir: &std::path::Path) -> Vec<Entry> {
    let Ok(read) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for file in read.flatten() {
        let path = file.path();
        let is_record = path.extension().is_some_and(|e| e == "json")
            && !file.file_name().to_string_lossy().starts_with('.');
        if !is_record {
            continue;
        }
        let Ok(bytes) = std::fs::read(&path) else {
            continue;
        };
        match serde_json::from_slice::<Entry>(&bytes) {
            Ok(e) if process::alive(e.pid) => out.push(e),
            _ => {
                let _ = std::fs::remove_file(&path);
            }
        }
    }
    out.sort_by(|a, b| a.name.cmp(&b.name));
    out
}

/// The instance a control command talks to: `name` when given, else the only running one;
/// with the iceoryx2 config file its launcher uses.
pub fn resolve(name: Option<&str>) -> anyhow::Result<(String, Option<PathBuf>)> {
    let running = running();
    let config_of = |e: &Entry| e.iceoryx2_config.as_ref().map(PathBuf::from);
    if let Some(n) = name {
        let config = running.iter().find(|e| e.name == n).and_then(config_of);
        return Ok((n.to_string(), config));
    }
    match running.as_slice() {
        [one] => Ok((one.name.clone(), config_of(one))),
        [] => bail!("no predator instance is running (start one with `predator launch CONFIG`, or name it with --name)"),
        many => bail!(
            "{} instances are running ({}): choose one with --name",
            many.len(),
            many.iter().map(|e| e.name.as_str()).collect::<Vec<_>>().join(", ")
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry(name: &str) -> Entry {
        Entry {
            name: name.to_string(),
            pid: std::process::id(),
            config: "config/sim.toml".into(),
            iceoryx2_config: None,
            robot_links: Vec::new(),
        }
    }

    /// CI once lost an instance this way: a control command of another instance read the
    /// record while its launcher was writing it, found it empty, and removed it as corrupt.
    #[test]
    fn a_reader_during_registration_never_loses_the_record() {
        let dir = std::env::temp_dir().join(format!("predator-registry-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let writer_dir = dir.clone();
        let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let writer_done = done.clone();
        let writer = std::thread::spawn(move || {
            let mut kept = Vec::new();
            for i in 0..300 {
                let name = format!("inst{i}");
                kept.push(register_in(&writer_dir, &entry(&name)).unwrap());
            }
            writer_done.store(true, std::sync::atomic::Ordering::SeqCst);
            kept
        });
        while !done.load(std::sync::atomic::Ordering::SeqCst) {
            running_in(&dir);
        }
        let kept = writer.join().unwrap();
        assert_eq!(
            running_in(&dir).len(),
            300,
            "a record was removed mid-write"
        );
        drop(kept);
        assert!(running_in(&dir).is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
