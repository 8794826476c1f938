//! One connection to a DV network stream.

use std::io::{ErrorKind, Read};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use crate::aedat4::decode::{decode, PacketInfo, RawPacket, Scratch};
use crate::aedat4::{parse_io_header, Aedat4Error, Aedat4Header, Aedat4Stats};
use crate::packet::Packet;

use super::{DvNetError, DvNetOptions};

/// Shortest wait of one [`DvNetClient::next_packet`] call.
const MIN_TIMEOUT: Duration = Duration::from_millis(1);
/// How much a packet buffer grows per read at least: a huge size field that the server does
/// not back allocates no more than what arrives, plus this.
const GROW: usize = 256 * 1024;

/// One connection to a DV network stream: the IOHeader, then packets.
///
/// The format and the rules are in the [module documentation](super). After an error for
/// which [`DvNetError::is_fatal`] is true, every call returns [`DvNetError::ConnectionLost`];
/// connect again (or use [`super::Reconnecting`]).
pub struct DvNetClient {
    addr: SocketAddr,
    stream: TcpStream,
    header: Aedat4Header,
    options: DvNetOptions,
    stats: Aedat4Stats,
    /// The packet header being received, and how much of it is there.
    head: [u8; 8],
    head_filled: usize,
    /// Once the header is complete: the content's size; `raw.bytes[..body_filled]` is there.
    body: Option<u32>,
    body_filled: usize,
    raw: RawPacket,
    scratch: Scratch,
    last_byte: Instant,
    lost: bool,
}

/// How a wait for bytes ended.
enum Fill {
    /// The buffer is full.
    Done,
    /// The deadline passed first.
    TimedOut,
    /// The server closed the connection.
    Closed,
}

/// Reads from `stream` into `buf[*filled..]` until it is full, the deadline passes or the
/// connection ends, adding what arrives to `*filled` and `*received`.
fn fill(
    stream: &mut TcpStream,
    buf: &mut [u8],
    filled: &mut usize,
    deadline: Instant,
    received: &mut u64,
) -> std::io::Result<Fill> {
    while *filled < buf.len() {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(Fill::TimedOut);
        }
        stream.set_read_timeout(Some(left))?;
        match stream.read(&mut buf[*filled..]) {
            Ok(0) => return Ok(Fill::Closed),
            Ok(n) => {
                *filled += n;
                *received += n as u64;
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                ) => {}
            Err(e) => return Err(e),
        }
    }
    Ok(Fill::Done)
}

impl DvNetClient {
    /// Connects to the server at `addr` and reads its IOHeader.
    ///
    /// Blocks for at most `options.connect_timeout` plus `options.header_timeout`.
    pub fn connect(addr: SocketAddr, options: DvNetOptions) -> Result<Self, DvNetError> {
        let connect_timeout = options.connect_timeout.max(MIN_TIMEOUT);
        let mut stream = TcpStream::connect_timeout(&addr, connect_timeout)
            .map_err(|source| DvNetError::Connect { addr, source })?;
        let header_timeout = options.header_timeout.max(MIN_TIMEOUT);
        let deadline = Instant::now() + header_timeout;
        let mut received = 0;
        let lost = |received, source| DvNetError::ConnectionLost {
            addr,
            bytes_received: received,
            packets: 0,
            inside: Some("the IOHeader"),
            source,
        };
        let read = |stream: &mut TcpStream, buf: &mut [u8], received: &mut u64| {
            let mut filled = 0;
            match fill(stream, buf, &mut filled, deadline, received) {
                Ok(Fill::Done) => Ok(()),
                Ok(Fill::TimedOut) => Err(DvNetError::HeaderTimeout {
                    addr,
                    timeout: header_timeout,
                    received: *received,
                }),
                Ok(Fill::Closed) => Err(lost(*received, None)),
                Err(e) => Err(lost(*received, Some(e))),
            }
        };
        let bad = |source| DvNetError::BadHeader { addr, source };
        let mut prefix = [0u8; 4];
        read(&mut stream, &mut prefix, &mut received)?;
        let size = u32::from_le_bytes(prefix);
        if u64::from(size) > options.max_header_bytes {
            // Refused before allocating it, with the error the header parser gives for it.
            return Err(bad(Aedat4Error::HeaderTooLarge {
                offset: 4,
                size: u64::from(size),
                limit: options.max_header_bytes,
            }));
        }
        let mut bytes = vec![0; size as usize];
        read(&mut stream, &mut bytes, &mut received)?;
        let header = parse_io_header(
            &mut (&prefix[..]).chain(&bytes[..]),
            0,
            options.max_header_bytes,
        )
        .map_err(bad)?;
        let stats = Aedat4Stats {
            bytes_read: received,
            ..Aedat4Stats::default()
        };
        Ok(Self {
            addr,
            stream,
            header,
            options,
            stats,
            head: [0; 8],
            head_filled: 0,
            body: None,
            body_filled: 0,
            raw: RawPacket::default(),
            scratch: Scratch::default(),
            last_byte: Instant::now(),
            lost: false,
        })
    }

    /// The server's address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// What the server's IOHeader says (its streams, sizes, compression).
    pub fn header(&self) -> &Aedat4Header {
        &self.header
    }

    /// What has been received and decoded: `bytes_read` counts every byte received, IOHeader
    /// included; `packets` the complete packets.
    pub fn stats(&self) -> &Aedat4Stats {
        &self.stats
    }

    /// Whether the connection has been given up after a fatal error.
    pub fn is_lost(&self) -> bool {
        self.lost
    }

