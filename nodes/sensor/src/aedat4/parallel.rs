//! Decoding on several threads: the calling thread walks the packet headers, the decoders (the
//! calling thread and workers) read, decompress and decode the packets, and the results come
//! back in file order.
//!
//! Each decoder reads its packets itself, at their offsets ([`ReadAt`]): the copy out of the
//! page cache (half the work of an uncompressed file) is spread over the threads too, and a
//! packet's bytes are read, decoded and held on the one core. Packet `n` goes to decoder
//! `n % decoders`, and each worker answers its packets in the order it got them, so the calling
//! thread receives packet `n` from that worker's answer channel (or decodes it, if it is its
//! own): no reordering buffer. Each decoder keeps its own set of buffers, so they stay in its
//! core's cache.

use std::fs::File;
use std::io::{self, Cursor, Read};
use std::ops::ControlFlow;
use std::sync::mpsc;

use crate::io::read_full;
use crate::packet::Packet;

use super::decode::{decode, Aedat4Stats, PacketInfo, RawPacket, Scratch};
use super::error::Aedat4Error;
use super::reader::{Aedat4Reader, Place};

/// Most decoding threads [`Aedat4Reader::for_each_parallel`] uses, the calling one included.
pub const MAX_WORKERS: usize = 64;
/// Most packets [`Aedat4Reader::for_each_parallel`] keeps in flight.
pub const MAX_AHEAD: usize = 1024;

/// Input that can be read at any offset, from several threads at once, without a cursor:
/// a file, or bytes in memory.
pub trait ReadAt: Sync {
    /// Reads into `buf` from `offset`; how many bytes were read (0 at or past the end).
    fn read_at(&self, buf: &mut [u8], offset: u64) -> io::Result<usize>;
    /// The size of the input in bytes.
    fn size(&self) -> io::Result<u64>;
}

impl ReadAt for File {
    fn read_at(&self, buf: &mut [u8], offset: u64) -> io::Result<usize> {
        #[cfg(unix)]
        return std::os::unix::fs::FileExt::read_at(self, buf, offset);
        #[cfg(windows)]
        return std::os::windows::fs::FileExt::seek_read(self, buf, offset);
    }

    fn size(&self) -> io::Result<u64> {
        self.metadata().map(|m| m.len())
    }
}

impl<T: AsRef<[u8]> + Sync> ReadAt for Cursor<T> {
    fn read_at(&self, buf: &mut [u8], offset: u64) -> io::Result<usize> {
        let bytes = self.get_ref().as_ref();
        let start = usize::try_from(offset).map_or(bytes.len(), |o| o.min(bytes.len()));
        let n = buf.len().min(bytes.len() - start);
        buf[..n].copy_from_slice(&bytes[start..start + n]);
        Ok(n)
    }

    fn size(&self) -> io::Result<u64> {
        Ok(self.get_ref().as_ref().len() as u64)
    }
}

/// `input` read from `offset` on, as a stream.
struct At<'a, R: ?Sized> {
    input: &'a R,
    offset: u64,
}

impl<R: ReadAt + ?Sized> Read for At<'_, R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.input.read_at(buf, self.offset)?;
        self.offset += n as u64;
        Ok(n)
    }
}

/// Reads from `offset` until `buf` is full or the input ends; how many bytes were read.
fn read_full_at<R: ReadAt + ?Sized>(input: &R, buf: &mut [u8], offset: u64) -> io::Result<usize> {
    read_full(&mut At { input, offset }, buf)
}

/// How [`Aedat4Reader::for_each_parallel`] spreads the work.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParallelOptions {
    /// Decoding threads, the calling one included, `1..=`[`MAX_WORKERS`] (clamped); 1 decodes
    /// on the calling thread alone.
    pub workers: usize,
    /// Packets in flight: read but not yet handed out (`workers..=`[`MAX_AHEAD`]; clamped).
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

/// A packet on its way through a decoder, and what reading and decoding it gave.
#[derive(Default)]
struct Job {
    raw: RawPacket,
    packet: Packet,
    result: Option<Result<(), Aedat4Error>>,
    stats: Aedat4Stats,
}

/// Reads the content of the packet `raw.info` names into `raw.bytes`.
fn read_content<R: ReadAt + ?Sized>(input: &R, raw: &mut RawPacket) -> Result<(), Aedat4Error> {
    let PacketInfo {
        index,
        offset,
        size,
        ..
    } = raw.info;
    let size = size as usize;
    // Only growth is zeroed; the rest is overwritten.
    raw.bytes.resize(size, 0);
    let got =
        read_full_at(input, &mut raw.bytes, offset + 8).map_err(|source| Aedat4Error::Io {
            offset: offset + 8,
            source,
        })?;
    if got < size {
        return Err(Aedat4Error::Truncated {
            offset,
            packet: Some(index),
            what: "packet",
            needed: size as u64 + 8,
            available: got as u64 + 8,
        });
    }
    Ok(())
}

