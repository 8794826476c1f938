//! `predator sim chase CONFIG`: a simulated launch config's closed loop in this process, on
//! simulated time: the world, the camera, the perception (the oracle's perfect one on the
//! camera's ground truth, or the accumulator and the CNN on its events and APS frames), the
//! extractor and the controller, each from its own library with the config's parameters.
//! Minutes of chase in seconds, the same on every machine, so a controller, world or weights
//! change can be scored before a real-time run. Offline, every CNN input is inferred the moment
//! it is made: the loop has no compute latency and skips nothing, so it scores perception and
//! control, not this machine's speed.

use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{bail, Context};
use predator_accumulator::{Accumulator, AccumulatorParams};
use predator_controller::field::ScanView;
use predator_controller::fsm::{Command, Controller, Inputs, Prey};
use predator_controller::ControllerParams;
use predator_extractor::{Extractor, ExtractorParams};
use predator_inferencer::InferencerParams;
use predator_messages::{
    ApsFrame, CnnInput, CnnOutput, DvsEvent, GroundTruth, Stamp, WorldState, CNN_OUTPUTS,
    DAVIS240_HEIGHT, DAVIS240_WIDTH, INPUT_ORIGIN_APS,
};
use predator_oracle::{Oracle, OracleParams};
use predator_sensor::{SensorParams, SimCamera, SimParams, SourceParams};
use predator_world::{Scan, Twist, World, WorldParams};
use serde::Serialize;

use crate::config::{self, NodeKind, Overrides};
use crate::progress::ProgressBar;

/// The flags of `predator sim chase`.
#[derive(Debug, clap::Args)]
pub struct ChaseArgs {
    /// A simulated launch config: a `world` node, a sensor with `source = "sim"`, an
    /// `extractor` and a `controller`; for the CNN's perception an `accumulator` and an
    /// `inferencer` (an `oracle` node's parameters are used when it has one).
    pub config: PathBuf,
    /// Who perceives: `oracle` (the truth's class, probability 1) or `cnn` (the config's
    /// accumulator and inferencer on the camera's events and APS frames). Default: `cnn` when
    /// the config has an `inferencer` node, else `oracle`, so each config runs as it launches.
    #[arg(long, value_enum, value_name = "WHO")]
    pub perception: Option<Perception>,
    /// Simulated seconds.
    #[arg(long, value_name = "SECONDS", default_value_t = 300.0)]
    pub duration: f64,
    /// Sets every `seed` parameter of the config, as `launch --seed` does.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Override a key of the config, as `launch --set` does
    /// (e.g. `nodes.world.params.prey_speed_mps=2`). Repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE", value_parser = Overrides::parse_set)]
    pub sets: Vec<(String, String)>,
    /// Camera renders per simulated second. Default: 200 for the oracle (it reads at most
    /// 200), the config's own `render_hz` for the CNN (the events depend on it).
    #[arg(long, value_name = "HZ")]
    pub render_hz: Option<f64>,
    /// One JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Print the controller's state, what it knows of the prey, the true distance and the
    /// command every 0.25 s of simulated time, on stderr.
    #[arg(long)]
    pub trace: bool,
}

/// What the offline chase reports.
#[derive(Debug, Serialize)]
pub struct ChaseOutcome {
    /// Simulated seconds.
    pub sim_time_s: f64,
    /// Captures.
    pub captures: u64,
    /// Captures per 5 minutes of simulated time.
    pub captures_per_5min: f64,
    /// Time from each (re)spawn of the prey to its capture, in seconds.
    pub time_to_capture_s: Vec<f64>,
    /// Contact episodes, both robots.
    pub collisions: u64,
    /// Distance the predator drove, in metres.
    pub distance_m: f64,
    /// The prey's behaviour.
    pub prey_behaviour: &'static str,
    /// The prey's speed, in m/s.
    pub prey_speed_mps: f64,
    /// Share of the controller's decisions in each FSM state, by state name.
    pub fsm_share: Vec<(&'static str, f64)>,
    /// Share of simulated time the prey was within the capture distance of the predator.
    pub share_within_capture_distance: f64,
    /// Share of simulated time the prey was in the capture zone (distance and cone).
    pub share_in_capture_zone: f64,
    /// Median distance between the robots' centres, in metres.
    pub median_distance_m: f64,
    /// `oracle` or `cnn`.
    pub perception: Perception,
    /// How the perception did against the camera's ground truth.
    pub scores: PerceptionScores,
}

/// Who perceives in a [`ClosedLoop`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Perception {
    /// The oracle: the class the ground truth implies, probability 1.
    Oracle,
    /// The accumulator and the CNN on the camera's events and APS frames.
    Cnn,
}

