//! A [`Recording`] written on a thread of its own, so the tick only copies its frame.
//!
//! Why: at 1,024 robots, turning one frame into messages and compressing them takes
//! milliseconds (the `/robots/state` JSON, the markers, zstd), which a 10-ms realtime tick
//! cannot pay; on the tick path it made 15-22% of the ticks of a 100-Hz run late. Here the
//! tick copies its frame into a free buffer of a bounded pool ([`pool_frames`] buffers, each
//! allocated once at the start: nothing is allocated per tick) and hands it to the thread,
//! which encodes, compresses and writes.
//!
//! When the thread falls behind and no buffer is free, [`Behind`] decides: a realtime run
//! drops the frame (the gap in the ticks is counted, the report's `dropped`), a lockstep run
//! waits for a buffer, so it never drops and records what it recorded on the tick path. The
//! last frame of a run is never dropped. The pool holds at most a fraction of a second of
//! frames, and the file is flushed every second as before, so a crash loses little more
//! than it did.

use crate::recording::Recording;
use crate::writer::WriteError;
use shared_types::frame::{FrameHeader, RobotFrame};
use std::sync::mpsc::{Receiver, SyncSender, TryRecvError, sync_channel};
use std::thread::JoinHandle;

/// Memory the pool of frame buffers may take.
const POOL_BYTES: usize = 8 << 20;

/// What the tick does when no frame buffer is free.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Behind {
    /// Drop the frame, counted (realtime: the run keeps its time).
    Drop,
    /// Wait for the recording thread (lockstep: nothing is dropped).
    Wait,
}

/// Frame buffers in the pool for `robots` robots: as many as fit in 8 MiB, between 4 and
/// 32 (a frame is 392 bytes per robot: at 1,024 robots 20, 0.2 s at 100 Hz; at 10 robots 32).
pub fn pool_frames(robots: usize) -> usize {
    (POOL_BYTES / (std::mem::size_of::<RobotFrame>() * robots.max(1))).clamp(4, 32)
}

struct Frame {
    header: FrameHeader,
    robots: Vec<RobotFrame>,
}

/// What the thread hands its frames to: a [`Recording`] (a test's writer elsewhere).
pub trait FrameWriter: Send + 'static {
    fn frame(&mut self, h: &FrameHeader, robots: &[RobotFrame]) -> Result<(), WriteError>;
}

impl FrameWriter for Recording {
    fn frame(&mut self, h: &FrameHeader, robots: &[RobotFrame]) -> Result<(), WriteError> {
        Recording::frame(self, h, robots)
    }
}

/// A recording fed from the tick loop and written on its own thread.
///
/// Frames go to the thread and buffers come back through two bounded channels, each as
/// long as the pool, so a hand-off never waits for room and the tick takes no lock the
/// thread could hold while it is preempted: a busy machine that deschedules the (lower
/// priority) thread cannot stall the tick.
pub struct ThreadedRecording<W: FrameWriter = Recording> {
    frames: Option<SyncSender<Frame>>,
    free: Receiver<Vec<RobotFrame>>,
    thread: Option<JoinHandle<Result<W, WriteError>>>,
    behind: Behind,
}

/// The error of a thread that panicked instead of returning one.
fn panicked() -> WriteError {
    WriteError::Io(std::io::Error::other("the recording thread panicked"))
}

/// The error of a thread that is gone without one (already reported).
fn stopped() -> WriteError {
    WriteError::Io(std::io::Error::other("the recording thread stopped"))
}

/// Puts the calling thread in the idle scheduling class (`SCHED_IDLE`; nice 10 where that is
/// refused): it runs on what the tick and other work leave of the cores and never preempts
/// the tick when a frame wakes it. With nice 10 alone, each wake-up at 20 Hz could take the
/// tick's core for a time slice (the record stage's p99 was 2.5 ms, at 100 Hz 0.17 ms).
fn yield_to_the_tick() {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: plain system calls on the calling thread (pid 0 / its own tid); `param` lives
    // across the call.
    unsafe {
        if libc::sched_setscheduler(0, libc::SCHED_IDLE, &param) != 0 {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::setpriority(libc::PRIO_PROCESS, tid, 10);
        }
    }
}

