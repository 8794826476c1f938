//! `predator sim ...`: the simulator in this process, without the pipeline: recordings in
//! PRED18's layout for datasets, and what the camera rendered, for checking its event model.

use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use predator_camera::CameraParams;
use predator_messages::{ApsFrame, DvsEvent, WorldState};
use predator_sensor::aedat2::Aedat2Writer;
use predator_sensor::distances::{path_beside, write_distances};
use predator_sensor::labels::{write_labels, Label, Target};
use predator_sensor::{SimCamera, SimParams};
use predator_world::{AutopilotParams, PredatorAutopilot, World, WorldParams};
use serde::{Deserialize, Serialize};

use crate::command::sim_chase::{ClosedLoop, Perception, Setup};
use crate::config::Overrides;
use crate::progress::ProgressBar;

/// `predator sim ...`.
#[derive(Debug, clap::Subcommand)]
pub enum SimCommand {
    /// Record simulated chases as PRED18's data ships: an AEDAT 2.0 recording (DVS events and APS
    /// frames) with a TargetLabeler file beside it, so training and evaluation read simulated and
    /// real recordings through one path, and the prey's true distance at each label
    /// (`<stem>-distances.txt`, for `dataset build`'s `size_distances_m`). The predator drives
    /// itself (it wanders, and turns towards the prey when it sees it ahead), so the views are
    /// those of a chase; with `--drive chase` the controller of a launch config drives it on the
    /// oracle's perception (or, with `--perception cnn`, on the config's own CNN), as `sim chase`
    /// runs it, so the views are those of the closed loop.
    Record(RecordArgs),
    /// Write what the camera rendered and what it made of it, for an independent check of the
    /// event model: intensity.npy (float32, T x 180 x 240, linear, row 0 at the bottom),
    /// t_us.npy (int64), events.aedat (AEDAT 2.0) and params.json (every model parameter).
    Render(RenderArgs),
    /// Score a simulated launch config's chase in seconds: its world, camera, perception (the
    /// oracle on the truth, or the accumulator and the CNN on the events and APS frames),
    /// extractor and controller in this process on simulated time (no pipeline, no real time,
    /// the same result on every machine). Captures, time to capture, collisions, FSM shares,
    /// and the perception's accuracy and bearing error against the truth.
    Chase(crate::command::sim_chase::ChaseArgs),
}

/// The flags both subcommands share.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    /// Output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Simulated seconds.
    #[arg(long, value_name = "SECONDS")]
    pub duration: f64,
    /// Seed of the world (scene, start poses, prey path), the autopilot and the camera.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Override a simulation key, e.g. `world.people.count=2` or `camera.render_hz=500`
    /// (tables `world`, `camera`, `autopilot`, and `label_hz`); an unknown key is an error
    /// naming it. Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = Overrides::parse_set)]
    pub sets: Vec<(String, String)>,
}

/// The flags of `predator sim record`.
#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// Output, duration, seed and overrides.
    #[command(flatten)]
    pub sim: SimArgs,
    /// The prey's speed in m/s (the world's `prey_speed_mps`).
    #[arg(long, value_name = "M_PER_S")]
    pub prey_speed: Option<f64>,
    /// Who drives the predator: `autopilot` (its own driver, the `autopilot` table; world and
    /// camera from their defaults and `--set`) or `chase` (the controller of `--config` on the
    /// perception `--perception` names, as `sim chase` runs it; world, camera, oracle,
    /// extractor and controller from that config, `--set` then takes the config's keys, e.g.
    /// `nodes.world.params.people.count=2`, and `--seed` sets its every seed).
    #[arg(long, value_enum, default_value_t = Drive::Autopilot)]
    pub drive: Drive,
    /// The simulated launch config of `--drive chase`, e.g. config/sim.toml.
    #[arg(long, value_name = "CONFIG")]
    pub config: Option<PathBuf>,
    /// Who perceives for the controller of `--drive chase`: `oracle` (the truth's class) or
    /// `cnn` (the config's accumulator and weights, as `sim chase` runs them), so a recording
    /// shows the views the CNN's own chase meets, its misses included. Default oracle.
    #[arg(long, value_enum, value_name = "WHO")]
    pub perception: Option<Perception>,
}

/// Who drives the predator of `predator sim record`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Drive {
    /// The world's [`PredatorAutopilot`].
    Autopilot,
    /// A launch config's controller on the oracle's perception, or the CNN's with
    /// `--perception cnn` ([`crate::command::sim_chase::ClosedLoop`]).
    Chase,
}

