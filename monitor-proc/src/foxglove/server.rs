//! Live Foxglove: `run --foxglove [ADDR]` serves run.mcap's channels on Foxglove's WebSocket
//! protocol (`foxglove.websocket.v1`, github.com/foxglove/ws-protocol) while the vehicle flies.
//! In Foxglove: *Open connection → Foxglove WebSocket → ws://ADDR*, then the layout file
//! (docs/MCAP.md).
//!
//! Two halves. [`LiveFeed`] is the [`Sink`] the monitor's collector writes to: it hands each
//! message to the server thread over a bounded queue and never waits (a full queue drops the
//! message, counted), and it does not even encode a channel nobody subscribed to
//! ([`Sink::wants`] reads one atomic word). The server thread owns the TCP listener and every
//! viewer: non-blocking handshakes, `subscribe` / `unsubscribe`, and binary *Message Data*
//! frames per subscription. A viewer that reads too slowly loses messages once its write buffer
//! holds [`WRITE_BUFFER`] bytes (counted), and never slows the others or the monitor.
//!
//! The WebSocket framing and handshake are tungstenite's; the protocol on top is a few JSON
//! objects and two binary layouts, written here (Foxglove's own SDK brings an async runtime and
//! its own copy of every channel's state, more than four fixed channels need).
//!
//! Time: message timestamps are the simulated clock (log time, as in run.mcap), and the server
//! declares the `time` capability and sends that clock every [`TIME_EVERY_NS`], so Foxglove's
//! timeline follows the flight in realtime and lockstep alike. The `world` → `ned` transform
//! is sent to every viewer that subscribes to `/tf`, whenever it joins.

use super::{Channel, ENCODING, SCHEMA_ENCODING, Sink};
use anyhow::{Context, Result};
use serde_json::{Value, json};
use std::io::ErrorKind;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::AtomicU32;
use std::sync::atomic::Ordering::Relaxed;
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{Callback, ErrorResponse, Request, Response};
use tungstenite::handshake::{HandshakeError, MidHandshake, server::ServerHandshake};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

/// Where `--foxglove` serves without an address (Foxglove's own default port).
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// The WebSocket subprotocol a viewer must offer.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Messages queued between the monitor and the server thread (about 2 s of every channel at
/// 1 kHz).
const QUEUE: usize = 16_384;
/// Bytes a viewer's connection may hold unsent before its messages are dropped.
pub const WRITE_BUFFER: usize = 8 << 20;
/// How often the server's time is sent, ns of simulated time.
pub const TIME_EVERY_NS: u64 = 10_000_000;
/// How long the server thread sleeps waiting for a message before it looks at the viewers.
const POLL: Duration = Duration::from_millis(2);
/// Viewers served at once (connected or shaking hands); one more is refused, so that a process
/// opening connections cannot take the monitor's memory ([`WRITE_BUFFER`] each at most).
pub const MAX_VIEWERS: usize = 8;
/// A viewer that has not finished its handshake by then is dropped.
const HANDSHAKE_TIMEOUT: Duration = Duration::from_secs(5);

/// Binary opcodes of the server's messages.
mod opcode {
    /// Message Data: opcode, subscription id (u32 LE), timestamp ns (u64 LE), payload.
    pub const MESSAGE_DATA: u8 = 0x01;
    /// Time: opcode, timestamp ns (u64 LE).
    pub const TIME: u8 = 0x02;
}

/// What the server tells a viewer about itself.
#[derive(Debug, Clone)]
pub struct ServerInfo {
    /// Scenario name.
    pub scenario: String,
    /// Its seed.
    pub seed: u64,
    /// Run mode.
    pub mode: String,
}

/// One encoded message of a channel.
struct Encoded {
    ch: Channel,
    log_ns: u64,
    payload: Vec<u8>,
}

