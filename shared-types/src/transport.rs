//! iceoryx2 transport shared by the four binaries (docs/ARCHITECTURE.md §1, §3).
//!
//! One publish-subscribe service per sample stream, `quadfdi/<domain>/<stream>`, plus one event
//! service per stream, `quadfdi/<domain>/<stream>/ready`, that the publisher notifies after each
//! sample so that receivers can sleep in the kernel instead of spinning.
//!
//! **Quality of service, chosen deliberately:**
//! - *no safe overflow, delivery by mode* ([`Delivery`]): in `realtime` a full subscriber queue
//!   refuses the new sample at once — the plant is the clock and never waits for a slow reader —
//!   and the loss shows as a gap in the receiver's ticks, counted, never silent; in `lockstep` the
//!   publisher retries (sleeping 20 µs between tries) until the reader has room, so nothing is
//!   lost, and gives up after 2 s so a dead reader cannot hang the run.
//! - *subscriber buffers*: 64 samples on the flight streams (64 ms of slack for a descheduled
//!   reader before anything is dropped), 256 for the monitor (it may fall behind by a quarter of
//!   a second while writing a status line);
//! - *history 0*: a late joiner (a restarted FDI) starts from live data, never from stale samples;
//! - **one writer per stream**: each service is created with at most 1 publisher (and its event
//!   with 1 notifier), 8 subscribers and 16 nodes, and checked for exactly these limits when
//!   opened, so a second writer — a stray process, a second run — is refused by the transport
//!   with an error naming the service; monitors and tools (the Python reader, `iox2`) can
//!   subscribe. A second process of the same role in a live domain is refused before it opens
//!   anything ([`Transport::new`]).
//!
//! **Wake-up strategies** ([`Wake`]): `event` blocks on the stream's event; `spin` polls the queue;
//! `hybrid` sleeps on CLOCK_MONOTONIC until shortly before a sample is due, polls for a bounded
//! window around that instant, then falls back to the event. (The event's own timeout cannot time
//! the window: it is a socket receive timeout, rounded up to whole jiffies.)

use crate::rt::now_ns;
use crate::services::{Stream, service_name};
use core::fmt::Debug;
use core::time::Duration;
use iceoryx2::node::NodeBuilder;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::PortFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;

/// The iceoryx2 service flavour: inter-process.
pub type Svc = ipc::Service;

/// Buffer of a flight process's subscriber, samples.
pub const FLIGHT_BUFFER: usize = 64;
/// Writers per stream.
pub const MAX_PUBLISHERS: usize = 1;
/// Readers per stream (the flight processes, the monitor, and room for tools).
pub const MAX_SUBSCRIBERS: usize = 8;
/// Nodes per service.
pub const MAX_NODES: usize = 16;
/// Buffer of the monitor's subscribers, samples.
pub const MONITOR_BUFFER: usize = 256;

/// What a publisher does when a subscriber's queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Drop the sample for that subscriber at once (realtime).
    Drop,
    /// Wait for room, up to 2 s, and send no wake-up events: receivers poll (lockstep).
    Lossless,
}

/// The pipeline's timing policy (docs/ARCHITECTURE.md §3): every wait of every process
/// has one of these bounds, so that no dead or hung peer can hang another process.
///
/// - Realtime never waits for a peer: the plant steps at its deadline with the newest command
///   it holds, the controller and the FDI answer the sample they have.
/// - Lockstep waits for the peer's sample of the tick, [`timing::LOCKSTEP_POLL`] at a time,
///   looking after each whether the peer's publisher still exists; a peer that is gone is
///   given up at once, a living one after [`timing::LOCKSTEP_GIVE_UP`].
pub mod timing {
    use core::time::Duration;