/// The flags of `predator sim render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Output, duration, seed and overrides.
    #[command(flatten)]
    pub sim: SimArgs,
    /// `off`: an ideal pixel array (no mismatch, no noise, no low-pass, no refractory period).
    #[arg(long, value_name = "on|off", default_value = "on")]
    pub noise: String,
}

/// Everything an offline simulation runs with.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSetup {
    /// The world (as a `world` stage's parameters).
    pub world: WorldParams,
    /// The camera (as a `sim` sensor's `camera` table).
    pub camera: CameraParams,
    /// The predator's autopilot.
    pub autopilot: AutopilotParams,
    /// Labels per second of recording time in the TargetLabeler file (0 = the default 100).
    pub label_hz: f64,
}

impl SimSetup {
    /// The defaults with `seed` everywhere and `sets` applied (checked: an unknown key is an
    /// error naming it).
    pub fn new(seed: u64, sets: &[(String, String)]) -> anyhow::Result<Self> {
        let mut setup = SimSetup::default();
        setup.world.seed = seed;
        setup.camera.seed = seed;
        setup.autopilot.seed = seed;
        if sets.is_empty() {
            return Ok(setup);
        }
        let mut table = toml::Table::try_from(&setup)?;
        for (key, value) in sets {
            let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(value.clone()));
            let parts: Vec<&str> = key.split('.').collect();
            let (last, parents) = parts.split_last().context("an empty key")?;
            let mut t = &mut table;
            for part in parents {
                t = t
                    .get_mut(*part)
                    .and_then(|v| v.as_table_mut())
                    .with_context(|| format!("--set {key}: no table `{part}`"))?;
            }
            t.insert(last.to_string(), value);
        }
        let text = toml::to_string(&table)?;
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("--set: {}", e.message()))
    }

    fn validate(&self) -> anyhow::Result<()> {
        use predator_runtime::StageParams;
        StageParams::validate(&self.world).map_err(|e| e.nested("world"))?;
        self.camera.validate().map_err(|e| e.nested("camera"))?;
        self.autopilot
            .validate()
            .map_err(|e| e.nested("autopilot"))?;
        if !(self.label_hz.is_finite() && (0.0..=10_000.0).contains(&self.label_hz)) {
            bail!("label_hz = {} is not a number in [0, 10000]", self.label_hz);
        }
        Ok(())
    }
}

/// The world, the autopilot and the camera, stepped together.
struct OfflineSim {
    world: World,
    autopilot: PredatorAutopilot,
    camera: SimCamera,
    state: Box<WorldState>,
    dt_s: f64,
}

impl OfflineSim {
    fn new(setup: &SimSetup) -> anyhow::Result<Self> {
        setup.validate()?;
        let camera = SimCamera::new(&SimParams {
            camera: setup.camera.clone(),
            ..SimParams::default()
        })?;
        Ok(Self {
            world: World::new(&setup.world)?,
            autopilot: PredatorAutopilot::new(&setup.autopilot)?,
            camera,
            state: Box::default(),
            dt_s: setup.world.step_ms / 1000.0,
        })
    }

    /// One world step and, when due, a render: appends the render's events to `events` and
    /// returns its truth.
    fn step(
        &mut self,
        events: &mut Vec<DvsEvent>,
    ) -> anyhow::Result<Option<predator_messages::GroundTruth>> {
        let twist = self.autopilot.twist(&self.world);
        let now = self.world.time_us();
        self.world.set_predator_cmd(twist, now);
        self.world.step(self.dt_s)?;
        predator_world::stage::fill_world_state(
            &mut self.state,
            &self.world.snapshot(),
            self.world.scene(),
        );
        self.state.sim_time_us = self.world.time_us();
        Ok(self
            .camera
            .push_world(&self.state, events)?
            .map(|r| r.truth))
    }
}

/// A simulation `record` steps: a world, whoever drives its predator, and the camera.
trait Recorded {
    /// One world step; on a render, its events appended to `events` and its truth returned.
    fn step_render(
        &mut self,
        events: &mut Vec<DvsEvent>,
    ) -> anyhow::Result<Option<predator_messages::GroundTruth>>;
    /// The world.
    fn world(&self) -> &World;
    /// The APS frame the camera finished by the last render, into `frame`; false when none.
    fn take_aps_frame(&mut self, frame: &mut ApsFrame) -> bool;
}

impl Recorded for OfflineSim {
    fn step_render(
        &mut self,
        events: &mut Vec<DvsEvent>,
    ) -> anyhow::Result<Option<predator_messages::GroundTruth>> {
        self.step(events)
    }
    fn world(&self) -> &World {
        &self.world
    }
    fn take_aps_frame(&mut self, frame: &mut ApsFrame) -> bool {
        self.camera.take_aps_frame(frame)
    }
}

