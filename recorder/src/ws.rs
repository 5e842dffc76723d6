//! The live view: a Foxglove WebSocket server with the recording's topics and schemas
//! ([`crate::topics`]), so Foxglove or Lichtblick ("Open connection -> Foxglove WebSocket")
//! shows a run while it runs, with the shipped layout.
//!
//! The tick loop only [`offer`](LiveServer::offer)s each frame to a short queue; a thread
//! of its own turns frames into messages with the same [`TopicStream`] as the file and hands
//! them to the SDK, whose async runtime runs on its own threads. When the queue is full the
//! oldest frame is dropped and counted, so a slow or absent viewer never holds a run back and
//! the viewer always gets the newest frames. `/world/static` is latched: sent again to every
//! client that subscribes to it, also mid-run. With [`FinalState::Keep`] every topic is
//! latched, so after the run [`hold`](LiveServer::hold) serves its final state to viewers
//! that connect late. The SDK's server listens on a local port behind a [`Shim`] on the
//! public address, which accepts both names of the subprotocol.

use crate::info::WorldInfo;
use crate::recording::RecordOptions;
use crate::stream::TopicStream;
use crate::topics::{Outlet, Topic};
use crate::writer::WriteError;
use crate::ws_shim::Shim;
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, WebSocketServerHandle};
use serde::{Deserialize, Serialize};
use shared_types::frame::{FrameHeader, RobotFrame};
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::Duration;

/// The default address of `--live`.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Frames waiting for the live thread: at 100 Hz, 0.64 s of simulated time.
const QUEUE_FRAMES: usize = 64;
/// How long the end of a run waits for the SDK to close its connections.
const CLOSE_WAIT: Duration = Duration::from_secs(2);
/// How often [`LiveServer::hold`] looks at its stop condition.
const HOLD_POLL: Duration = Duration::from_millis(50);

/// What the live view did (the summary's `live`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LiveReport {
    /// `ws://HOST:PORT` it served on (the port chosen when asked for port 0).
    pub addr: String,
    /// Client connections during the run.
    pub clients: u64,
    /// Frames turned into messages for the clients.
    pub frames_sent: u64,
    /// Frames dropped because the live side had not taken the ones before.
    pub dropped: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum LiveServeError {
    #[error("cannot serve the live view on {addr}: {cause}")]
    Bind {
        addr: SocketAddr,
        #[source]
        cause: std::io::Error,
    },
    #[error("cannot start the live view on {addr}: {cause}")]
    Start { addr: SocketAddr, cause: String },
}

struct Frame {
    header: FrameHeader,
    robots: Vec<RobotFrame>,
}

#[derive(Default)]
struct QueueState {
    frames: VecDeque<Frame>,
    /// Frame buffers the live thread is done with, for the next frames: no allocation per tick.
    spare: Vec<Vec<RobotFrame>>,
    closed: bool,
    dropped: u64,
}

/// The bounded queue between the tick loop and the live thread.
#[derive(Default)]
struct Queue {
    state: Mutex<QueueState>,
    ready: Condvar,
}

impl Queue {
    fn lock(&self) -> MutexGuard<'_, QueueState> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Never waits for the live thread: a full queue loses its oldest frame.
    fn push(&self, header: &FrameHeader, robots: &[RobotFrame]) {
        let mut s = self.lock();
        let mut buf = if s.frames.len() >= QUEUE_FRAMES {
            s.dropped += 1;
            s.frames.pop_front().map(|f| f.robots).unwrap_or_default()
        } else {
            s.spare.pop().unwrap_or_default()
        };
        buf.clear();
        buf.extend_from_slice(robots);
        s.frames.push_back(Frame {
            header: *header,
            robots: buf,
        });
        drop(s);
        self.ready.notify_one();
    }

    /// The next frame; `None` once closed and empty.
    fn pop(&self) -> Option<Frame> {
        let mut s = self.lock();
        loop {
            if let Some(f) = s.frames.pop_front() {
                return Some(f);
            }
            if s.closed {
                return None;
            }
            s = self.ready.wait(s).unwrap_or_else(|e| e.into_inner());
        }
    }

    fn recycle(&self, robots: Vec<RobotFrame>) {
        self.lock().spare.push(robots);
    }

    fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_all();
    }
}

/// What the live view keeps once the run's frames are sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FinalState {
    /// Nothing: `finish` closes the connections (`--live`).
    Close,
    /// The last message of every snapshot topic, for [`LiveServer::hold`] (`--live-hold`).
    Keep,
}

/// The last message (log time, bytes) of each latched topic, for clients that subscribe
/// later: `/world/static` and `/events/recent` (the events so far) always, with
/// [`FinalState::Keep`] every topic but `/events`.
/// Those messages are complete snapshots of their topics, so the last ones are the whole
/// current state; an event is one event, and an old one is no state.
struct Latch {
    all: bool,
    last: Mutex<[Option<Latched>; Topic::ALL.len()]>,
}

/// A latched message: its log time and bytes.
type Latched = (u64, Vec<u8>);

impl Latch {
    fn new(keep: FinalState) -> Self {
        Self {
            all: keep == FinalState::Keep,
            last: Mutex::default(),
        }
    }

