//! Multi-process runs (DESIGN.md §1, §5): launch plant, controller and FDI as their own
//! processes under one `--domain`, read every stream over iceoryx2, score the run, and stop them.
//!
//! The monitor never sits in the flight loop: the three flight processes do not depend on it.
//! It joins the four streams by tick in a preallocated ring and hands each complete tick to the
//! library's [`Scorer`]. Latencies come from the stamps the samples carry:
//! detection loop = Health_k.stamp − Health_k.sensor_stamp; control loop =
//! Sensor_{k+1}.cmd_received − Sensor_k.stamp; end to end = Health_k received here − Sensor_k.stamp.

use anyhow::{Context, Result, bail};
use monitor_proc::report::{Latency, LatencySummary, Report, Samples};
use monitor_proc::score::Scorer;
use shared_types::cli::PipelineMode;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::samples::{NO_TICK, SENSOR_FLAG_END};
use shared_types::services::Stream;
use shared_types::transport::{MONITOR_BUFFER, Transport, Wake};
use shared_types::{
    CommandSample, HealthSample, Scenario, SensorSample, TICK_NS, TICK_S, TruthSample,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};

/// Options of a multi-process run.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// realtime or lockstep.
    pub mode: PipelineMode,
    /// iceoryx2 domain.
    pub domain: String,
    /// Wake-up strategy for every process (`auto`, `event`, `spin`, `hybrid`, `hybrid:L:W`).
    pub wake: String,
    /// `--rt` for every process.
    pub rt: bool,
    /// Output folder.
    pub out: PathBuf,
    /// Write every command and health sample to `commands.bin` / `health.bin`.
    pub record_streams: bool,
    /// Print a status line every second.
    pub status: bool,
    /// Extra arguments for plant-proc (test aids such as `--glitch-ticks`).
    pub plant_args: Vec<String>,
}

const RING: usize = 1024;

#[derive(Clone, Copy)]
struct Slot {
    tick: u64,
    sensor_stamp: u64,
    truth: Option<TruthSample>,
    cmd: Option<CommandSample>,
    health: Option<HealthSample>,
}

const EMPTY: Slot = Slot {
    tick: NO_TICK,
    sensor_stamp: 0,
    truth: None,
    cmd: None,
    health: None,
};

struct Proc {
    name: &'static str,
    child: Child,
    exited: Option<std::process::ExitStatus>,
    ended_at_s: Option<f64>,
    rss_start_kb: u64,
    rss_end_kb: u64,
}

/// Resident set size of `pid`, kB (0 if unreadable).
fn rss_kb(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse().ok())
        })
        .unwrap_or(0)
}

fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating monitor-proc")?;
    let p = exe.with_file_name(name);
    if !p.exists() {
        bail!(
            "{} not found next to {} (build the workspace: cargo build --release)",
            p.display(),
            exe.display()
        );
    }
    Ok(p)
}

fn spawn(name: &'static str, scenario: &Path, o: &LaunchOptions, extra: &[&str]) -> Result<Proc> {
    let mut c = Command::new(sibling(name)?);
    c.arg("--scenario").arg(scenario).args([
        "--domain",
        &o.domain,
        "--mode",
        o.mode.name(),
        "--wake",
        &o.wake,
    ]);
    c.arg("--out").arg(&o.out);
    if o.rt {
        c.arg("--rt");
    }
    c.args(extra);
    let child = c.spawn().with_context(|| format!("starting {name}"))?;
    Ok(Proc {
        name,
        child,
        exited: None,
        ended_at_s: None,
        rss_start_kb: 0,
        rss_end_kb: 0,
    })
}

fn describe(status: &std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("killed by signal {s}"),
        _ => "unknown status".into(),
    }
}

fn summarise(r: &LatencyRecorder) -> LatencySummary {
    let (p50, p99, p999, max, count) = r.summary();
    LatencySummary {
        count,
        p50,
        p99,
        p999,
        max,
    }
}

struct Collector {
    ring: Vec<Slot>,
    next: u64,
    newest_sensor: u64,
    last: [u64; 4],
    lost: u64,
    received: [u64; 4],
    late_health: u64,
    detection: LatencyRecorder,
    control: LatencyRecorder,
    end_to_end: LatencyRecorder,
    plant_misses: u32,
    /// Samples rejected by plant, controller and FDI (their running counts).
    rejected_by: [u64; 3],
    end_seen: bool,
    commands: Vec<CommandSample>,
    healths: Vec<HealthSample>,
    record_streams: bool,
    realtime: bool,
}

