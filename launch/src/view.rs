//! What `predator view` draws: a pure function of a [`ViewState`] (the newest sample of each
//! topic it shows and the launcher's status), so it renders the same into a terminal and into
//! ratatui's `TestBackend` in a test. No IPC here; `command::view` fills the state.
//!
//! ```
//! use predator::view::{render, ViewState};
//! use ratatui::{backend::TestBackend, Terminal};
//! let mut terminal = Terminal::new(TestBackend::new(100, 30)).unwrap();
//! let state = ViewState::new("sim");
//! terminal.draw(|frame| render(frame, &state)).unwrap();
//! let screen = predator::view::screen_text(terminal.backend().buffer());
//! assert!(screen.contains("waiting for cnn/input"));
//! ```

use ratatui::buffer::Buffer;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::canvas::{Canvas, Points};
use ratatui::widgets::{Block, Paragraph, Wrap};
use ratatui::Frame;

use predator_messages::{
    CnnInput, CnnOutput, ControllerState, NodeStatus, PreyPosition, CNN_OUTPUTS, CNN_OUTPUT_NAMES,
    FSM_NAMES, INPUT_ORIGIN_APS, NODE_RUNNING, POSITION_HAS_DISTANCE, STOP_NAMES,
};

use crate::report::{format_us, NodeLine};

/// A sample older than this (host time since it was published) is marked stale.
pub const STALE_AFTER_NS: u64 = 1_000_000_000;

/// Everything the view shows, as it stands.
#[derive(Debug, Clone, Default)]
pub struct ViewState {
    /// The instance.
    pub instance: String,
    /// Host time of this state (`CLOCK_MONOTONIC`, ns): ages are taken against it.
    pub now_host_ns: u64,
    /// The newest CNN input.
    pub input: Option<Box<CnnInput>>,
    /// The newest CNN output.
    pub output: Option<CnnOutput>,
    /// The newest prey position.
    pub position: Option<PreyPosition>,
    /// The newest controller state.
    pub controller: Option<ControllerState>,
    /// The newest laser scan heard on the robot link.
    pub scan: Option<ScanPicture>,
    /// Why there is no scan to show (no controller, the link cannot be joined), if one is
    /// known.
    pub scan_note: Option<String>,
    /// Every node as the launcher reported it last.
    pub nodes: Vec<NodeStatus>,
    /// Why the launcher's status is missing or old (it did not answer, it stopped).
    pub status_note: Option<String>,
}

/// A laser scan as the view draws it: rays counter-clockwise from `angle_min_rad`, 0 rad
/// straight ahead.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScanPicture {
    /// Angle of the first ray in rad.
    pub angle_min_rad: f32,
    /// Angle between rays in rad.
    pub angle_increment_rad: f32,
    /// Shortest valid range in m.
    pub range_min_m: f32,
    /// Longest valid range in m.
    pub range_max_m: f32,
    /// Ranges in m (outside the valid range: no return).
    pub ranges_m: Vec<f32>,
    /// Host time it arrived (`CLOCK_MONOTONIC`, ns).
    pub received_host_ns: u64,
}

/// Half the width of the laser picture's square, in m: the room around the robot that
/// matters for its avoidance.
pub const SCAN_VIEW_M: f64 = 4.0;

impl ScanPicture {
    /// The valid returns as points in the view's frame (m): the robot at the origin, ahead up,
    /// its left on the left.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.ranges_m
            .iter()
            .enumerate()
            .filter(|(_, r)| r.is_finite() && **r >= self.range_min_m && **r <= self.range_max_m)
            .map(|(i, r)| {
                let a =
                    f64::from(self.angle_min_rad) + i as f64 * f64::from(self.angle_increment_rad);
                let r = f64::from(*r);
                (-r * a.sin(), r * a.cos())
            })
            .collect()
    }

    /// The nearest valid return in m.
    pub fn nearest_m(&self) -> Option<f32> {
        self.ranges_m
            .iter()
            .copied()
            .filter(|r| r.is_finite() && *r >= self.range_min_m && *r <= self.range_max_m)
            .min_by(f32::total_cmp)
    }
}

impl ViewState {
    /// A state with nothing received yet.
    pub fn new(instance: &str) -> Self {
        Self {
            instance: instance.to_string(),
            ..Self::default()
        }
    }

