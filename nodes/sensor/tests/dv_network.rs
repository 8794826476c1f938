//! predator's DV network client against dv-processing's own `NetworkWriter` on 127.0.0.1:
//! events (LZ4) and frames, event for event and frame for frame, and reconnection when the
//! server goes away and comes back.
//!
//! `tests/py/serve_dv_stream.py` serves the streams and writes the data it hands to
//! dv-processing as JSON in DV's conventions (origin top-left); this test converts it to jAER's
//! itself and compares. Every wait has a deadline, and the script is killed when a test ends.

#[allow(dead_code)] // `run_script` is for the tests that run a script to its end
mod common;

use std::io::{BufRead, BufReader};
use std::net::{SocketAddr, TcpListener};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{self, Receiver};
use std::time::{Duration, Instant};

use common::{int, FrameData};
use predator_messages::DvsEvent;
use predator_sensor::aedat4::{Compression, StreamKind};
use predator_sensor::dvnet::{
    Backoff, DvNetClient, DvNetError, DvNetOptions, Reconnecting, Status,
};
use predator_sensor::Packet;
use serde_json::Value;

/// Longest a test waits for anything.
const DEADLINE: Duration = Duration::from_secs(60);

/// A free loopback port: bound to port 0, then released for the script to bind.
fn free_port() -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind a loopback port");
    listener.local_addr().unwrap().port()
}

fn loopback(port: u16) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], port))
}

/// The serving script: its process, killed when dropped, and its stdout lines.
struct Server {
    child: Child,
    lines: Receiver<String>,
}

impl Server {
    fn start(python: &std::path::Path, args: &[String]) -> Self {
        let mut child = Command::new(python)
            .arg(common::script("serve_dv_stream.py"))
            .args(args)
            .stdout(Stdio::piped())
            .spawn()
            .expect("start the serving script");
        let stdout = child.stdout.take().unwrap();
        let (send, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if send.send(line).is_err() {
                    break;
                }
            }
        });
        Self { child, lines }
    }

    /// Waits for the script to print `want`.
    fn expect_line(&self, want: &str) {
        let start = Instant::now();
        while let Some(left) = DEADLINE.checked_sub(start.elapsed()) {
            match self.lines.recv_timeout(left) {
                Ok(line) if line == want => return,
                Ok(_) => {}
                Err(e) => panic!("the script did not print {want:?}: {e}"),
            }
        }
        panic!("the script did not print {want:?} within {DEADLINE:?}");
    }

    /// Waits for the script to end, and checks that it succeeded.
    fn finish(mut self) {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                assert!(status.success(), "the serving script failed: {status}");
                return;
            }
            assert!(start.elapsed() < DEADLINE, "the serving script did not end");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The events and frames of one round of the script's JSON, in jAER's conventions.
fn expected(json: &Value, round: usize) -> (Vec<DvsEvent>, Vec<FrameData>) {
    let height = int(&json["height"]) as u16;
    let round = &json["rounds"][round];
    let events = common::dv_events(&round["events"], height);
    let frames = common::dv_frames(&round["frames"]);
    (events, frames)
}

fn read_json(path: &std::path::Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).expect("the script's JSON")).unwrap()
}