    /// How every lockstep wait waits: polling, yielding the CPU after each empty poll. Lockstep is
    /// a batch mode that may burn CPU; a blocking wake-up would add two kernel wake-ups to every
    /// tick (and its publishers send no events: [`super::Delivery::Lossless`]).
    pub const LOCKSTEP_WAKE: super::Wake = super::Wake::Yield;
    /// A `yield` wait polls and yields this long, then naps [`YIELD_NAP`] at a time.
    pub const YIELD_POLL: Duration = Duration::from_micros(50);
    /// A `yield` wait's nap once it has polled [`YIELD_POLL`].
    pub const YIELD_NAP: Duration = Duration::from_micros(20);
    /// A lockstep wait for a peer's sample looks this often whether the peer still lives.
    pub const LOCKSTEP_POLL: Duration = Duration::from_millis(100);
    /// A lockstep wait gives up on a living but silent peer after this long.
    pub const LOCKSTEP_GIVE_UP: Duration = Duration::from_secs(2);
    /// A lossless (lockstep) publisher waits this long for room in a full queue before dropping.
    pub const LOSSLESS_GIVE_UP: Duration = Duration::from_secs(2);
    /// Sleep between a lossless publisher's retries.
    pub const LOSSLESS_RETRY: Duration = Duration::from_micros(20);
    /// A sensor feed that hears nothing for this long looks whether the plant still lives.
    pub const SENSOR_QUIET: Duration = Duration::from_secs(1);
    /// A sensor feed gives up on a living but silent plant after this long.
    pub const SENSOR_SILENT_LIMIT: Duration = Duration::from_secs(5);
    /// Opening a service another process is creating is retried this often...
    pub const OPEN_RETRIES: u32 = 50;
    /// ... this long apart.
    pub const OPEN_RETRY: Duration = Duration::from_millis(10);
    /// A blocking wait on an event wakes at least this often (to look at the stop flag).
    pub const EVENT_SLICE: Duration = Duration::from_millis(100);

    /// `d` in nanoseconds.
    pub const fn ns(d: Duration) -> u64 {
        d.as_nanos() as u64
    }
}

pub use timing::LOSSLESS_GIVE_UP;

/// How a lockstep wait for a peer's sample ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerWait {
    /// The awaited sample came.
    Arrived,
    /// The peer's publisher is gone (its process died or left).
    Gone,
    /// The peer lives but sent nothing for [`timing::LOCKSTEP_GIVE_UP`].
    Silent,
    /// The stop flag was set.
    Stopped,
}

/// How a receiver waits for its next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wake {
    /// Block on the iceoryx2 event until notified.
    Event,
    /// Poll the queue continuously (yielding the CPU every 4,096 empty polls).
    Spin,
    /// Poll the queue, yielding the CPU after every empty poll, for [`timing::YIELD_POLL`]; then
    /// nap [`timing::YIELD_NAP`] at a time: lockstep's wake-up ([`timing::LOCKSTEP_WAKE`]), where
    /// four processes hand each tick round on two cores.
    Yield,
    /// Event until `spin_lead_us` before the sample is due, then poll for up to
    /// `spin_window_us`, then event again.
    Hybrid {
        /// Start polling this long before the expected arrival, µs.
        spin_lead_us: u32,
        /// Poll at most this long, µs.
        spin_window_us: u32,
    },
}

impl Wake {
    /// The default hybrid window (see the pipeline bench for how it was chosen).
    pub const HYBRID: Wake = Wake::Hybrid {
        spin_lead_us: 30,
        spin_window_us: 150,
    };

    /// Parse `event`, `spin`, `hybrid` or `hybrid:LEAD:WINDOW` (µs).
    ///
    /// The default is `event` (docs/TUNING.md, "Transport").
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "event" => Ok(Self::Event),
            "spin" => Ok(Self::Spin),
            "yield" => Ok(Self::Yield),
            "hybrid" => Ok(Self::HYBRID),
            _ => {
                let p: Vec<&str> = s.split(':').collect();
                if p.len() == 3 && p[0] == "hybrid" {
                    let lead = p[1].parse().map_err(|_| {
                        format!("--wake {s}: lead '{}' is not a number of µs", p[1])
                    })?;
                    let window = p[2].parse().map_err(|_| {
                        format!("--wake {s}: window '{}' is not a number of µs", p[2])
                    })?;
                    Ok(Self::Hybrid {
                        spin_lead_us: lead,
                        spin_window_us: window,
                    })
                } else {
                    Err(format!(
                        "--wake '{s}': expected event, spin, yield, hybrid or hybrid:LEAD_US:WINDOW_US"
                    ))
                }
            }
        }
    }

    /// Canonical text (inverse of [`Wake::parse`]).
    pub fn to_arg(self) -> String {
        match self {
            Self::Event => "event".into(),
            Self::Spin => "spin".into(),
            Self::Yield => "yield".into(),
            Self::Hybrid {
                spin_lead_us,
                spin_window_us,
            } => format!("hybrid:{spin_lead_us}:{spin_window_us}"),
        }
    }
}

