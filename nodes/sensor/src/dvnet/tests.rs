//! The client against in-process fake servers on 127.0.0.1: framing across reads, header and
//! packet errors, lost and stalled connections, reconnection with backoff.

use std::io::Write;
use std::net::{SocketAddr, TcpListener};
use std::thread::{sleep, JoinHandle};
use std::time::{Duration, Instant};

use predator_messages::DvsEvent;

use super::*;
use crate::aedat4::tests::{compress, events_fb, io_header, stream_xml};
use crate::aedat4::{Aedat4Error, Compression};
use crate::packet::Packet;

/// Longest any test waits for anything.
const DEADLINE: Duration = Duration::from_secs(10);

/// What a fake server does on one connection, in order; then it closes it.
enum Step {
    Send(Vec<u8>),
    Pause(u64),
    /// Keeps the connection open until the client closes it (or [`DEADLINE`]): for tests
    /// where the client must give up first, however slowly it runs.
    HoldUntilClosed,
}

/// The IOHeader of one event stream (id 0) of `width` x `height`, as the server sends it.
fn header(compression: Compression, width: u16, height: u16) -> Vec<u8> {
    io_header(
        compression as i32,
        -1,
        &stream_xml(&[(0, "EVTS", Some((width, height)))]),
    )
}

/// A packet of stream `id` with `content` as it is.
fn packet(id: i32, content: &[u8]) -> Vec<u8> {
    let mut out = id.to_le_bytes().to_vec();
    out.extend_from_slice(&(content.len() as i32).to_le_bytes());
    out.extend_from_slice(content);
    out
}

/// Events `(t, x, y, on)` at DV coordinates `i, i / 2` for `i` in `range`.
fn dv_events(range: std::ops::Range<i16>) -> Vec<(i64, i16, i16, bool)> {
    range
        .map(|i| (1000 + i64::from(i), i, i / 2, i % 3 == 0))
        .collect()
}

/// The same events in jAER coordinates on a sensor `height` rows high.
fn jaer(events: &[(i64, i16, i16, bool)], height: u16) -> Vec<DvsEvent> {
    events
        .iter()
        .map(|&(t, x, y, on)| DvsEvent::new(t, x as u16, height - 1 - y as u16, on))
        .collect()
}

/// Serves `connections` one after another on `listener`, each with its steps, then returns.
/// Panics (failing the test at `join`) when a client does not come within [`DEADLINE`].
fn serve_on(listener: TcpListener, connections: Vec<Vec<Step>>) -> JoinHandle<()> {
    listener.set_nonblocking(true).unwrap();
    std::thread::spawn(move || {
        for steps in connections {
            let start = Instant::now();
            let mut stream = loop {
                match listener.accept() {
                    Ok((stream, _)) => break stream,
                    Err(_) if start.elapsed() < DEADLINE => sleep(Duration::from_millis(2)),
                    Err(e) => panic!("no client came: {e}"),
                }
            };
            stream.set_nonblocking(false).unwrap();
            for step in steps {
                match step {
                    // The client may have gone; that is its test's business.
                    Step::Send(bytes) => drop(stream.write_all(&bytes)),
                    Step::Pause(ms) => sleep(Duration::from_millis(ms)),
                    Step::HoldUntilClosed => {
                        let _ = stream.set_read_timeout(Some(DEADLINE));
                        let _ = std::io::copy(&mut stream, &mut std::io::sink());
                    }
                }
            }
        }
    })
}

/// A fake server on a free loopback port.
fn serve(connections: Vec<Vec<Step>>) -> (SocketAddr, JoinHandle<()>) {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    (addr, serve_on(listener, connections))
}

/// Options with short timeouts for the tests.
fn quick() -> DvNetOptions {
    DvNetOptions {
        connect_timeout: Duration::from_secs(2),
        header_timeout: Duration::from_millis(500),
        ..DvNetOptions::default()
    }
}

/// Reads packets until a fatal error: the events, how many calls returned nothing, the error.
fn drain(client: &mut DvNetClient) -> (Vec<DvsEvent>, usize, DvNetError) {
    let (mut events, mut idle, mut packet) = (Vec::new(), 0, Packet::default());
    let start = Instant::now();
    while start.elapsed() < DEADLINE {
        match client.next_packet(&mut packet, Duration::from_millis(5)) {
            Ok(true) => events.extend_from_slice(&packet.events),
            Ok(false) => idle += 1,
            Err(error) if error.is_fatal() => return (events, idle, error),
            Err(error) => panic!("unexpected {error}"),
        }
    }
    panic!("the connection did not end");
}

