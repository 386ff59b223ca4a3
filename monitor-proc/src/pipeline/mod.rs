//! Multi-process runs (docs/ARCHITECTURE.md §1): launch plant, controller and FDI as
//! their own processes under one `--domain`, read every stream over iceoryx2, score the run, and
//! stop them.
//!
//! The monitor never sits in the flight loop: the three flight processes do not depend on it.
//! [`supervisor`] starts and watches the processes, [`collector`] joins the streams by tick and
//! hands each complete tick to the [`Scorer`], [`run`] ties them together and the scorer writes
//! the report.

pub mod collector;
pub mod supervisor;

use crate::foxglove::server::{LiveFeed, ServerInfo};
use crate::live::{Live, Snapshot};
use crate::report::{Report, RunFacts};
use crate::score::{Scorer, TickRecord};
use anyhow::{Context, Result};
use collector::{Collector, Inboxes, Keep};
use shared_types::cli::PipelineMode;
use shared_types::latency::LatencyRecorder;
use shared_types::rt::now_ns;
use shared_types::transport::{Transport, Wakes};
use shared_types::{FaultKinds, FlightMode, MotorSet, Scenario};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use supervisor::{Exit, Role, Supervisor};

/// Options of a multi-process run.
#[derive(Debug, Clone)]
pub struct LaunchOptions {
    /// realtime or lockstep.
    pub mode: PipelineMode,
    /// iceoryx2 domain.
    pub domain: String,
    /// Wake-up strategies of the answering processes.
    pub wake: Wakes,
    /// `--rt` for every process.
    pub rt: bool,
    /// Output folder.
    pub out: PathBuf,
    /// Write every command and health sample to `commands.bin` / `health.bin`.
    pub record_streams: bool,
    /// Write `flight.csv` (docs/LOG.md): what `monitor-proc replay` takes.
    pub flight_log: bool,
    /// Show the live view (dashboard or status line).
    pub status: bool,
    /// Extra arguments for plant-proc (test aids such as `--glitch-ticks`).
    pub plant_args: Vec<String>,
    /// Write `out/timeseries.csv` as the run goes.
    pub timeseries: bool,
    /// Write `out/run.mcap` (docs/MCAP.md) as the run goes.
    pub mcap: bool,
    /// Send the verdicts to a ground station at this `HOST:PORT` ([`crate::ground`]).
    pub mavlink: Option<String>,
    /// Serve the run live to Foxglove at this `HOST:PORT` ([`crate::foxglove::server`]).
    pub foxglove: Option<String>,
}

impl LaunchOptions {
    /// A quiet run of `mode` under `domain` writing to `out`, with the default wake-up and
    /// ordinary scheduling.
    pub fn new(mode: PipelineMode, domain: impl Into<String>, out: impl Into<PathBuf>) -> Self {
        Self {
            mode,
            domain: domain.into(),
            wake: Wakes::DEFAULT,
            rt: false,
            out: out.into(),
            record_streams: false,
            flight_log: false,
            status: false,
            plant_args: Vec::new(),
            timeseries: false,
            mcap: false,
            mavlink: None,
            foxglove: None,
        }
    }
}

/// How long the processes get to finish after the end marker before they are killed, ms.
const END_GRACE_MS: u64 = 1_000;
/// How often the processes are looked at, ns.
const POLL_NS: u64 = 20_000_000;

