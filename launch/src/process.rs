//! Starting and signalling node processes.

use std::path::Path;
use std::process::{Child, Command, Stdio};

use predator_messages::env;
use predator_runtime::Instance;

use crate::config::{NodeKind, NodeSpec};

/// Starts `spec` as a process of `instance`; `exe` is the `predator` binary (for built-in
/// stages). The node gets the `PREDATOR_*` environment, its own process group (so a Ctrl-C in
/// the launcher's terminal reaches only the launcher, which then stops the nodes in order), and
/// SIGTERM if the launcher dies.
pub fn spawn(spec: &NodeSpec, instance: &Instance, exe: &Path) -> std::io::Result<Child> {
    let mut cmd = match &spec.kind {
        NodeKind::Builtin(stage) => {
            let mut c = Command::new(exe);
            c.arg("node").arg(stage);
            c
        }
        NodeKind::Command { program, args } => {
            let mut c = Command::new(program);
            c.args(args);
            c
        }
    };
    cmd.env(env::INSTANCE, instance.name())
        .env(env::NODE, &spec.name)
        .env(env::PARAMS, &spec.params_json)
        .env(
            env::IOX2_PREFIX,
            predator_messages::iceoryx2_prefix(instance.name()),
        )
        .envs(&spec.env)
        .stdin(Stdio::null());
    match instance.base_config() {
        Some(path) => cmd.env(env::IOX2_CONFIG, path),
        None => cmd.env_remove(env::IOX2_CONFIG),
    };
    use std::os::unix::process::CommandExt;
    cmd.process_group(0);
    // SAFETY: the closure runs in the child between fork and exec and only calls prctl(2), which
    // is async-signal-safe; it touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    cmd.spawn()
}

/// Sends `signal` to the process group of `child` (the node and whatever it started).
pub fn signal_group(child: &Child, signal: rustix::process::Signal) {
    let pid = rustix::process::Pid::from_child(child);
    // The group may be gone already (the node exited): nothing to do then.
    let _ = rustix::process::kill_process_group(pid, signal);
}

/// True when a process with this pid exists.
pub fn alive(pid: u32) -> bool {
    rustix::process::Pid::from_raw(pid as i32)
        .is_some_and(|p| rustix::process::test_kill_process(p).is_ok())
}
