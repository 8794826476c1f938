//! `predator view`: a live terminal picture of a running instance (the CNN input, the ten
//! outputs, the prey's angle and distance, the controller's decision, the laser scan around the
//! robot, every node's counters).
//!
//! It attaches as the probe does: a late joiner that opens the topics' services without asking
//! for any QoS, with a small buffer, on services whose publishers overwrite the oldest sample
//! when a reader falls behind, so it can never slow a stage; it publishes and notifies nothing.
//! The scan is heard on the controller's ROS 2 domain by a best-effort listener
//! ([`predator_controller::ros::tap`]), which a reliable or best-effort writer never waits for.
//! What it draws is [`crate::view::render`] of a [`ViewState`]; this module only fills the state
//! and runs the terminal.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{ipc, Node, ServiceName};
use iceoryx2::service::port_factory::PortFactory as _;
use predator_controller::ros::tap::{Heard, RobotTap};
use predator_messages::{
    topic, CnnInput, CnnOutput, ControlRequest, ControllerState, PreyPosition, COMMAND_STATUS,
};
use predator_runtime::{clock, Instance, Payload};
use ratatui::crossterm::event::{self, Event};

use crate::view::{quits, render, ScanPicture, ViewState};

/// Buffer the view asks for (at most the service's): it shows the newest sample only.
const VIEW_BUFFER: usize = 4;
/// How often the screen is drawn and the inputs are read.
const FRAME: Duration = Duration::from_millis(100);
/// How often the launcher is asked for its status.
const STATUS_EVERY: Duration = Duration::from_secs(1);
/// How long one status request may take.
const STATUS_TIMEOUT: Duration = Duration::from_millis(800);
/// How often a service that is not open yet is tried again.
const RETRY_EVERY: Duration = Duration::from_secs(1);

/// The flags of `predator view`.
#[derive(Debug, clap::Args)]
pub struct ViewArgs {
    /// Instance name (default: the only running instance).
    #[arg(long)]
    pub name: Option<String>,
}

/// The newest sample of one topic, as a late joiner reads it.
struct Latest<T: Payload> {
    name: ServiceName,
    subscriber: Option<Subscriber<ipc::Service, T, ()>>,
    tried: Option<Instant>,
}

impl<T: Payload> Latest<T> {
    fn new(instance: &Instance, topic: &str) -> anyhow::Result<Self> {
        Ok(Self {
            name: instance.service_name(topic)?,
            subscriber: None,
            tried: None,
        })
    }

    /// Opens the service when it is there (without QoS: the launcher's settings stand).
    fn open(&mut self, node: &Node<ipc::Service>) {
        if self.subscriber.is_some() || self.tried.is_some_and(|t| t.elapsed() < RETRY_EVERY) {
            return;
        }
        self.tried = Some(Instant::now());
        let Ok(service) = node
            .service_builder(&self.name)
            .publish_subscribe::<T>()
            .open()
        else {
            return;
        };
        let buffer = service
            .static_config()
            .subscriber_max_buffer_size()
            .min(VIEW_BUFFER);
        match service.subscriber_builder().buffer_size(buffer).create() {
            Ok(s) => self.subscriber = Some(s),
            Err(e) => tracing::debug!(service = %self.name, error = ?e, "cannot subscribe"),
        }
    }

    /// Takes every waiting sample and gives `keep` the newest.
    fn newest(&mut self, node: &Node<ipc::Service>, keep: impl FnOnce(&T)) -> anyhow::Result<()> {
        self.open(node);
        let Some(sub) = &self.subscriber else {
            return Ok(());
        };
        let mut newest = None;
        while let Some(sample) = sub
            .receive()
            .map_err(|e| anyhow!("receive on {}: {e:?}", self.name))?
        {
            newest = Some(sample);
        }
        if let Some(sample) = newest {
            keep(sample.payload());
        }
        Ok(())
    }
}

/// Every input of the view.
struct Sources {
    input: Latest<CnnInput>,
    output: Latest<CnnOutput>,
    position: Latest<PreyPosition>,
    controller: Latest<ControllerState>,
    /// The listener on the first controller's robot link, or why there is none.
    laser: Result<RobotTap, String>,
    heard: Vec<Heard>,
    asked: Option<Instant>,
}

impl Sources {
    fn new(instance: &Instance) -> anyhow::Result<Self> {
        Ok(Self {
            input: Latest::new(instance, topic::CNN_INPUT.name)?,
            output: Latest::new(instance, topic::CNN_OUTPUT.name)?,
            position: Latest::new(instance, topic::PREY_POSITION.name)?,
            controller: Latest::new(instance, topic::CONTROLLER_STATE.name)?,
            laser: listen(instance),
            heard: Vec::new(),
            asked: None,
        })
    }