/// What a multi-process run produced.
pub struct Outcome {
    /// report.json content.
    pub report: Report,
    /// Every process ended well and the run was not interrupted.
    pub ok: bool,
    /// Every process ended well (exit code 0, in time).
    pub processes_ok: bool,
    /// The user stopped the run.
    pub interrupted: bool,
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

/// How the run is going, from the monitor's side.
#[derive(Default)]
struct RunState {
    notes: Vec<String>,
    ok: bool,
    interrupted: bool,
}

impl RunState {
    fn note(&mut self, n: String) {
        self.notes.push(n);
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
            priority: (o.mode == PipelineMode::Realtime)
                .then_some(shared_types::rt::placement::MONITOR.priority),
            cpu: None,
        };
        for w in shared_types::rt::apply_rt(req) {
            eprintln!("monitor-proc: warning: {w}");
        }
    }
    refuse_live_domain(&o.domain)?;
    let t = Transport::new("monitor", &o.domain)?;
    let inboxes = Inboxes::open(&t)?;
    let mut plant_extra = vec!["--wait-for", "controller,fdi,monitor"];
    plant_extra.extend(o.plant_args.iter().map(String::as_str));
    let mut procs = Supervisor::start(scenario_file, o, &plant_extra)?;
    let _placed = place_in_lockstep(o.mode);
    std::fs::create_dir_all(&o.out).with_context(|| format!("creating {}", o.out.display()))?;
    let (mut col, mut scorer) = open_records(scenario, o)?;
    let state = supervise(
        scenario,
        o.status,
        &mut procs,
        &inboxes,
        &mut col,
        &mut scorer,
        stop,
    )?;
    col.flush(&mut scorer, true, false);
    outcome(scenario, o, procs, col, scorer, state, stop)
}

/// Lockstep: this thread takes the monitor's CPU ([`shared_types::rt::placement`]) once the
/// flight processes are started, so that they place themselves over every allowed CPU (a
/// child inherits the mask of the thread that starts it), until the returned guard is dropped
/// at the end of the run (a campaign's thread starts the next run with its mask as before).
fn place_in_lockstep(mode: PipelineMode) -> Option<shared_types::rt::PinnedThread> {
    if mode != PipelineMode::Lockstep {
        return None;
    }
    let cpu = shared_types::rt::lockstep_cpu(shared_types::rt::placement::MONITOR.lockstep_slot)?;
    shared_types::rt::PinnedThread::new(&[cpu])
        .map_err(|w| eprintln!("monitor-proc: warning: {w}"))
        .ok()
}

/// A second run on a live domain would fight the first for its streams: refuse it before
/// anything is created or opened. (Dead owners are cleaned up by Transport::new; tools that only
/// watch — a test's reader, the Python example — do not own the domain.)
fn refuse_live_domain(domain: &str) -> Result<()> {
    let owners = ["plant", "controller", "fdi", "monitor"]
        .map(|r| shared_types::transport::node_name(domain, r));
    let live: Vec<_> = shared_types::transport::live_nodes(domain)
        .into_iter()
        .filter(|n| owners.contains(&n.name))
        .collect();
    if !live.is_empty() {
        anyhow::bail!(
            "domain '{domain}' is in use by a live run ({}): choose another --domain or stop that run",
            shared_types::transport::describe_nodes(&live)
        );
    }
    Ok(())
}

/// The collector (with its logs in the run folder) and the scorer (with timeseries.csv if asked).
fn open_records(scenario: &Scenario, o: &LaunchOptions) -> Result<(Collector, Scorer)> {
    let keep = Keep {
        streams: o.record_streams,
        flight_log: o.flight_log,
        mcap: o.mcap,
    };
    let mut col = Collector::new(scenario, &o.out, keep, o.mode == PipelineMode::Realtime)
        .with_context(|| format!("creating the logs in {}", o.out.display()))?;
    if let Some(addr) = &o.mavlink {
        let link = crate::ground::GroundLink::connect(addr)
            .with_context(|| format!("--mavlink {addr}: opening the UDP link"))?;
        col = col.with_ground(link);
    }
    if let Some(addr) = &o.foxglove {
        let info = ServerInfo {
            scenario: scenario.name.clone(),
            seed: scenario.seed,
            mode: o.mode.name().into(),
        };
        let feed = LiveFeed::bind(addr, &info)?;
        eprintln!(
            "monitor-proc: Foxglove live on ws://{} (Open connection → Foxglove WebSocket)",
            feed.address()
        );
        col = col.with_foxglove(feed);
    }
    let mut scorer = Scorer::new(scenario);
    if o.timeseries {
        let p = o.out.join("timeseries.csv");
        scorer = scorer
            .with_timeseries(&p)
            .with_context(|| format!("creating {}", p.display()))?;
    }
    Ok((col, scorer))
}