impl Recorded for ClosedLoop {
    fn step_render(
        &mut self,
        events: &mut Vec<DvsEvent>,
    ) -> anyhow::Result<Option<predator_messages::GroundTruth>> {
        Ok(self.step(events)?.truth)
    }
    fn world(&self) -> &World {
        ClosedLoop::world(self)
    }
    fn take_aps_frame(&mut self, frame: &mut ApsFrame) -> bool {
        ClosedLoop::take_aps_frame(self, frame)
    }
}

/// The simulation of `args`, its file stem and its labels per second.
fn recorded(args: &RecordArgs) -> anyhow::Result<(Box<dyn Recorded>, String, f64)> {
    let seed = args.sim.seed;
    match (args.drive, &args.config) {
        (Drive::Autopilot, Some(config)) => bail!(
            "--config {} drives by a controller: add --drive chase",
            config.display()
        ),
        (Drive::Autopilot, None) if args.perception.is_some() => {
            bail!("--perception is who perceives for a chase: add --drive chase --config CONFIG")
        }
        (Drive::Autopilot, None) => {
            let mut setup = SimSetup::new(seed, &args.sim.sets)?;
            if let Some(speed) = args.prey_speed {
                setup.world.prey_speed_mps = speed;
            }
            let sim = OfflineSim::new(&setup)?;
            Ok((Box::new(sim), format!("sim-seed{seed}"), setup.label_hz))
        }
        (Drive::Chase, None) => bail!("--drive chase needs --config (a simulated launch config)"),
        (Drive::Chase, Some(config)) => {
            let mut sets = args.sim.sets.clone();
            if let Some(speed) = args.prey_speed {
                sets.push((
                    "nodes.world.params.prey_speed_mps".to_owned(),
                    format!("{speed:?}"),
                ));
            }
            let overrides = Overrides {
                seed: Some(seed),
                sets,
            };
            let perception = args.perception.unwrap_or(Perception::Oracle);
            let setup = Setup::load(config, &overrides, None, Some(perception))?;
            let sim = ClosedLoop::new(&setup)?;
            let stem = match perception {
                Perception::Oracle => format!("sim-chase-seed{seed}"),
                Perception::Cnn => format!("sim-cnn-chase-seed{seed}"),
            };
            Ok((Box::new(sim), stem, 0.0))
        }
    }
}

impl SimCommand {
    /// Runs the subcommand.
    pub fn run(self) -> anyhow::Result<()> {
        match self {
            Self::Record(args) => record(&args),
            Self::Render(args) => render(&args),
            Self::Chase(args) => crate::command::sim_chase::run(&args),
        }
    }
}

fn check_duration(d: f64) -> anyhow::Result<i64> {
    if !(d.is_finite() && d > 0.0 && d <= 86_400.0) {
        bail!("--duration {d} is not a number of seconds in (0, 86400]");
    }
    Ok((d * 1e6).round() as i64)
}

fn writer(path: &Path) -> anyhow::Result<Aedat2Writer<BufWriter<std::fs::File>>> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    Ok(Aedat2Writer::new(BufWriter::new(file))?)
}

/// Writes `events`, with `frame` (when one is due) placed at its readout end among them.
fn write_render(
    out: &mut Aedat2Writer<BufWriter<std::fs::File>>,
    events: &[DvsEvent],
    frame: Option<&ApsFrame>,
) -> anyhow::Result<()> {
    let split = frame.map_or(events.len(), |f| {
        events.partition_point(|e| e.t_us <= f.frame_end_t_us)
    });
    out.write_events(&events[..split])?;
    if let Some(f) = frame {
        out.write_frame(f)?;
    }
    out.write_events(&events[split..])?;
    Ok(())
}

/// What a recording holds, and what its predator did.
#[derive(Debug, Clone, PartialEq)]
struct RecordSummary {
    /// The recording.
    path: PathBuf,
    /// Its TargetLabeler file.
    labels_path: PathBuf,
    /// The true distance at each label (`<stem>-distances.txt`).
    distances_path: PathBuf,
    /// Events written.
    events: u64,
    /// APS frames written.
    frames: u64,
    /// Labels written.
    labels: usize,
    /// Labels with a target.
    labels_with_target: usize,
    /// Distance the predator drove, in metres.
    distance_m: f64,
    /// Captures.
    captures: u64,
}

