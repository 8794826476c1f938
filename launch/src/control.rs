//! The control channel of an instance: iceoryx2 request-response, with an event service of the
//! same name that wakes the launcher (a server cannot sit in a WaitSet itself).

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::{ipc, Node};
use predator_messages::{topic, ControlReply, ControlRequest, MAX_IOX2_NODES};
use predator_runtime::Instance;

/// A request the launcher has taken and not yet answered.
pub type PendingRequest = ActiveRequest<ipc::Service, ControlRequest, (), ControlReply, ()>;

/// The launcher's end.
pub struct ControlServer {
    server: Server<ipc::Service, ControlRequest, (), ControlReply, ()>,
    listener: Listener<ipc::Service>,
}

impl ControlServer {
    /// Creates the control services of `instance`. Fails when another launcher serves them.
    pub fn create(node: &Node<ipc::Service>, instance: &Instance) -> anyhow::Result<Self> {
        let name = instance.service_name(topic::CONTROL)?;
        let service = node
            .service_builder(&name)
            .request_response::<ControlRequest, ControlReply>()
            .max_servers(1)
            .max_clients(8)
            .max_nodes(MAX_IOX2_NODES)
            .open_or_create()
            .map_err(|e| anyhow!("cannot open control service {name}: {e:?}"))?;
        let server = service.server_builder().create().map_err(|e| {
            anyhow!("cannot serve {name} (is another launcher of this instance running?): {e:?}")
        })?;
        let listener = node
            .service_builder(&name)
            .event()
            .max_nodes(MAX_IOX2_NODES)
            .open_or_create()
            .map_err(|e| anyhow!("cannot open control events {name}: {e:?}"))?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("cannot listen on {name}: {e:?}"))?;
        Ok(Self { server, listener })
    }

    /// The listener to attach to the launcher's WaitSet.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Takes the next waiting request (after consuming the wake-up events).
    pub fn receive(&self) -> Option<PendingRequest> {
        let _ = self.listener.try_wait(|_| {});
        match self.server.receive() {
            Ok(r) => r,
            Err(e) => {
                tracing::warn!(error = ?e, "cannot receive control request");
                None
            }
        }
    }
}

/// Answers `request` with `reply`.
pub fn answer(request: PendingRequest, reply: &ControlReply) {
    if let Err(e) = request.send_copy(*reply) {
        tracing::warn!(error = ?e, "cannot answer control request");
    }
}

/// Sends `request` to the launcher of `instance` and waits up to `timeout` for the answer.
pub fn call(
    instance: &Instance,
    request: ControlRequest,
    timeout: Duration,
) -> anyhow::Result<ControlReply> {
    let not_running = || {
        anyhow!(
            "no launcher is running for instance `{}` (start one with `predator launch`)",
            instance.name()
        )
    };
    // Ask the registry first: a control command for an instance that does not run must not
    // leave iceoryx2 files of that instance behind.
    if !crate::registry::running()
        .iter()
        .any(|e| e.name == instance.name())
    {
        return Err(not_running());
    }
    let node = instance.create_node::<ipc::Service>(&format!("ctl-{}", std::process::id()))?;
    let name = instance.service_name(topic::CONTROL)?;
    let service = node
        .service_builder(&name)
        .request_response::<ControlRequest, ControlReply>()
        .open()
        .map_err(|_| not_running())?;
    let client = service
        .client_builder()
        .create()
        .map_err(|e| anyhow!("cannot create control client: {e:?}"))?;
    let notifier: Notifier<ipc::Service> = node
        .service_builder(&name)
        .event()
        .open()
        .map_err(|_| not_running())?
        .notifier_builder()
        .create()
        .map_err(|e| anyhow!("cannot notify the launcher: {e:?}"))?;
    let pending = client
        .send_copy(request)
        .map_err(|e| anyhow!("cannot send control request: {e:?}"))?;
    notifier
        .notify()
        .map_err(|e| anyhow!("cannot wake the launcher: {e:?}"))?;
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(reply) = pending
            .receive()
            .map_err(|e| anyhow!("cannot receive the launcher's answer: {e:?}"))?
        {
            return Ok(*reply.payload());
        }
        if Instant::now() >= deadline {
            bail!(
                "the launcher of instance `{}` did not answer within {:.1} s",
                instance.name(),
                timeout.as_secs_f64()
            );
        }
        // A short-lived command waiting for one answer: a 2 ms poll costs nothing and keeps
        // the launcher free of a per-client event service.
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// Fails with the launcher's message when it refused the command.
pub fn check(reply: &ControlReply) -> anyhow::Result<()> {
    if reply.ok == 1 {
        Ok(())
    } else {
        Err(anyhow!("{}", predator_messages::text_of(&reply.message)))
            .context("the launcher refused")
    }
}