/// A polling loop's bookkeeping: how long it polled, and when to give the CPU away.
///
/// `spin` yields the CPU every 4,096 polls (it is meant to own a core), `yield` after every poll
/// (lockstep: the peer it waits for may need this very core); `hybrid` every 8 polls
/// (under a microsecond of added latency), so that on two cores the plant or the controller,
/// woken on the poller's core, runs at once instead of waiting for the scheduler to preempt it.
#[derive(Debug, Default)]
struct Poll {
    polls: u32,
    since: Option<u64>,
    spent: u64,
}

impl Poll {
    /// One more poll found nothing at `now`.
    fn step(&mut self, now: u64, wake: Wake) {
        let since = *self.since.get_or_insert(now);
        self.polls = self.polls.wrapping_add(1);
        if wake == Wake::Yield && now.saturating_sub(since) > timing::ns(timing::YIELD_POLL) {
            // The peer is not running: nap rather than yield, so that other work on the machine
            // (a build, another pipeline) gives the CPU back within a nap instead of keeping it
            // for its whole time slice.
            std::thread::sleep(timing::YIELD_NAP);
            return;
        }
        let every = match wake {
            Wake::Spin => 4096,
            Wake::Yield => 1,
            Wake::Event | Wake::Hybrid { .. } => 8,
        };
        if self.polls.is_multiple_of(every) {
            std::thread::yield_now();
        } else {
            core::hint::spin_loop();
        }
    }

    /// Polling stops at `now` (the loop sleeps or returns).
    fn pause(&mut self, now: u64) {
        if let Some(t) = self.since.take() {
            self.spent += now.saturating_sub(t);
        }
    }

    /// Polling time, closing an open stretch now.
    fn spent_ns(&mut self) -> u64 {
        self.pause(now_ns());
        self.spent
    }
}

/// The wake-up of each answering process (docs/TUNING.md, "Transport").
///
/// The defaults were chosen by `monitor-proc bench` on the 2-core target: the FDI polls inside
/// a short window around the sensor sample's predicted arrival (`hybrid`), which takes the
/// detection loop's median under 10 µs for about 3 % of a core; the controller blocks on the
/// event — a second poller on two cores would take the CPU the plant needs to publish.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wakes {
    /// fdi-proc: the detection loop.
    pub fdi: Wake,
    /// controller-proc: the control loop.
    pub controller: Wake,
}

impl Wakes {
    /// fdi-proc `hybrid`, controller-proc `event`.
    pub const DEFAULT: Wakes = Wakes {
        fdi: Wake::HYBRID,
        controller: Wake::Event,
    };
}

impl Default for Wakes {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// A transport failure at start-up or run time, with context.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct TransportError(pub String);

/// Open or create a service, retrying briefly: several processes open the same service at once,
/// and iceoryx2 reports the loser of the creation race as "being created by another instance".
fn open_with_retry<T, E: Debug>(
    name: &str,
    mut open: impl FnMut() -> Result<T, E>,
) -> Result<T, TransportError> {
    let mut last = String::new();
    for _ in 0..timing::OPEN_RETRIES {
        match open() {
            Ok(f) => return Ok(f),
            Err(e) => {
                last = format!("{e:?}");
                std::thread::sleep(timing::OPEN_RETRY);
            }
        }
    }
    Err(TransportError(format!("opening service {name}: {last}")))
}

fn err(ctx: impl core::fmt::Display, e: impl Debug) -> TransportError {
    TransportError(format!("{ctx}: {e:?}"))
}

/// A live iceoryx2 node of a quadfdi domain.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LiveNode {
    /// Node name (`quadfdi-<domain>-<role>`).
    pub name: String,
    /// Its process.
    pub pid: i32,
}