/// One message from the monitor to the server thread.
enum Frame {
    /// For the viewers subscribed now.
    Message(Encoded),
    /// For those and for every viewer that subscribes later.
    Static(Encoded),
    /// The simulated time reached, ns.
    Time(u64),
}

/// What the server did, for the run's notes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ServerCounts {
    /// Viewers that completed the handshake.
    pub viewers: u64,
    /// Handshakes refused or failed (no `foxglove.websocket.v1`, not WebSocket, too slow, more
    /// than [`MAX_VIEWERS`]).
    pub refused: u64,
    /// Message Data frames sent.
    pub sent: u64,
    /// Messages a slow viewer did not get (its write buffer was full).
    pub dropped_slow: u64,
    /// Messages the monitor had no room for in the server's queue.
    pub dropped_queue: u64,
}

/// State the monitor and the server thread share.
#[derive(Default)]
struct Shared {
    /// Bit `Channel::index()` set when some viewer subscribes to that channel.
    wanted: AtomicU32,
    /// Viewers connected.
    viewers: AtomicU32,
}

/// The monitor's side of the live server: a [`Sink`].
pub struct LiveFeed {
    tx: Option<SyncSender<Frame>>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<ServerCounts>>,
    addr: SocketAddr,
    dropped: u64,
    next_time_ns: u64,
}

impl std::fmt::Debug for LiveFeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveFeed")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

impl LiveFeed {
    /// Listen on `addr` and start the server thread.
    pub fn bind(addr: &str, info: &ServerInfo) -> Result<Self> {
        let listener = TcpListener::bind(addr)
            .with_context(|| format!("--foxglove {addr}: listening for Foxglove"))?;
        listener
            .set_nonblocking(true)
            .with_context(|| format!("--foxglove {addr}: making the listener non-blocking"))?;
        let local = listener.local_addr()?;
        let (tx, rx) = sync_channel(QUEUE);
        let shared = Arc::new(Shared::default());
        let server = Server {
            listener,
            rx,
            shared: Arc::clone(&shared),
            info: server_info(info),
            advertise: advertise(),
            pending: Vec::new(),
            viewers: Vec::new(),
            statics: Vec::new(),
            counts: ServerCounts::default(),
        };
        let thread = std::thread::Builder::new()
            .name("foxglove-server".into())
            .spawn(move || server.run())
            .context("starting the Foxglove server thread")?;
        Ok(Self {
            tx: Some(tx),
            shared,
            thread: Some(thread),
            addr: local,
            dropped: 0,
            next_time_ns: 0,
        })
    }

    /// The address served.
    pub fn address(&self) -> SocketAddr {
        self.addr
    }

    /// Send what is queued, close every viewer and stop the server; what it did.
    pub fn finish(&mut self) -> ServerCounts {
        drop(self.tx.take());
        let mut c = self
            .thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        c.dropped_queue = self.dropped;
        c
    }

    fn send(&mut self, f: Frame) {
        let Some(tx) = &self.tx else {
            return;
        };
        match tx.try_send(f) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => self.dropped += 1,
            // The server thread is gone (it panicked): nothing more to serve.
            Err(TrySendError::Disconnected(_)) => self.tx = None,
        }
    }
}

impl Drop for LiveFeed {
    fn drop(&mut self) {
        self.finish();
    }
}

impl Sink for LiveFeed {
    fn wants(&self, ch: Channel) -> bool {
        self.shared.wanted.load(Relaxed) & (1 << ch.index()) != 0
    }

    fn write(&mut self, ch: Channel, log_ns: u64, _publish_ns: u64, payload: &str) {
        if self.wants(ch) {
            let payload = payload.as_bytes().to_vec();
            self.send(Frame::Message(Encoded {
                ch,
                log_ns,
                payload,
            }));
        }
    }

    fn write_static(&mut self, ch: Channel, log_ns: u64, payload: &str) {
        let payload = payload.as_bytes().to_vec();
        self.send(Frame::Static(Encoded {
            ch,
            log_ns,
            payload,
        }));
    }