impl Perception {
    fn name(self) -> &'static str {
        match self {
            Self::Oracle => "oracle",
            Self::Cnn => "CNN",
        }
    }
}

/// Perception against the ground truth: each output's top class against the class the newest
/// truth at its input's time implies (the oracle's rule), and each prey position's bearing
/// against the true one while the prey is visible.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PerceptionScores {
    /// Outputs scored.
    pub outputs: u64,
    /// Of `outputs`, those whose top class was the truth's.
    pub correct: u64,
    /// Outputs of DVS histograms scored.
    pub outputs_dvs: u64,
    /// Of `outputs_dvs`, correct.
    pub correct_dvs: u64,
    /// Outputs of APS frames scored.
    pub outputs_aps: u64,
    /// Of `outputs_aps`, correct.
    pub correct_aps: u64,
    /// Prey positions scored for bearing.
    pub bearings: u64,
    /// Sum of their absolute bearing errors, in degrees.
    pub bearing_abs_err_sum_deg: f64,
    /// Outputs by true class (rows) and top class (columns), in `CNN_OUTPUT_NAMES` order.
    pub confusion: [[u64; CNN_OUTPUTS]; CNN_OUTPUTS],
}

impl PerceptionScores {
    /// The share of outputs whose top class was the truth's (`None` without outputs).
    pub fn accuracy(&self) -> Option<f64> {
        (self.outputs > 0).then(|| self.correct as f64 / self.outputs as f64)
    }

    /// The mean absolute bearing error, in degrees (`None` without positions).
    pub fn bearing_mae_deg(&self) -> Option<f64> {
        (self.bearings > 0).then(|| self.bearing_abs_err_sum_deg / self.bearings as f64)
    }

    fn output(&mut self, truth_class: usize, o: &CnnOutput) {
        let best = predator_dataset::eval::predicted_class(&o.probabilities);
        let hit = u64::from(best == truth_class);
        if let Some(row) = self.confusion.get_mut(truth_class) {
            row[best] += 1;
        }
        self.outputs += 1;
        self.correct += hit;
        if o.input_origin == INPUT_ORIGIN_APS {
            self.outputs_aps += 1;
            self.correct_aps += hit;
        } else {
            self.outputs_dvs += 1;
            self.correct_dvs += hit;
        }
    }
}

/// Renders per simulated second of an oracle's chase by default: the oracle reads at most 200.
const ORACLE_RENDER_HZ: f64 = 200.0;

/// The parameters of the nodes the chase uses, read from a checked config.
pub struct Setup {
    world: WorldParams,
    camera: SimParams,
    oracle: OracleParams,
    extractor: ExtractorParams,
    controller: ControllerParams,
    perception: Perception,
    /// The accumulator and the inferencer of the CNN's perception.
    cnn: Option<(AccumulatorParams, InferencerParams)>,
}

fn params_of<T: serde::de::DeserializeOwned>(
    cfg: &config::LaunchConfig,
    stage: &str,
) -> anyhow::Result<Option<T>> {
    let Some(node) = cfg
        .nodes
        .iter()
        .find(|n| matches!(n.kind, NodeKind::Builtin(s) if s == stage))
    else {
        return Ok(None);
    };
    let params = serde_json::from_str(&node.params_json)
        .with_context(|| format!("the params of node `{}`", node.name))?;
    Ok(Some(params))
}

