//! When to restart a node that exited: the policy, the window and the backoff.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::config::{Policy, RestartPolicy};

/// What to do with a node that exited.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ExitDecision {
    /// Start it again after this delay.
    RestartAfter(Duration),
    /// Leave it down: the policy does not restart this kind of exit.
    Stay,
    /// Leave it down: it exited too often within the window.
    GiveUp,
}

/// Restarts of one node within the policy's window.
#[derive(Debug, Clone)]
pub struct RestartTracker {
    policy: RestartPolicy,
    recent: VecDeque<Instant>,
}

impl RestartTracker {
    /// A tracker for `policy`.
    pub fn new(policy: RestartPolicy) -> Self {
        Self {
            policy,
            recent: VecDeque::new(),
        }
    }

    /// Uses `policy` from now on (a reread config), keeping the restarts already counted.
    pub fn set_policy(&mut self, policy: RestartPolicy) {
        self.policy = policy;
    }

    /// The node exited at `now`; `failed` when with an error code or a signal.
    pub fn on_exit(&mut self, now: Instant, failed: bool) -> ExitDecision {
        let wanted = match self.policy.policy {
            Policy::Never => false,
            Policy::OnFailure => failed,
            Policy::Always => true,
        };
        if !wanted {
            return ExitDecision::Stay;
        }
        let window = Duration::from_secs_f64(self.policy.window_s);
        while self
            .recent
            .front()
            .is_some_and(|t| now.duration_since(*t) > window)
        {
            self.recent.pop_front();
        }
        if self.recent.len() >= self.policy.max as usize {
            return ExitDecision::GiveUp;
        }
        let doublings = self.recent.len().min(20) as u32;
        self.recent.push_back(now);
        let base = self.policy.backoff_ms;
        let cap = self.policy.backoff_max_ms.unwrap_or(base);
        let delay = base.saturating_mul(1u64 << doublings).min(cap);
        ExitDecision::RestartAfter(Duration::from_millis(delay))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn policy(policy: Policy, max: u32, backoff_max_ms: Option<u64>) -> RestartPolicy {
        RestartPolicy {
            policy,
            max,
            window_s: 10.0,
            backoff_ms: 100,
            backoff_max_ms,
            unresponsive_s: None,
        }
    }

    #[test]
    fn each_policy_restarts_what_it_says() {
        let t0 = Instant::now();
        let mut never = RestartTracker::new(policy(Policy::Never, 5, None));
        assert_eq!(never.on_exit(t0, true), ExitDecision::Stay);
        let mut on_failure = RestartTracker::new(policy(Policy::OnFailure, 5, None));
        assert_eq!(on_failure.on_exit(t0, false), ExitDecision::Stay);
        assert_eq!(
            on_failure.on_exit(t0, true),
            ExitDecision::RestartAfter(Duration::from_millis(100))
        );
        let mut always = RestartTracker::new(policy(Policy::Always, 5, None));
        assert!(matches!(
            always.on_exit(t0, false),
            ExitDecision::RestartAfter(_)
        ));
    }

    #[test]
    fn too_many_restarts_in_the_window_give_up_and_old_ones_expire() {
        let t0 = Instant::now();
        let mut t = RestartTracker::new(policy(Policy::Always, 2, None));
        assert!(matches!(t.on_exit(t0, true), ExitDecision::RestartAfter(_)));
        assert!(matches!(t.on_exit(t0, true), ExitDecision::RestartAfter(_)));
        assert_eq!(t.on_exit(t0, true), ExitDecision::GiveUp);
        let later = t0 + Duration::from_secs(11);
        assert!(matches!(
            t.on_exit(later, true),
            ExitDecision::RestartAfter(_)
        ));
    }

    #[test]
    fn backoff_doubles_up_to_its_cap() {
        let t0 = Instant::now();
        let mut t = RestartTracker::new(policy(Policy::Always, 10, Some(350)));
        let delays: Vec<_> = (0..4)
            .map(|_| match t.on_exit(t0, true) {
                ExitDecision::RestartAfter(d) => d.as_millis(),
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(delays, [100, 200, 350, 350]);
    }
}