fn record(args: &RecordArgs) -> anyhow::Result<()> {
    let s = record_to(args)?;
    eprintln!(
        "wrote {} ({} events, {} APS frames, {} s; the predator drove {:.1} m, {} captures), {} ({} labels, {} with the target) and {}",
        s.path.display(),
        s.events,
        s.frames,
        args.sim.duration,
        s.distance_m,
        s.captures,
        s.labels_path.display(),
        s.labels,
        s.labels_with_target,
        s.distances_path.display()
    );
    Ok(())
}

fn record_to(args: &RecordArgs) -> anyhow::Result<RecordSummary> {
    let end_us = check_duration(args.sim.duration)?;
    let (mut sim, stem, label_hz) = recorded(args)?;
    std::fs::create_dir_all(&args.sim.out)
        .with_context(|| format!("cannot create {}", args.sim.out.display()))?;
    let path = args.sim.out.join(format!("{stem}.aedat"));
    let mut out = writer(&path)?;
    let label_period_us = (1e6 / if label_hz > 0.0 { label_hz } else { 100.0 }) as i64;
    let mut next_label_us = 0;
    let (mut labels, mut distances) = (Vec::new(), Vec::new());
    let (mut events, mut frame) = (Vec::new(), Box::<ApsFrame>::default());
    let (mut event_count, mut frames) = (0u64, 0u64);
    let mut bar = ProgressBar::new("sim record");
    while sim.world().time_us() < end_us {
        events.clear();
        let Some(truth) = sim.step_render(&mut events)? else {
            continue;
        };
        let has_frame = sim.take_aps_frame(&mut frame);
        write_render(&mut out, &events, has_frame.then_some(&*frame))?;
        event_count += events.len() as u64;
        frames += u64::from(has_frame);
        let t = sim.world().time_us();
        if t >= next_label_us {
            labels.push(Label {
                frame: labels.len() as i64,
                t_us: t,
                target: (truth.has_target == 1).then(|| Target {
                    x: truth.x_px.round() as i32,
                    y: truth.y_px.round() as i32,
                    type_id: 0,
                    width: truth.width_px.round() as i32,
                    height: truth.height_px.round() as i32,
                }),
            });
            let seen = truth.has_target == 1;
            distances.push((t, if seen { truth.distance_m } else { f32::NAN }));
            next_label_us = t + label_period_us;
        }
        bar.set(
            t as f64,
            end_us as f64,
            &format!(
                "{event_count} events, {} captures",
                sim.world().stats().captures
            ),
        );
    }
    bar.finish();
    out.finish()?;
    let label_path = args.sim.out.join(format!("{stem}-targets.txt"));
    let file = std::fs::File::create(&label_path)
        .with_context(|| format!("cannot create {}", label_path.display()))?;
    write_labels(file, &labels)?;
    let distances_path = path_beside(&path);
    let file = std::fs::File::create(&distances_path)
        .with_context(|| format!("cannot create {}", distances_path.display()))?;
    write_distances(file, &distances)?;
    let stats = sim.world().stats();
    Ok(RecordSummary {
        path,
        labels_path: label_path,
        distances_path,
        events: event_count,
        frames,
        labels: labels.len(),
        labels_with_target: labels.iter().filter(|l| l.target.is_some()).count(),
        distance_m: stats.distance_m,
        captures: stats.captures,
    })
}