    fn latches(&self, topic: Topic) -> bool {
        topic == Topic::World
            || topic == Topic::RecentEvents
            || (self.all && topic != Topic::Events)
    }

    /// Keeps `data` as the topic's last message, reusing the buffer of the one before.
    fn keep(&self, topic: Topic, log_time: u64, data: &[u8]) {
        if !self.latches(topic) {
            return;
        }
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        let (t, buf) = last[topic as usize].get_or_insert_with(Default::default);
        *t = log_time;
        buf.clear();
        buf.extend_from_slice(data);
    }

    fn last(&self, topic: Topic) -> Option<Latched> {
        self.last.lock().unwrap_or_else(|e| e.into_inner())[topic as usize].clone()
    }
}

/// The SDK's channels as an [`Outlet`]: a message nobody subscribed to and nobody latches is
/// not even built.
struct WsOutlet {
    channels: Vec<Arc<RawChannel>>,
    latch: Arc<Latch>,
}

impl Outlet for WsOutlet {
    fn wants(&self, topic: Topic) -> bool {
        self.latch.latches(topic) || self.channels[topic as usize].has_sinks()
    }

    fn write(&mut self, topic: Topic, log_time: u64, data: &[u8]) -> Result<(), WriteError> {
        self.latch.keep(topic, log_time, data);
        self.channels[topic as usize].log_with_meta(data, PartialMetadata::with_log_time(log_time));
        Ok(())
    }
}

/// Counts connections and re-sends a latched topic's last message to each new subscriber.
struct Listener {
    channels: Vec<Arc<RawChannel>>,
    latch: Arc<Latch>,
    clients: Arc<AtomicU64>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        let Some(i) = self.channels.iter().position(|c| c.id() == channel.id()) else {
            return;
        };
        if let Some((t, data)) = self.latch.last(Topic::ALL[i]) {
            let meta = PartialMetadata::with_log_time(t);
            self.channels[i].log_with_meta_to_sink(&data, meta, client.sink_id());
        }
    }

    fn on_client_connect(&self) {
        self.clients.fetch_add(1, Ordering::Relaxed);
    }
}

/// A running live view; [`finish`](Self::finish) ends it.
pub struct LiveServer {
    queue: Arc<Queue>,
    thread: Option<JoinHandle<()>>,
    server: Option<WebSocketServerHandle>,
    shim: Shim,
    clients: Arc<AtomicU64>,
    /// Frames the live thread turned into messages.
    sent: Arc<AtomicU64>,
    /// The SDK's server holds its context weakly: it lives as long as the view.
    _ctx: Arc<Context>,
}

fn channels(ctx: &Arc<Context>) -> Result<Vec<Arc<RawChannel>>, String> {
    Topic::ALL
        .iter()
        .map(|t| {
            let s = t.schema();
            ctx.channel_builder(t.name())
                .message_encoding(t.message_encoding())
                .schema(Schema::new(s.name, s.encoding, s.data))
                .build_raw()
                .map_err(|e| format!("channel {}: {e}", t.name()))
        })
        .collect()
}

impl LiveServer {
    /// Binds `addr` (port 0: any free port), advertises the topics and starts the live
    /// thread, which writes `/world/static` at once.
    pub fn start(
        addr: SocketAddr,
        info: WorldInfo,
        opts: &RecordOptions,
        keep: FinalState,
    ) -> Result<Self, LiveServeError> {
        let start_err = |cause: String| LiveServeError::Start { addr, cause };
        let ctx = Context::new();
        let chans = channels(&ctx).map_err(start_err)?;
        let latch = Arc::new(Latch::new(keep));
        let clients = Arc::new(AtomicU64::new(0));
        let listener = Listener {
            channels: chans.clone(),
            latch: Arc::clone(&latch),
            clients: Arc::clone(&clients),
        };
        let server = ctx
            .websocket_server()
            .name(format!("rendezvous {}", info.scenario))
            .bind("127.0.0.1", 0)
            .listener(Arc::new(listener))
            .start_blocking()
            .map_err(|e| start_err(e.to_string()))?;
        let backend = SocketAddr::from(([127, 0, 0, 1], server.port()));
        let shim =
            Shim::start(addr, backend).map_err(|cause| LiveServeError::Bind { addr, cause })?;
        let queue = Arc::new(Queue::default());
        let mut stream = TopicStream::new(info, opts);
        let mut out = WsOutlet {
            channels: chans,
            latch,
        };
        let (q, sent) = (Arc::clone(&queue), Arc::new(AtomicU64::new(0)));
        let counted = Arc::clone(&sent);
        let thread = std::thread::Builder::new()
            .name("live-view".into())
            .spawn(move || {
                let _ = stream.static_world(&mut out);
                while let Some(f) = q.pop() {
                    // The outlet cannot fail; a frame out of order is skipped.
                    let _ = stream.frame(&f.header, &f.robots, &mut out);
                    counted.fetch_add(1, Ordering::Relaxed);
                    q.recycle(f.robots);
                }
            })
            .map_err(|e| start_err(e.to_string()))?;
        Ok(Self {
            queue,
            thread: Some(thread),
            server: Some(server),
            shim,
            clients,
            sent,
            _ctx: ctx,
        })
    }