#[test]
fn packets_arrive_in_pieces_in_jaer_coordinates_then_the_loss_is_reported() {
    let (a, b) = (dv_events(0..40), dv_events(40..45));
    let head = header(Compression::Lz4, 64, 32);
    let first = packet(0, &compress(Compression::Lz4, &events_fb(&a)));
    let second = packet(0, &compress(Compression::Lz4, &events_fb(&b)));
    let total = (head.len() + first.len() + second.len()) as u64;
    // The header and the first packet in pieces, cut inside the packet header and its content.
    let mut steps = vec![Step::Send(head), Step::Pause(20)];
    for piece in [&first[..3], &first[3..20], &first[20..]] {
        steps.extend([Step::Send(piece.to_vec()), Step::Pause(30)]);
    }
    steps.push(Step::Send(second));
    let (addr, server) = serve(vec![steps]);

    let mut client = DvNetClient::connect(addr, quick()).unwrap();
    let stream = client.header().first_of(crate::aedat4::StreamKind::Events);
    assert_eq!(stream.and_then(|s| s.size), Some((64, 32)));
    assert_eq!(client.header().compression, Compression::Lz4);
    let (events, _, error) = drain(&mut client);
    server.join().unwrap();

    let want: Vec<_> = jaer(&a, 32).into_iter().chain(jaer(&b, 32)).collect();
    assert_eq!(events, want);
    match error {
        DvNetError::ConnectionLost {
            bytes_received,
            packets: 2,
            inside: None,
            source: None,
            ..
        } => assert_eq!(bytes_received, total),
        other => panic!("unexpected {other:?}"),
    }
    assert!(client.is_lost());
    assert_eq!(client.stats().dvs_events, 45);
    assert_eq!(client.stats().bytes_read, total);
    let again = client.next_packet(&mut Packet::default(), Duration::from_millis(1));
    assert!(matches!(again, Err(DvNetError::ConnectionLost { .. })));
}

#[test]
fn a_truncated_packet_is_a_lost_connection_inside_a_packet() {
    let whole = packet(0, &events_fb(&dv_events(0..10)));
    for (cut, inside) in [(5, "a packet header"), (8, "a packet"), (40, "a packet")] {
        let head = header(Compression::None, 64, 32);
        let sent = (head.len() + cut) as u64;
        let (addr, server) = serve(vec![vec![
            Step::Send(head),
            Step::Send(whole[..cut].to_vec()),
        ]]);
        let mut client = DvNetClient::connect(addr, quick()).unwrap();
        let (events, _, error) = drain(&mut client);
        server.join().unwrap();
        assert!(events.is_empty());
        match error {
            DvNetError::ConnectionLost {
                bytes_received,
                packets: 0,
                inside: Some(what),
                ..
            } => assert_eq!((bytes_received, what), (sent, inside), "cut at {cut}"),
            other => panic!("cut at {cut}: unexpected {other:?}"),
        }
    }
}

/// The error of connecting to a server that sends `bytes` (and holds the connection until the
/// client gives up).
fn connect_error(bytes: &[u8], options: DvNetOptions) -> DvNetError {
    let (addr, server) = serve(vec![vec![
        Step::Send(bytes.to_vec()),
        Step::HoldUntilClosed,
    ]]);
    let error = DvNetClient::connect(addr, options).unwrap_err();
    server.join().unwrap();
    assert!(error.is_fatal());
    assert_eq!(error.addr(), addr);
    error
}

#[test]
fn bad_headers_are_refused() {
    let error = connect_error(b"\x08\0\0\0not a FB", quick());
    assert!(
        matches!(
            &error,
            DvNetError::BadHeader {
                source: Aedat4Error::InvalidHeader { offset: 4, .. },
                ..
            }
        ),
        "{error:?}"
    );
    // A file's magic line read as a size: far above the limit.
    let error = connect_error(b"#!AER-DAT4.0\r\n", quick());
    assert!(
        matches!(
            &error,
            DvNetError::BadHeader {
                source: Aedat4Error::HeaderTooLarge { offset: 4, .. },
                ..
            }
        ),
        "{error:?}"
    );
    let sizeless = io_header(0, -1, &stream_xml(&[(0, "EVTS", None)]));
    let error = connect_error(&sizeless, quick());
    assert!(
        matches!(
            &error,
            DvNetError::BadHeader {
                source: Aedat4Error::MissingStreamSize { stream_id: 0, .. },
                ..
            }
        ),
        "{error:?}"
    );
    let head = header(Compression::None, 64, 32);
    let impatient = DvNetOptions {
        header_timeout: Duration::from_millis(100),
        ..quick()
    };
    let error = connect_error(&head[..head.len() - 3], impatient);
    assert!(
        matches!(
            &error,
            DvNetError::HeaderTimeout { received, .. } if *received == head.len() as u64 - 3
        ),
        "{error:?}"
    );
    let (addr, server) = serve(vec![vec![Step::Send(head[..10].to_vec())]]);
    let error = DvNetClient::connect(addr, quick()).unwrap_err();
    server.join().unwrap();
    assert!(
        matches!(
            &error,
            DvNetError::ConnectionLost {
                bytes_received: 10,
                inside: Some("the IOHeader"),
                ..
            }
        ),
        "{error:?}"
    );
    let closed = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let error = DvNetClient::connect(closed, quick()).unwrap_err();
    assert!(matches!(error, DvNetError::Connect { .. }), "{error:?}");
    assert!(error.to_string().contains(&closed.to_string()), "{error}");
}