impl Collector {
    fn new(s: &Scenario, record: bool, realtime: bool) -> Self {
        let secs = (s.duration_s.ceil() as usize) + 2;
        let cap = if record { s.ticks() as usize + 1 } else { 0 };
        Self {
            ring: vec![EMPTY; RING],
            next: 0,
            newest_sensor: 0,
            last: [NO_TICK; 4],
            lost: 0,
            received: [0; 4],
            late_health: 0,
            detection: LatencyRecorder::new(secs, 1000),
            control: LatencyRecorder::new(secs, 1000),
            end_to_end: LatencyRecorder::new(secs, 1000),
            plant_misses: 0,
            rejected_by: [0; 3],
            end_seen: false,
            commands: Vec::with_capacity(cap),
            healths: Vec::with_capacity(cap),
            record_streams: record,
            realtime,
        }
    }

    fn seq(&mut self, stream: usize, tick: u64) {
        let last = self.last[stream];
        if last != NO_TICK && tick > last + 1 {
            self.lost += tick - last - 1;
        }
        if last == NO_TICK && tick > 0 {
            self.lost += tick;
        }
        self.last[stream] = tick;
        self.received[stream] += 1;
    }

    fn slot(&mut self, tick: u64) -> &mut Slot {
        let s = &mut self.ring[(tick % RING as u64) as usize];
        if s.tick != tick {
            *s = Slot { tick, ..EMPTY };
        }
        s
    }

    fn on_sensor(&mut self, s: &SensorSample) {
        if s.flags & SENSOR_FLAG_END != 0 {
            self.end_seen = true;
            return;
        }
        self.seq(0, s.tick);
        self.newest_sensor = self.newest_sensor.max(s.tick);
        self.slot(s.tick).sensor_stamp = s.stamp_ns;
        if s.cmd_tick != NO_TICK && s.cmd_received_ns != 0 {
            let prev = self.ring[(s.cmd_tick % RING as u64) as usize];
            if prev.tick == s.cmd_tick && prev.sensor_stamp != 0 {
                self.control
                    .record(s.cmd_received_ns.saturating_sub(prev.sensor_stamp));
            }
        }
    }

    fn on_truth(&mut self, t: &TruthSample) {
        self.seq(1, t.tick);
        self.plant_misses = t.cmd_deadline_misses;
        self.rejected_by[0] = u64::from(t.cmd_rejected);
        self.slot(t.tick).truth = Some(*t);
    }

    fn on_command(&mut self, c: &CommandSample) {
        self.seq(2, c.tick);
        self.rejected_by[1] = u64::from(c.rejected);
        if self.record_streams && self.commands.len() < self.commands.capacity() {
            self.commands.push(*c);
        }
        self.slot(c.tick).cmd = Some(*c);
    }

    fn on_health(&mut self, h: &HealthSample, rx_ns: u64) {
        self.seq(3, h.tick);
        self.rejected_by[2] = u64::from(h.rejected);
        let det = h.stamp_ns.saturating_sub(h.sensor_stamp_ns);
        self.detection.record(det);
        self.end_to_end
            .record(rx_ns.saturating_sub(h.sensor_stamp_ns));
        if self.realtime && det > TICK_NS {
            self.late_health += 1;
        }
        if self.record_streams && self.healths.len() < self.healths.capacity() {
            self.healths.push(*h);
        }
        self.slot(h.tick).health = Some(*h);
    }

    /// Hand complete ticks to the scorer, in order; give up on a tick 512 ticks behind.
    fn flush(&mut self, scorer: &mut Scorer, all: bool, fdi_alive: bool) {
        loop {
            let s = self.ring[(self.next % RING as u64) as usize];
            if s.tick != self.next {
                if all || self.newest_sensor > self.next + 512 {
                    if self.next > self.newest_sensor {
                        return;
                    }
                    self.next += 1;
                    continue;
                }
                return;
            }
            let complete =
                s.truth.is_some() && s.cmd.is_some() && (s.health.is_some() || !fdi_alive);
            if !(complete || all || self.newest_sensor > self.next + 512) {
                return;
            }
            if let (Some(t), Some(c)) = (s.truth, s.cmd) {
                scorer.record(&t, &c, s.health.as_ref());
            }
            self.next += 1;
        }
    }
}