/// The node name of `role` in `domain`.
pub fn node_name(domain: &str, role: &str) -> String {
    format!("quadfdi-{domain}-{role}")
}

/// The live nodes of `domain` (dead ones are not listed; [`Transport::new`] cleans them up).
pub fn live_nodes(domain: &str) -> Vec<LiveNode> {
    use iceoryx2::node::NodeView;
    let prefix = node_name(domain, "");
    let mut out = Vec::new();
    let _ = Node::<Svc>::list(Config::global_config(), |state| {
        if let NodeState::Alive(view) = state
            && let Some(d) = view.details()
            && d.name().as_str().starts_with(&prefix)
        {
            out.push(LiveNode {
                name: d.name().as_str().to_string(),
                pid: d.process_id().value(),
            });
        }
        CallbackProgression::Continue
    });
    out
}

/// `name (pid N), …` for an error message.
pub fn describe_nodes(nodes: &[LiveNode]) -> String {
    nodes
        .iter()
        .map(|n| format!("{} (pid {})", n.name, n.pid))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One process's iceoryx2 node in one domain, of service variant `S` (the pipeline's
/// [`Svc`]; `monitor-proc bench-transport` also builds one of [`crate::semaphore::Service`]).
pub struct TransportOf<S: Service> {
    node: Node<S>,
    domain: String,
}

/// The pipeline's transport: the default (Unix-socket event) variant.
pub type Transport = TransportOf<Svc>;

impl<S: Service> TransportOf<S> {
    /// Create the node `name` for `domain` and remove what dead processes of earlier runs left
    /// behind (iceoryx2's dead-node clean-up), so a run after a crash needs no manual clean-up.
    /// Refused, before anything is created or opened, when a live process already holds the
    /// node of this role in this domain.
    pub fn new(name: &str, domain: &str) -> Result<Self, TransportError> {
        crate::services::validate_domain(domain).map_err(TransportError)?;
        // iceoryx2 warns at every start that it runs on its built-in configuration, which is
        // intended here; keep its errors (IOX2_LOG_LEVEL overrides).
        set_log_level_from_env_or(LogLevel::Error);
        let mine = node_name(domain, name);
        let twins: Vec<LiveNode> = live_nodes(domain)
            .into_iter()
            .filter(|n| n.name == mine)
            .collect();
        if !twins.is_empty() {
            return Err(TransportError(format!(
                "domain '{domain}' already has a live {name}: {} — refusing to start a second one",
                describe_nodes(&twins)
            )));
        }
        if let Some(w) = crate::rt::precise_timers() {
            eprintln!("{name}: warning: {w}");
        }
        let node_name: NodeName = mine
            .as_str()
            .try_into()
            .map_err(|e| err(format!("node name for {name}"), e))?;
        let node = NodeBuilder::new()
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| err(format!("creating iceoryx2 node {name}"), e))?;
        let t = Self {
            node,
            domain: domain.to_string(),
        };
        t.cleanup_dead_nodes();
        Ok(t)
    }

    /// Remove the resources of dead nodes; returns how many were cleaned.
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }

    fn pubsub<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        stream: Stream,
    ) -> Result<PubSubFactory<S, T, ()>, TransportError> {
        let name = service_name(&self.domain, stream);
        let sn: ServiceName = name.as_str().try_into().map_err(|e| err(&name, e))?;
        open_with_retry(&name, || {
            self.node
                .service_builder(&sn)
                .publish_subscribe::<T>()
                .enable_safe_overflow(false)
                .history_size(0)
                .subscriber_max_buffer_size(MONITOR_BUFFER)
                .subscriber_max_borrowed_samples(4)
                .max_publishers(MAX_PUBLISHERS)
                .max_subscribers(MAX_SUBSCRIBERS)
                .max_nodes(MAX_NODES)
                .open_or_create()
        })
        .and_then(|f| {
            let c = f.static_config();
            if c.max_publishers() != MAX_PUBLISHERS {
                return Err(TransportError(format!(
                    "service {name} exists with {} publishers allowed, not quadfdi's one writer: another program created it in this domain",
                    c.max_publishers()
                )));
            }
            Ok(f)
        })
    }

    fn event(
        &self,
        stream: Stream,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, TransportError> {
        let name = format!("{}/ready", service_name(&self.domain, stream));
        let sn: ServiceName = name.as_str().try_into().map_err(|e| err(&name, e))?;
        open_with_retry(&name, || {
            self.node
                .service_builder(&sn)
                .event()
                .max_notifiers(MAX_PUBLISHERS)
                .max_listeners(MAX_SUBSCRIBERS)
                .max_nodes(MAX_NODES)
                .open_or_create()
        })
        .and_then(|f| {
            if f.static_config().max_notifiers() != MAX_PUBLISHERS {
                return Err(TransportError(format!(
                    "service {name} exists with {} notifiers allowed, not quadfdi's one writer: another program created it in this domain",
                    f.static_config().max_notifiers()
                )));
            }
            Ok(f)
        })
    }

    /// Publisher (and notifier) for `stream`.
    pub fn outbox<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        stream: Stream,
        delivery: Delivery,
    ) -> Result<Outbox<T, S>, TransportError> {
        use iceoryx2::port::BackpressureAction;
        use iceoryx2::port::backpressure_strategy::BackpressureStrategy;
        let service = self.pubsub::<T>(stream)?;
        let builder = service
            .publisher_builder()
            .max_loaned_samples(2)
            .backpressure_strategy(BackpressureStrategy::DiscardData);
        let builder = match delivery {
            Delivery::Drop => builder,
            Delivery::Lossless => {
                builder.set_backpressure_handler(|info: &iceoryx2::port::BackpressureInfo| {
                    if info.elapsed_time < LOSSLESS_GIVE_UP {
                        std::thread::sleep(timing::LOSSLESS_RETRY);
                        BackpressureAction::Retry
                    } else {
                        BackpressureAction::DiscardData
                    }
                })
            }
        };
        let publisher = builder.create().map_err(|e| {
            let name = service_name(&self.domain, stream);
            match e {
                iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers => {
                    TransportError(format!(
                        "{name} already has its one writer: refusing a second publisher (another process of this role runs in domain '{}')",
                        self.domain
                    ))
                }
                e => err(format!("publisher on {name}"), e),
            }
        })?;
        let event = self.event(stream)?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| err(format!("notifier on {}", stream.leaf()), e))?;
        Ok(Outbox {
            publisher,
            notifier,
            service,
            sent: 0,
            // Lockstep's receivers poll (timing::LOCKSTEP_WAKE): events would only cost syscalls.
            notify: delivery == Delivery::Drop,
        })
    }

    /// Subscriber (and listener) for `stream`, queue of `buffer` samples.
    pub fn inbox<T: Debug + Copy + ZeroCopySend + 'static>(
        &self,
        stream: Stream,
        buffer: usize,
    ) -> Result<Inbox<T, S>, TransportError> {
        let service = self.pubsub::<T>(stream)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MONITOR_BUFFER))
            .create()
            .map_err(|e| err(format!("subscriber on {}", stream.leaf()), e))?;
        let event = self.event(stream)?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| err(format!("listener on {}", stream.leaf()), e))?;
        Ok(Inbox {
            subscriber,
            listener,
            service,
            polled_ns: core::cell::Cell::new(0),
        })
    }
}