impl Setup {
    /// The nodes' parameters of the simulated launch config at `path` with `overrides`;
    /// `render_hz`, when given, replaces the camera's renders per simulated second (`1..=10000`);
    /// `perception`, when given, who perceives (default: the CNN when the config has an
    /// inferencer, else the oracle).
    pub fn load(
        path: &Path,
        overrides: &Overrides,
        render_hz: Option<f64>,
        perception: Option<Perception>,
    ) -> anyhow::Result<Self> {
        let cfg = config::load_with(path, overrides)?;
        let need = |what: &str| {
            anyhow::anyhow!(
                "{} has no `{what}` node: a closed loop offline runs a simulated config",
                path.display()
            )
        };
        let world: WorldParams = params_of(&cfg, "world")?.ok_or_else(|| need("world"))?;
        let sensor: SensorParams = params_of(&cfg, "sensor")?.ok_or_else(|| need("sensor"))?;
        let SourceParams::Sim(mut camera) = sensor.source else {
            bail!("the sensor of {} is not `source = \"sim\"`", path.display());
        };
        if let Some(hz) = render_hz {
            if !(hz.is_finite() && (1.0..=10_000.0).contains(&hz)) {
                bail!("--render-hz {hz} is not in 1..=10000");
            }
            camera.camera.render_hz = hz;
        }
        let inferencer: Option<InferencerParams> = params_of(&cfg, "inferencer")?;
        let perception = perception.unwrap_or(if inferencer.is_some() {
            Perception::Cnn
        } else {
            Perception::Oracle
        });
        let cnn = match (perception, inferencer) {
            (Perception::Oracle, _) => None,
            (Perception::Cnn, None) => bail!(
                "{} has no `inferencer` node: the CNN's perception runs a config's weights",
                path.display()
            ),
            (Perception::Cnn, Some(inferencer)) => {
                let accumulator =
                    params_of(&cfg, "accumulator")?.ok_or_else(|| need("accumulator"))?;
                Some((accumulator, inferencer))
            }
        };
        Ok(Self {
            world,
            camera,
            oracle: params_of(&cfg, "oracle")?.unwrap_or_default(),
            extractor: params_of(&cfg, "extractor")?.ok_or_else(|| need("extractor"))?,
            controller: params_of(&cfg, "controller")?.ok_or_else(|| need("controller"))?,
            perception,
            cnn,
        })
    }

    fn of(args: &ChaseArgs) -> anyhow::Result<Self> {
        let overrides = Overrides {
            seed: args.seed,
            sets: args.sets.clone(),
        };
        let mut setup = Self::load(&args.config, &overrides, args.render_hz, args.perception)?;
        if setup.perception == Perception::Oracle && args.render_hz.is_none() {
            setup.camera.camera.render_hz = ORACLE_RENDER_HZ;
        }
        Ok(setup)
    }

    /// Who perceives.
    pub fn perception(&self) -> Perception {
        self.perception
    }
}

/// What the controller decided at one step of a [`ClosedLoop`].
#[derive(Debug, Clone, Copy)]
pub struct Decision {
    /// The command it sent to the base.
    pub cmd: Command,
    /// The newest prey position it knew.
    pub prey: Option<Prey>,
}

/// What one [`ClosedLoop::step`] did.
#[derive(Debug, Clone, Copy, Default)]
pub struct Step {
    /// The camera's ground truth, when it rendered at this step.
    pub truth: Option<GroundTruth>,
    /// The controller's decision, when it ran at this step.
    pub decision: Option<Decision>,
}

/// A simulated config's closed loop, one world step at a time: the world, the camera (its
/// events and APS frames as the sensor would publish them, and its ground truth), the oracle on
/// that truth, the extractor and the controller, whose command drives the predator. Used by
/// `sim chase` (scores) and `sim record --drive chase` (recordings of the controller's views).
pub struct ClosedLoop {
    world: World,
    camera: SimCamera,
    /// The oracle: the perception, or the scorer of the CNN's.
    oracle: Oracle,
    /// The CNN's perception, when it perceives.
    cnn: Option<Box<CnnPerception>>,
    scores: PerceptionScores,
    extractor: Extractor,
    controller: Controller,
    dt_s: f64,
    tick_us: i64,
    state: Box<WorldState>,
    scan: Option<(Scan, i64)>,
    yaw: Option<f64>,
    prey: Option<(Prey, i64)>,
    next_tick_us: i64,
    seq: u64,
    /// The sequence number of the CNN's last output.
    output_seq: u64,
    /// The outputs of one render, kept for its allocation.
    outputs: Vec<CnnOutput>,
}

/// The accumulator and the CNN of a [`ClosedLoop`], as the live stages run them: the camera's
/// events into DVS histograms, its APS frames (when the accumulator wants them) into frames,
/// each input through the network at once.
struct CnnPerception {
    accumulator: Accumulator,
    network: predator_inferencer::Stage,
    input: Box<CnnInput>,
    frame: Box<ApsFrame>,
    /// `frame` came with the last render and nobody has taken it yet.
    frame_fresh: bool,
}