/// Receive and score until the flight ends and every process has left (or is stopped), noting
/// how each process ended.
fn supervise(
    scenario: &Scenario,
    status: bool,
    procs: &mut Supervisor,
    inboxes: &Inboxes,
    col: &mut Collector,
    scorer: &mut Scorer,
    stop: &AtomicBool,
) -> Result<RunState> {
    let mut state = RunState {
        ok: true,
        ..RunState::default()
    };
    let mut live = Live::new(status);
    let mut events = Events::default();
    let mut last_poll = 0u64;

    loop {
        if stop.load(Relaxed) && !state.interrupted {
            state.interrupted = true;
            state.note(format!("interrupted by the user at t = {:.3} s", col.t_s()));
            procs.terminate();
        }
        col.receive(inboxes)?;
        col.flush(scorer, false, procs.alive(Role::Fdi));
        let now = now_ns();
        if now - last_poll > POLL_NS {
            last_poll = now;
            let exits = procs.poll(col.flying(), col.t_s());
            if exits.iter().any(|e| e.success) && !col.end_seen() {
                // A process that ended well may have ended with the run: when the monitor is
                // behind (lockstep under load), the end marker is still queued behind samples
                // it has not read yet.
                col.drain(inboxes)?;
                col.flush(scorer, false, procs.alive(Role::Fdi));
            }
            let over = col.end_seen() || state.interrupted;
            for exit in exits {
                on_exit(&exit, over, col.t_s(), &mut state, &mut events, &live);
            }
            if state.interrupted && !procs.all_exited() {
                procs.terminate();
            }
        }
        if let Some(r) = scorer.last() {
            events.follow(r);
        }
        if live.due(now) {
            live.show(now, &snapshot(scenario, col, scorer, &events));
        }
        if procs.all_exited() {
            // What they sent before they left is still queued: the end marker may be among it.
            col.drain(inboxes)?;
            if !(col.end_seen() || state.interrupted) {
                state.note("every process ended before the run finished".into());
                state.ok = false;
            }
            break;
        }
        if (col.end_seen() || state.interrupted) && !procs.wait_all(END_GRACE_MS) {
            for role in procs.kill_remaining() {
                state.note(format!(
                    "{} did not stop within 1 s of the end; killed",
                    role.binary()
                ));
                state.ok = false;
            }
        }
    }
    Ok(state)
}

/// The report and the outcome once every process has left.
fn outcome(
    scenario: &Scenario,
    o: &LaunchOptions,
    procs: Supervisor,
    mut col: Collector,
    mut scorer: Scorer,
    state: RunState,
    stop: &AtomicBool,
) -> Result<Outcome> {
    // Complete: the flight ran to its end. A process that died is still reported (notes,
    // processes) and makes the launcher exit non-zero.
    let complete = col.end_seen() && !state.interrupted;
    let mut notes = state.notes;
    if let Some(Err(e)) = col.finish_mcap() {
        notes.push(e);
    }
    if let Some((addr, c)) = col.finish_foxglove() {
        notes.push(format!(
            "Foxglove on ws://{addr}: {} viewers ({} refused), {} messages sent, {} dropped for slow viewers, {} dropped at the monitor",
            c.viewers, c.refused, c.sent, c.dropped_slow, c.dropped_queue
        ));
    }
    if let Some(g) = col.ground() {
        let c = g.counts();
        notes.push(format!(
            "MAVLink to {}: {} messages sent ({} STATUSTEXT), {} sends failed",
            g.address(),
            c.sent,
            c.texts,
            c.failed
        ));
    }
    let facts = RunFacts {
        mode: o.mode.name().into(),
        latency: col.latency(),
        deadline_misses: col.deadline_misses(),
        samples: col.samples(scenario.ticks(), complete, procs.succeeded(Role::Fdi)),
        complete,
        notes,
        processes: procs.report(&o.out),
        memory: crate::report::Memory::now(),
    };
    let report = scorer.report(scenario, facts);
    write_histograms(&o.out, &col)?;
    col.finish()
        .with_context(|| format!("writing the logs in {}", o.out.display()))?;
    Ok(Outcome {
        report,
        ok: state.ok && !state.interrupted,
        processes_ok: state.ok,
        interrupted: state.interrupted && stop.load(Relaxed),
        scorer,
        latency: col.into_histograms(),
    })
}