/// What a multi-process run produced.
pub struct Outcome {
    /// report.json content.
    pub report: Report,
    /// Every process ended well and the run was not interrupted.
    pub ok: bool,
    /// Per-tick records (timeseries.csv, report.html).
    pub scorer: Scorer,
    /// Detection loop, control loop and end-to-end histograms.
    pub latency: [(&'static str, LatencyRecorder); 3],
}

impl Outcome {
    /// The histograms by name, for the percentile plot.
    pub fn curves(&self) -> Vec<(&'static str, &hdrhistogram::Histogram<u64>)> {
        self.latency
            .iter()
            .map(|(n, r)| (*n, r.histogram()))
            .collect()
    }
}

/// Run `scenario` across processes.
pub fn run(
    scenario: &Scenario,
    scenario_file: &Path,
    o: &LaunchOptions,
    stop: &AtomicBool,
) -> Result<Outcome> {
    if o.rt {
        // Low real-time priority: above ordinary processes, below every flight process.
        let req = shared_types::rt::RtRequest {
            priority: shared_types::rt::priority::MONITOR,
            cpu: None,
        };
        for w in shared_types::rt::apply_rt(req) {
            eprintln!("monitor-proc: warning: {w}");
        }
    }
    let t = Transport::new("monitor", &o.domain)?;
    let sensor = t.inbox::<SensorSample>(Stream::Sensor, MONITOR_BUFFER)?;
    let truth = t.inbox::<TruthSample>(Stream::Truth, MONITOR_BUFFER)?;
    let command = t.inbox::<CommandSample>(Stream::Command, MONITOR_BUFFER)?;
    let health = t.inbox::<HealthSample>(Stream::Health, MONITOR_BUFFER)?;

    let mut plant_extra = vec!["--wait-for", "controller,fdi,monitor"];
    plant_extra.extend(o.plant_args.iter().map(String::as_str));
    let mut procs = vec![
        spawn("controller-proc", scenario_file, o, &[])?,
        spawn("fdi-proc", scenario_file, o, &[])?,
        spawn("plant-proc", scenario_file, o, &plant_extra)?,
    ];
    let mut col = Collector::new(scenario, o.record_streams, o.mode == PipelineMode::Realtime);
    let mut scorer = Scorer::new(scenario);
    let mut notes = Vec::new();
    let mut ok = true;
    let mut interrupted = false;
    let mut live = crate::live::Live::new(o.status);
    let mut events: Vec<String> = Vec::with_capacity(EVENTS + 1);
    let (mut last_mode, mut last_mask, mut kinds_seen) = (u8::MAX, 0u8, 0u8);
    let mut last_child_check = 0u64;
    let started = now_ns();
    let never = AtomicBool::new(false);

    loop {
        if stop.load(Relaxed) && !interrupted {
            interrupted = true;
            notes.push(format!(
                "interrupted by the user at t = {:.3} s",
                col.newest_sensor as f64 * TICK_S
            ));
            terminate(&mut procs);
        }
        // Wake on health (the last stream of a tick), drain everything.
        if let Some(h) = health.recv_until(Wake::Event, 0, now_ns() + 2_000_000, &never)? {
            col.on_health(&h, now_ns());
        }
        while let Some(s) = sensor.try_recv()? {
            col.on_sensor(&s);
        }
        while let Some(x) = truth.try_recv()? {
            col.on_truth(&x);
        }
        while let Some(c) = command.try_recv()? {
            col.on_command(&c);
        }
        while let Some(h) = health.try_recv()? {
            col.on_health(&h, now_ns());
        }
        let fdi_alive = procs
            .iter()
            .any(|p| p.name == "fdi-proc" && p.exited.is_none());
        col.flush(&mut scorer, false, fdi_alive);

        let now = now_ns();
        if now - last_child_check > 20_000_000 {
            last_child_check = now;
            let flying = col.newest_sensor > 0;
            for p in procs.iter_mut() {
                if p.exited.is_none() {
                    // Memory: first reading once the run ticks, last reading while alive.
                    let rss = rss_kb(p.child.id());
                    if flying && p.rss_start_kb == 0 {
                        p.rss_start_kb = rss;
                    }
                    if rss > 0 {
                        p.rss_end_kb = rss;
                    }
                }
                if p.exited.is_none()
                    && let Ok(Some(st)) = p.child.try_wait()
                {
                    p.exited = Some(st);
                    p.ended_at_s = Some(col.newest_sensor as f64 * TICK_S);
                    let clean = st.success() && (col.end_seen || interrupted);
                    if !clean {
                        ok = false;
                        notes.push(format!(
                            "{} ended with {} at t = {:.3} s",
                            p.name,
                            describe(&st),
                            col.newest_sensor as f64 * TICK_S
                        ));
                        event(
                            &mut events,
                            format!(
                                "t {:7.3} s  {} ended with {}",
                                col.newest_sensor as f64 * TICK_S,
                                p.name,
                                describe(&st)
                            ),
                        );
                        if !matches!(live, crate::live::Live::Dashboard { .. }) {
                            eprintln!("monitor-proc: {} ended with {}", p.name, describe(&st));
                        }
                        // Without a plant or a controller there is no flight: stop the rest.
                        if p.name == "fdi-proc" {
                            notes.push(
                                "the flight went on without health samples (nominal allocation)"
                                    .into(),
                            );
                        } else {
                            interrupted = true;
                        }
                    }
                }
            }
            if interrupted && !procs.iter().all(|p| p.exited.is_some()) {
                terminate(&mut procs);
            }
        }
        if let Some(r) = scorer.records().last() {
            let t = r.tick as f64 * TICK_S;
            if r.mode != last_mode {
                last_mode = r.mode;
                let name = shared_types::FlightMode::from_u8(r.mode).map_or("?", |m| m.name());
                event(&mut events, format!("t {t:7.3} s  mode {name}"));
            }
            let rising = r.mask & !last_mask;
            last_mask = r.mask;
            let last_kind = std::mem::replace(&mut kinds_seen, r.kind);
            for m in 0..4 {
                if rising & (1 << m) != 0 {
                    event(
                        &mut events,
                        format!("t {t:7.3} s  motor {} declared faulty", m + 1),
                    );
                }
                let k = shared_types::samples::fault_kind::of(r.kind, m);
                if r.mask & (1 << m) != 0
                    && k != shared_types::samples::fault_kind::of(last_kind, m)
                {
                    event(
                        &mut events,
                        format!(
                            "t {t:7.3} s  motor {}: {}",
                            m + 1,
                            shared_types::samples::fault_kind::name(k)
                        ),
                    );
                }
            }
        }
        if live.due(now) {
            live.show(now, &snapshot(scenario, &col, &scorer, &events));
        }
        let all_exited = procs.iter().all(|p| p.exited.is_some());
        if all_exited && (col.end_seen || interrupted) {
            break;
        }
        if all_exited && !col.end_seen {
            notes.push("every process ended before the run finished".into());
            ok = false;
            break;
        }
        if (col.end_seen || interrupted) && now - started > 0 {
            // Give the others a second to finish after the end marker.
            if procs.iter().any(|p| p.exited.is_none()) && !wait_all(&mut procs, 1_000) {
                for p in procs.iter_mut().filter(|p| p.exited.is_none()) {
                    notes.push(format!(
                        "{} did not stop within 1 s of the end; killed",
                        p.name
                    ));
                    p.child.kill().ok();
                    p.exited = p.child.wait().ok();
                    ok = false;
                }
            }
        }
    }
    drop(live);
    // Drain what is left.
    while let Some(h) = health.try_recv()? {
        col.on_health(&h, now_ns());
    }
    while let Some(x) = truth.try_recv()? {
        col.on_truth(&x);
    }
    while let Some(c) = command.try_recv()? {
        col.on_command(&c);
    }
    col.flush(&mut scorer, true, false);

    // Complete: the flight ran to its end. A process that died is still reported (notes,
    // processes) and makes the launcher exit non-zero.
    let complete = col.end_seen && !interrupted;
    let ticks = scenario.ticks();
    let mut missing_at_end = 0;
    for (i, n) in col.received.iter().enumerate() {
        if complete && *n < ticks && (i != 3 || fdi_ran(&procs)) {
            missing_at_end += ticks - n;
        }
    }
    let report = Report {
        scenario: scenario.name.clone(),
        mode: o.mode.name().into(),
        seed: scenario.seed,
        duration_s: scenario.duration_s,
        faults: scorer.faults(scenario),
        false_alarms: scorer.false_alarms(),
        tracking: scorer.tracking(),
        latency_ns: Latency {
            detection_loop: summarise(&col.detection),
            control_loop: summarise(&col.control),
            end_to_end: summarise(&col.end_to_end),
        },
        deadline_misses: u64::from(col.plant_misses) + col.late_health,
        samples: Samples {
            sensor_sent: col.received[0],
            health_received: col.received[3],
            lost: col.lost.max(missing_at_end),
            rejected: col.rejected_by.iter().sum(),
        },
        complete,
        notes,
        processes: procs
            .iter()
            .map(|p| monitor_proc::report::ProcessReport {
                name: p.name.to_string(),
                pid: p.child.id(),
                exit: p.exited.as_ref().map_or("running".into(), describe),
                ended_at_s: p.ended_at_s,
                rss_start_kb: p.rss_start_kb,
                rss_end_kb: p.rss_end_kb,
            })
            .collect(),
    };
    write_histograms(&o.out, &col)?;
    if o.record_streams {
        write_stream(&o.out.join("commands.bin"), &col.commands)?;
        write_stream(&o.out.join("health.bin"), &col.healths)?;
    }
    Ok(Outcome {
        report,
        ok: ok && !interrupted,
        scorer,
        latency: [
            ("detection loop", col.detection),
            ("control loop", col.control),
            ("end to end", col.end_to_end),
        ],
    })
}

/// Events kept for the live view.
const EVENTS: usize = 32;

fn event(events: &mut Vec<String>, e: String) {
    if events.len() == EVENTS {
        events.remove(0);
    }
    events.push(e);
}

fn snapshot(
    scenario: &Scenario,
    col: &Collector,
    scorer: &Scorer,
    events: &[String],
) -> crate::live::Snapshot {
    let three = |r: &LatencyRecorder| {
        let (p50, p99, _, max, _) = r.summary();
        [p50, p99, max]
    };
    let mut s = crate::live::Snapshot {
        scenario: scenario.name.clone(),
        t_s: col.newest_sensor as f64 * TICK_S,
        duration_s: scenario.duration_s,
        mode: "-".into(),
        detection: three(&col.detection),
        control: three(&col.control),
        lost: col.lost,
        misses: u64::from(col.plant_misses) + col.late_health,
        rejected: col.rejected_by.iter().sum(),
        events: events.to_vec(),
        ..Default::default()
    };
    if let Some(r) = scorer.records().last() {
        s.mode = shared_types::FlightMode::from_u8(r.mode)
            .map_or("?", |m| m.name())
            .into();
        s.pos = r.pos;
        s.pos_ref = r.pos_ref;
        s.w_est = r.w_est;
        s.gamma = r.gamma_est;
        s.w_true = r.w_true;
        s.mask = r.mask;
        s.kind = r.kind;
        s.residual_rate = r.residual_rate;
        s.threshold_rate = r.threshold_rate;
    }
    s
}

fn fdi_ran(procs: &[Proc]) -> bool {
    procs
        .iter()
        .any(|p| p.name == "fdi-proc" && p.exited.is_some_and(|s| s.success()))
}

fn terminate(procs: &mut [Proc]) {
    use nix::sys::signal::{Signal, kill};
    use nix::unistd::Pid;
    for p in procs.iter().filter(|p| p.exited.is_none()) {
        kill(Pid::from_raw(p.child.id() as i32), Signal::SIGTERM).ok();
    }
}

fn wait_all(procs: &mut [Proc], ms: u64) -> bool {
    let until = now_ns() + ms * 1_000_000;
    while now_ns() < until {
        for p in procs.iter_mut().filter(|p| p.exited.is_none()) {
            if let Ok(Some(st)) = p.child.try_wait() {
                p.exited = Some(st);
            }
        }
        if procs.iter().all(|p| p.exited.is_some()) {
            return true;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    false
}

fn write_histograms(dir: &Path, c: &Collector) -> Result<()> {
    for (name, h) in [
        ("detection_loop", &c.detection),
        ("control_loop", &c.control),
        ("end_to_end", &c.end_to_end),
    ] {
        let p = dir.join(format!("{name}.hgrm"));
        h.write_hgrm(
            std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?,
        )?;
        let p = dir.join(format!("{name}.hlog"));
        h.write_interval_log(
            std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?,
            1.0,
            name,
        )?;
    }
    Ok(())
}

/// Raw samples, back to back, in the layout of docs/LAYOUT.md.
fn write_stream<T: shared_types::encode::Le>(path: &Path, v: &[T]) -> Result<()> {
    std::fs::write(path, shared_types::encode::encode_all(v))
        .with_context(|| format!("writing {}", path.display()))
}
