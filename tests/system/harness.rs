//! Starting instances, asking them things, and waiting for conditions.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde_json::Value;

#[path = "../peers.rs"]
mod peers;

/// Deadline for anything a loaded 2-core machine should manage.
pub const PATIENCE: Duration = Duration::from_secs(60);

pub fn predator() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_predator"));
    c.env("PREDATOR_LOG", "warn");
    c
}

/// A unique instance name and folder for one test.
pub struct Scratch {
    pub name: String,
    pub dir: PathBuf,
}

impl Scratch {
    pub fn new(tag: &str) -> Self {
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, Ordering::SeqCst);
        let name = format!("{tag}{}x{n}", std::process::id());
        assert!(name.len() <= 24, "instance name {name} too long");
        let dir = std::env::temp_dir().join(format!("predator-test-{name}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self { name, dir }
    }

    pub fn write(&self, file: &str, text: &str) -> PathBuf {
        let p = self.dir.join(file);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A running `predator launch`; stopped (SIGTERM, then SIGKILL) when dropped.
pub struct Launch {
    child: Option<Child>,
    pub name: String,
}

impl Launch {
    pub fn start(config: &Path, name: &str, extra: &[&str]) -> Self {
        Self::start_logging(config, name, extra, Stdio::inherit())
    }

    /// [`Self::start`] with the launcher's (and so every node's) log written to `log`.
    pub fn start_logged(config: &Path, name: &str, log: &Path) -> Self {
        let file = std::fs::File::create(log).expect("create the log file");
        Self::start_logging(config, name, &[], Stdio::from(file))
    }

    fn start_logging(config: &Path, name: &str, extra: &[&str], stderr: Stdio) -> Self {
        let mut command = predator();
        command
            .arg("launch")
            .arg(config)
            .args(["--name", name])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(stderr);
        // A test run killed before its drops ran must not leave launchers (and their nodes)
        // running: the launcher gets SIGTERM when the thread that started it ends.
        use std::os::unix::process::CommandExt;
        // SAFETY: the closure runs in the child between fork and exec and only calls prctl(2),
        // which is async-signal-safe; it touches no memory of the parent.
        unsafe {
            command.pre_exec(|| {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM as libc::c_ulong) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = command.spawn().expect("start predator launch");
        Self {
            child: Some(child),
            name: name.to_string(),
        }
    }

    fn child(&mut self) -> &mut Child {
        self.child.as_mut().expect("launcher still owned")
    }

    /// The launcher's pid.
    pub fn pid(&mut self) -> u32 {
        self.child().id()
    }

    /// Whether the launcher is still running.
    pub fn running(&mut self) -> bool {
        matches!(self.child().try_wait(), Ok(None))
    }

    /// Waits until every node in `nodes` runs with a pid.
    pub fn wait_running(&mut self, nodes: &[&str]) -> Value {
        let name = self.name.clone();
        // What the launcher last said, so a timeout shows which node was not running and why.
        let mut last = None;
        let deadline = Instant::now() + PATIENCE;
        loop {
            if let Ok(Some(status)) = self.child().try_wait() {
                panic!("the launcher of {name} exited early: {status}");
            }
            if let Some(s) = status(&name) {
                let all = nodes
                    .iter()
                    .all(|n| node(&s, n).is_some_and(|v| v["state"] == "running" && v["pid"] != 0));
                if all {
                    return s;
                }
                last = Some(s);
            }
            assert!(
                Instant::now() < deadline,
                "timed out waiting for nodes {nodes:?} of {name} running; last status: {}",
                last.as_ref()
                    .map_or("none (the launcher never answered)".to_string(), |s| s
                        .to_string())
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Waits for the launcher to exit by itself and returns its output.
    pub fn wait_exit(mut self) -> Output {
        let name = self.name.clone();
        wait_for(&format!("launcher {name} to exit"), || {
            self.child().try_wait().unwrap().map(|_| ())
        });
        self.child.take().unwrap().wait_with_output().unwrap()
    }
}

impl Drop for Launch {
    fn drop(&mut self) {
        let Some(child) = self.child.as_mut() else {
            return;
        };
        if let Ok(None) = child.try_wait() {
            let pid = rustix::process::Pid::from_child(child);
            let _ = rustix::process::kill_process(pid, rustix::process::Signal::TERM);
            let deadline = Instant::now() + Duration::from_secs(20);
            while Instant::now() < deadline {
                if let Ok(Some(_)) = child.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Polls `f` until it returns `Some`, for up to [`PATIENCE`].
pub fn wait_for<T>(what: &str, mut f: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + PATIENCE;
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// `predator status --json --name NAME`, or None while the launcher does not answer.
pub fn status(name: &str) -> Option<Value> {
    let out = predator()
        .args(["status", "--json", "--name", name])
        .output()
        .unwrap();
    if !out.status.success() {
        return None;
    }
    serde_json::from_slice(&out.stdout).ok()
}

/// The status entry of `node`.
pub fn node<'a>(status: &'a Value, node: &str) -> Option<&'a Value> {
    status["nodes"]
        .as_array()?
        .iter()
        .find(|n| n["node"] == node)
}

pub fn pid_of(status: &Value, n: &str) -> u64 {
    node(status, n).and_then(|v| v["pid"].as_u64()).unwrap_or(0)
}

/// `predator replay TRIAL --name NAME --json EXTRA...` to completion: its summary.
pub fn replay(name: &str, trial: &Path, extra: &[&str]) -> Value {
    let trial = trial.to_str().unwrap();
    let mut args = vec!["replay", trial, "--name", name, "--json"];
    args.extend_from_slice(extra);
    let out = run_ok(&args);
    serde_json::from_slice(&out.stdout).expect("the replay's summary is JSON")
}

/// Runs `predator ARGS` to completion.
pub fn run(args: &[&str]) -> Output {
    predator().args(args).output().unwrap()
}

/// Runs `predator ARGS` to completion and asserts that it succeeded (its stderr when not).
pub fn run_ok(args: &[&str]) -> Output {
    let out = run(args);
    assert!(
        out.status.success(),
        "predator {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// The peer Python if it runs `import` (see `tests/peers.rs`); `packages` is what to
/// pip-install for it.
pub fn peer_python(import: &str, packages: &str) -> Option<PathBuf> {
    peers::peer_python(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join(".."),
        import,
        packages,
    )
}

/// `predator probe SERVICE --json --count N --name NAME`: the parsed lines.
pub fn probe(name: &str, service: &str, count: u64) -> Vec<Value> {
    let out = run_ok(&[
        "probe",
        service,
        "--json",
        "--count",
        &count.to_string(),
        "--name",
        name,
    ]);
    json_lines(&out.stdout)
}

pub fn json_lines(bytes: &[u8]) -> Vec<Value> {
    String::from_utf8_lossy(bytes)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
        .collect()
}

/// A probe running in the background, its lines arriving on a channel.
pub struct Stream {
    child: Child,
    pub lines: mpsc::Receiver<Value>,
}

impl Stream {
    pub fn start(name: &str, service: &str) -> Self {
        let mut child = predator()
            .args(["probe", service, "--json", "--name", name])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(serde_json::from_str(&line).unwrap()).is_err() {
                    break;
                }
            }
        });
        Self { child, lines: rx }
    }

    /// Freezes the probe process (SIGSTOP), as a reader that stopped reading.
    pub fn stop_process(&self) {
        let pid = rustix::process::Pid::from_child(&self.child);
        rustix::process::kill_process(pid, rustix::process::Signal::STOP).unwrap();
    }

    /// Lets a frozen probe go on (SIGCONT).
    pub fn continue_process(&self) {
        let pid = rustix::process::Pid::from_child(&self.child);
        rustix::process::kill_process(pid, rustix::process::Signal::CONT).unwrap();
    }

    /// The next line, within [`PATIENCE`].
    pub fn next(&self) -> Value {
        self.lines
            .recv_timeout(PATIENCE)
            .expect("the probe printed nothing")
    }
}

impl Drop for Stream {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn alive(pid: u64) -> bool {
    Path::new(&format!("/proc/{pid}")).exists()
        && !std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .is_ok_and(|s| s.split(") ").nth(1).is_some_and(|r| r.starts_with('Z')))
}

/// The instance's iceoryx2 files left on this machine.
pub fn instance_files(name: &str) -> Vec<PathBuf> {
    predator::cleanup::instance_files(&predator_runtime::Instance::new(name, None).unwrap())
}

/// A config with the synthetic sensor (batches every `batch_ms`) and the accumulator.
pub fn pipeline_config(batch_ms: f64, events_per_frame: u32) -> String {
    format!(
        r#"
name = "unused"
stop_timeout_ms = 5000
[nodes.sensor]
stage = "sensor"
restart = {{ policy = "on-failure", max = 20, window_s = 60, backoff_ms = 100 }}
[nodes.sensor.params]
source = "synthetic"
event_rate_hz = 100000.0
batch_period_ms = {batch_ms}

[nodes.accumulator]
stage = "accumulator"
restart = {{ policy = "on-failure", max = 20, window_s = 60, backoff_ms = 100 }}
[nodes.accumulator.params]
events_per_frame = {events_per_frame}
"#
    )
}