/// A process ended: note it unless it ended well; without a plant or a controller there is no
/// flight, so the rest is stopped.
fn on_exit(
    exit: &Exit,
    run_over: bool,
    t_s: f64,
    state: &mut RunState,
    events: &mut Events,
    live: &Live,
) {
    if exit.clean(run_over) {
        return;
    }
    let name = exit.role.binary();
    state.ok = false;
    state.note(format!("{name} ended with {} at t = {t_s:.3} s", exit.how));
    events.push(format!("t {t_s:7.3} s  {name} ended with {}", exit.how));
    if !matches!(live, Live::Dashboard { .. }) {
        eprintln!("monitor-proc: {name} ended with {}", exit.how);
    }
    if exit.role.flight_needs_it() {
        state.interrupted = true;
    } else {
        state.note("the flight went on without health samples (nominal allocation)".into());
    }
}

/// Events kept for the live view.
const EVENTS: usize = 32;

/// The live view's event list: mode changes, declarations and kinds, process exits.
#[derive(Default)]
struct Events {
    list: Vec<String>,
    mode: Option<u8>,
    mask: MotorSet,
    kinds: FaultKinds,
}

impl Events {
    fn push(&mut self, e: String) {
        if self.list.len() == EVENTS {
            self.list.remove(0);
        }
        self.list.push(e);
    }

    /// Note what changed in the newest record.
    fn follow(&mut self, r: &TickRecord) {
        let t = r.tick as f64 * shared_types::TICK_S;
        if self.mode != Some(r.mode) {
            self.mode = Some(r.mode);
            let name = FlightMode::from_u8(r.mode).map_or("?", FlightMode::name);
            self.push(format!("t {t:7.3} s  mode {name}"));
        }
        for m in r.mask.minus(self.mask).iter() {
            self.push(format!("t {t:7.3} s  motor {} declared faulty", m + 1));
        }
        for m in r.mask.iter() {
            let k = r.kinds.get(m);
            if k != self.kinds.get(m) {
                self.push(format!("t {t:7.3} s  motor {}: {k}", m + 1));
            }
        }
        self.mask = r.mask;
        self.kinds = r.kinds;
    }
}

fn snapshot(scenario: &Scenario, col: &Collector, scorer: &Scorer, events: &Events) -> Snapshot {
    let mut s = Snapshot {
        scenario: scenario.name.clone(),
        t_s: col.t_s(),
        duration_s: scenario.duration_s,
        mode: "-".into(),
        detection: col.detection_so_far(),
        control: col.control_so_far(),
        lost: col.lost(),
        misses: col.deadline_misses(),
        rejected: col.rejected(),
        events: events.list.clone(),
        ..Default::default()
    };
    if let Some(r) = scorer.last() {
        s.mode = FlightMode::from_u8(r.mode)
            .map_or("?", FlightMode::name)
            .into();
        s.pos = r.pos;
        s.pos_ref = r.pos_ref;
        s.w_est = r.w_est;
        s.gamma = r.gamma_est;
        s.w_true = r.w_true;
        s.mask = r.mask;
        s.kinds = r.kinds;
        s.residual_rate = r.residual_rate;
        s.threshold_rate = r.threshold_rate;
    }
    s
}

fn write_histograms(dir: &Path, c: &Collector) -> Result<()> {
    for (name, h) in c.histograms() {
        let p = dir.join(format!("{name}.hgrm"));
        h.write_hgrm(
            std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?,
        )?;
    }
    Ok(())
}