fn render(args: &RenderArgs) -> anyhow::Result<()> {
    let end_us = check_duration(args.sim.duration)?;
    let mut setup = SimSetup::new(args.sim.seed, &args.sim.sets)?;
    match args.noise.as_str() {
        "on" => {}
        "off" => setup.camera.noise = false,
        other => bail!("--noise {other}: on or off"),
    }
    let mut sim = OfflineSim::new(&setup)?;
    let dir = &args.sim.out;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut out = writer(&dir.join("events.aedat"))?;
    let mut files: Option<predator_camera::RenderWriter> = None;
    let mut events = Vec::new();
    let mut frame = Box::<ApsFrame>::default();
    let mut bar = ProgressBar::new("sim render");
    while sim.world.time_us() < end_us {
        events.clear();
        if sim.step(&mut events)?.is_none() {
            continue;
        }
        let camera = sim.camera.camera();
        let files = match &mut files {
            Some(f) => f,
            None => files.insert(predator_camera::RenderWriter::create(dir, camera)?),
        };
        files.push(camera)?;
        let has_frame = sim.camera.take_aps_frame(&mut frame);
        write_render(&mut out, &events, has_frame.then_some(&*frame))?;
        bar.set(sim.world.time_us() as f64, end_us as f64, "");
    }
    bar.finish();
    out.finish()?;
    if let Some(f) = files {
        f.finish()?;
    }
    eprintln!(
        "wrote {}/intensity.npy, t_us.npy, events.aedat and params.json",
        dir.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(pairs: &[&str]) -> Vec<(String, String)> {
        pairs
            .iter()
            .map(|p| Overrides::parse_set(p).unwrap())
            .collect()
    }

    #[test]
    fn the_seed_reaches_every_part_and_sets_change_keys_by_name() {
        let s = SimSetup::new(9, &set(&["world.people.count=2", "camera.render_hz=500"])).unwrap();
        assert_eq!((s.world.seed, s.camera.seed, s.autopilot.seed), (9, 9, 9));
        assert_eq!((s.world.people.count, s.camera.render_hz), (2, 500.0));
        let e = SimSetup::new(1, &set(&["camera.render_hertz=500"])).unwrap_err();
        assert!(e.to_string().contains("render_hertz"), "{e}");
        let e = SimSetup::new(1, &set(&["cam.render_hz=500"])).unwrap_err();
        assert!(e.to_string().contains("cam"), "{e}");
        let bad = SimSetup::new(1, &set(&["camera.render_hz=0"])).unwrap();
        let e = bad.validate().unwrap_err();
        assert!(e.to_string().starts_with("camera.render_hz"), "{e}");
    }

    fn record_args(dir: &Path, drive: Drive, config: Option<PathBuf>) -> RecordArgs {
        RecordArgs {
            sim: SimArgs {
                out: dir.to_path_buf(),
                duration: 3.0,
                // A start with the prey in view from the first second.
                seed: 6,
                sets: Vec::new(),
            },
            prey_speed: Some(1.0),
            drive,
            config,
            perception: None,
        }
    }

    fn sim_toml() -> PathBuf {
        PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/sim.toml"))
    }

    #[test]
    fn a_chase_driven_recording_has_labelled_targets_and_a_predator_the_controller_moved() {
        let dir = std::env::temp_dir().join(format!("predator-simrec-{}", std::process::id()));
        let mut args = record_args(&dir, Drive::Chase, Some(sim_toml()));
        // The camera at 200 renders per second keeps the test short; the loop is the same.
        args.sim.sets = set(&["nodes.sensor.params.camera.render_hz=200"]);
        let s = record_to(&args).unwrap();
        let labels = std::fs::File::open(&s.labels_path).unwrap();
        let parsed = predator_sensor::labels::parse_labels(labels).unwrap();
        let distances = std::fs::File::open(&s.distances_path).unwrap();
        let distances = predator_sensor::distances::parse_distances(distances).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        // One distance per label at its time, a number exactly where the label has a target.
        assert_eq!(distances.len(), s.labels);
        for label in parsed.labels() {
            let d = distances.at(label.t_us).unwrap();
            assert_eq!(d.is_nan(), label.target.is_none(), "{label:?}: {d}");
            assert!(d.is_nan() || (0.3..30.0).contains(&d), "{label:?}: {d}");
        }
        assert!(s.path.ends_with("sim-chase-seed6.aedat"), "{s:?}");
        assert!(s.events > 0 && s.frames > 0, "{s:?}");
        assert_eq!(parsed.labels().len(), s.labels);
        assert!(s.labels >= 250, "{s:?}");
        assert!(s.labels_with_target > 100, "{s:?}");
        assert!(s.distance_m > 0.5, "{s:?}");
    }

    #[test]
    fn a_chase_the_cnn_drives_records_the_aps_frames_the_cnn_saw() {
        let dir = std::env::temp_dir().join(format!("predator-simrec-cnn-{}", std::process::id()));
        let mut args = record_args(&dir, Drive::Chase, Some(sim_toml()));
        args.perception = Some(Perception::Cnn);
        args.sim.duration = 1.0;
        let s = record_to(&args).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(s.path.ends_with("sim-cnn-chase-seed6.aedat"), "{s:?}");
        // 15 APS frames per second: the CNN took each, and each reaches the recording.
        assert!(s.events > 0 && s.frames >= 14, "{s:?}");
    }

    #[test]
    fn a_config_without_the_chase_drive_and_a_chase_drive_without_a_config_are_refused() {
        let dir = std::env::temp_dir();
        let e = record_to(&record_args(&dir, Drive::Autopilot, Some(sim_toml()))).unwrap_err();
        assert!(e.to_string().contains("--drive chase"), "{e}");
        let e = record_to(&record_args(&dir, Drive::Chase, None)).unwrap_err();
        assert!(e.to_string().contains("needs --config"), "{e}");
        let mut args = record_args(&dir, Drive::Autopilot, None);
        args.perception = Some(Perception::Cnn);
        let e = record_to(&args).unwrap_err();
        assert!(e.to_string().contains("--drive chase"), "{e}");
    }
}