    /// The newest scan the listener heard since the last frame.
    fn newest_scan(&mut self) -> Option<ScanPicture> {
        let tap = self.laser.as_mut().ok()?;
        self.heard.clear();
        tap.wait(Duration::ZERO, &mut self.heard);
        self.heard.iter().rev().find_map(|h| match h {
            Heard::Scan(s) => Some(ScanPicture {
                angle_min_rad: s.angle_min,
                angle_increment_rad: s.angle_increment,
                range_min_m: s.range_min,
                range_max_m: s.range_max,
                ranges_m: s.ranges.clone(),
                received_host_ns: clock::now_host_ns(),
            }),
            _ => None,
        })
    }

    /// Brings `state` up to date.
    fn update(
        &mut self,
        node: &Node<ipc::Service>,
        instance: &Instance,
        state: &mut ViewState,
    ) -> anyhow::Result<()> {
        self.input
            .newest(node, |m| state.input = Some(Box::new(*m)))?;
        self.output.newest(node, |m| state.output = Some(*m))?;
        self.position.newest(node, |m| state.position = Some(*m))?;
        self.controller
            .newest(node, |m| state.controller = Some(*m))?;
        if let Some(scan) = self.newest_scan() {
            state.scan = Some(scan);
        }
        state.scan_note = self.laser.as_ref().err().cloned();
        if self.asked.is_none_or(|t| t.elapsed() >= STATUS_EVERY) {
            self.asked = Some(Instant::now());
            let request = ControlRequest {
                command: COMMAND_STATUS,
                ..ControlRequest::default()
            };
            match crate::control::call(instance, request, STATUS_TIMEOUT) {
                Ok(reply) => {
                    let n = (reply.node_count as usize).min(reply.nodes.len());
                    state.nodes = reply.nodes[..n].to_vec();
                    state.status_note = None;
                }
                Err(e) => state.status_note = Some(crate::cli::error_text(&e)),
            }
        }
        state.now_host_ns = clock::now_host_ns();
        Ok(())
    }
}

/// Runs `predator view` until `q`, Esc, Ctrl-C or SIGTERM, and restores the terminal.
pub fn run(args: &ViewArgs) -> anyhow::Result<()> {
    // No logger: a line on stderr would tear the screen.
    let instance = super::instance(args.name.as_deref())?;
    if !is_running(&instance) {
        bail!(
            "no launcher is running for instance `{}` (start one with `predator launch`)",
            instance.name()
        );
    }
    if !std::io::stdout().is_terminal() {
        bail!("predator view draws in a terminal, and its output is not one");
    }
    let node = instance.create_node::<ipc::Service>(&format!("view-{}", std::process::id()))?;
    let mut sources = Sources::new(&instance)?;
    let mut state = ViewState::new(instance.name());
    let mut terminal = ratatui::try_init().context("cannot set up the terminal")?;
    let result = (|| -> anyhow::Result<()> {
        loop {
            sources.update(&node, &instance, &mut state)?;
            terminal
                .draw(|frame| render(frame, &state))
                .context("cannot draw")?;
            if wants_quit(FRAME)? || predator_runtime::signals::after_interrupt() {
                return Ok(());
            }
        }
    })();
    ratatui::restore();
    // A view of an instance that is not running must not leave its files behind.
    if !is_running(&instance) {
        drop(sources);
        drop(node);
        crate::cleanup::finish(&instance)?;
    }
    result
}

/// A listener on the robot link of the instance's first controller (the laser scan is on
/// ROS 2, not on iceoryx2), joined as that controller joins its domain (loopback only when it
/// is); or why there is none.
fn listen(instance: &Instance) -> Result<RobotTap, String> {
    let links = crate::registry::running()
        .into_iter()
        .find(|e| e.name == instance.name())
        .map(|e| e.robot_links)
        .unwrap_or_default();
    let Some(link) = links.first() else {
        return Err("no controller in this instance: no robot link to listen to".into());
    };
    let Some(topics) = link.topics() else {
        return Err("the launcher is older than the view: restart it to see the scan".into());
    };
    let name = format!("predator_view_{}", std::process::id());
    RobotTap::connect(link.domain, link.loopback_only, &topics, &name)
        .map_err(|e| format!("cannot listen on DDS domain {}: {e}", link.domain))
}

/// Whether the launcher of `instance` runs.
fn is_running(instance: &Instance) -> bool {
    crate::registry::running()
        .iter()
        .any(|e| e.name == instance.name())
}

/// Waits up to `timeout` for input; true when a key asks to quit.
fn wants_quit(timeout: Duration) -> anyhow::Result<bool> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if !event::poll(left).context("cannot read the terminal")? {
            return Ok(false);
        }
        if let Event::Key(key) = event::read().context("cannot read the terminal")? {
            if quits(&key) {
                return Ok(true);
            }
        }
        if left.is_zero() {
            return Ok(false);
        }
    }
}