impl CnnPerception {
    fn new(accumulator: &AccumulatorParams, inferencer: &InferencerParams) -> anyhow::Result<Self> {
        let model = inferencer.load()?;
        let side = model.arch().input_side;
        if usize::from(accumulator.side) != side {
            bail!(
                "the accumulator makes {0}x{0} inputs, the weights {1} take {2}x{2}",
                accumulator.side,
                inferencer.weights.display(),
                side
            );
        }
        Ok(Self {
            accumulator: Accumulator::new(accumulator, DAVIS240_WIDTH, DAVIS240_HEIGHT)?,
            network: predator_inferencer::Stage::new(&model, inferencer.isa()?)?,
            input: Box::default(),
            frame: Box::default(),
            frame_fresh: false,
        })
    }

    /// The outputs of one render's `events` and the APS frame the camera finished by it.
    fn perceive(
        &mut self,
        events: &[DvsEvent],
        camera: &mut SimCamera,
        outputs: &mut Vec<CnnOutput>,
    ) -> anyhow::Result<()> {
        let (input, network) = (&mut self.input, &mut self.network);
        let mut failed = None;
        self.accumulator.push_events(events, |frame| {
            frame.write_to(input);
            match network.infer(input) {
                Ok(o) => outputs.push(o),
                Err(e) => failed = Some(e),
            }
        });
        if let Some(e) = failed {
            return Err(e.into());
        }
        self.frame_fresh = camera.take_aps_frame(&mut self.frame);
        if self.frame_fresh && self.accumulator.aps_wanted() {
            self.accumulator.push_aps(&self.frame, &mut self.input)?;
            outputs.push(self.network.infer(&self.input)?);
        }
        Ok(())
    }
}