    /// Where clients connect.
    pub fn addr(&self) -> SocketAddr {
        self.shim.addr()
    }

    /// Offers one tick's frame; never waits for the viewer.
    pub fn offer(&self, header: &FrameHeader, robots: &[RobotFrame]) {
        self.queue.push(header, robots);
    }

    /// Sends what is queued, closes the connections and reports.
    pub fn finish(mut self) -> LiveReport {
        self.drain();
        self.close();
        self.report()
    }

    /// What the live view did so far.
    pub fn report(&self) -> LiveReport {
        LiveReport {
            addr: format!("ws://{}", self.addr()),
            clients: self.clients.load(Ordering::Relaxed),
            frames_sent: self.sent.load(Ordering::Relaxed),
            dropped: self.queue.lock().dropped,
        }
    }

    /// After the run: sends what is queued, then keeps serving the final state (the latched
    /// last message of every topic, with [`FinalState::Keep`]) to viewers that connect,
    /// until `stop` says so or `at_most` has passed; then closes and reports.
    pub fn hold(mut self, stop: &dyn Fn() -> bool, at_most: Option<Duration>) -> LiveReport {
        self.drain();
        let start = std::time::Instant::now();
        while !stop() && at_most.is_none_or(|d| start.elapsed() < d) {
            std::thread::sleep(HOLD_POLL);
        }
        self.close();
        self.report()
    }

    /// Ends the frame queue and waits until the live thread has sent every queued frame
    /// (the run is over: nothing more will be offered).
    pub fn drain(&mut self) {
        self.queue.close();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl LiveServer {
    /// Stops the SDK's server, waiting at most [`CLOSE_WAIT`] for its connections to close
    /// (a client that stopped reading is not waited for), then stops accepting.
    fn close(&mut self) {
        if let Some(s) = self.server.take() {
            let (done, wait) = std::sync::mpsc::channel();
            let shutdown = s.stop();
            std::thread::spawn(move || {
                shutdown.wait_blocking();
                let _ = done.send(());
            });
            let _ = wait.recv_timeout(CLOSE_WAIT);
        }
        self.shim.stop();
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.drain();
        self.close();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(tick: u64) -> FrameHeader {
        FrameHeader {
            tick,
            ..FrameHeader::default()
        }
    }

    #[test]
    fn a_full_queue_drops_its_oldest_frames_and_counts_them() {
        let q = Queue::default();
        let robots = [RobotFrame::default(); 3];
        for tick in 0..100 {
            q.push(&header(tick), &robots);
        }
        assert_eq!(q.lock().dropped, 100 - QUEUE_FRAMES as u64);
        q.close();
        let ticks: Vec<u64> = std::iter::from_fn(|| q.pop())
            .map(|f| f.header.tick)
            .collect();
        let newest: Vec<u64> = (100 - QUEUE_FRAMES as u64..100).collect();
        assert_eq!(ticks, newest, "the newest frames are kept, in order");
    }

    #[test]
    fn the_latch_keeps_the_last_message_of_the_topics_it_latches() {
        let close = Latch::new(FinalState::Close);
        close.keep(Topic::Tf, 5, b"tf");
        close.keep(Topic::World, 1, b"world");
        close.keep(Topic::World, 2, b"w2");
        assert_eq!(
            close.last(Topic::Tf),
            None,
            "only /world/static while running"
        );
        assert_eq!(close.last(Topic::World), Some((2, b"w2".to_vec())));
        let keep = Latch::new(FinalState::Keep);
        for (t, data) in [(1, &b"first"[..]), (2, b"last")] {
            keep.keep(Topic::Markers, t, data);
        }
        assert_eq!(keep.last(Topic::Markers), Some((2, b"last".to_vec())));
        assert!(
            Topic::ALL
                .iter()
                .all(|&t| keep.latches(t) == (t != Topic::Events))
        );
        keep.keep(Topic::Events, 3, b"an event");
        assert_eq!(keep.last(Topic::Events), None, "an old event is no state");
    }

    #[test]
    fn a_taken_address_is_a_bind_error_naming_it() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = taken.local_addr().unwrap();
        let info: WorldInfo = serde_json::from_value(serde_json::json!({
            "scenario": "t", "description": "", "bounds": [[0.0, 0.0], [1.0, 1.0]], "dt": 0.01,
            "seed": 0, "robots": 1, "radius": 0.5, "safe_distance": 1.0, "sensing_range": 2.0,
            "rendezvous": [0.5, 0.5], "reach_radius": 1.0, "controller": "nsb",
            "circulation": "paper", "obstacles": [], "settings": {}
        }))
        .unwrap();
        let err = match LiveServer::start(addr, info, &RecordOptions::default(), FinalState::Close)
        {
            Err(e) => e,
            Ok(_) => panic!("bound a taken address"),
        };
        assert!(matches!(err, LiveServeError::Bind { addr: a, .. } if a == addr));
        assert!(
            err.to_string()
                .starts_with(&format!("cannot serve the live view on {addr}: "))
        );
    }
}
