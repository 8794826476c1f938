//! Multi-process tests: the real `predator` binary, real processes, real iceoryx2.
//!
//! Every test runs its own instance (a unique name, so its own iceoryx2 domain) from its own
//! temporary folder, waits on conditions with generous deadlines (never on fixed sleeps), and
//! stops what it started even when it fails.

mod harness;

mod chase;
mod cli;
mod config_errors;
mod control;
mod inferencer;
mod isolation;
mod latency;
mod pipeline;
mod python;
mod recordings;
mod recordings_cut;
mod signals;
mod supervision;
mod trial;
mod view;
