//! Decoding on several threads: the calling thread reads packets, workers decompress and decode
//! them, and the results come back in file order.
//!
//! Packet `n` goes to worker `n % workers`, and each worker answers its packets in the order it
//! got them, so the calling thread receives packet `n` from that worker's answer channel: no
//! reordering buffer, and a worker that died (it cannot: decoding does not panic) would show as
//! a closed channel rather than a hang.

use std::io::Read;
use std::ops::ControlFlow;
use std::sync::mpsc;

use crate::aedat2::Packet;

use super::decode::{decode, Aedat4Stats, PacketInfo, RawPacket, Scratch};
use super::error::Aedat4Error;
use super::reader::Aedat4Reader;

/// Most workers [`Aedat4Reader::for_each_parallel`] starts.
pub const MAX_WORKERS: usize = 64;

/// How [`Aedat4Reader::for_each_parallel`] spreads the work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParallelOptions {
    /// Decoding threads, `1..=`[`MAX_WORKERS`] (clamped).
    pub workers: usize,
    /// Packets in flight: read but not yet handed out (at least `workers`; raised to it).
    /// Memory is about `ahead` times the largest packet, stored and decoded.
    pub ahead: usize,
}

impl Default for ParallelOptions {
    /// As many workers as the machine has cores (at least 2), 4 packets in flight each.
    fn default() -> Self {
        let workers = std::thread::available_parallelism()
            .map_or(2, usize::from)
            .clamp(2, MAX_WORKERS);
        Self {
            workers,
            ahead: 4 * workers,
        }
    }
}

/// A packet on its way through a worker, and what decoding it gave.
#[derive(Default)]
struct Job {
    raw: RawPacket,
    packet: Packet,
    result: Option<Result<(), Aedat4Error>>,
    stats: Aedat4Stats,
}

impl<R: Read> Aedat4Reader<R> {
    /// Decodes the rest of the file on `options.workers` threads, handing each packet to `f` in
    /// file order on the calling thread, filled as [`Self::next_packet`] would have filled it.
    ///
    /// Stops when `f` returns [`ControlFlow::Break`], at the end of the file, or at the first
    /// error in file order, which it returns after handing out every packet before it. The
    /// reader is finished afterwards (packets read ahead are dropped): [`Self::next_packet`]
    /// returns `Ok(false)`. The stats count every packet read and the items handed out.
    pub fn for_each_parallel<F>(
        &mut self,
        options: ParallelOptions,
        mut f: F,
    ) -> Result<(), Aedat4Error>
    where
        F: FnMut(&PacketInfo, &Packet) -> ControlFlow<()>,
    {
        let workers = options.workers.clamp(1, MAX_WORKERS);
        let ahead = options.ahead.max(workers);
        let Self {
            framing,
            header,
            options: reader_options,
            stats,
            ..
        } = self;
        let (header, limit) = (&*header, reader_options.max_packet_bytes);
        let result = std::thread::scope(|scope| {
            let mut to_workers = Vec::with_capacity(workers);
            let mut from_workers = Vec::with_capacity(workers);
            for _ in 0..workers {
                let (job_tx, job_rx) = mpsc::channel::<Job>();
                let (done_tx, done_rx) = mpsc::channel::<Job>();
                scope.spawn(move || {
                    let mut scratch = Scratch::default();
                    for mut job in job_rx {
                        job.stats = Aedat4Stats::default();
                        let result = decode(
                            header,
                            limit,
                            &job.raw,
                            &mut scratch,
                            &mut job.packet,
                            &mut job.stats,
                        );
                        job.result = Some(result);
                        if done_tx.send(job).is_err() {
                            break;
                        }
                    }
                });
                to_workers.push(job_tx);
                from_workers.push(done_rx);
            }
            let mut free: Vec<Job> = (0..ahead).map(|_| Job::default()).collect();
            let (mut sent, mut delivered) = (0u64, 0u64);
            let mut read_error = None;
            loop {
                while read_error.is_none() && sent - delivered < ahead as u64 {
                    let Some(mut job) = free.pop() else { break };
                    match framing.next_raw(&mut job.raw, stats) {
                        Ok(true) => {
                            let worker = (sent % workers as u64) as usize;
                            if to_workers[worker].send(job).is_err() {
                                return Ok(());
                            }
                            sent += 1;
                        }
                        Ok(false) => {
                            free.push(job);
                            break;
                        }
                        Err(error) => read_error = Some(error),
                    }
                }
                if delivered == sent {
                    return read_error.map_or(Ok(()), Err);
                }
                let worker = (delivered % workers as u64) as usize;
                let Ok(job) = from_workers[worker].recv() else {
                    return Ok(());
                };
                delivered += 1;
                stats.add_decoded(&job.stats);
                match job.result {
                    Some(Err(error)) => return Err(error),
                    _ => {
                        if f(&job.raw.info, &job.packet).is_break() {
                            return Ok(());
                        }
                    }
                }
                free.push(job);
            }
            // Dropping `to_workers` here ends the workers; the scope joins them.
        });
        framing.finish();
        result
    }
}