impl<W: FrameWriter> ThreadedRecording<W> {
    /// Starts the thread that writes `rec`; `robots` sizes the pool's buffers.
    pub fn start(rec: W, robots: usize, behind: Behind) -> Result<Self, WriteError> {
        let k = pool_frames(robots);
        let (frames, queued) = sync_channel::<Frame>(k);
        let (give_back, free) = sync_channel::<Vec<RobotFrame>>(k);
        for _ in 0..k {
            let _ = give_back.send(Vec::with_capacity(robots));
        }
        let thread = std::thread::Builder::new()
            .name("recording".into())
            .spawn(move || write_frames(rec, &queued, &give_back, behind))?;
        Ok(Self {
            frames: Some(frames),
            free,
            thread: Some(thread),
            behind,
        })
    }

    /// A free buffer: at once, or, with none free, `None` ([`Behind::Drop`], never for the
    /// last frame) or the next one the thread gives back ([`Behind::Wait`]).
    fn buffer(&mut self, last: bool) -> Result<Option<Vec<RobotFrame>>, WriteError> {
        match self.free.try_recv() {
            Ok(b) => return Ok(Some(b)),
            Err(TryRecvError::Disconnected) => return Err(self.join_error()),
            Err(TryRecvError::Empty) if self.behind == Behind::Drop && !last => {
                return Ok(None);
            }
            Err(TryRecvError::Empty) => {}
        }
        match self.free.recv() {
            Ok(b) => Ok(Some(b)),
            Err(_) => Err(self.join_error()),
        }
    }

    /// Hands one tick's frame to the thread: copied into a free buffer, or, with none free,
    /// dropped ([`Behind::Drop`], never the last frame) or waited for ([`Behind::Wait`]).
    /// A dropped frame is a gap in the ticks the recording gets, which counts it (the
    /// report's `dropped`). An error the thread stopped on is returned here, at the next frame.
    pub fn frame(&mut self, h: &FrameHeader, robots: &[RobotFrame]) -> Result<(), WriteError> {
        let Some(mut buf) = self.buffer(h.last != 0)? else {
            return Ok(());
        };
        buf.clear();
        buf.extend_from_slice(robots);
        let frame = Frame {
            header: *h,
            robots: buf,
        };
        // Never full: there are no more buffers than the channel holds.
        match self.frames.as_ref().map(|f| f.try_send(frame)) {
            Some(Ok(())) => Ok(()),
            _ => Err(self.join_error()),
        }
    }

    fn join_error(&mut self) -> WriteError {
        self.stop().err().unwrap_or_else(stopped)
    }

    /// Waits until every frame handed over is written; the writer back.
    pub fn join(mut self) -> Result<W, WriteError> {
        self.stop()
    }

    /// Closes the queue and waits for the thread: its writer, or why it ended (`stopped`
    /// when it was already joined).
    fn stop(&mut self) -> Result<W, WriteError> {
        self.frames = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(panicked()),
            None => Err(stopped()),
        }
    }
}

