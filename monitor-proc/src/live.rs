//! The live view of a multi-process run: a ratatui dashboard redrawn four times a second when
//! stdout is a terminal, one plain status line a second on stderr when it is not.
//!
//! The dashboard uses the alternate screen but not raw mode, so Ctrl-C still reaches the
//! monitor as SIGINT and stops the run the usual way; the terminal is restored when the view
//! is dropped. Drawing happens in the monitor only, which is never in the flight loop.

use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;
use ratatui::layout::{Constraint, Direction, Layout};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Borders, Cell, Gauge, Paragraph, Row, Table};
use shared_types::{FaultKinds, MotorSet};
use std::io::{IsTerminal, Stdout};

/// What the view shows, taken from the collector and the scorer's newest record.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    /// Scenario name.
    pub scenario: String,
    /// Simulated time of the newest sensor sample, s.
    pub t_s: f64,
    /// Scenario duration, s.
    pub duration_s: f64,
    /// Flight mode name.
    pub mode: String,
    /// True position, m NED.
    pub pos: [f32; 3],
    /// Reference, m NED.
    pub pos_ref: [f32; 3],
    /// Estimated W, γ̂ and true W per motor.
    pub w_est: [f32; 4],
    /// γ̂ per motor.
    pub gamma: [f32; 4],
    /// Injected W per motor.
    pub w_true: [f32; 4],
    /// Motors declared faulty.
    pub mask: MotorSet,
    /// Their fault kinds.
    pub kinds: FaultKinds,
    /// Rate residuals and their thresholds, rad/s.
    pub residual_rate: [f32; 3],
    /// Thresholds, rad/s.
    pub threshold_rate: [f32; 3],
    /// Detection loop p50, p99, max so far, ns.
    pub detection: [u64; 3],
    /// Control loop p50, p99, max so far, ns.
    pub control: [u64; 3],
    /// Lost samples.
    pub lost: u64,
    /// Deadline misses.
    pub misses: u64,
    /// Rejected samples.
    pub rejected: u64,
    /// Recent events (newest last).
    pub events: Vec<String>,
}

/// Status output of a run.
pub enum Live {
    /// Nothing.
    Off,
    /// One line a second on stderr.
    Line { last_ns: u64 },
    /// The dashboard.
    Dashboard {
        term: Box<Terminal<CrosstermBackend<Stdout>>>,
        last_ns: u64,
    },
}

impl Live {
    /// The dashboard when `enabled` and stdout is a terminal, else a status line when `enabled`.
    pub fn new(enabled: bool) -> Self {
        if !enabled {
            return Self::Off;
        }
        if std::io::stdout().is_terminal() {
            let mut out = std::io::stdout();
            let entered = ratatui::crossterm::execute!(
                out,
                ratatui::crossterm::terminal::EnterAlternateScreen,
                ratatui::crossterm::cursor::Hide
            );
            if entered.is_ok()
                && let Ok(term) = Terminal::new(CrosstermBackend::new(std::io::stdout()))
            {
                return Self::Dashboard {
                    term: Box::new(term),
                    last_ns: 0,
                };
            }
        }
        Self::Line { last_ns: 0 }
    }

    /// Whether a refresh is due at `now_ns`.
    pub fn due(&self, now_ns: u64) -> bool {
        match self {
            Self::Off => false,
            Self::Line { last_ns } => now_ns.saturating_sub(*last_ns) >= 1_000_000_000,
            Self::Dashboard { last_ns, .. } => now_ns.saturating_sub(*last_ns) >= 250_000_000,
        }
    }