#[test]
fn a_bad_packet_is_skipped_and_an_oversized_one_ends_the_connection() {
    let good = dv_events(0..4);
    let (addr, server) = serve(vec![vec![
        Step::Send(header(Compression::None, 64, 32)),
        Step::Send(packet(7, &events_fb(&good))), // a stream the header does not list
        Step::Send(packet(0, b"\x04\0\0\0junk")),
        Step::Send(packet(0, &events_fb(&good))),
        Step::Send([0i32.to_le_bytes(), (-5i32).to_le_bytes()].concat()),
        Step::Pause(300),
    ]]);
    let mut client = DvNetClient::connect(addr, quick()).unwrap();
    let mut out = Packet::default();
    let wait = Duration::from_secs(5);
    let error = client.next_packet(&mut out, wait).unwrap_err();
    assert!(
        matches!(
            &error,
            DvNetError::BadPacket {
                packet: 0,
                source: Aedat4Error::UnknownStream { stream_id: 7, .. },
                ..
            }
        ),
        "{error:?}"
    );
    assert!(!error.is_fatal());
    let error = client.next_packet(&mut out, wait).unwrap_err();
    assert!(
        matches!(&error, DvNetError::BadPacket { packet: 1, .. }),
        "{error:?}"
    );
    assert!(client.next_packet(&mut out, wait).unwrap());
    assert_eq!(out.events, jaer(&good, 32));
    let error = client.next_packet(&mut out, wait).unwrap_err();
    assert!(
        matches!(
            &error,
            DvNetError::OversizedPacket {
                packet: 3,
                stream_id: 0,
                size: -5,
                ..
            }
        ),
        "{error:?}"
    );
    assert!(error.is_fatal() && client.is_lost() && out.events.is_empty());
    assert_eq!(client.stats().invalid_packets, 2);
    server.join().unwrap();

    // Above the limit, before any of its content is read.
    let options = DvNetOptions {
        max_packet_bytes: 100,
        ..quick()
    };
    let (addr, server) = serve(vec![vec![
        Step::Send(header(Compression::None, 64, 32)),
        Step::Send(packet(0, &[0; 101])),
    ]]);
    let mut client = DvNetClient::connect(addr, options).unwrap();
    let error = client.next_packet(&mut out, wait).unwrap_err();
    assert!(
        matches!(
            &error,
            DvNetError::OversizedPacket {
                size: 101,
                limit: 100,
                offset,
                ..
            } if *offset == header(Compression::None, 64, 32).len() as u64
        ),
        "{error:?}"
    );
    server.join().unwrap();
}

#[test]
fn a_silent_connection_stalls_only_when_asked_to() {
    let connection = || {
        vec![
            Step::Send(header(Compression::None, 64, 32)),
            Step::HoldUntilClosed,
        ]
    };
    let (addr, server) = serve(vec![connection(), connection()]);
    let mut out = Packet::default();
    let mut client = DvNetClient::connect(addr, quick()).unwrap();
    for _ in 0..5 {
        assert!(!client
            .next_packet(&mut out, Duration::from_millis(20))
            .unwrap());
    }
    drop(client);
    let options = DvNetOptions {
        stall_timeout: Some(Duration::from_millis(60)),
        ..quick()
    };
    let mut client = DvNetClient::connect(addr, options).unwrap();
    let start = Instant::now();
    let (_, idle, error) = drain(&mut client);
    assert!(
        idle >= 1 && start.elapsed() >= Duration::from_millis(60),
        "{idle}"
    );
    match error {
        DvNetError::Stalled { silent, .. } => assert!(silent >= Duration::from_millis(60)),
        other => panic!("unexpected {other:?}"),
    }
    drop(client); // the server holds the connection until then
    server.join().unwrap();
}