    /// "" for a fresh sample published at `published_ns`, else how old it is.
    fn age_note(&self, published_ns: u64) -> String {
        let age = self.now_host_ns.saturating_sub(published_ns);
        if age > STALE_AFTER_NS {
            format!(" · stale {:.1} s", age as f64 / 1e9)
        } else {
            String::new()
        }
    }
}

/// Whether `key` ends the view: `q`, Esc or Ctrl-C (raw mode turns Ctrl-C into a key).
pub fn quits(key: &KeyEvent) -> bool {
    key.kind != KeyEventKind::Release
        && match key.code {
            KeyCode::Char('q') | KeyCode::Esc => true,
            KeyCode::Char('c') => key.modifiers.contains(KeyModifiers::CONTROL),
            _ => false,
        }
}

/// Draws `state` over the whole frame.
pub fn render(frame: &mut Frame<'_>, state: &ViewState) {
    let node_rows = u16::try_from(state.nodes.len().max(1)).unwrap_or(u16::MAX);
    let [title, top, bottom] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(20),
        Constraint::Length(node_rows.saturating_add(3).max(LASER_ROWS)),
    ])
    .areas(frame.area());
    frame.render_widget(
        Paragraph::new(Line::from(vec![
            Span::styled("predator view", Style::new().add_modifier(Modifier::BOLD)),
            Span::raw(format!(
                " · instance `{}` · q or Ctrl-C quits",
                state.instance
            )),
        ])),
        title,
    );
    let [image, outputs, right] = Layout::horizontal([
        Constraint::Length(38),
        Constraint::Min(30),
        Constraint::Length(34),
    ])
    .areas(top);
    render_input(frame, image, state);
    render_outputs(frame, outputs, state);
    let [position, controller] =
        Layout::vertical([Constraint::Length(9), Constraint::Min(9)]).areas(right);
    render_position(frame, position, state);
    render_controller(frame, controller, state);
    let [nodes, laser] =
        Layout::horizontal([Constraint::Min(60), Constraint::Length(LASER_COLUMNS)]).areas(bottom);
    render_nodes(frame, nodes, state);
    render_laser(frame, laser, state);
}

/// Size of the laser panel, borders included.
const LASER_COLUMNS: u16 = 30;
const LASER_ROWS: u16 = 12;

/// The newest scan around the robot, ahead up, [`SCAN_VIEW_M`] to each side, in braille dots
/// (2 x 4 per cell, which every UTF-8 terminal shows), the robot a `▲` at the centre.
fn render_laser(frame: &mut Frame<'_>, area: Rect, state: &ViewState) {
    let Some(scan) = &state.scan else {
        let note = state
            .scan_note
            .clone()
            .unwrap_or_else(|| "waiting for a scan".to_string());
        frame.render_widget(
            Paragraph::new(note)
                .wrap(Wrap { trim: true })
                .block(Block::bordered().title(" Laser ")),
            area,
        );
        return;
    };
    let nearest = scan
        .nearest_m()
        .map_or("-".to_string(), |r| format!("{r:.2} m"));
    let title = format!(
        " Laser ±{SCAN_VIEW_M:.0} m · {nearest}{} ",
        state.age_note(scan.received_host_ns)
    );
    // A cell is about twice as tall as it is wide: the x span follows the panel's shape so
    // that a circle stays round.
    let inner = Block::bordered().inner(area);
    let aspect = if inner.height == 0 {
        1.0
    } else {
        f64::from(inner.width) / (2.0 * f64::from(inner.height))
    };
    let points = scan.points();
    let canvas = Canvas::default()
        .block(Block::bordered().title(title))
        .marker(Marker::Braille)
        .x_bounds([-SCAN_VIEW_M * aspect, SCAN_VIEW_M * aspect])
        .y_bounds([-SCAN_VIEW_M, SCAN_VIEW_M])
        .paint(move |ctx| {
            ctx.draw(&Points {
                coords: &points,
                color: Color::Yellow,
            });
            ctx.print(0.0, 0.0, Span::styled("▲", Style::new().fg(Color::Cyan)));
        });
    frame.render_widget(canvas, area);
}

/// Grey level of `v` (0..=1) in the 256-colour palette's grey ramp (232 black .. 255 white),
/// which every terminal over SSH and tmux shows.
fn grey(v: f32) -> Color {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    Color::Indexed(232 + (v * 23.0).round() as u8)
}

