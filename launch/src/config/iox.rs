//! The iceoryx2 config a launch config names: every key known, every value of its type, and a
//! root path this user can write.

use std::path::{Path, PathBuf};

use toml::de::DeTable;

use super::{read, ConfigError, Ctx};

/// iceoryx2 ignores keys it does not know; a typo there would silently keep a default. Every key
/// of the file must exist in iceoryx2's own default config, every value must be of the type
/// iceoryx2 reads (it would refuse the whole file only when the first node starts), and the
/// root path must be one this user can write.
pub(super) fn check_file(path: &Path) -> Result<(), ConfigError> {
    let text = read(path)?;
    let ctx = Ctx { path, text: &text };
    let doc = DeTable::parse(&text).map_err(|e| ctx.toml_error(None, e))?;
    let defaults = toml::Table::try_from(iceoryx2::config::Config::default()).map_err(|e| {
        ctx.at(
            0..0,
            "(file)",
            format!("cannot list iceoryx2's settings: {e}"),
        )
    })?;
    fn walk(
        ctx: &Ctx<'_>,
        prefix: &str,
        table: &DeTable<'_>,
        known: &toml::Table,
    ) -> Result<(), ConfigError> {
        for (k, v) in table.iter() {
            let key = format!("{prefix}{}", k.get_ref());
            let Some(default) = known.get(k.get_ref().as_ref()) else {
                let mut names: Vec<&str> = known.keys().map(String::as_str).collect();
                names.sort_unstable();
                return Err(ctx.at(
                    k.span(),
                    &key,
                    format!("iceoryx2 has no such setting (here: {})", names.join(", ")),
                ));
            };
            match (v.get_ref().as_table(), default.as_table()) {
                (Some(t), Some(d)) => walk(ctx, &format!("{key}."), t, d)?,
                (None, None) => {}
                _ => {
                    return Err(ctx.at(v.span(), &key, format!("expected {}", default.type_str())))
                }
            }
        }
        Ok(())
    }
    walk(&ctx, "", doc.get_ref(), &defaults)?;
    // Every value as iceoryx2 itself reads it: a wrong type is named with its line and key.
    let config: iceoryx2::config::Config =
        toml::from_str(&text).map_err(|e| ctx.toml_error(Some(doc.get_ref()), e))?;
    let root = PathBuf::from(config.global.root_path().to_string());
    check_root(&root).map_err(|problem| {
        let span = doc
            .get_ref()
            .get("global")
            .and_then(|g| g.get_ref().as_table())
            .and_then(|g| g.get("root-path"))
            .map_or(0..0, |v| v.span());
        ctx.at(span, "global.root-path", problem.to_string())
    })
}

/// Why iceoryx2 could not keep its records under a root path.
#[derive(Debug, thiserror::Error)]
pub enum RootProblem {
    /// The path, or a folder on the way to it, is not a folder.
    #[error("{path} is not a directory (iceoryx2's root path must be one)")]
    NotADirectory {
        /// What is in the way.
        path: PathBuf,
    },
    /// The folder (or the nearest existing folder above it) cannot be written by this user.
    #[error("iceoryx2's root path {root} cannot be written ({dir}: {source})")]
    NotWritable {
        /// The root path.
        root: PathBuf,
        /// The folder that was tried.
        dir: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// Checks that iceoryx2 can keep its records under `root`: it is a writable folder, or the
/// nearest folder above it that exists is writable (iceoryx2 creates the rest). The check writes
/// and removes one empty file there, since only a write tells (read-only mounts, `/proc`).
pub fn check_root(root: &Path) -> Result<(), RootProblem> {
    let mut dir = root;
    let dir = loop {
        match std::fs::metadata(dir) {
            Ok(m) if m.is_dir() => break dir,
            Ok(_) => {
                return Err(RootProblem::NotADirectory {
                    path: dir.to_path_buf(),
                })
            }
            Err(_) => match dir.parent() {
                Some(parent) if !parent.as_os_str().is_empty() => dir = parent,
                _ => break Path::new("/"),
            },
        }
    };
    // Unique to this call: checks run in parallel (tests, two launchers).
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let probe = dir.join(format!(".predator-write-check-{}-{n}", std::process::id()));
    let unwritable = |source| RootProblem::NotWritable {
        root: root.to_path_buf(),
        dir: dir.to_path_buf(),
        source,
    };
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(unwritable)?;
    std::fs::remove_file(&probe).map_err(unwritable)
}

/// iceoryx2's built-in root path (used when a launch config names no iceoryx2 config).
pub fn default_root() -> PathBuf {
    PathBuf::from(
        iceoryx2::config::Config::default()
            .global
            .root_path()
            .to_string(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch folder of this test process.
    fn scratch(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("predator-iox-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn the_shipped_iceoryx2_config_checks_and_typos_in_one_are_found() {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/iceoryx2.toml");
        check_file(&shipped).unwrap();
        let dir = std::env::temp_dir().join(format!("predator-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("iox.toml");
        std::fs::write(&bad, "[global]\nroot-path = \"/tmp/x/\"\n[global.node]\ncleanup-dead-nodes-on-creaton = true\n").unwrap();
        let e = check_file(&bad).unwrap_err();
        assert_eq!(
            (e.line, e.key.as_str()),
            (4, "global.node.cleanup-dead-nodes-on-creaton"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_iceoryx2_value_of_the_wrong_type_is_named_by_line_and_key() {
        let dir = scratch("type");
        let cases = [
            (
                "[global.node]\ncleanup-dead-nodes-on-creation = \"yes\"\n",
                2,
                "global.node.cleanup-dead-nodes-on-creation",
            ),
            ("[global]\nroot-path = 7\n", 2, "global.root-path"),
            (
                "[global.creation-timeout]\nsecs = -1\n",
                2,
                "global.creation-timeout.secs",
            ),
        ];
        for (text, line, key) in cases {
            let file = dir.join("iox.toml");
            std::fs::write(&file, text).unwrap();
            let e = check_file(&file).unwrap_err();
            assert_eq!((e.line, e.key.as_str()), (line, key), "{text}: {e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_iceoryx2_root_path_that_cannot_be_written_is_refused_at_its_key() {
        let dir = scratch("root");
        std::fs::write(dir.join("plain-file"), b"").unwrap();
        let in_the_way = dir.join("plain-file").join("below");
        for root in [
            Path::new("/proc/predator-no-such-root/"),
            in_the_way.as_path(),
        ] {
            let file = dir.join("iox.toml");
            std::fs::write(
                &file,
                format!("[global]\nroot-path = \"{}/\"\n", root.display()),
            )
            .unwrap();
            let e = check_file(&file).unwrap_err();
            assert_eq!((e.line, e.key.as_str()), (2, "global.root-path"), "{e}");
        }
        // A folder that does not exist yet under a writable one is fine: iceoryx2 makes it.
        check_root(&dir.join("not-yet/deeper")).unwrap();
        assert!(!dir.join("not-yet").exists(), "the check made folders");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