    fn time(&mut self, log_ns: u64) {
        if log_ns >= self.next_time_ns && self.shared.viewers.load(Relaxed) > 0 {
            self.next_time_ns = log_ns + TIME_EVERY_NS;
            self.send(Frame::Time(log_ns));
        }
    }
}

/// `serverInfo`, sent to every viewer first.
fn server_info(i: &ServerInfo) -> String {
    json!({
        "op": "serverInfo",
        "name": concat!("quadfdi monitor-proc ", env!("CARGO_PKG_VERSION")),
        "capabilities": ["time"],
        "supportedEncodings": [],
        "metadata": {"scenario": i.scenario, "seed": i.seed.to_string(), "mode": i.mode},
        "sessionId": format!("{}-{}", i.scenario, std::process::id()),
    })
    .to_string()
}

/// `advertise` of every channel; channel id = [`Channel::index`] + 1.
fn advertise() -> String {
    let channels: Vec<Value> = Channel::ALL
        .iter()
        .map(|ch| {
            json!({
                "id": channel_id(*ch),
                "topic": ch.topic(),
                "encoding": ENCODING,
                "schemaName": ch.schema_name(),
                "schema": ch.schema(),
                "schemaEncoding": SCHEMA_ENCODING,
            })
        })
        .collect();
    json!({"op": "advertise", "channels": channels}).to_string()
}

fn channel_id(ch: Channel) -> u32 {
    ch.index() as u32 + 1
}

fn channel_of(id: u64) -> Option<Channel> {
    let i = usize::try_from(id.checked_sub(1)?).ok()?;
    Channel::ALL.get(i).copied()
}

/// `status` at `level` (0 info, 1 warning, 2 error).
fn status(level: u8, message: &str) -> Message {
    Message::text(json!({"op": "status", "level": level, "message": message}).to_string())
}

/// Message Data of `payload` for subscription `sub`.
fn message_data(sub: u32, log_ns: u64, payload: &[u8]) -> Message {
    let mut b = Vec::with_capacity(13 + payload.len());
    b.push(opcode::MESSAGE_DATA);
    b.extend_from_slice(&sub.to_le_bytes());
    b.extend_from_slice(&log_ns.to_le_bytes());
    b.extend_from_slice(payload);
    Message::binary(b)
}

fn time_message(log_ns: u64) -> Message {
    let mut b = Vec::with_capacity(9);
    b.push(opcode::TIME);
    b.extend_from_slice(&log_ns.to_le_bytes());
    Message::binary(b)
}

/// Accepts the handshake of a viewer that offers [`SUBPROTOCOL`] and answers with it.
#[derive(Debug, Clone, Copy)]
struct Subprotocol;

impl Callback for Subprotocol {
    fn on_request(self, req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
        let offered = req
            .headers()
            .get_all("Sec-WebSocket-Protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .flat_map(|v| v.split(','))
            .any(|p| p.trim() == SUBPROTOCOL);
        if !offered {
            let mut e = ErrorResponse::new(Some(format!(
                "this server speaks the {SUBPROTOCOL} subprotocol only"
            )));
            *e.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
            return Err(e);
        }
        resp.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            tungstenite::http::HeaderValue::from_static(SUBPROTOCOL),
        );
        Ok(resp)
    }
}

type Handshake = MidHandshake<ServerHandshake<TcpStream, Subprotocol>>;

/// A viewer whose handshake is under way.
struct Pending {
    mid: Handshake,
    since: Instant,
}

/// A connected viewer and its subscriptions (subscription id, channel).
struct Viewer {
    ws: WebSocket<TcpStream>,
    subs: Vec<(u32, Channel)>,
    open: bool,
}

/// The server thread's state.
struct Server {
    listener: TcpListener,
    rx: Receiver<Frame>,
    shared: Arc<Shared>,
    info: String,
    advertise: String,
    pending: Vec<Pending>,
    viewers: Vec<Viewer>,
    statics: Vec<Encoded>,
    counts: ServerCounts,
}