/// The image as rows of half blocks: each character is two pixel rows, the upper one in the
/// foreground and the lower in the background.
fn image_lines(side: usize, values: &[f32]) -> Vec<Line<'static>> {
    let at = |row: usize, col: usize| values.get(row * side + col).copied().unwrap_or(0.0);
    (0..side.div_ceil(2))
        .map(|r| {
            let spans: Vec<Span<'static>> = (0..side)
                .map(|c| {
                    let (upper, lower) = (at(2 * r, c), at(2 * r + 1, c));
                    Span::styled("▀", Style::new().fg(grey(upper)).bg(grey(lower)))
                })
                .collect();
            Line::from(spans)
        })
        .collect()
}

fn render_input(frame: &mut Frame<'_>, area: Rect, state: &ViewState) {
    let Some(input) = &state.input else {
        let block = Block::bordered().title(" CNN input ");
        frame.render_widget(Paragraph::new("waiting for cnn/input").block(block), area);
        return;
    };
    let origin = if input.origin == INPUT_ORIGIN_APS {
        "APS"
    } else {
        "DVS"
    };
    let title = format!(
        " CNN input {origin} {s}x{s}{} ",
        state.age_note(input.stamp.published_host_ns),
        s = input.side
    );
    let block = Block::bordered().title(title);
    let lines = match input.image() {
        Some(values) => image_lines(usize::from(input.side), values),
        None => vec![Line::from(format!("malformed: side {}", input.side))],
    };
    frame.render_widget(Paragraph::new(lines).block(block), area);
}

/// A bar of `width` cells filled to `fraction` (0..=1), in eighths of a cell.
fn bar(fraction: f32, width: usize) -> String {
    const EIGHTHS: [char; 8] = [' ', '▏', '▎', '▍', '▌', '▋', '▊', '▉'];
    let f = if fraction.is_finite() {
        fraction.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let eighths = (f * (width * 8) as f32).round() as usize;
    let (full, part) = (eighths / 8, eighths % 8);
    let mut s = "█".repeat(full);
    if full < width {
        s.push(EIGHTHS[part]);
        s.push_str(&" ".repeat(width - full - 1));
    }
    s
}

fn render_outputs(frame: &mut Frame<'_>, area: Rect, state: &ViewState) {
    let Some(output) = &state.output else {
        let block = Block::bordered().title(" CNN outputs ");
        frame.render_widget(Paragraph::new("waiting for cnn/output").block(block), area);
        return;
    };
    let title = format!(
        " CNN outputs · {} µs{} ",
        output.inference_us,
        state.age_note(output.stamp.published_host_ns)
    );
    let p = &output.probabilities;
    let best = (0..CNN_OUTPUTS)
        .max_by(|&a, &b| p[a].total_cmp(&p[b]))
        .unwrap_or(0);
    // Name (4), a space, the bar, a space, the value (4), and the border.
    let width = usize::from(area.width)
        .saturating_sub(2 + 4 + 1 + 1 + 4)
        .max(1);
    let lines: Vec<Line<'static>> = (0..CNN_OUTPUTS)
        .map(|i| {
            let style = if i == best {
                Style::new().fg(Color::Yellow).add_modifier(Modifier::BOLD)
            } else {
                Style::new()
            };
            Line::from(vec![
                Span::styled(format!("{:<4} ", CNN_OUTPUT_NAMES[i]), style),
                Span::styled(bar(p[i], width), style),
                Span::styled(format!(" {:.2}", p[i]), style),
            ])
        })
        .collect();
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title)),
        area,
    );
}

/// The name of a `SIDE_*` value.
fn side_name(side: u8) -> &'static str {
    ["left", "centre", "right", "none"]
        .get(usize::from(side))
        .copied()
        .unwrap_or("?")
}

/// The name of a `SIZE_*` value.
fn size_name(size: u8) -> &'static str {
    match size {
        0 => "S",
        1 => "M",
        2 => "XL",
        255 => "none",
        _ => "?",
    }
}

