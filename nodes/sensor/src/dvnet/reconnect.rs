//! A DV network stream that connects again whenever the server goes away.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crate::aedat4::{Aedat4Header, Aedat4Stats};
use crate::packet::Packet;

use super::{DvNetClient, DvNetError, DvNetOptions};

/// How long [`Reconnecting`] waits between connection attempts: `initial`, then twice as long
/// after every failed attempt, up to `max`. The first wait follows a lost connection (or a
/// failed first attempt); a connection made starts the sequence again.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    /// The first wait (100 ms).
    pub initial: Duration,
    /// The longest wait (2 s).
    pub max: Duration,
}

impl Default for Backoff {
    fn default() -> Self {
        Self {
            initial: Duration::from_millis(100),
            max: Duration::from_secs(2),
        }
    }
}

/// What one [`Reconnecting::next_packet`] call did.
#[derive(Debug)]
#[non_exhaustive]
#[must_use]
pub enum Status {
    /// A packet was decoded into `out`.
    Packet,
    /// Nothing arrived in time, or the next connection attempt is not due yet.
    Idle,
    /// A connection was made and its IOHeader read ([`Reconnecting::header`]).
    Connected {
        /// Connections made so far, this one included (1 for the first; more are reconnects).
        connects: u64,
    },
    /// The connection was lost, or a connection attempt failed.
    Disconnected {
        /// Why.
        error: DvNetError,
        /// When the next attempt is due.
        retry_in: Duration,
        /// Failed attempts in a row: 0 when a live connection was just lost, 1 for the first
        /// failed attempt after that (or at the start), and so on. A change of state is
        /// `failures <= 1`; log the others quietly.
        failures: u32,
    },
}

/// What a [`Reconnecting`] has seen so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReconnectStats {
    /// Connections made (IOHeader read).
    pub connects: u64,
    /// Live connections lost.
    pub losses: u64,
    /// Connection attempts that failed (refused, timed out, bad IOHeader).
    pub failed_attempts: u64,
    /// Received and decoded, over all connections (see [`DvNetClient::stats`]).
    pub decoded: Aedat4Stats,
}

impl ReconnectStats {
    /// Connections made after the first.
    pub fn reconnects(&self) -> u64 {
        self.connects.saturating_sub(1)
    }
}

/// A DV network stream that connects again, with a [`Backoff`], whenever the connection is
/// lost, and reads the new IOHeader each time.
///
/// It connects on the first [`Self::next_packet`] call, not on construction. A connection
/// attempt blocks for at most [`DvNetOptions::connect_timeout`] plus
/// [`DvNetOptions::header_timeout`] (immediate on loopback when nothing listens).
#[derive(Debug)]
pub struct Reconnecting {
    addr: SocketAddr,
    options: DvNetOptions,
    backoff: Backoff,
    /// The wait after the next failed attempt.
    delay: Duration,
    client: Option<DvNetClient>,
    next_attempt: Instant,
    failures: u32,
    stats: ReconnectStats,
}

impl Reconnecting {
    /// A stream from the server at `addr`; nothing happens until [`Self::next_packet`].
    pub fn new(addr: SocketAddr, options: DvNetOptions, backoff: Backoff) -> Self {
        Self {
            addr,
            options,
            backoff,
            delay: backoff.initial,
            client: None,
            next_attempt: Instant::now(),
            failures: 0,
            stats: ReconnectStats::default(),
        }
    }

    /// The server's address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The IOHeader of the current connection; `None` while disconnected.
    pub fn header(&self) -> Option<&Aedat4Header> {
        self.client.as_ref().map(DvNetClient::header)
    }

    /// Whether a connection is up.
    pub fn is_connected(&self) -> bool {
        self.client.is_some()
    }

    /// Connections, losses, failed attempts, and what was decoded over all connections.
    pub fn stats(&self) -> ReconnectStats {
        let mut stats = self.stats;
        if let Some(client) = &self.client {
            add(&mut stats.decoded, client.stats());
        }
        stats
    }

    /// Waits up to `timeout` for the next packet, connecting first when a connection is due,
    /// and decodes it into `out` (cleared first, and left empty unless [`Status::Packet`]).
    ///
    /// Returns `Err` only for [`DvNetError::BadPacket`], after which the connection goes on;
    /// every other error ends the connection and comes back as [`Status::Disconnected`]. A
    /// call that connects can take longer than `timeout` (see the type's documentation).
    pub fn next_packet(
        &mut self,
        out: &mut Packet,
        timeout: Duration,
    ) -> Result<Status, DvNetError> {
        if let Some(client) = &mut self.client {
            return match client.next_packet(out, timeout) {
                Ok(true) => Ok(Status::Packet),
                Ok(false) => Ok(Status::Idle),
                Err(error) if !error.is_fatal() => Err(error),
                Err(error) => {
                    add(&mut self.stats.decoded, client.stats());
                    self.client = None;
                    self.stats.losses += 1;
                    self.failures = 0;
                    Ok(self.schedule(error))
                }
            };
        }
        out.clear();
        let wait = self.next_attempt.saturating_duration_since(Instant::now());
        if !wait.is_zero() {
            std::thread::sleep(wait.min(timeout));
            if Instant::now() < self.next_attempt {
                return Ok(Status::Idle);
            }
        }
        match DvNetClient::connect(self.addr, self.options) {
            Ok(client) => {
                self.client = Some(client);
                self.stats.connects += 1;
                self.failures = 0;
                self.delay = self.backoff.initial;
                Ok(Status::Connected {
                    connects: self.stats.connects,
                })
            }
            Err(error) => {
                self.stats.failed_attempts += 1;
                self.failures = self.failures.saturating_add(1);
                Ok(self.schedule(error))
            }
        }
    }

    /// Sets the next attempt one backoff step from now and reports `error`.
    fn schedule(&mut self, error: DvNetError) -> Status {
        let retry_in = self.delay;
        self.delay = (self.delay.saturating_mul(2)).min(self.backoff.max);
        self.next_attempt = Instant::now() + retry_in;
        Status::Disconnected {
            error,
            retry_in,
            failures: self.failures,
        }
    }
}

/// Adds the counts of one connection's `stats` to `total`.
fn add(total: &mut Aedat4Stats, stats: &Aedat4Stats) {
    total.bytes_read += stats.bytes_read;
    total.packets += stats.packets;
    total.add_decoded(stats);
}