impl<W: FrameWriter> Drop for ThreadedRecording<W> {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

/// The thread: every frame handed over, written in order, its buffer given back; it ends
/// when the sender is dropped and the queue is empty, or at the first error.
fn write_frames<W: FrameWriter>(
    mut rec: W,
    queued: &Receiver<Frame>,
    give_back: &SyncSender<Vec<RobotFrame>>,
    behind: Behind,
) -> Result<W, WriteError> {
    if behind == Behind::Drop {
        yield_to_the_tick();
    }
    while let Ok(f) = queued.recv() {
        rec.frame(&f.header, &f.robots)?;
        let _ = give_back.send(f.robots);
    }
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;

    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::Duration;

    /// Notes the ticks it writes; each write waits until `open`.
    struct Gated {
        open: Arc<AtomicBool>,
        ticks: Vec<u64>,
    }

    impl FrameWriter for Gated {
        fn frame(&mut self, h: &FrameHeader, _: &[RobotFrame]) -> Result<(), WriteError> {
            while !self.open.load(Ordering::SeqCst) {
                std::thread::sleep(Duration::from_millis(1));
            }
            self.ticks.push(h.tick);
            Ok(())
        }
    }

    /// Opens `gate` in 50 ms, from another thread.
    fn open_soon(gate: &Arc<AtomicBool>) -> std::thread::JoinHandle<()> {
        let gate = Arc::clone(gate);
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            gate.store(true, Ordering::SeqCst);
        })
    }

    fn header(tick: u64, last: bool) -> FrameHeader {
        FrameHeader {
            tick,
            last: u32::from(last),
            ..FrameHeader::default()
        }
    }

    fn gated(behind: Behind) -> (ThreadedRecording<Gated>, Arc<AtomicBool>) {
        let gate = Arc::new(AtomicBool::new(false));
        let w = Gated {
            open: Arc::clone(&gate),
            ticks: Vec::new(),
        };
        (ThreadedRecording::start(w, 3, behind).unwrap(), gate)
    }

    #[test]
    fn the_pool_holds_a_fifth_of_a_second_of_a_1024_robot_run_at_100_hz() {
        assert_eq!(std::mem::size_of::<RobotFrame>(), 392);
        assert_eq!(pool_frames(1024), 20);
        assert_eq!((pool_frames(10), pool_frames(100_000)), (32, 4));
    }

    /// With the thread held up, the frames beyond the pool are dropped (a gap in the ticks
    /// written); the last frame waits for a buffer and gets in.
    #[test]
    fn a_thread_behind_drops_frames_but_never_the_last() {
        let (mut t, gate) = gated(Behind::Drop);
        let robots = [RobotFrame::default(); 3];
        let pool = pool_frames(3) as u64;
        // The gate is shut: every buffer is queued or being written, and the 5 frames
        // beyond the pool return at once, dropped.
        for k in 0..pool + 5 {
            t.frame(&header(k, false), &robots).unwrap();
        }
        let releaser = open_soon(&gate);
        t.frame(&header(pool + 5, true), &robots).unwrap();
        releaser.join().unwrap();
        let w = t.join().unwrap();
        let mut want: Vec<u64> = (0..pool).collect();
        want.push(pool + 5);
        assert_eq!(w.ticks, want);
    }

    /// Waiting drops nothing however long the thread is held up.
    #[test]
    fn a_waiting_run_loses_no_frame() {
        let (mut t, gate) = gated(Behind::Wait);
        let robots = [RobotFrame::default(); 3];
        let releaser = open_soon(&gate);
        for k in 0..200 {
            t.frame(&header(k, k == 199), &robots).unwrap();
        }
        releaser.join().unwrap();
        assert_eq!(t.join().unwrap().ticks, (0..200).collect::<Vec<_>>());
    }

    /// A write error stops the thread; the next frame returns it, and nothing hangs.
    #[test]
    fn a_write_error_reaches_the_tick() {
        struct Failing;
        impl FrameWriter for Failing {
            fn frame(&mut self, _: &FrameHeader, _: &[RobotFrame]) -> Result<(), WriteError> {
                Err(WriteError::Io(std::io::Error::other("disk full")))
            }
        }
        let mut t = ThreadedRecording::start(Failing, 3, Behind::Wait).unwrap();
        let robots = [RobotFrame::default(); 3];
        let mut err = None;
        for k in 0..1000 {
            if let Err(e) = t.frame(&header(k, false), &robots) {
                err = Some(e);
                break;
            }
        }
        let e = err.expect("the error came back");
        assert!(e.to_string().contains("disk full"), "{e}");
    }
}