/// Sending side of one stream.
pub struct Outbox<T: Debug + Copy + ZeroCopySend + 'static, S: Service = Svc> {
    publisher: Publisher<S, T, ()>,
    notifier: Notifier<S>,
    service: PubSubFactory<S, T, ()>,
    sent: u64,
    notify: bool,
}

impl<T: Debug + Copy + ZeroCopySend + 'static, S: Service> Outbox<T, S> {
    /// Publish one sample (zero-copy loan, write, send) and notify its receivers.
    pub fn send(&mut self, value: T) -> Result<(), TransportError> {
        let sample = self.publisher.loan_uninit().map_err(|e| err("loan", e))?;
        sample
            .write_payload(value)
            .send()
            .map_err(|e| err("send", e))?;
        self.sent += 1;
        if self.notify {
            self.notifier.notify().map_err(|e| err("notify", e))?;
        }
        Ok(())
    }

    /// Publish one sample written in place in shared memory: the slot is default-initialised,
    /// `fill` writes it, then it is sent — no copy of the whole value through the stack, which
    /// matters for large payloads (`monitor-proc bench-payload` measures the difference).
    pub fn send_in_place(&mut self, fill: impl FnOnce(&mut T)) -> Result<(), TransportError>
    where
        T: Default,
    {
        let mut sample = self.publisher.loan().map_err(|e| err("loan", e))?;
        fill(sample.payload_mut());
        sample.send().map_err(|e| err("send", e))?;
        self.sent += 1;
        if self.notify {
            self.notifier.notify().map_err(|e| err("notify", e))?;
        }
        Ok(())
    }

    /// Samples sent.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Subscribers currently connected to the stream.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }
}

