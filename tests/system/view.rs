//! `predator view` in a real terminal: a tmux pane (a private tmux server per test), read back
//! with `capture-pane`, driven with `send-keys`.

use std::path::Path;
use std::process::{Command, Output};

use crate::harness::*;

/// A tmux server of this test alone (its own socket), killed when dropped.
struct Tmux {
    socket: String,
}

impl Tmux {
    /// `None` when tmux is not installed (skipped), unless `PREDATOR_REQUIRE_PEERS=1`.
    fn start(name: &str) -> Option<Self> {
        let works = Command::new("tmux")
            .arg("-V")
            .output()
            .is_ok_and(|o| o.status.success());
        if !works {
            assert!(
                std::env::var("PREDATOR_REQUIRE_PEERS").as_deref() != Ok("1"),
                "PREDATOR_REQUIRE_PEERS=1 but tmux is not installed (apt-get install tmux)"
            );
            eprintln!("skipped: tmux is not installed (apt-get install tmux)");
            return None;
        }
        let tmux = Self {
            socket: format!("predator-{name}"),
        };
        tmux.ok(&["new-session", "-d", "-s", "view", "-x", "120", "-y", "40"]);
        Some(tmux)
    }

    fn run(&self, args: &[&str]) -> Output {
        Command::new("tmux")
            .args(["-L", &self.socket, "-f", "/dev/null"])
            .args(args)
            .output()
            .expect("run tmux")
    }

    fn ok(&self, args: &[&str]) -> String {
        let out = self.run(args);
        assert!(
            out.status.success(),
            "tmux {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    fn screen(&self) -> String {
        self.ok(&["capture-pane", "-p", "-t", "view"])
    }

    fn pane(&self, format: &str) -> String {
        self.ok(&["display-message", "-p", "-t", "view", format])
            .trim()
            .to_string()
    }
}

impl Drop for Tmux {
    fn drop(&mut self) {
        let _ = self.run(&["kill-server"]);
    }
}

/// The view of the shipped simulation shows every node by name and the controller's FSM state,
/// draws the CNN input and the laser scan heard on ROS 2, and `q` or Ctrl-C ends it with exit status 0 and the terminal given
/// back (no alternate screen left on).
#[test]
fn the_view_in_a_terminal_shows_the_nodes_and_the_fsm_state_and_q_restores_it() {
    let s = Scratch::new("view");
    let Some(tmux) = Tmux::start(&s.name) else {
        return;
    };
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/sim.toml");
    let mut launch = Launch::start(&config, &s.name, &[]);
    let nodes = [
        "world",
        "sensor",
        "accumulator",
        "inferencer",
        "extractor",
        "controller",
    ];
    launch.wait_running(&nodes);
    let exe = env!("CARGO_BIN_EXE_predator");
    // The shell reports the view's exit status and whether the terminal's settings (raw mode
    // off, echo on) are as before, then keeps the pane.
    let command = format!(
        "before=$(stty -g); {exe} view --name {name}; status=$?; \
         if [ \"$(stty -g)\" = \"$before\" ]; then t=restored; else t=changed; fi; \
         echo \"view exited $status, terminal $t\"; sleep 600",
        name = s.name
    );
    for key in ["q", "C-c"] {
        tmux.ok(&["respawn-pane", "-k", "-t", "view", &command]);
        let screen = wait_for("the view to show every node and an FSM state", || {
            let screen = tmux.screen();
            let fsm = predator_messages::FSM_NAMES
                .iter()
                .any(|f| screen.contains(&format!("state    {f}")));
            let all = nodes.iter().all(|n| screen.contains(&format!("│{n:<14} ")));
            // The CNN input in half blocks, and the laser scan in braille dots.
            let laser = screen.contains("Laser ±")
                && screen
                    .chars()
                    .any(|c| ('\u{2801}'..='\u{28ff}').contains(&c));
            (fsm && all && laser && screen.contains('▀')).then_some(screen)
        });
        assert!(screen.contains("running"), "{screen}");
        assert_eq!(
            tmux.pane("#{alternate_on}"),
            "1",
            "drawn on the alternate screen"
        );
        tmux.ok(&["send-keys", "-t", "view", key]);
        let line = wait_for(&format!("the view to exit on {key}"), || {
            let screen = tmux.screen();
            screen
                .lines()
                .find(|l| l.starts_with("view exited"))
                .map(str::to_string)
        });
        assert_eq!(line.trim(), "view exited 0, terminal restored", "{key}");
        assert_eq!(
            tmux.pane("#{alternate_on}"),
            "0",
            "{key}: off the alternate screen"
        );
    }
    assert!(launch.running(), "the instance runs on after the view left");
}

/// A view of an instance that does not run is an error at once that names it, and leaves no
/// iceoryx2 file of that instance behind.
#[test]
fn a_view_of_an_instance_that_does_not_run_fails_at_once_naming_it() {
    let s = Scratch::new("noview");
    let out = run(&["view", "--name", &s.name]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("no launcher is running for instance `{}`", s.name)),
        "{err}"
    );
    assert!(instance_files(&s.name).is_empty());
}