#[test]
fn receives_what_dv_processing_serves() {
    let Some(python) = common::peer_python() else {
        return;
    };
    let dir = common::TempDir::new("dv-network");
    let json_path = dir.0.join("expected.json");
    let (events_port, frames_port) = (free_port(), free_port());
    let args = [
        json_path
            .to_str()
            .expect("a UTF-8 temporary path")
            .to_owned(),
        events_port.to_string(),
        format!("--frames-port={frames_port}"),
        "--compression=LZ4".to_owned(),
        "--events=5000".to_owned(),
        "--wait-s=30".to_owned(),
    ];
    let server = Server::start(&python, &args);
    server.expect_line("ready 0");

    let options = DvNetOptions::default();
    let mut events_client = DvNetClient::connect(loopback(events_port), options).unwrap();
    let mut frames_client = DvNetClient::connect(loopback(frames_port), options).unwrap();
    let header = events_client.header();
    assert_eq!(header.compression, Compression::Lz4);
    assert_eq!(header.data_table_position, None);
    let stream = header
        .first_of(StreamKind::Events)
        .expect("an event stream");
    assert_eq!(
        (stream.size, stream.source.as_str()),
        (Some((346, 260)), "DAVIS346_net")
    );
    let stream = frames_client.header().first_of(StreamKind::Frames);
    assert_eq!(stream.expect("a frame stream").size, Some((346, 260)));

    // Both at once: the server ends only when both queues have drained.
    let (mut events, mut frames) = (Vec::new(), Vec::new());
    let mut packet = Packet::default();
    let mut open = [true, true];
    let start = Instant::now();
    while open.contains(&true) {
        assert!(start.elapsed() < DEADLINE, "the streams did not end");
        for (k, client) in [&mut events_client, &mut frames_client]
            .into_iter()
            .enumerate()
        {
            if !open[k] {
                continue;
            }
            match client.next_packet(&mut packet, Duration::from_millis(20)) {
                Ok(true) => {
                    events.extend_from_slice(&packet.events);
                    frames.extend(packet.frames.iter().map(|f| common::frame_data(f)));
                }
                Ok(false) => {}
                Err(DvNetError::ConnectionLost {
                    inside: None,
                    source: None,
                    ..
                }) => open[k] = false,
                Err(error) => panic!("stream {k}: {error}"),
            }
        }
    }
    server.finish();

    let (want_events, want_frames) = expected(&read_json(&json_path), 0);
    assert!(want_events.len() == 5000 && want_frames.len() == 2);
    common::check_events("events", &events, &want_events);
    common::check_frames("frames", &frames, &want_frames);
    let stats = events_client.stats();
    assert!(
        stats.packets >= 5,
        "several event packets: {}",
        stats.packets
    );
    assert_eq!(
        (stats.invalid_packets, stats.skipped.events_out_of_range),
        (0, 0)
    );
    assert_eq!(frames_client.stats().frames, 2);
}

#[test]
fn reconnects_when_the_server_restarts() {
    let Some(python) = common::peer_python() else {
        return;
    };
    let dir = common::TempDir::new("dv-network-reconnect");
    let json_path = dir.0.join("expected.json");
    let port = free_port();
    let args = [
        json_path
            .to_str()
            .expect("a UTF-8 temporary path")
            .to_owned(),
        port.to_string(),
        "--rounds=2".to_owned(),
        "--events=3000".to_owned(),
        "--gap-s=0.5".to_owned(),
        "--wait-s=30".to_owned(),
    ];
    let server = Server::start(&python, &args);

    let backoff = Backoff::default();
    let mut source = Reconnecting::new(loopback(port), DvNetOptions::default(), backoff);
    let mut per_connection: Vec<Vec<DvsEvent>> = Vec::new();
    let mut packet = Packet::default();
    let mut refused = 0;
    let start = Instant::now();
    while source.stats().losses < 2 {
        assert!(start.elapsed() < DEADLINE, "stuck: {:?}", source.stats());
        match source.next_packet(&mut packet, Duration::from_millis(50)) {
            Ok(Status::Packet) => {
                let events = per_connection
                    .last_mut()
                    .expect("a packet before any connection");
                events.extend_from_slice(&packet.events);
            }
            Ok(Status::Connected { connects }) => {
                per_connection.push(Vec::new());
                assert_eq!(connects, per_connection.len() as u64);
                let stream = source.header().unwrap().first_of(StreamKind::Events);
                assert_eq!(stream.unwrap().size, Some((346, 260)));
            }
            Ok(Status::Disconnected {
                failures, retry_in, ..
            }) => {
                assert!(retry_in >= backoff.initial && retry_in <= backoff.max);
                if failures > 0 {
                    refused += 1;
                }
            }
            Ok(_) => {}
            Err(error) => panic!("{error}"),
        }
    }
    server.finish();

    let json = read_json(&json_path);
    assert_eq!(per_connection.len(), 2);
    for (round, got) in per_connection.iter().enumerate() {
        let (want, _) = expected(&json, round);
        assert_eq!(want.len(), 3000);
        common::check_events(&format!("round {round}"), got, &want);
    }
    // Whether an attempt fell into the gap between the rounds depends on timing; the unit test
    // `reconnects_after_the_server_goes_away_and_rereads_the_header` makes sure of one.
    let stats = source.stats();
    assert_eq!(
        (stats.connects, stats.reconnects(), stats.losses),
        (2, 1, 2)
    );
    assert_eq!(stats.failed_attempts, refused);
    assert_eq!(stats.decoded.dvs_events, 6000);
}
