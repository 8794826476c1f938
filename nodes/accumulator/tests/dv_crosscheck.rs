//! Cross-check of [`BackgroundActivityFilter`] (jAER's semantics, the spec) against
//! dv-processing's `BackgroundActivityNoiseFilter`, event for event.
//!
//! The two filters use different rules (see "Compared with dv-processing" in the docs of
//! `predator_accumulator::filter`), but the rules coincide on in-order streams whose supporting
//! events lie off the sensor border and that start at least `dt` after time 0, with jAER's
//! `let_first_event_through` off. The tests feed such streams to both and require the same
//! decision for every event; then they check dv-processing against a small model of its rule on
//! a stream with border events and a start-up phase, and one crafted stream where the filters
//! must differ in the documented ways.
//!
//! dv-processing runs in Python through `tests/dv_ba_decisions.py`, with the interpreter at
//! `$PREDATOR_PEER_PYTHON`, else `<workspace>/.venv/bin/python`. When it or `dv_processing` is
//! missing the tests are skipped, unless `PREDATOR_REQUIRE_PEERS=1`, which makes them fail.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

use predator_accumulator::BackgroundActivityFilter;
use predator_messages::{DvsEvent, DAVIS240_HEIGHT, DAVIS240_WIDTH};
use predator_sensor::{SyntheticParams, SyntheticSource};

const W: u16 = DAVIS240_WIDTH;
const H: u16 = DAVIS240_HEIGHT;

#[path = "../../../tests/peers.rs"]
mod peers;

/// dv-processing's filter, reached through the helper script.
struct Dv {
    python: PathBuf,
}

/// The peer, or `None` (after saying so on stderr) when it is missing and not required; looked
/// for once per run.
///
/// # Panics
/// When it is missing and `PREDATOR_REQUIRE_PEERS=1`.
fn dv() -> Option<Dv> {
    static PYTHON: OnceLock<Option<PathBuf>> = OnceLock::new();
    let python = PYTHON.get_or_init(|| {
        let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        peers::peer_python(
            &workspace,
            "import dv_processing, numpy",
            "dv-processing numpy",
        )
    });
    python.clone().map(|python| Dv { python })
}

/// A path in the temp folder that no other test of this run uses.
fn temp_path(what: &str) -> PathBuf {
    static NEXT: AtomicUsize = AtomicUsize::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    std::env::temp_dir().join(format!(
        "predator-dv-crosscheck-{}-{n}.{what}",
        std::process::id()
    ))
}

/// The peers' raw records: 16-byte little-endian i64 t_us, u16 x, u16 y, u8 polarity, 3 zeros.
fn raw_bytes(events: &[DvsEvent]) -> Vec<u8> {
    let mut bytes = Vec::with_capacity(events.len() * 16);
    for e in events {
        bytes.extend_from_slice(&e.t_us.to_le_bytes());
        bytes.extend_from_slice(&e.x.to_le_bytes());
        bytes.extend_from_slice(&e.y.to_le_bytes());
        bytes.extend_from_slice(&[e.polarity, 0, 0, 0]);
    }
    bytes
}

impl Dv {
    /// dv-processing's decision for each event, or the script's complaint.
    fn try_decisions(
        &self,
        width: u16,
        height: u16,
        dt_us: i64,
        events: &[DvsEvent],
    ) -> Result<Vec<bool>, String> {
        let (input, output) = (temp_path("bin"), temp_path("out"));
        std::fs::write(&input, raw_bytes(events)).expect("write the event file");
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/dv_ba_decisions.py");
        let run = Command::new(&self.python)
            .arg(script)
            .arg(&input)
            .args([width.to_string(), height.to_string(), dt_us.to_string()])
            .arg("--out")
            .arg(&output)
            .output()
            .expect("run the helper script");
        let decisions = std::fs::read(&output);
        let _ = std::fs::remove_file(&input);
        let _ = std::fs::remove_file(&output);
        if !run.status.success() {
            return Err(String::from_utf8_lossy(&run.stderr).into_owned());
        }
        let decisions = decisions.expect("the script wrote its decisions");
        assert_eq!(decisions.len(), events.len(), "one decision per event");
        Ok(decisions.into_iter().map(|d| d != 0).collect())
    }

    fn decisions(&self, width: u16, height: u16, dt_us: i64, events: &[DvsEvent]) -> Vec<bool> {
        self.try_decisions(width, height, dt_us, events)
            .unwrap_or_else(|e| panic!("dv_ba_decisions.py failed: {e}"))
    }
}

/// predator's (jAER's) decisions, no subsampling.
fn jaer(width: u16, height: u16, dt_us: i64, first: bool, events: &[DvsEvent]) -> Vec<bool> {
    let mut f = BackgroundActivityFilter::new(width, height, dt_us, 0, first);
    events.iter().map(|e| f.accept(e)).collect()
}