    /// Waits up to `timeout` (at least 1 ms) for the next packet and decodes it into `out`
    /// (cleared first).
    ///
    /// `Ok(true)`: a packet was decoded (events, one frame, IMU samples or triggers, as its
    /// stream carries; empty for a stream of another kind). `Ok(false)`: no complete packet
    /// arrived in time; what did arrive is kept for the next call. `Err`: see
    /// [`DvNetError::is_fatal`]; [`DvNetError::BadPacket`] leaves `out` empty and the
    /// connection at the next packet.
    pub fn next_packet(&mut self, out: &mut Packet, timeout: Duration) -> Result<bool, DvNetError> {
        if self.lost {
            out.clear();
            return Err(self.lost_error(None));
        }
        let deadline = Instant::now() + timeout.max(MIN_TIMEOUT);
        let result = self.receive(deadline);
        match result {
            Ok(true) => {
                let index = self.raw.info.index;
                let limit = self.options.max_packet_bytes;
                decode(
                    &self.header,
                    limit,
                    &self.raw,
                    &mut self.scratch,
                    out,
                    &mut self.stats,
                )
                .map_err(|source| DvNetError::BadPacket {
                    addr: self.addr,
                    packet: index,
                    source,
                })?;
                Ok(true)
            }
            Ok(false) => {
                out.clear();
                Ok(false)
            }
            Err(error) => {
                out.clear();
                self.lost = error.is_fatal();
                Err(error)
            }
        }
    }

    /// Receives until a packet is complete in `self.raw` (`Ok(true)`) or the deadline passes.
    fn receive(&mut self, deadline: Instant) -> Result<bool, DvNetError> {
        let before = self.stats.bytes_read;
        let result = self.receive_inner(deadline);
        if self.stats.bytes_read != before {
            self.last_byte = Instant::now();
        }
        match result {
            Ok(Fill::Done) => Ok(true),
            Ok(Fill::Closed) => Err(self.lost_error(None)),
            Err(Some(e)) => Err(self.lost_error(Some(e))),
            Err(None) => Err(self.oversized()),
            Ok(Fill::TimedOut) => match self.options.stall_timeout {
                Some(stall) if self.last_byte.elapsed() >= stall => Err(DvNetError::Stalled {
                    addr: self.addr,
                    silent: self.last_byte.elapsed(),
                    bytes_received: self.stats.bytes_read,
                }),
                _ => Ok(false),
            },
        }
    }

    /// The framing of [`Self::receive`]; `Err(None)` for a size field out of range.
    fn receive_inner(&mut self, deadline: Instant) -> Result<Fill, Option<std::io::Error>> {
        let Self {
            stream,
            options,
            stats,
            head,
            head_filled,
            body,
            body_filled,
            raw,
            ..
        } = self;
        let size = match *body {
            Some(size) => size,
            None => {
                match fill(stream, head, head_filled, deadline, &mut stats.bytes_read)? {
                    Fill::Done => {}
                    other => return Ok(other),
                }
                let [s0, s1, s2, s3, z0, z1, z2, z3] = *head;
                let size = i32::from_le_bytes([z0, z1, z2, z3]);
                let size = u32::try_from(size)
                    .ok()
                    .filter(|&size| size as usize <= options.max_packet_bytes)
                    .ok_or(None)?;
                raw.info = PacketInfo {
                    index: stats.packets,
                    offset: stats.bytes_read - 8,
                    stream_id: i32::from_le_bytes([s0, s1, s2, s3]),
                    size,
                };
                // `raw.bytes` keeps its length: only growth is zeroed, and it grows as bytes
                // arrive, so a size the server does not back allocates little.
                *body = Some(size);
                *body_filled = 0;
                size
            }
        };
        let size = size as usize;
        while *body_filled < size {
            let end = size.min(raw.bytes.len().saturating_mul(2).max(*body_filled + GROW));
            raw.bytes.resize(end, 0);
            match fill(
                stream,
                &mut raw.bytes[..end],
                body_filled,
                deadline,
                &mut stats.bytes_read,
            )? {
                Fill::Done => {}
                other => return Ok(other),
            }
        }
        *body = None;
        *head_filled = 0;
        stats.packets += 1;
        Ok(Fill::Done)
    }

    /// The error for a connection that ended (or failed with `source`) where it is now.
    fn lost_error(&self, source: Option<std::io::Error>) -> DvNetError {
        let inside = match (self.body, self.head_filled) {
            (Some(_), _) => Some("a packet"),
            (None, 0) => None,
            (None, _) => Some("a packet header"),
        };
        DvNetError::ConnectionLost {
            addr: self.addr,
            bytes_received: self.stats.bytes_read,
            packets: self.stats.packets,
            inside,
            source,
        }
    }

    /// The error for the packet header just received, whose size is out of range.
    fn oversized(&self) -> DvNetError {
        let [s0, s1, s2, s3, z0, z1, z2, z3] = self.head;
        DvNetError::OversizedPacket {
            addr: self.addr,
            packet: self.stats.packets,
            offset: self.stats.bytes_read - 8,
            stream_id: i32::from_le_bytes([s0, s1, s2, s3]),
            size: i32::from_le_bytes([z0, z1, z2, z3]),
            limit: self.options.max_packet_bytes,
        }
    }
}

impl std::fmt::Debug for DvNetClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DvNetClient")
            .field("addr", &self.addr)
            .field("header", &self.header)
            .field("stats", &self.stats)
            .field("lost", &self.lost)
            .finish_non_exhaustive()
    }
}
