//! The live view: a Foxglove WebSocket server with the recording's topics and schemas
//! ([`crate::topics`]), so Foxglove or Lichtblick ("Open connection -> Foxglove WebSocket")
//! shows a run while it runs, with the shipped layout.
//!
//! The tick loop only [`offer`](LiveServer::offer)s each frame to a short queue; a thread
//! of its own turns frames into messages with the same [`TopicStream`] as the file and hands
//! them to the SDK, whose async runtime runs on its own threads. When the queue is full the
//! oldest frame is dropped and counted, so a slow or absent viewer never holds a run back and
//! the viewer always gets the newest frames. `/world/static` is latched: sent again to every
//! client that subscribes to it, also mid-run. The SDK's server listens on a local port
//! behind a [`Shim`] on the public address, which accepts both names of the subprotocol.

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

/// The last `/world/static` message, for clients that subscribe later.
type Latch = Arc<Mutex<Option<(u64, Vec<u8>)>>>;

/// The SDK's channels as an [`Outlet`]: a message nobody subscribed to is not even built.
struct WsOutlet {
    channels: Vec<Arc<RawChannel>>,
    latch: Latch,
}

impl Outlet for WsOutlet {
    fn wants(&self, topic: Topic) -> bool {
        topic == Topic::World || self.channels[topic as usize].has_sinks()
    }

    fn write(&mut self, topic: Topic, log_time: u64, data: &[u8]) -> Result<(), WriteError> {
        if topic == Topic::World {
            let mut l = self.latch.lock().unwrap_or_else(|e| e.into_inner());
            *l = Some((log_time, data.to_vec()));
        }
        self.channels[topic as usize].log_with_meta(data, PartialMetadata::with_log_time(log_time));
        Ok(())
    }
}

/// Counts connections and re-sends the latched `/world/static` to each new subscriber.
struct Listener {
    world: Arc<RawChannel>,
    latch: Latch,
    clients: Arc<AtomicU64>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.id() != self.world.id() {
            return;
        }
        let latched = self.latch.lock().unwrap_or_else(|e| e.into_inner()).clone();
        if let Some((t, data)) = latched {
            let meta = PartialMetadata::with_log_time(t);
            self.world
                .log_with_meta_to_sink(&data, meta, client.sink_id());
        }
    }

    fn on_client_connect(&self) {
        self.clients.fetch_add(1, Ordering::Relaxed);
    }
}

/// A running live view; [`finish`](Self::finish) ends it.
pub struct LiveServer {
    queue: Arc<Queue>,
    thread: Option<JoinHandle<u64>>,
    server: Option<WebSocketServerHandle>,
    shim: Shim,
    clients: Arc<AtomicU64>,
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
    ) -> Result<Self, LiveServeError> {
        let start_err = |cause: String| LiveServeError::Start { addr, cause };
        let ctx = Context::new();
        let chans = channels(&ctx).map_err(start_err)?;
        let latch = Latch::default();
        let clients = Arc::new(AtomicU64::new(0));
        let listener = Listener {
            world: Arc::clone(&chans[Topic::World as usize]),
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
        let q = Arc::clone(&queue);
        let thread = std::thread::Builder::new()
            .name("live-view".into())
            .spawn(move || {
                let _ = stream.static_world(&mut out);
                let mut sent = 0;
                while let Some(f) = q.pop() {
                    // The outlet cannot fail; a frame out of order is skipped.
                    let _ = stream.frame(&f.header, &f.robots, &mut out);
                    sent += 1;
                    q.recycle(f.robots);
                }
                sent
            })
            .map_err(|e| start_err(e.to_string()))?;
        Ok(Self {
            queue,
            thread: Some(thread),
            server: Some(server),
            shim,
            clients,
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
        self.queue.close();
        let sent = self.thread.take().and_then(|t| t.join().ok()).unwrap_or(0);
        self.close();
        LiveReport {
            addr: format!("ws://{}", self.addr()),
            clients: self.clients.load(Ordering::Relaxed),
            frames_sent: sent,
            dropped: self.queue.lock().dropped,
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
        self.queue.close();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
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
        let err = match LiveServer::start(addr, info, &RecordOptions::default()) {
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