impl Server {
    /// Serve until the monitor's side is dropped, then send what is left and close.
    fn run(mut self) -> ServerCounts {
        loop {
            self.accept();
            self.handshakes();
            self.requests();
            match self.rx.recv_timeout(POLL) {
                Ok(f) => {
                    self.dispatch(f);
                    while let Ok(f) = self.rx.try_recv() {
                        self.dispatch(f);
                    }
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            self.flush();
        }
        self.close();
        self.counts
    }

    fn accept(&mut self) {
        loop {
            match self.listener.accept() {
                Ok(_) if self.pending.len() + self.viewers.len() >= MAX_VIEWERS => {
                    // Dropped at once: the connection closes.
                    self.counts.refused += 1;
                }
                Ok((stream, _)) => {
                    let started = stream.set_nonblocking(true).is_ok();
                    let config = WebSocketConfig::default().max_write_buffer_size(WRITE_BUFFER);
                    match tungstenite::accept_hdr_with_config(stream, Subprotocol, Some(config)) {
                        Ok(ws) if started => self.welcome(ws),
                        Err(HandshakeError::Interrupted(mid)) if started => {
                            self.pending.push(Pending {
                                mid,
                                since: Instant::now(),
                            });
                        }
                        _ => self.counts.refused += 1,
                    }
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock => return,
                Err(_) => return,
            }
        }
    }

    fn handshakes(&mut self) {
        for p in std::mem::take(&mut self.pending) {
            match p.mid.handshake() {
                Ok(ws) => self.welcome(ws),
                Err(HandshakeError::Interrupted(mid)) if p.since.elapsed() < HANDSHAKE_TIMEOUT => {
                    self.pending.push(Pending {
                        mid,
                        since: p.since,
                    });
                }
                Err(_) => self.counts.refused += 1,
            }
        }
    }

    /// A viewer connected: tell it who we are and what we have.
    fn welcome(&mut self, ws: WebSocket<TcpStream>) {
        let mut v = Viewer {
            ws,
            subs: Vec::new(),
            open: true,
        };
        v.queue(Message::text(self.info.clone()), &mut self.counts);
        v.queue(Message::text(self.advertise.clone()), &mut self.counts);
        self.viewers.push(v);
        self.counts.viewers += 1;
        self.publish_state();
    }

    /// Read every viewer's requests; drop those that left.
    fn requests(&mut self) {
        let mut changed = false;
        for v in &mut self.viewers {
            changed |= v.read_requests(&self.statics, &mut self.counts);
        }
        let before = self.viewers.len();
        self.viewers.retain(|v| v.open);
        if changed || self.viewers.len() != before {
            self.publish_state();
        }
    }

    fn dispatch(&mut self, f: Frame) {
        match f {
            Frame::Message(m) => self.deliver(&m),
            Frame::Static(m) => {
                self.deliver(&m);
                self.statics.push(m);
            }
            Frame::Time(ns) => {
                for v in &mut self.viewers {
                    v.queue(time_message(ns), &mut self.counts);
                }
            }
        }
    }

    fn deliver(&mut self, m: &Encoded) {
        for v in &mut self.viewers {
            v.deliver(m, &mut self.counts);
        }
    }

    fn flush(&mut self) {
        for v in &mut self.viewers {
            v.flush();
        }
    }

    /// The monitor is done: close every viewer, giving each up to a second to take the rest.
    fn close(&mut self) {
        let until = Instant::now() + Duration::from_secs(1);
        for v in &mut self.viewers {
            v.ws.close(None).ok();
        }
        while Instant::now() < until && self.viewers.iter().any(|v| v.open) {
            for v in &mut self.viewers {
                v.flush();
                // Reading lets the viewer's close reply in; it ends the connection.
                v.read_requests(&[], &mut ServerCounts::default());
            }
            std::thread::sleep(POLL);
        }
    }

    /// Tell the monitor which channels anyone wants and how many viewers there are.
    fn publish_state(&self) {
        let wanted = self
            .viewers
            .iter()
            .flat_map(|v| v.subs.iter())
            .fold(0u32, |m, (_, ch)| m | 1 << ch.index());
        self.shared.wanted.store(wanted, Relaxed);
        self.shared
            .viewers
            .store(self.viewers.len() as u32, Relaxed);
    }
}

impl Viewer {
    /// Queue `m`; a full write buffer drops it (counted), a broken connection closes.
    fn queue(&mut self, m: Message, counts: &mut ServerCounts) -> bool {
        if !self.open {
            return false;
        }
        match self.ws.write(m) {
            Ok(()) => true,
            Err(tungstenite::Error::Io(e)) if e.kind() == ErrorKind::WouldBlock => true,
            Err(tungstenite::Error::WriteBufferFull(_)) => {
                counts.dropped_slow += 1;
                false
            }
            Err(_) => {
                self.open = false;
                false
            }
        }
    }

    /// One Message Data of `m` per subscription of this viewer to its channel.
    fn deliver(&mut self, m: &Encoded, counts: &mut ServerCounts) {
        for i in 0..self.subs.len() {
            let (sub, ch) = self.subs[i];
            if ch == m.ch && self.queue(message_data(sub, m.log_ns, &m.payload), counts) {
                counts.sent += 1;
            }
        }
    }

    fn flush(&mut self) {
        match self.ws.flush() {
            Ok(()) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == ErrorKind::WouldBlock => {}
            Err(_) => self.open = false,
        }
    }

    /// Take every request the viewer sent; true if its subscriptions changed.
    fn read_requests(&mut self, statics: &[Encoded], counts: &mut ServerCounts) -> bool {
        let mut changed = false;
        while self.open {
            match self.ws.read() {
                Ok(Message::Text(t)) => changed |= self.request(t.as_str(), statics, counts),
                Ok(Message::Binary(_)) => {
                    self.queue(status(1, "this server takes no client messages"), counts);
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if e.kind() == ErrorKind::WouldBlock => break,
                Err(_) => self.open = false,
            }
        }
        changed
    }

    /// One JSON request: `subscribe` or `unsubscribe` (anything else gets a warning status).
    fn request(&mut self, text: &str, statics: &[Encoded], counts: &mut ServerCounts) -> bool {
        let Ok(req) = serde_json::from_str::<Value>(text) else {
            self.queue(status(2, "a request must be a JSON object"), counts);
            return false;
        };
        match req["op"].as_str() {
            Some("subscribe") => self.subscribe(&req, statics, counts),
            Some("unsubscribe") => {
                let ids: Vec<u64> = req["subscriptionIds"]
                    .as_array()
                    .map(|a| a.iter().filter_map(Value::as_u64).collect())
                    .unwrap_or_default();
                let before = self.subs.len();
                self.subs.retain(|(s, _)| !ids.contains(&u64::from(*s)));
                self.subs.len() != before
            }
            op => {
                let m = format!("unsupported op {}", op.unwrap_or("(none)"));
                self.queue(status(1, &m), counts);
                false
            }
        }
    }

    fn subscribe(&mut self, req: &Value, statics: &[Encoded], counts: &mut ServerCounts) -> bool {
        let mut changed = false;
        for s in req["subscriptions"].as_array().into_iter().flatten() {
            let id = s["id"].as_u64().and_then(|i| u32::try_from(i).ok());
            let ch = s["channelId"].as_u64().and_then(channel_of);
            let (Some(id), Some(ch)) = (id, ch) else {
                self.queue(status(2, &format!("bad subscription {s}")), counts);
                continue;
            };
            if self.subs.iter().any(|(i, _)| *i == id) {
                self.queue(
                    status(2, &format!("subscription id {id} is in use")),
                    counts,
                );
                continue;
            }
            self.subs.push((id, ch));
            changed = true;
            for m in statics.iter().filter(|m| m.ch == ch) {
                if self.queue(message_data(id, m.log_ns, &m.payload), counts) {
                    counts.sent += 1;
                }
            }
        }
        changed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use tungstenite::client::IntoClientRequest;

    fn info() -> ServerInfo {
        ServerInfo {
            scenario: "unit".into(),
            seed: 3,
            mode: "lockstep".into(),
        }
    }

    /// A viewer of `feed` offering `protocol` (none: no Sec-WebSocket-Protocol header).
    fn viewer(
        feed: &LiveFeed,
        protocol: Option<&str>,
    ) -> tungstenite::Result<WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>> {
        let mut req = format!("ws://{}", feed.address())
            .into_client_request()
            .unwrap();
        if let Some(p) = protocol {
            req.headers_mut()
                .insert("Sec-WebSocket-Protocol", p.parse().unwrap());
        }
        tungstenite::connect(req).map(|(ws, _)| ws)
    }

    fn text(ws: &mut WebSocket<impl std::io::Read + std::io::Write>) -> Value {
        match ws.read().unwrap() {
            Message::Text(t) => serde_json::from_str(t.as_str()).unwrap(),
            m => panic!("expected text, got {m:?}"),
        }
    }

    /// The next Message Data (Time messages skipped): subscription, timestamp, payload.
    fn data(ws: &mut WebSocket<impl std::io::Read + std::io::Write>) -> (u32, u64, String) {
        loop {
            match ws.read().unwrap() {
                Message::Binary(b) if b[0] == opcode::MESSAGE_DATA => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                    let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    return (sub, t, String::from_utf8(b[13..].to_vec()).unwrap());
                }
                Message::Binary(b) if b[0] == opcode::TIME => {}
                m => panic!("expected binary, got {m:?}"),
            }
        }
    }

    fn until(cond: impl Fn() -> bool) {
        let t0 = Instant::now();
        while !cond() {
            assert!(t0.elapsed() < Duration::from_secs(5), "timed out");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    #[test]
    fn a_viewer_gets_info_channels_the_static_transform_and_what_it_subscribed_to() {
        let mut feed = LiveFeed::bind("127.0.0.1:0", &info()).unwrap();
        feed.write_static(Channel::Tf, 0, r#"{"static":true}"#);
        let mut ws = viewer(&feed, Some(SUBPROTOCOL)).unwrap();
        let i = text(&mut ws);
        assert_eq!(i["op"], "serverInfo");
        assert_eq!(i["capabilities"], json!(["time"]));
        assert_eq!(i["metadata"]["scenario"], "unit");
        let a = text(&mut ws);
        assert_eq!(a["op"], "advertise");
        assert!(!feed.wants(Channel::Health), "nobody subscribed yet");

        let health = channel_id(Channel::Health);
        let tf = channel_id(Channel::Tf);
        let sub = json!({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": health}, {"id": 8, "channelId": tf}]});
        ws.send(Message::text(sub.to_string())).unwrap();
        until(|| feed.wants(Channel::Health) && feed.wants(Channel::Tf));
        assert!(!feed.wants(Channel::Sensor));
        // The transform written before the viewer came, on its subscription.
        assert_eq!(data(&mut ws), (8, 0, r#"{"static":true}"#.into()));

        feed.write(Channel::Sensor, 1_000_000, 0, "{\"not\":\"wanted\"}");
        feed.time(1_000_000);
        feed.write(Channel::Health, 1_000_000, 5, r#"{"tick":1}"#);
        assert_eq!(data(&mut ws), (7, 1_000_000, r#"{"tick":1}"#.into()));

        let unsub = json!({"op": "unsubscribe", "subscriptionIds": [7]});
        ws.send(Message::text(unsub.to_string())).unwrap();
        until(|| !feed.wants(Channel::Health));
        let c = feed.finish();
        assert_eq!((c.viewers, c.refused, c.sent), (1, 0, 2));
        // The server closes the connection when the run ends.
        loop {
            match ws.read() {
                Ok(Message::Close(_)) | Err(_) => break,
                Ok(_) => {}
            }
        }
    }

    #[test]
    fn viewers_without_the_subprotocol_or_speaking_no_websocket_are_refused() {
        use std::io::{Read, Write};
        let mut feed = LiveFeed::bind("127.0.0.1:0", &info()).unwrap();
        match viewer(&feed, None) {
            Err(tungstenite::Error::Http(r)) => assert_eq!(r.status(), 400),
            other => panic!("expected HTTP 400, got {other:?}"),
        }
        assert!(viewer(&feed, Some("other.v1")).is_err());
        let mut raw = TcpStream::connect(feed.address()).unwrap();
        raw.write_all(b"GARBAGE\r\n\r\n").unwrap();
        let mut buf = Vec::new();
        raw.read_to_end(&mut buf).ok();
        // A well-behaved viewer still gets served after all that.
        let mut ws = viewer(&feed, Some(SUBPROTOCOL)).unwrap();
        assert_eq!(text(&mut ws)["op"], "serverInfo");
        ws.send(Message::text("not json")).unwrap();
        ws.send(Message::text(
            r#"{"op":"subscribe","subscriptions":[{"id":1,"channelId":99}]}"#,
        ))
        .unwrap();
        assert_eq!(text(&mut ws)["op"], "advertise");
        assert_eq!(text(&mut ws)["level"], 2, "bad JSON is an error status");
        assert_eq!(
            text(&mut ws)["level"],
            2,
            "an unknown channel is an error status"
        );
        let c = feed.finish();
        assert_eq!((c.viewers, c.refused), (1, 3));
    }

    #[test]
    fn more_viewers_than_the_cap_are_refused_and_the_rest_still_served() {
        let mut feed = LiveFeed::bind("127.0.0.1:0", &info()).unwrap();
        let mut kept: Vec<_> = (0..MAX_VIEWERS)
            .map(|_| viewer(&feed, Some(SUBPROTOCOL)).unwrap())
            .collect();
        assert!(viewer(&feed, Some(SUBPROTOCOL)).is_err(), "one too many");
        for ws in &mut kept {
            assert_eq!(text(ws)["op"], "serverInfo");
        }
        let c = feed.finish();
        assert_eq!((c.viewers, c.refused), (MAX_VIEWERS as u64, 1));
    }

    #[test]
    fn channel_ids_start_at_one_and_name_every_channel() {
        for ch in Channel::ALL {
            assert_eq!(channel_of(u64::from(channel_id(ch))), Some(ch));
        }
        assert_eq!(channel_of(0), None);
        assert_eq!(channel_of(Channel::ALL.len() as u64 + 1), None);
    }

    #[test]
    fn message_data_is_opcode_subscription_time_payload_little_endian() {
        let Message::Binary(b) = message_data(0x0102_0304, 0x1122_3344_5566_7788, b"{}") else {
            panic!("binary");
        };
        assert_eq!(
            &b[..],
            &[
                1, 4, 3, 2, 1, 0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11, b'{', b'}'
            ]
        );
    }

    #[test]
    fn the_advertisement_lists_every_topic_with_its_json_schema() {
        let a: Value = serde_json::from_str(&advertise()).unwrap();
        let chans = a["channels"].as_array().unwrap();
        assert_eq!(chans.len(), Channel::ALL.len());
        for (c, ch) in chans.iter().zip(Channel::ALL) {
            assert_eq!(c["topic"], ch.topic());
            assert_eq!(c["encoding"], "json");
            assert_eq!(c["schemaEncoding"], "jsonschema");
            let schema: Value = serde_json::from_str(c["schema"].as_str().unwrap()).unwrap();
            assert_eq!(schema["type"], "object", "{}", ch.topic());
        }
    }
}