impl<R: ReadAt> Aedat4Reader<R> {
    /// Decodes the rest of the file on `options.workers` threads, the calling one included,
    /// handing each packet to `f` in file order on the calling thread, filled as
    /// [`Self::next_packet`] would have filled it.
    ///
    /// The threads read the packets at their offsets (the input's cursor is not used), so the
    /// input must not change meanwhile; its size is taken once, at the start.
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
        let decoders = options.workers.clamp(1, MAX_WORKERS);
        let ahead = options.ahead.clamp(decoders, MAX_AHEAD);
        let Self {
            framing,
            header,
            options: reader_options,
            stats,
            ..
        } = self;
        let (header, limit) = (&*header, reader_options.max_packet_bytes);
        let (input, place) = framing.split();
        if place.is_finished() {
            return Ok(());
        }
        let size = input.size().map_err(|source| Aedat4Error::Io {
            offset: place.offset(),
            source,
        });
        let work = |scratch: &mut Scratch, job: &mut Job| {
            job.stats = Aedat4Stats::default();
            let result = read_content(input, &mut job.raw).and_then(|()| {
                decode(
                    header,
                    limit,
                    &job.raw,
                    scratch,
                    &mut job.packet,
                    &mut job.stats,
                )
            });
            job.result = Some(result);
        };
        let result = std::thread::scope(|scope| {
            let size = size?;
            // Decoder 0 is the calling thread: its packets wait in `mine` until their turn, so
            // that there are as many busy threads as decoders (a calling thread that only
            // waited would wake up, and take a core from a worker, for every packet).
            let mut to_workers = Vec::with_capacity(decoders - 1);
            let mut from_workers = Vec::with_capacity(decoders - 1);
            for _ in 1..decoders {
                let (job_tx, job_rx) = mpsc::channel::<Job>();
                let (done_tx, done_rx) = mpsc::channel::<Job>();
                scope.spawn(move || {
                    let mut scratch = Scratch::default();
                    for mut job in job_rx {
                        work(&mut scratch, &mut job);
                        if done_tx.send(job).is_err() {
                            break;
                        }
                    }
                });
                to_workers.push(job_tx);
                from_workers.push(done_rx);
            }
            let mut scratch = Scratch::default();
            let mut mine = std::collections::VecDeque::new();
            // Each decoder's own buffers: a packet's job comes back to the decoder that had it.
            let mut free: Vec<Vec<Job>> = (0..decoders)
                .map(|d| {
                    let jobs = ahead / decoders + usize::from(d < ahead % decoders);
                    (0..jobs).map(|_| Job::default()).collect()
                })
                .collect();
            let (mut sent, mut delivered) = (0u64, 0u64);
            let mut read_error = None;
            loop {
                while read_error.is_none() && sent - delivered < ahead as u64 {
                    let decoder = (sent % decoders as u64) as usize;
                    let Some(mut job) = free[decoder].pop() else {
                        break;
                    };
                    match next_place(input, place, size, stats) {
                        Ok(Some(info)) => {
                            job.raw.info = info;
                            if decoder == 0 {
                                mine.push_back(job);
                            } else if to_workers[decoder - 1].send(job).is_err() {
                                return Ok(());
                            }
                            sent += 1;
                        }
                        Ok(None) => {
                            free[decoder].push(job);
                            break;
                        }
                        Err(error) => {
                            free[decoder].push(job);
                            read_error = Some(error);
                        }
                    }
                }
                if delivered == sent {
                    return read_error.map_or(Ok(()), Err);
                }
                let decoder = (delivered % decoders as u64) as usize;
                let job = if decoder == 0 {
                    let Some(mut job) = mine.pop_front() else {
                        return Ok(()); // cannot be: packet `delivered` was queued here
                    };
                    work(&mut scratch, &mut job);
                    job
                } else {
                    let Ok(job) = from_workers[decoder - 1].recv() else {
                        return Ok(());
                    };
                    job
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
                free[decoder].push(job);
            }
            // Dropping `to_workers` here ends the workers; the scope joins them.
        });
        framing.finish();
        result
    }
}

/// The place of the next packet, from its header read at its offset (its content is left to
/// the worker), or `None` at the end; an error ends the reading.
fn next_place<R: ReadAt>(
    input: &R,
    place: &mut Place,
    size: u64,
    stats: &mut Aedat4Stats,
) -> Result<Option<PacketInfo>, Aedat4Error> {
    if place.is_finished() || place.at_data_table() {
        return Ok(None);
    }
    let result = (|| {
        let offset = place.offset();
        let mut head = [0u8; 8];
        let got = read_full_at(input, &mut head, offset)
            .map_err(|source| Aedat4Error::Io { offset, source })?;
        let Some((stream_id, content)) = place.parse_head(head, got)? else {
            return Ok(None);
        };
        let available = size.saturating_sub(offset);
        if available < u64::from(content) + 8 {
            return Err(place.truncated("packet", u64::from(content) + 8, available));
        }
        Ok(Some(place.advance(stream_id, content, stats)))
    })();
    if !matches!(result, Ok(Some(_))) {
        place.finish();
    }
    result
}