/// dv-processing's rule as found by experiment (dv-processing 2.0.4): every event writes its
/// time into its *own* pixel of a map that starts at 0 (not "unset"); it passes when one of its
/// up to 8 neighbours inside the sensor has `t - stamp < dt`.
fn dv_model(width: u16, height: u16, dt_us: i64, events: &[DvsEvent]) -> Vec<bool> {
    let (w, h) = (i32::from(width), i32::from(height));
    let mut map = vec![0i64; (w * h) as usize];
    let mut out = Vec::with_capacity(events.len());
    for e in events {
        let (x, y) = (i32::from(e.x), i32::from(e.y));
        map[(y * w + x) as usize] = e.t_us;
        let mut pass = false;
        for (dx, dy) in NEIGHBOURS {
            let (nx, ny) = (x + dx, y + dy);
            if (0..w).contains(&nx) && (0..h).contains(&ny) {
                pass |= e.t_us - map[(ny * w + nx) as usize] < dt_us;
            }
        }
        out.push(pass);
    }
    out
}

const NEIGHBOURS: [(i32, i32); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Panics at the first event where `got` and `want` differ, naming it.
fn assert_same(what: &str, events: &[DvsEvent], got: &[bool], want: &[bool]) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    if let Some(i) = (0..got.len()).find(|&i| got[i] != want[i]) {
        panic!(
            "{what}: event {i} of {} ({:?}) differs: dv-processing {}, predator {}",
            events.len(),
            events[i],
            got[i],
            want[i]
        );
    }
}

/// SplitMix64: a tiny deterministic generator, so the streams are the same on every run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `lo..hi`.
    fn range(&mut self, lo: i64, hi: i64) -> i64 {
        lo + (self.next() % (hi - lo) as u64) as i64
    }
}

/// `n` events on the interior pixels (`1..width-1` x `1..height-1`) from time `dt_us` on, gaps
/// of `0..max_gap` µs (0: bursts at one time). A third of them repeat the previous pixel or step
/// to one of its neighbours, so both own-pixel repeats and supported events are common.
fn interior_stream(
    rng: &mut Rng,
    width: u16,
    height: u16,
    dt_us: i64,
    max_gap: i64,
    n: usize,
) -> Vec<DvsEvent> {
    let (w, h) = (i64::from(width), i64::from(height));
    let (mut t, mut x, mut y) = (dt_us, w / 2, h / 2);
    (0..n)
        .map(|_| {
            t += rng.range(0, max_gap);
            match rng.range(0, 6) {
                0 => {} // the same pixel again
                1 => {
                    x = (x + rng.range(-1, 2)).clamp(1, w - 2);
                    y = (y + rng.range(-1, 2)).clamp(1, h - 2);
                }
                _ => {
                    x = rng.range(1, w - 1);
                    y = rng.range(1, h - 1);
                }
            }
            DvsEvent::new(t, x as u16, y as u16, rng.next() & 1 == 0)
        })
        .collect()
}

/// `duration_s` of the default synthetic DAVIS240 scene, in time order from time 0.
fn synthetic(duration_s: f64) -> Vec<DvsEvent> {
    let mut source = SyntheticSource::new(SyntheticParams {
        duration_s,
        ..Default::default()
    })
    .expect("valid synthetic parameters");
    let (mut batch, mut events) = (Vec::new(), Vec::new());
    while source.next_batch(&mut batch).is_some() {
        events.extend_from_slice(&batch);
    }
    events
}

fn on_border(e: &DvsEvent, width: u16, height: u16) -> bool {
    e.x == 0 || e.y == 0 || e.x == width - 1 || e.y == height - 1
}

fn passed(decisions: &[bool]) -> usize {
    decisions.iter().filter(|&&d| d).count()
}

#[test]
fn random_interior_streams_agree_event_for_event() {
    let Some(dv) = dv() else { return };
    let mut rng = Rng(7);
    // (sensor, dt, largest gap, events): a tiny sensor where most events meet, the DAVIS240,
    // dt of 1 µs where only equal timestamps support each other.
    for (w, h, dt, max_gap, n) in [
        (12, 9, 1_000, 400, 20_000),
        (W, H, 10_000, 40, 50_000),
        (W, H, 2_000, 5, 50_000),
        (5, 4, 1, 2, 5_000),
    ] {
        let events = interior_stream(&mut rng, w, h, dt, max_gap, n);
        let want = jaer(w, h, dt, false, &events);
        let got = dv.decisions(w, h, dt, &events);
        let what = format!("{w}x{h}, dt {dt} µs");
        assert_same(&what, &events, &got, &want);
        let k = passed(&want);
        assert!(k > n / 20 && k < n - n / 20, "{what}: {k} of {n} passed");
    }
}