/// Receiving side of one stream.
pub struct Inbox<T: Debug + Copy + ZeroCopySend + 'static, S: Service = Svc> {
    subscriber: Subscriber<S, T, ()>,
    listener: Listener<S>,
    service: PubSubFactory<S, T, ()>,
    /// Time spent in polling loops, ns.
    polled_ns: core::cell::Cell<u64>,
}

impl<T: Debug + Copy + ZeroCopySend + 'static, S: Service> Inbox<T, S> {
    /// The next queued sample, if any (copied out: samples are small and `Copy`).
    pub fn try_recv(&self) -> Result<Option<T>, TransportError> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(*s.payload())),
            Ok(None) => Ok(None),
            Err(e) => Err(err("receive", e)),
        }
    }

    /// The next queued sample, if any, read in place in shared memory by `read`.
    pub fn try_recv_with<R>(
        &self,
        read: impl FnOnce(&T) -> R,
    ) -> Result<Option<R>, TransportError> {
        match self.subscriber.receive() {
            Ok(Some(s)) => Ok(Some(read(s.payload()))),
            Ok(None) => Ok(None),
            Err(e) => Err(err("receive", e)),
        }
    }

    /// Publishers currently connected to the stream (0 once the producer is gone and cleaned up).
    pub fn publishers(&self) -> usize {
        self.service.dynamic_config().number_of_publishers()
    }

    /// Time this inbox's waits spent polling (`spin`, or `hybrid` inside its window), ns: the
    /// CPU a polling wake-up burns.
    pub fn polled_ns(&self) -> u64 {
        self.polled_ns.get()
    }

    /// Lockstep: receive until `arrived` says the awaited sample came (every sample received is
    /// handed to it), the peer is gone, it stayed silent past the give-up, or `stop` is set —
    /// the one wait for a peer's tick every process uses ([`timing`]).
    pub fn await_peer(
        &self,
        t: &TransportOf<S>,
        stop: &core::sync::atomic::AtomicBool,
        mut arrived: impl FnMut(T) -> bool,
    ) -> Result<PeerWait, TransportError> {
        use core::sync::atomic::Ordering::Relaxed;
        let give_up = now_ns() + timing::ns(timing::LOCKSTEP_GIVE_UP);
        loop {
            let slice = (now_ns() + timing::ns(timing::LOCKSTEP_POLL)).min(give_up);
            match self.recv_until(timing::LOCKSTEP_WAKE, 0, slice, stop)? {
                Some(v) if arrived(v) => return Ok(PeerWait::Arrived),
                Some(_) => {}
                None if stop.load(Relaxed) => return Ok(PeerWait::Stopped),
                None => {
                    t.cleanup_dead_nodes();
                    if self.publishers() == 0 {
                        return Ok(PeerWait::Gone);
                    }
                    if now_ns() >= give_up {
                        return Ok(PeerWait::Silent);
                    }
                }
            }
        }
    }

    /// Block until a sample comes, with no give-up: the event's untimed wait, which for the
    /// semaphore variant ([`crate::semaphore`]) is `sem_wait` on a futex (its timed wait is
    /// iceoryx2's adaptive wait, a poll loop). For `bench-transport` only: a flight process
    /// never waits without a deadline.
    pub fn recv_untimed(&self) -> Result<T, TransportError> {
        loop {
            if let Some(v) = self.try_recv()? {
                return Ok(v);
            }
            self.listener
                .blocking_wait(|_| {})
                .map_err(|e| err("untimed wait", e))?;
        }
    }

    /// Block on the stream's event for at most `timeout`; true if notified.
    pub fn wait_event(&self, timeout: Duration) -> bool {
        self.listener
            .timed_wait(|_| {}, timeout)
            .is_ok_and(|n| n > 0)
    }

    /// Wait for a sample with strategy `wake`: `expected_ns` is the earliest instant it is due
    /// (CLOCK_MONOTONIC, 0 if unknown), `deadline_ns` when to give up. Returns `None` at the
    /// deadline or when `stop` is set. Time spent polling is added to [`Inbox::polled_ns`].
    pub fn recv_until(
        &self,
        wake: Wake,
        expected_ns: u64,
        deadline_ns: u64,
        stop: &core::sync::atomic::AtomicBool,
    ) -> Result<Option<T>, TransportError> {
        let mut poll = Poll::default();
        let got = self.wait(wake, expected_ns, deadline_ns, stop, &mut poll);
        self.polled_ns
            .set(self.polled_ns.get().saturating_add(poll.spent_ns()));
        got
    }

    fn wait(
        &self,
        wake: Wake,
        expected_ns: u64,
        deadline_ns: u64,
        stop: &core::sync::atomic::AtomicBool,
        poll: &mut Poll,
    ) -> Result<Option<T>, TransportError> {
        use core::sync::atomic::Ordering::Relaxed;
        loop {
            if let Some(v) = self.try_recv()? {
                return Ok(Some(v));
            }
            let now = now_ns();
            if now >= deadline_ns || stop.load(Relaxed) {
                return Ok(None);
            }
            let spin = match wake {
                Wake::Spin | Wake::Yield => true,
                Wake::Event => false,
                Wake::Hybrid {
                    spin_lead_us,
                    spin_window_us,
                } => {
                    let from = expected_ns.saturating_sub(u64::from(spin_lead_us) * 1000);
                    let to = expected_ns + u64::from(spin_window_us) * 1000;
                    if now < from {
                        // Sleep on the clock, not on the event: the event's timeout is a socket
                        // SO_RCVTIMEO, which Linux rounds up to whole jiffies (1–4 ms) and would
                        // oversleep the window. Nothing is due before `from` anyway.
                        poll.pause(now);
                        crate::rt::sleep_until_ns(from.min(deadline_ns));
                        continue;
                    }
                    now < to
                }
            };
            if spin {
                poll.step(now, wake);
            } else {
                poll.pause(now);
                let left = (deadline_ns - now).min(timing::ns(timing::EVENT_SLICE));
                self.listener
                    .timed_wait(|_| {}, Duration::from_nanos(left))
                    .ok();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_wake_up_reads_back_from_its_own_text_and_a_bad_one_says_what_is_expected() {
        for w in [
            Wake::Event,
            Wake::Spin,
            Wake::Yield,
            Wake::HYBRID,
            Wake::Hybrid {
                spin_lead_us: 60,
                spin_window_us: 200,
            },
        ] {
            assert_eq!(Wake::parse(&w.to_arg()), Ok(w));
        }
        assert_eq!(Wake::parse("hybrid"), Ok(Wake::HYBRID));
        let e = Wake::parse("futex").unwrap_err();
        assert!(
            e.contains("yield") && e.contains("hybrid:LEAD_US:WINDOW_US"),
            "{e}"
        );
        assert!(Wake::parse("hybrid:x:3").unwrap_err().contains("lead 'x'"));
        assert_eq!(Wakes::default(), Wakes::DEFAULT);
        assert_eq!(Wakes::DEFAULT.controller, Wake::Event);
    }

    #[test]
    fn a_poll_counts_only_the_time_it_polled() {
        let mut p = Poll::default();
        p.step(1_000, Wake::Yield);
        p.step(1_500, Wake::Yield);
        p.pause(4_000);
        assert_eq!(p.spent, 3_000);
        p.pause(9_000); // not polling: nothing added
        assert_eq!(p.spent, 3_000);
    }
}