fn render_position(frame: &mut Frame<'_>, area: Rect, state: &ViewState) {
    let Some(p) = &state.position else {
        let block = Block::bordered().title(" Prey ");
        frame.render_widget(
            Paragraph::new("waiting for prey/position").block(block),
            area,
        );
        return;
    };
    let title = format!(" Prey{} ", state.age_note(p.stamp.published_host_ns));
    let distance = if p.flags & POSITION_HAS_DISTANCE != 0 {
        format!("{:.2} m (raw {:.2})", p.distance_m, p.distance_raw_m)
    } else {
        "-".to_string()
    };
    let lines = vec![
        Line::from(format!(
            "angle    {:.1}° (raw {:.1})",
            p.angle_deg, p.angle_raw_deg
        )),
        Line::from(format!("bearing  {:+.1}°", p.bearing_deg)),
        Line::from(format!("distance {distance}")),
        Line::from(format!(
            "side     {} (raw {})",
            side_name(p.side),
            side_name(p.side_raw)
        )),
        Line::from(format!(
            "size     {} (raw {})",
            size_name(p.size),
            size_name(p.size_raw)
        )),
    ];
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title)),
        area,
    );
}

/// A value in ms, or `-` when there is none (infinity).
fn ms(v: f32) -> String {
    if v.is_finite() {
        format!("{v:.0} ms")
    } else {
        "-".to_string()
    }
}

fn render_controller(frame: &mut Frame<'_>, area: Rect, state: &ViewState) {
    let Some(c) = &state.controller else {
        let block = Block::bordered().title(" Controller ");
        frame.render_widget(
            Paragraph::new("waiting for controller/state").block(block),
            area,
        );
        return;
    };
    let title = format!(" Controller{} ", state.age_note(c.stamp.published_host_ns));
    let fsm = FSM_NAMES
        .get(usize::from(c.fsm_state))
        .copied()
        .unwrap_or("?");
    let stop = STOP_NAMES
        .get(usize::from(c.stop_reason))
        .copied()
        .unwrap_or("?");
    let fsm_style = Style::new().add_modifier(Modifier::BOLD).fg(match fsm {
        "safe_stop" => Color::Red,
        "avoid" => Color::Magenta,
        "goal_achieved" => Color::Green,
        _ => Color::Cyan,
    });
    let obstacle = if c.nearest_obstacle_m.is_finite() {
        format!("{:.2} m", c.nearest_obstacle_m)
    } else {
        "-".to_string()
    };
    let lines = vec![
        Line::from(vec![Span::raw("state    "), Span::styled(fsm, fsm_style)]),
        Line::from(format!("stop     {stop}")),
        Line::from(format!(
            "command  {:+.2} m/s {:+.2} rad/s",
            c.linear_mps, c.angular_radps
        )),
        Line::from(format!("obstacle {obstacle}")),
        Line::from(format!("prey age {}", ms(c.prey_age_ms))),
        Line::from(format!("scan age {}", ms(c.scan_age_ms))),
    ];
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title)),
        area,
    );
}

fn render_nodes(frame: &mut Frame<'_>, area: Rect, state: &ViewState) {
    let title = match &state.status_note {
        Some(note) => format!(" Nodes · {note} "),
        None => " Nodes ".to_string(),
    };
    let header = format!(
        "{:<14} {:<11} {:<12} {:>7} {:>7} {:>6} {:>5} {:>9} {:>9}",
        "NODE", "STAGE", "STATE", "IN/s", "OUT/s", "DROPS", "STALE", "P50 LAT", "P99 LAT"
    );
    let mut lines = vec![Line::styled(
        header,
        Style::new().add_modifier(Modifier::BOLD),
    )];
    for s in &state.nodes {
        let l = NodeLine::of(s);
        let counted = |v: String| if l.has_stats { v } else { "-".to_string() };
        let latency = |v: f32| {
            if l.has_stats && l.latency_samples > 0 {
                format_us(v)
            } else {
                "-".to_string()
            }
        };
        let text = format!(
            "{:<14} {:<11} {:<12} {:>7} {:>7} {:>6} {:>5} {:>9} {:>9}",
            l.node,
            l.stage,
            l.state,
            counted(format!("{:.0}", l.in_rate_hz)),
            counted(format!("{:.0}", l.out_rate_hz)),
            counted(l.dropped.to_string()),
            counted(l.stale.to_string()),
            latency(l.p50_latency_us),
            latency(l.p99_latency_us),
        );
        let style = if s.state == NODE_RUNNING {
            Style::new()
        } else {
            Style::new().fg(Color::Red)
        };
        lines.push(Line::styled(text, style));
    }
    if state.nodes.is_empty() {
        lines.push(Line::from("waiting for the launcher's status"));
    }
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(title)),
        area,
    );
}