#[test]
fn border_events_with_interior_support_agree() {
    let Some(dv) = dv() else { return };
    let dt = 1_000;
    // Every border pixel of the DAVIS240 once, each in its own cluster 3 dt after the previous
    // one (so clusters never support each other): an interior neighbour (cycling through the
    // ones the pixel has), then the border pixel after a delay around dt, or the border pixel
    // alone. The support is always interior, the border events only receive it.
    let (w, h) = (i32::from(W), i32::from(H));
    let border = (0..w)
        .flat_map(|x| [(x, 0), (x, h - 1)])
        .chain((1..h - 1).flat_map(|y| [(0, y), (w - 1, y)]));
    let delays = [Some(0), Some(1), Some(dt - 1), Some(dt), Some(dt + 1), None];
    let mut events = Vec::new();
    for (k, (bx, by)) in border.enumerate() {
        let t = dt + 3 * dt * k as i64;
        let inside: Vec<(i32, i32)> = NEIGHBOURS
            .iter()
            .map(|(dx, dy)| (bx + dx, by + dy))
            .filter(|&(x, y)| x > 0 && x < w - 1 && y > 0 && y < h - 1)
            .collect();
        let (px, py) = inside[k % inside.len()];
        match delays[k % delays.len()] {
            Some(d) => {
                events.push(DvsEvent::new(t, px as u16, py as u16, true));
                events.push(DvsEvent::new(t + d, bx as u16, by as u16, false));
            }
            None => events.push(DvsEvent::new(t, bx as u16, by as u16, false)),
        }
    }
    let want = jaer(W, H, dt, false, &events);
    assert_same(
        "border receivers",
        &events,
        &dv.decisions(W, H, dt, &events),
        &want,
    );
    assert!(passed(&want) > 300, "{} passed", passed(&want));
}

#[test]
fn synthetic_scene_away_from_border_and_start_up_agrees() {
    let Some(dv) = dv() else { return };
    // The paper's 10 ms, the stage's default. Off the border, and moved one dt later so that
    // dv-processing's map of zeros supports nothing.
    let dt = 10_000;
    let events: Vec<DvsEvent> = synthetic(1.0)
        .into_iter()
        .filter(|e| !on_border(e, W, H))
        .map(|e| DvsEvent {
            t_us: e.t_us + dt,
            ..e
        })
        .collect();
    let want = jaer(W, H, dt, false, &events);
    assert_same(
        "synthetic scene",
        &events,
        &dv.decisions(W, H, dt, &events),
        &want,
    );
    let k = passed(&want);
    assert!(k > events.len() / 2 && k < events.len(), "{k} passed");
}

#[test]
fn dv_processing_follows_the_documented_rule_on_the_whole_scene() {
    let Some(dv) = dv() else { return };
    // Border pixels and the start-up included; 2 ms is dv-processing's default dt.
    for dt in [2_000, 10_000] {
        let events = synthetic(0.5);
        let got = dv.decisions(W, H, dt, &events);
        assert_same(
            &format!("dv model, dt {dt}"),
            &events,
            &got,
            &dv_model(W, H, dt, &events),
        );
        // jAER's rule (first events blocked) passes a subset of what dv-processing passes:
        // the stamp in an event's own cell comes from an interior neighbour, whose own pixel
        // dv-processing stamped at the same time.
        let ours = jaer(W, H, dt, false, &events);
        assert!(
            ours.iter().zip(&got).all(|(&o, &d)| !o || d),
            "dt {dt}: predator passed an event dv-processing did not"
        );
        let extra = passed(&got) - passed(&ours);
        assert!(extra > 0, "dt {dt}: the scene shows no difference at all");
    }
}

#[test]
fn border_support_and_start_up_differ_as_documented() {
    let Some(dv) = dv() else { return };
    let dt = 1_000;
    let ev = |t, x, y| DvsEvent::new(t, x, y, true);
    let events = [
        // 0: before dt, alone. dv-processing's map starts at 0, so every neighbour is "recent".
        ev(10, 120, 90),
        // 1: alone, later. Its cell was never stamped: only jAER's first-event rule passes it.
        ev(5_000, 60, 60),
        // 2, 3: a left-border event, then its interior neighbour. dv-processing's border event
        // stamps its own pixel, jAER's stamps nothing.
        ev(10_000, 0, 90),
        ev(10_001, 1, 90),
        // 4, 5: border to border.
        ev(20_000, 0, 100),
        ev(20_001, 0, 101),
        // 6, 7: the top-right corner, then its interior neighbour.
        ev(30_000, W - 1, H - 1),
        ev(30_001, W - 2, H - 2),
        // 8, 9: interior support: both pass 9.
        ev(40_000, 120, 120),
        ev(40_001, 121, 121),
    ];
    let got = dv.decisions(W, H, dt, &events);
    let (f, t) = (false, true);
    assert_eq!(got, [t, f, f, t, f, t, f, t, f, t], "dv-processing");
    assert_eq!(got, dv_model(W, H, dt, &events), "dv model");
    assert_eq!(
        jaer(W, H, dt, false, &events),
        [f, f, f, f, f, f, f, f, f, t],
        "predator, let_first_event_through off"
    );
    // With it on (the stage's default), no cell here was stamped before its first event.
    assert_eq!(jaer(W, H, dt, true, &events), [t; 10], "predator, default");

    // Time going backwards: jAER passes a negative `t - stamp`, dv-processing refuses the input.
    let backwards = [ev(2_000, 5, 5), ev(1_000, 6, 5)];
    assert_eq!(jaer(W, H, dt, false, &backwards), [f, t]);
    let err = dv
        .try_decisions(W, H, dt, &backwards)
        .expect_err("dv-processing takes no event earlier than the one before");
    assert!(err.contains("out of order"), "{err}");
}