    /// Show `s`.
    pub fn show(&mut self, now_ns: u64, s: &Snapshot) {
        match self {
            Self::Off => {}
            Self::Line { last_ns } => {
                *last_ns = now_ns;
                eprintln!("{}", line(s));
            }
            Self::Dashboard { term, last_ns } => {
                *last_ns = now_ns;
                // A failed draw (terminal gone) is not a reason to stop a flight.
                let _ = term.draw(|f| draw(f, s));
            }
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        if let Self::Dashboard { .. } = self {
            let _ = ratatui::crossterm::execute!(
                std::io::stdout(),
                ratatui::crossterm::cursor::Show,
                ratatui::crossterm::terminal::LeaveAlternateScreen
            );
        }
    }
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// The plain status line.
pub fn line(s: &Snapshot) -> String {
    format!(
        "t {:>6.1} s  mode {:<8} pos [{:+.2} {:+.2} {:+.2}]  W [{:.2} {:.2} {:.2} {:.2}]  declared {}  detection loop p50 {:.1} µs p99 {:.1} µs max {:.1} µs  lost {}  misses {}",
        s.t_s,
        s.mode,
        s.pos[0],
        s.pos[1],
        s.pos[2],
        s.w_est[0],
        s.w_est[1],
        s.w_est[2],
        s.w_est[3],
        s.mask,
        us(s.detection[0]),
        us(s.detection[1]),
        us(s.detection[2]),
        s.lost,
        s.misses
    )
}

fn draw(f: &mut ratatui::Frame, s: &Snapshot) {
    let rows = Layout::default()
        .direction(Direction::Vertical)
        .constraints([
            Constraint::Length(3),
            Constraint::Length(8),
            Constraint::Length(7),
            Constraint::Min(3),
        ])
        .split(f.area());
    let ratio = if s.duration_s > 0.0 {
        (s.t_s / s.duration_s).clamp(0.0, 1.0)
    } else {
        0.0
    };
    f.render_widget(
        Gauge::default()
            .block(
                Block::default()
                    .borders(Borders::ALL)
                    .title(format!(" quadfdi · {} · mode {} ", s.scenario, s.mode)),
            )
            .gauge_style(Style::default().fg(Color::Cyan))
            .ratio(ratio)
            .label(format!("t {:.1} / {:.1} s", s.t_s, s.duration_s)),
        rows[0],
    );
    let mid = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(40), Constraint::Percentage(60)])
        .split(rows[1]);
    let axes = ["N", "E", "D"];
    let pos_rows = (0..3).map(|i| {
        Row::new(vec![
            Cell::from(axes[i]),
            Cell::from(format!("{:+8.3}", s.pos[i])),
            Cell::from(format!("{:+8.3}", s.pos_ref[i])),
            Cell::from(format!("{:+7.3}", s.pos[i] - s.pos_ref[i])),
        ])
    });
    f.render_widget(
        Table::new(
            pos_rows,
            [
                Constraint::Length(3),
                Constraint::Length(9),
                Constraint::Length(9),
                Constraint::Length(8),
            ],
        )
        .header(Row::new(vec!["", "pos [m]", "ref [m]", "error"]).style(bold()))
        .block(Block::default().borders(Borders::ALL).title(" position ")),
        mid[0],
    );
    let motor_rows = (0..4).map(|m| {
        let flagged = s.mask.contains(m);
        let style = if flagged {
            Style::default().fg(Color::Red).add_modifier(Modifier::BOLD)
        } else {
            Style::default()
        };
        Row::new(vec![
            Cell::from(format!("{}", m + 1)),
            Cell::from(format!("{:.3}", s.w_est[m])),
            Cell::from(format!("{:.3}", s.gamma[m])),
            Cell::from(format!("{:.3}", s.w_true[m])),
            Cell::from(if flagged { s.kinds.get(m).name() } else { "ok" }),
        ])
        .style(style)
    });
    f.render_widget(
        Table::new(
            motor_rows,
            [
                Constraint::Length(6),
                Constraint::Length(8),
                Constraint::Length(8),
                Constraint::Length(8),
                Constraint::Length(13),
            ],
        )
        .header(Row::new(vec!["motor", "W est", "γ̂", "W true", "fault"]).style(bold()))
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" motor health "),
        ),
        mid[1],
    );
    let low = Layout::default()
        .direction(Direction::Horizontal)
        .constraints([Constraint::Percentage(50), Constraint::Percentage(50)])
        .split(rows[2]);
    let names = ["p", "q", "r"];
    let res_rows = (0..3).map(|i| {
        let r = s.residual_rate[i].abs();
        let t = s.threshold_rate[i].max(1e-9);
        let frac = (r / t).min(2.0);
        let bar: String = "█".repeat((frac * 8.0) as usize);
        let style = if r > t {
            Style::default().fg(Color::Red)
        } else {
            Style::default()
        };
        Row::new(vec![
            Cell::from(names[i]),
            Cell::from(format!("{:+.4}", s.residual_rate[i])),
            Cell::from(format!("{:.4}", s.threshold_rate[i])),
            Cell::from(bar),
        ])
        .style(style)
    });
    f.render_widget(
        Table::new(
            res_rows,
            [
                Constraint::Length(2),
                Constraint::Length(9),
                Constraint::Length(10),
                Constraint::Min(8),
            ],
        )
        .header(Row::new(vec!["", "residual", "threshold", "|r| / threshold"]).style(bold()))
        .block(
            Block::default()
                .borders(Borders::ALL)
                .title(" rate residuals [rad/s] "),
        ),
        low[0],
    );
    let lat = vec![
        Line::from(format!(
            "detection  p50 {:>6.1}  p99 {:>6.1}  max {:>7.1} µs",
            us(s.detection[0]),
            us(s.detection[1]),
            us(s.detection[2])
        )),
        Line::from(format!(
            "control    p50 {:>6.1}  p99 {:>6.1}  max {:>7.1} µs",
            us(s.control[0]),
            us(s.control[1]),
            us(s.control[2])
        )),
        Line::from(vec![
            Span::raw("lost "),
            count(s.lost),
            Span::raw("   deadline misses "),
            count(s.misses),
            Span::raw("   rejected "),
            count(s.rejected),
        ]),
    ];
    f.render_widget(
        Paragraph::new(lat).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" loop latency so far "),
        ),
        low[1],
    );
    let ev: Vec<Line> = s
        .events
        .iter()
        .rev()
        .take(rows[3].height.saturating_sub(2) as usize)
        .rev()
        .map(|e| Line::from(e.as_str()))
        .collect();
    f.render_widget(
        Paragraph::new(ev).block(
            Block::default()
                .borders(Borders::ALL)
                .title(" events (Ctrl-C stops the run, the report is still written) "),
        ),
        rows[3],
    );
}

fn bold() -> Style {
    Style::default().add_modifier(Modifier::BOLD)
}

fn count(n: u64) -> Span<'static> {
    let s = Span::raw(n.to_string());
    if n == 0 {
        s.style(Style::default().fg(Color::Green))
    } else {
        s.style(Style::default().fg(Color::Yellow))
    }
}