impl ClosedLoop {
    /// The loop of `setup` at time 0.
    pub fn new(setup: &Setup) -> anyhow::Result<Self> {
        let c = &setup.controller;
        Ok(Self {
            world: World::new(&setup.world)?,
            camera: SimCamera::new(&setup.camera)?,
            oracle: Oracle::new(&setup.oracle)?,
            cnn: match &setup.cnn {
                Some((accumulator, inferencer)) => {
                    Some(Box::new(CnnPerception::new(accumulator, inferencer)?))
                }
                None => None,
            },
            scores: PerceptionScores::default(),
            extractor: Extractor::new(&setup.extractor)?,
            controller: Controller::new(&c.fsm, &c.field, &c.safety)?,
            dt_s: setup.world.step_ms / 1000.0,
            tick_us: (c.tick_ms * 1000.0).round().max(1.0) as i64,
            state: Box::default(),
            scan: None,
            yaw: None,
            prey: None,
            next_tick_us: 0,
            seq: 0,
            output_seq: 0,
            outputs: Vec::new(),
        })
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The APS frame the camera finished by the last render, into `frame` (false when none):
    /// the one the CNN's perception took, or the camera's own for the oracle's.
    pub fn take_aps_frame(&mut self, frame: &mut ApsFrame) -> bool {
        match &mut self.cnn {
            Some(cnn) if cnn.frame_fresh => {
                cnn.frame_fresh = false;
                *frame = *cnn.frame;
                true
            }
            Some(_) => false,
            None => self.camera.take_aps_frame(frame),
        }
    }

    /// How the perception did against the ground truth so far.
    pub fn scores(&self) -> &PerceptionScores {
        &self.scores
    }

    /// One world step; when due, a render (its events appended to `events`) whose truth goes
    /// through the oracle and the extractor; when a fresh prey position came or the
    /// controller's tick is due, a controller decision, sent to the world.
    pub fn step(&mut self, events: &mut Vec<DvsEvent>) -> anyhow::Result<Step> {
        let out = self.world.step(self.dt_s)?;
        let t_us = self.world.time_us();
        if let Some(s) = out.scan {
            self.scan = Some((s, t_us));
        }
        if let Some(o) = out.odom {
            self.yaw = Some(o.pose.yaw_rad);
        }
        predator_world::stage::fill_world_state(
            &mut self.state,
            &self.world.snapshot(),
            self.world.scene(),
        );
        self.state.sim_time_us = t_us;
        let mut step = Step::default();
        let mut fresh = false;
        if let Some(render) = self.camera.push_world(&self.state, events)? {
            self.seq += 1;
            let truth = GroundTruth {
                stamp: stamp(t_us, self.seq),
                ..render.truth
            };
            step.truth = Some(truth);
            let mut outputs = std::mem::take(&mut self.outputs);
            outputs.clear();
            match &mut self.cnn {
                None => outputs.extend(self.oracle.push(&truth)?),
                Some(cnn) => {
                    cnn.perceive(events, &mut self.camera, &mut outputs)?;
                    if let Ok(class) = self.oracle.class(&truth) {
                        for o in &outputs {
                            self.scores.output(class, o);
                        }
                    }
                }
            }
            for output in &mut outputs {
                output.stamp = if self.cnn.is_some() {
                    self.output_seq += 1;
                    stamp(t_us, self.output_seq)
                } else {
                    truth.stamp
                };
                if let Some(p) = self.extractor.push(output, ns(t_us))? {
                    if truth.has_target == 1 && truth.bearing_deg.is_finite() {
                        self.scores.bearings += 1;
                        self.scores.bearing_abs_err_sum_deg +=
                            (f64::from(p.bearing_deg) - f64::from(truth.bearing_deg)).abs();
                    }
                    self.prey = Some((Prey::from_position(&p), t_us));
                    fresh = true;
                }
            }
            self.outputs = outputs;
        }
        if !(fresh || t_us >= self.next_tick_us) {
            return Ok(step);
        }
        self.next_tick_us = t_us + self.tick_us;
        let age = |at: i64| Duration::from_micros((t_us - at).max(0) as u64);
        let inputs = Inputs {
            now: Duration::from_micros(t_us.max(0) as u64),
            prey: self.prey.map(|(p, at)| (p, age(at))),
            scan: self.scan.as_ref().map(|(s, at)| {
                (
                    ScanView {
                        angle_min_rad: s.angle_min_rad,
                        angle_increment_rad: s.angle_increment_rad,
                        range_min_m: s.range_min_m,
                        range_max_m: s.range_max_m,
                        ranges_m: &s.ranges_m,
                    },
                    age(*at),
                )
            }),
            odom_yaw_rad: self.yaw,
        };
        let cmd = self.controller.step(&inputs);
        self.world
            .set_predator_cmd(Twist::new(cmd.linear_mps, 0.0, cmd.angular_radps), t_us);
        step.decision = Some(Decision {
            cmd,
            prey: self.prey.map(|(p, _)| p),
        });
        Ok(step)
    }
}

/// Runs the chase of `args` to its end.
pub fn chase(args: &ChaseArgs, progress: bool) -> anyhow::Result<ChaseOutcome> {
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 86_400.0) {
        bail!(
            "--duration {} is not a number of seconds in (0, 86400]",
            args.duration
        );
    }
    let setup = Setup::of(args)?;
    let end_us = (args.duration * 1e6).round() as i64;
    let mut sim = ClosedLoop::new(&setup)?;
    let tick_us = sim.tick_us;
    let mut events = Vec::new();
    let mut fsm_counts = [0u64; 256];
    let mut bar = progress.then(|| ProgressBar::new("sim chase"));
    let (mut steps, mut within, mut in_zone) = (0u64, 0u64, 0u64);
    let mut distances = Vec::new();
    while sim.world.time_us() < end_us {
        events.clear();
        let step = sim.step(&mut events)?;
        let world = &sim.world;
        let t_us = world.time_us();
        let rel = world.predator().pose.to_body(world.prey().pose.position());
        steps += 1;
        within += u64::from(rel.norm() <= setup.world.capture_distance_m);
        in_zone += u64::from(world.prey_in_capture_zone());
        if steps % 100 == 0 {
            distances.push(rel.norm());
        }
        let Some(Decision { cmd, prey }) = step.decision else {
            continue;
        };
        if args.trace && t_us % 250_000 < tick_us {
            eprintln!(
                "t {:.2} state {} prey {:?} true {:.2} cmd {:.2} {:.2} nearest {:.2}",
                t_us as f64 / 1e6,
                cmd.state,
                prey.map(|p| (p.side, p.size, p.bearing_deg, p.distance_m)),
                rel.norm(),
                cmd.linear_mps,
                cmd.angular_radps,
                cmd.nearest_obstacle_m
            );
        }
        fsm_counts[usize::from(cmd.state)] += 1;
        if let Some(bar) = &mut bar {
            bar.set(
                t_us as f64,
                end_us as f64,
                &format!("{} captures", world.stats().captures),
            );
        }
    }
    if let Some(mut bar) = bar {
        bar.finish();
    }
    let stats = sim.world.stats();
    let decisions: u64 = fsm_counts.iter().sum();
    Ok(ChaseOutcome {
        sim_time_s: stats.sim_time_s,
        captures: stats.captures,
        captures_per_5min: stats.captures as f64 * 300.0 / stats.sim_time_s.max(1e-9),
        time_to_capture_s: stats.time_to_capture_s.clone(),
        collisions: stats.collisions.total,
        distance_m: stats.distance_m,
        prey_behaviour: stats.prey_behaviour.name(),
        prey_speed_mps: stats.prey_speed_mps,
        fsm_share: fsm_counts
            .iter()
            .enumerate()
            .filter(|(_, n)| **n > 0)
            .map(|(s, n)| {
                (
                    predator_messages::FSM_NAMES
                        .get(s)
                        .copied()
                        .unwrap_or("unknown"),
                    *n as f64 / decisions.max(1) as f64,
                )
            })
            .collect(),
        share_within_capture_distance: within as f64 / steps.max(1) as f64,
        share_in_capture_zone: in_zone as f64 / steps.max(1) as f64,
        median_distance_m: {
            distances.sort_by(f64::total_cmp);
            distances
                .get(distances.len() / 2)
                .copied()
                .unwrap_or(f64::NAN)
        },
        perception: setup.perception,
        scores: sim.scores.clone(),
    })
}

