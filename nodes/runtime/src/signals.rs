//! Which signals stop a process: SIGINT and SIGTERM, and nothing else.
//!
//! iceoryx2 installs one handler for every non-fatal signal it can catch (SIGCONT, SIGTSTP,
//! SIGUSR1, SIGURG, ...) and reports any of them that cuts a wait short as `Interrupt`. A freeze and resume (`kill -STOP` / `kill -CONT`, a shell's `fg`) sends
//! SIGCONT, so a loop that took `Interrupt` for a stop request would end a healthy node. The
//! functions here look at which signal it was and wait again unless it asks to stop.
//!
//! Because iceoryx2's handler catches SIGTSTP too, Ctrl-Z would no longer suspend the process;
//! [`after_interrupt`] suspends it as the default action would (with SIGSTOP, which nobody can
//! catch), so Ctrl-Z and `fg` behave as in any other program.

use std::time::Duration;

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;
use iceoryx2::waitset::{WaitSet, WaitSetRunError, WaitSetRunResult};
use iceoryx2_bb_posix::signal::{NonFatalFetchableSignal, SignalHandler};

/// What a process does about a signal that interrupted its wait.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnSignal {
    /// SIGINT or SIGTERM: leave the loop and shut down cleanly.
    Stop,
    /// SIGTSTP (Ctrl-Z): suspend, as the default action would, then go on.
    Suspend,
    /// Anything else (SIGCONT after a freeze, SIGUSR1, SIGURG, none known): go on waiting.
    Continue,
}

/// What to do about `signal`, the last one iceoryx2's handler caught (`None`: none since the
/// last look, e.g. an interrupt with no handler of ours, as after SIGSTOP and SIGCONT).
pub fn classify(signal: Option<NonFatalFetchableSignal>) -> OnSignal {
    match signal {
        Some(NonFatalFetchableSignal::Interrupt | NonFatalFetchableSignal::Terminate) => {
            OnSignal::Stop
        }
        Some(NonFatalFetchableSignal::TerminalStop) => OnSignal::Suspend,
        _ => OnSignal::Continue,
    }
}

/// Reads (and so resets) the last signal iceoryx2's handler caught and acts on it: returns true
/// when the process was asked to stop, suspends it on SIGTSTP. The caller must act on a `true`
/// itself: iceoryx2's next wait would not see the request again.
pub fn after_interrupt() -> bool {
    let signal = SignalHandler::last_signal();
    match classify(signal) {
        OnSignal::Stop => true,
        OnSignal::Suspend => {
            tracing::info!("suspended (SIGTSTP); continues on SIGCONT");
            // Stops this process until SIGCONT; the call returns once it runs again.
            let _ = rustix::process::kill_process(
                rustix::process::getpid(),
                rustix::process::Signal::STOP,
            );
            false
        }
        OnSignal::Continue => {
            if signal.is_some() {
                tracing::debug!(?signal, "a signal that is no stop request");
            }
            false
        }
    }
}

/// `waitset.wait_and_process(f)`, but a signal other than SIGINT or SIGTERM does not end it.
/// Returns `TerminationRequest` on SIGINT/SIGTERM, and whatever else iceoryx2 returns
/// (`StopRequest` when `f` said stop).
///
/// Each round looks at the last signal itself before it waits: iceoryx2 reads (and resets) it at
/// the start of every wait and keeps only SIGINT and SIGTERM, so a SIGTSTP that came while the
/// callback ran would otherwise be lost.
pub fn wait_and_process<S: Service, F>(
    waitset: &WaitSet<S>,
    mut f: F,
) -> Result<WaitSetRunResult, WaitSetRunError>
where
    F: FnMut(WaitSetAttachmentId<S>) -> CallbackProgression,
{
    loop {
        if after_interrupt() {
            return Ok(WaitSetRunResult::TerminationRequest);
        }
        match waitset.wait_and_process_once(&mut f)? {
            // The signal is looked at on the next round.
            WaitSetRunResult::Interrupt | WaitSetRunResult::AllEventsHandled => {}
            other => return Ok(other),
        }
    }
}

/// `node.wait(cycle)` for a polling loop: false when the process was asked to stop (SIGINT or
/// SIGTERM), true otherwise (also after any other signal).
pub fn node_wait<S: Service>(node: &Node<S>, cycle: Duration) -> bool {
    match node.wait(cycle) {
        Ok(()) => true,
        Err(NodeWaitFailure::TerminationRequest) => false,
        Err(NodeWaitFailure::Interrupt) => !after_interrupt(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_sigint_and_sigterm_stop_and_sigtstp_suspends() {
        use NonFatalFetchableSignal as S;
        assert_eq!(classify(Some(S::Interrupt)), OnSignal::Stop);
        assert_eq!(classify(Some(S::Terminate)), OnSignal::Stop);
        assert_eq!(classify(Some(S::TerminalStop)), OnSignal::Suspend);
        for other in [
            S::Continue,
            S::UserDefined1,
            S::UrgentDataAvailableAtSocket,
            S::Abort,
        ] {
            assert_eq!(classify(Some(other)), OnSignal::Continue, "{other:?}");
        }
        assert_eq!(classify(None), OnSignal::Continue);
    }
}