#[test]
fn backoff_doubles_up_to_its_maximum() {
    let closed = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap();
    let backoff = Backoff {
        initial: Duration::from_millis(5),
        max: Duration::from_millis(20),
    };
    let mut source = Reconnecting::new(closed, quick(), backoff);
    let mut out = Packet::default();
    let mut waits = Vec::new();
    while waits.len() < 5 {
        match source.next_packet(&mut out, DEADLINE).unwrap() {
            Status::Disconnected {
                error: DvNetError::Connect { .. },
                retry_in,
                failures,
            } => waits.push((failures, retry_in.as_millis())),
            other => panic!("unexpected {other:?}"),
        }
    }
    assert_eq!(waits, [(1, 5), (2, 10), (3, 20), (4, 20), (5, 20)]);
    assert!(!source.is_connected() && source.header().is_none());
    assert_eq!(source.stats().failed_attempts, 5);
    assert_eq!(source.stats().connects, 0);
}

#[test]
fn reconnects_after_the_server_goes_away_and_rereads_the_header() {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    let batches = [dv_events(0..10), dv_events(10..30), dv_events(30..33)];
    let sizes = [(64, 32), (64, 48), (80, 40)];
    let connection = |i: usize| {
        let (w, h) = sizes[i];
        vec![
            Step::Send(header(Compression::Zstd, w, h)),
            Step::Send(packet(
                0,
                &compress(Compression::Zstd, &events_fb(&batches[i])),
            )),
        ]
    };
    // Two connections, then the port closed until the client has been refused, then a third.
    let (first, third) = (vec![connection(0), connection(1)], vec![connection(2)]);
    let (refused_tx, refused_rx) = std::sync::mpsc::channel::<()>();
    let server = std::thread::spawn(move || {
        serve_on(listener, first).join().unwrap();
        refused_rx
            .recv_timeout(DEADLINE)
            .expect("a refused attempt");
        serve_on(TcpListener::bind(addr).unwrap(), third)
            .join()
            .unwrap();
    });

    let backoff = Backoff {
        initial: Duration::from_millis(10),
        max: Duration::from_millis(40),
    };
    let mut source = Reconnecting::new(addr, quick(), backoff);
    let mut out = Packet::default();
    let (mut events, mut heights, mut refused) = (Vec::new(), Vec::new(), 0);
    let start = Instant::now();
    while source.stats().losses < 3 {
        assert!(start.elapsed() < DEADLINE, "stuck: {:?}", source.stats());
        match source
            .next_packet(&mut out, Duration::from_millis(20))
            .unwrap()
        {
            Status::Packet => {
                let height = source.header().unwrap().streams[0].size.unwrap().1;
                events.extend(out.events.iter().map(|e| (*e, height)));
            }
            Status::Idle => assert!(out.events.is_empty()),
            Status::Connected { connects } => {
                heights.push(source.header().unwrap().streams[0].size.unwrap().1);
                assert_eq!(connects, heights.len() as u64);
            }
            Status::Disconnected {
                failures, retry_in, ..
            } => {
                assert!(retry_in <= backoff.max);
                if failures > 0 {
                    refused += 1;
                    assert!(!source.is_connected());
                    let _ = refused_tx.send(());
                }
            }
        }
    }
    server.join().unwrap();

    assert_eq!(heights, [32, 48, 40]);
    let want: Vec<_> = batches
        .iter()
        .zip(sizes)
        .flat_map(|(batch, (_, h))| jaer(batch, h).into_iter().map(move |e| (e, h)))
        .collect();
    assert_eq!(events, want);
    assert!(refused >= 1, "attempts while the port was closed");
    let stats = source.stats();
    assert_eq!(
        (stats.connects, stats.reconnects(), stats.losses),
        (3, 2, 3)
    );
    assert_eq!(stats.failed_attempts, refused);
    assert_eq!((stats.decoded.packets, stats.decoded.dvs_events), (3, 33));
}

/// Keeps the fake servers honest: a server that goes away while a client reads is seen.
#[test]
fn a_client_blocked_in_a_read_sees_the_close() {
    let (addr, server) = serve(vec![vec![
        Step::Send(header(Compression::None, 64, 32)),
        Step::Pause(50),
    ]]);
    let mut client = DvNetClient::connect(addr, quick()).unwrap();
    let error = client
        .next_packet(&mut Packet::default(), Duration::from_secs(5))
        .unwrap_err();
    assert!(matches!(error, DvNetError::ConnectionLost { .. }));
    server.join().unwrap();
}