fn ns(t_us: i64) -> u64 {
    t_us.max(0) as u64 * 1000
}

fn stamp(t_us: i64, seq: u64) -> Stamp {
    Stamp {
        origin_t_us: t_us,
        origin_host_ns: ns(t_us),
        seq,
        ..Stamp::default()
    }
}

/// `predator sim chase`.
pub fn run(args: &ChaseArgs) -> anyhow::Result<()> {
    use std::io::IsTerminal;
    let o = chase(args, std::io::stderr().is_terminal())?;
    if args.json {
        println!("{}", serde_json::to_string(&o)?);
        return Ok(());
    }
    let median = {
        let mut t = o.time_to_capture_s.clone();
        t.sort_by(f64::total_cmp);
        t.get(t.len() / 2).copied()
    };
    println!(
        "{} s of {} prey at {} m/s ({} perception)",
        o.sim_time_s,
        o.prey_behaviour,
        o.prey_speed_mps,
        o.perception.name()
    );
    println!(
        "  captures      {} ({:.1} per 5 min), median time to capture {}",
        o.captures,
        o.captures_per_5min,
        median.map_or("-".into(), |m| format!("{m:.1} s"))
    );
    println!("  collisions    {}", o.collisions);
    println!(
        "  distance      median {:.2} m; within capture distance {:.1}% of the time, in the zone {:.1}%",
        o.median_distance_m,
        o.share_within_capture_distance * 100.0,
        o.share_in_capture_zone * 100.0
    );
    println!("  driven        {:.1} m", o.distance_m);
    let share: Vec<String> = o
        .fsm_share
        .iter()
        .map(|(s, f)| format!("{s} {:.0}%", f * 100.0))
        .collect();
    println!("  fsm           {}", share.join(", "));
    let pct = |n: u64, of: u64| {
        if of == 0 {
            "-".to_string()
        } else {
            format!("{:.1}%", 100.0 * n as f64 / of as f64)
        }
    };
    let sc = &o.scores;
    if o.perception == Perception::Cnn {
        println!(
            "  perception    {} CNN outputs, accuracy {} (DVS {} of {}, APS {} of {})",
            sc.outputs,
            pct(sc.correct, sc.outputs),
            pct(sc.correct_dvs, sc.outputs_dvs),
            sc.outputs_dvs,
            pct(sc.correct_aps, sc.outputs_aps),
            sc.outputs_aps
        );
    }
    println!(
        "  bearing       {} over {} positions with the prey in view",
        sc.bearing_mae_deg().map_or("-".into(), |m| format!(
            "error {m:.2} deg = {:.1}% of the field of view",
            100.0 * m / 81.0
        )),
        sc.bearings
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(sets: &[&str], duration: f64) -> ChaseArgs {
        ChaseArgs {
            config: PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../config/sim-oracle.toml"
            )),
            duration,
            seed: Some(2),
            sets: sets
                .iter()
                .map(|s| Overrides::parse_set(s).unwrap())
                .collect(),
            render_hz: Some(50.0),
            perception: None,
            json: true,
            trace: false,
        }
    }

    #[test]
    fn the_shipped_oracle_config_catches_a_slow_evasive_prey_offline_and_the_same_way_twice() {
        let a = args(&["nodes.world.params.prey_speed_mps=0.5"], 40.0);
        let first = chase(&a, false).unwrap();
        assert!(first.captures >= 1, "{first:?}");
        assert!(first.distance_m > 5.0, "{first:?}");
        let again = chase(&a, false).unwrap();
        assert_eq!(first.time_to_capture_s, again.time_to_capture_s);
    }

    #[test]
    fn the_closed_loop_drives_the_predator_by_the_controllers_commands() {
        let a = args(&[], 3.0);
        let setup = Setup::of(&a).unwrap();
        let mut sim = ClosedLoop::new(&setup).unwrap();
        let (mut events, mut decisions, mut truths) = (Vec::new(), 0u64, 0u64);
        let (mut last, mut event_count) = (None, 0usize);
        while sim.world().time_us() < 3_000_000 {
            events.clear();
            let step = sim.step(&mut events).unwrap();
            event_count += events.len();
            truths += u64::from(step.truth.is_some());
            if let Some(d) = step.decision {
                decisions += 1;
                last = Some(d.cmd);
            }
        }
        // 50 renders per second; a decision at least every controller tick.
        assert!(truths >= 140, "{truths}");
        let tick_s = setup.controller.tick_ms / 1000.0;
        assert!(decisions as f64 >= 2.9 / tick_s, "{decisions}");
        assert!(event_count > 0);
        assert!(last.is_some());
        assert!(
            sim.world().stats().distance_m > 0.5,
            "{:?}",
            sim.world().stats()
        );
    }

    #[test]
    fn the_default_config_chases_on_the_cnns_perception_and_scores_it_against_the_truth() {
        let mut a = args(&["nodes.world.params.prey_speed_mps=0.5"], 4.0);
        a.config = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../config/sim.toml"));
        // A start with the prey in view; 250 renders per second keep the test short.
        a.seed = Some(6);
        a.render_hz = Some(250.0);
        let setup = Setup::of(&a).unwrap();
        assert_eq!(setup.perception(), Perception::Cnn);
        let o = chase(&a, false).unwrap();
        let s = &o.scores;
        assert_eq!(o.perception, Perception::Cnn);
        // DVS histograms of 5000 events and 15 APS frames per second, each scored.
        assert!(s.outputs_dvs >= 4 && s.outputs_aps >= 40, "{s:?}");
        assert_eq!(s.outputs, s.outputs_dvs + s.outputs_aps);
        // The shipped weights are far better than chance (10%) on their own camera's views.
        assert!(s.accuracy().unwrap() > 0.4, "{s:?}");
        assert!(
            s.bearings > 0 && s.bearing_mae_deg().unwrap() < 20.0,
            "{s:?}"
        );
        assert!(o.distance_m > 0.5, "{o:?}");
        // The oracle on the same config perceives perfectly.
        a.perception = Some(Perception::Oracle);
        let oracle = chase(&a, false).unwrap();
        assert_eq!(oracle.scores.outputs, 0);
        assert!(oracle.scores.bearings > 0, "{:?}", oracle.scores);
    }

    #[test]
    fn the_cnns_perception_needs_an_inferencer() {
        let mut a = args(&[], 1.0);
        a.perception = Some(Perception::Cnn);
        let e = chase(&a, false).unwrap_err();
        assert!(format!("{e:#}").contains("no `inferencer` node"), "{e:#}");
    }

    #[test]
    fn a_config_without_a_world_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("predator-simchase-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = dir.join("plain.toml");
        std::fs::write(
            &config,
            "name = \"plain\"\n[nodes.sensor]\nstage = \"sensor\"\n[nodes.sensor.params]\nsource = \"synthetic\"\n",
        )
        .unwrap();
        let mut a = args(&[], 1.0);
        a.seed = None;
        a.config = config;
        let e = chase(&a, false).unwrap_err();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(format!("{e:#}").contains("no `world` node"), "{e:#}");
    }
}