/// The characters of `buffer`, one line per row (for tests and `--help`-free checks).
pub fn screen_text(buffer: &Buffer) -> String {
    let area = buffer.area;
    let mut out = String::new();
    for y in area.top()..area.bottom() {
        for x in area.left()..area.right() {
            out.push_str(buffer[(x, y)].symbol());
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use predator_messages::{
        fixed_text, NodeStats, FSM_APPROACH, FSM_SAFE_STOP, NODE_UNRESPONSIVE, SIDE_LEFT,
        SIZE_MEDIUM, STOP_PERCEPTION_DEAD,
    };
    use ratatui::backend::TestBackend;
    use ratatui::crossterm::event::KeyEventState;
    use ratatui::Terminal;

    use super::*;

    fn draw(state: &ViewState, width: u16, height: u16) -> (String, Buffer) {
        let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
        terminal.draw(|f| render(f, state)).unwrap();
        let buffer = terminal.backend().buffer().clone();
        (screen_text(&buffer), buffer)
    }

    fn full_state() -> ViewState {
        let mut input = Box::<CnnInput>::default();
        input.side = 36;
        for (i, v) in input.values[..36 * 36].iter_mut().enumerate() {
            *v = if i < 36 { 1.0 } else { 0.0 }; // the top row white
        }
        let mut output = CnnOutput {
            inference_us: 42,
            ..CnnOutput::default()
        };
        output.probabilities = [0.01; CNN_OUTPUTS];
        output.probabilities[1] = 0.91; // L:M
        let position = PreyPosition {
            angle_deg: 120.0,
            angle_raw_deg: 118.0,
            bearing_deg: -13.5,
            distance_m: 1.7,
            distance_raw_m: 1.6,
            flags: POSITION_HAS_DISTANCE,
            side: SIDE_LEFT,
            side_raw: SIDE_LEFT,
            size: SIZE_MEDIUM,
            size_raw: SIZE_MEDIUM,
            ..PreyPosition::default()
        };
        let controller = ControllerState {
            fsm_state: FSM_APPROACH,
            linear_mps: 0.8,
            angular_radps: 0.25,
            nearest_obstacle_m: 2.5,
            prey_age_ms: 12.0,
            scan_age_ms: f32::INFINITY,
            ..ControllerState::default()
        };
        let node = |name: &str, stage: &str, state: u8| NodeStatus {
            node: fixed_text(name),
            stage: fixed_text(stage),
            state,
            has_stats: 1,
            stats: NodeStats {
                in_rate_hz: 100.0,
                out_rate_hz: 99.0,
                dropped: 3,
                latency_samples: 99,
                p50_latency_us: 1500.0,
                p99_latency_us: 25_000.0,
                ..NodeStats::default()
            },
            ..NodeStatus::default()
        };
        ViewState {
            instance: "trial".into(),
            now_host_ns: 5_000_000_000,
            input: Some(input),
            output: Some(output),
            position: Some(position),
            controller: Some(controller),
            // A wall 2 m ahead, across the front half.
            scan: Some(ScanPicture {
                angle_min_rad: -1.2,
                angle_increment_rad: 0.02,
                range_min_m: 0.05,
                range_max_m: 30.0,
                ranges_m: (0..120)
                    .map(|i| 2.0 / (-1.2f32 + i as f32 * 0.02).cos())
                    .collect(),
                received_host_ns: 4_900_000_000,
            }),
            scan_note: None,
            nodes: vec![
                node("sensor", "sensor", NODE_RUNNING),
                node("extractor", "extractor", NODE_RUNNING),
                node("controller", "controller", NODE_UNRESPONSIVE),
            ],
            status_note: None,
        }
        .with_published(4_900_000_000)
    }

    impl ViewState {
        fn with_published(mut self, ns: u64) -> Self {
            if let Some(i) = self.input.as_mut() {
                i.stamp.published_host_ns = ns;
            }
            for stamp in [
                self.output.as_mut().map(|o| &mut o.stamp),
                self.position.as_mut().map(|p| &mut p.stamp),
                self.controller.as_mut().map(|c| &mut c.stamp),
            ]
            .into_iter()
            .flatten()
            {
                stamp.published_host_ns = ns;
            }
            self
        }
    }

    /// The rows of the laser panel: the last `LASER_COLUMNS` columns of the rows from its
    /// title down.
    fn laser_rows(screen: &str) -> Vec<String> {
        let lines: Vec<&str> = screen.lines().collect();
        let top = lines.iter().position(|l| l.contains(" Laser")).unwrap();
        lines[top..top + usize::from(LASER_ROWS)]
            .iter()
            .map(|l| {
                let chars: Vec<char> = l.chars().collect();
                chars[chars.len() - usize::from(LASER_COLUMNS)..]
                    .iter()
                    .collect()
            })
            .collect()
    }

    #[test]
    fn the_laser_scan_is_drawn_around_the_robot_ahead_up() {
        let (screen, _) = draw(&full_state(), 120, 34);
        let rows = laser_rows(&screen);
        assert!(
            rows[0].contains("Laser ±4 m · 2.00 m"),
            "{}",
            rows.join("\n")
        );
        let braille = |r: &String| {
            r.chars()
                .filter(|c| ('\u{2801}'..='\u{28ff}').contains(c))
                .count()
        };
        let robot = rows
            .iter()
            .position(|r| r.contains('▲'))
            .expect("the robot");
        let above: usize = rows[1..robot].iter().map(braille).sum();
        let below: usize = rows[robot + 1..].iter().map(braille).sum();
        // The wall is 2 m ahead (half way to the top), and there is nothing behind.
        assert!(above > 10, "{}", rows.join("\n"));
        assert_eq!(below, 0, "{}", rows.join("\n"));
        let wall = rows.iter().position(|r| braille(r) > 5).unwrap();
        assert!(wall > 1 && wall < robot - 1, "{}", rows.join("\n"));
    }

    #[test]
    fn without_a_scan_the_laser_panel_says_why() {
        let mut state = full_state();
        state.scan = None;
        state.scan_note = Some("no controller in this instance".into());
        let (screen, _) = draw(&state, 120, 34);
        assert!(screen.contains("no controller in this"), "{screen}");
        state.scan_note = None;
        let (screen, _) = draw(&state, 120, 34);
        assert!(screen.contains("waiting for a scan"), "{screen}");
    }

    #[test]
    fn scan_points_skip_rays_without_a_return_and_put_the_left_on_the_left() {
        let scan = ScanPicture {
            angle_min_rad: -std::f32::consts::FRAC_PI_2,
            angle_increment_rad: std::f32::consts::FRAC_PI_2,
            range_min_m: 0.1,
            range_max_m: 10.0,
            ranges_m: vec![1.0, f32::INFINITY, 2.0, 0.01],
            received_host_ns: 0,
        };
        let p = scan.points();
        assert_eq!(p.len(), 2);
        // -90 degrees is the robot's right: +x on the screen; +90 its left.
        assert!((p[0].0 - 1.0).abs() < 1e-6 && p[0].1.abs() < 1e-6, "{p:?}");
        assert!((p[1].0 + 2.0).abs() < 1e-6 && p[1].1.abs() < 1e-6, "{p:?}");
        assert_eq!(scan.nearest_m(), Some(1.0));
    }

    #[test]
    fn an_empty_state_says_what_it_waits_for() {
        let (screen, _) = draw(&ViewState::new("sim"), 120, 34);
        for topic in [
            "cnn/input",
            "cnn/output",
            "prey/position",
            "controller/state",
        ] {
            assert!(screen.contains(&format!("waiting for {topic}")), "{screen}");
        }
        assert!(
            screen.contains("waiting for the launcher's status"),
            "{screen}"
        );
        assert!(screen.contains("instance `sim`"), "{screen}");
    }

    #[test]
    fn the_cnn_input_is_drawn_as_half_blocks_in_grey() {
        let (screen, buffer) = draw(&full_state(), 120, 34);
        let rows: Vec<&str> = screen.lines().filter(|l| l.contains('▀')).collect();
        assert_eq!(rows.len(), 18, "{screen}");
        assert!(
            rows.iter().all(|r| r.matches('▀').count() == 36),
            "{screen}"
        );
        assert!(screen.contains("CNN input DVS 36x36"), "{screen}");
        // The first cell of the image: its upper pixel (the top row) white, the lower black.
        let cell = &buffer[(1, 2)];
        assert_eq!(cell.symbol(), "▀");
        assert_eq!(
            (cell.fg, cell.bg),
            (Color::Indexed(255), Color::Indexed(232))
        );
        let below = &buffer[(1, 3)];
        assert_eq!(
            (below.fg, below.bg),
            (Color::Indexed(232), Color::Indexed(232))
        );
    }

    #[test]
    fn the_ten_outputs_are_named_bars_with_the_winner_longest() {
        let (screen, _) = draw(&full_state(), 120, 34);
        for name in CNN_OUTPUT_NAMES {
            assert!(screen.contains(&format!("{name:<4} ")), "{name}: {screen}");
        }
        let bar_of = |name: &str| {
            screen
                .lines()
                .find(|l| l.contains(&format!("│{name:<4} ")))
                .map_or(0, |l| l.matches('█').count())
        };
        assert!(bar_of("L:M") > 20 * bar_of("L:S").max(1), "{screen}");
        assert!(screen.contains("0.91"), "{screen}");
        assert!(
            screen.contains("42 µs"),
            "the forward pass's time: {screen}"
        );
    }

    #[test]
    fn the_angle_distance_and_the_controllers_decision_are_shown() {
        let (screen, _) = draw(&full_state(), 120, 34);
        for text in [
            "angle    120.0° (raw 118.0)",
            "bearing  -13.5°",
            "distance 1.70 m (raw 1.60)",
            "side     left",
            "size     M",
            "state    approach",
            "stop     none",
            "command  +0.80 m/s +0.25 rad/s",
            "obstacle 2.50 m",
            "prey age 12 ms",
            "scan age -",
        ] {
            assert!(screen.contains(text), "{text}: {screen}");
        }
    }

    #[test]
    fn a_safety_stop_shows_its_reason() {
        let mut state = full_state();
        if let Some(c) = state.controller.as_mut() {
            c.fsm_state = FSM_SAFE_STOP;
            c.stop_reason = STOP_PERCEPTION_DEAD;
        }
        let (screen, _) = draw(&state, 120, 34);
        assert!(screen.contains("state    safe_stop"), "{screen}");
        assert!(screen.contains("stop     perception_dead"), "{screen}");
    }

    #[test]
    fn each_node_shows_its_state_rates_drops_and_latency() {
        let (screen, _) = draw(&full_state(), 120, 34);
        let row = |name: &str| {
            screen
                .lines()
                .find(|l| l.contains(&format!("│{name:<14} ")))
                .unwrap_or_else(|| panic!("{name}: {screen}"))
                .to_string()
        };
        let sensor = row("sensor");
        for field in ["running", "100", "99", "3", "1500 µs", "25.0 ms"] {
            assert!(sensor.contains(field), "{field}: {sensor}");
        }
        assert!(row("controller").contains("unresponsive"), "{screen}");
    }

    #[test]
    fn old_samples_are_marked_stale() {
        let state = full_state().with_published(1_000_000_000);
        let (screen, _) = draw(&state, 120, 34);
        assert!(screen.contains("stale 4.0 s"), "{screen}");
        let (fresh, _) = draw(&full_state(), 120, 34);
        assert!(!fresh.contains("stale"), "{fresh}");
    }

    #[test]
    fn a_malformed_input_is_named_not_drawn() {
        let mut state = full_state();
        if let Some(i) = state.input.as_mut() {
            i.side = 500;
        }
        let (screen, _) = draw(&state, 120, 34);
        assert!(screen.contains("malformed: side 500"), "{screen}");
    }

    #[test]
    fn a_small_terminal_clips_without_panicking() {
        for (w, h) in [(1, 1), (20, 5), (80, 24)] {
            let _ = draw(&full_state(), w, h);
        }
    }

    #[test]
    fn bars_fill_in_eighths_of_a_cell() {
        assert_eq!(bar(0.0, 4), "    ");
        assert_eq!(bar(1.0, 4), "████");
        assert_eq!(bar(0.5, 4), "██  ");
        assert_eq!(bar(1.0 / 32.0, 4), "▏   ");
        assert_eq!(bar(f32::NAN, 2), "  ");
    }

    #[test]
    fn q_escape_and_ctrl_c_quit_and_other_keys_do_not() {
        let key = |code, modifiers| KeyEvent {
            code,
            modifiers,
            kind: KeyEventKind::Press,
            state: KeyEventState::NONE,
        };
        assert!(quits(&key(KeyCode::Char('q'), KeyModifiers::NONE)));
        assert!(quits(&key(KeyCode::Esc, KeyModifiers::NONE)));
        assert!(quits(&key(KeyCode::Char('c'), KeyModifiers::CONTROL)));
        assert!(!quits(&key(KeyCode::Char('c'), KeyModifiers::NONE)));
        assert!(!quits(&key(KeyCode::Char('x'), KeyModifiers::NONE)));
    }
}
