//! Both names of the Foxglove WebSocket subprotocol on one port.
//!
//! The `foxglove` SDK's server (0.30) accepts only `foxglove.sdk.v1`; Lichtblick up to 1.10
//! and the npm `@foxglove/ws-protocol` client offer `foxglove.websocket.v1`, the same protocol
//! under its former name (foxglove/ros-foxglove-bridge#382, lichtblick-suite/lichtblick#819).
//! The shim listens on the public address, renames the offered subprotocol in the upgrade
//! request when a client offers only the old name, renames it back in the answer, and then
//! copies bytes both ways between the client and the SDK's server on a local port. It never
//! buffers more than the sockets do, so a client that stops reading still fills up and the
//! SDK drops its oldest messages for that client alone.

use std::io::{self, Read, Write};
use std::net::{Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

const OLD: &str = "foxglove.websocket.v1";
const NEW: &str = "foxglove.sdk.v1";
/// Longest HTTP upgrade request or answer read before giving up on a connection.
const MAX_HEAD: usize = 16 << 10;
/// How often the accept loop looks whether it should stop.
const POLL: Duration = Duration::from_millis(20);

pub struct Shim {
    addr: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Shim {
    /// Listens on `public` (port 0: any free port) and forwards to the SDK at `backend`.
    pub fn start(public: SocketAddr, backend: SocketAddr) -> io::Result<Self> {
        let listener = TcpListener::bind(public)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("live-accept".into())
            .spawn(move || accept_loop(&listener, backend, &s))?;
        Ok(Self {
            addr,
            stop,
            thread: Some(thread),
        })
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops accepting; connections end when the SDK's server closes them.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Shim {
    fn drop(&mut self) {
        self.stop();
    }
}

fn accept_loop(listener: &TcpListener, backend: SocketAddr, stop: &AtomicBool) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((conn, _)) => {
                let _ = std::thread::Builder::new()
                    .name("live-conn".into())
                    .spawn(move || {
                        let _ = forward(conn, backend);
                    });
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => std::thread::sleep(POLL),
            Err(_) => std::thread::sleep(POLL),
        }
    }
}

/// One connection: the handshake with the name translated, then bytes both ways.
fn forward(mut client: TcpStream, backend: SocketAddr) -> io::Result<()> {
    client.set_nonblocking(false)?;
    let _ = client.set_nodelay(true);
    let mut server = TcpStream::connect(backend)?;
    let _ = server.set_nodelay(true);
    let (head, rest) = read_head(&mut client)?;
    let old_only = offers(&head, OLD) && !offers(&head, NEW);
    // A head and the bytes after it, its protocol renamed `from` -> `to` for an old client.
    let pass = |to_peer: &mut TcpStream, head: &str, rest: &[u8], from: &str, to: &str| {
        let head = if old_only {
            rename_protocol(head, from, to)
        } else {
            head.to_string()
        };
        to_peer.write_all(head.as_bytes())?;
        to_peer.write_all(rest)
    };
    pass(&mut server, &head, &rest, OLD, NEW)?;
    let (answer, rest) = read_head(&mut server)?;
    pass(&mut client, &answer, &rest, NEW, OLD)?;
    let (mut c_read, mut s_write) = (client.try_clone()?, server.try_clone()?);
    let up = std::thread::spawn(move || {
        let _ = io::copy(&mut c_read, &mut s_write);
        let _ = s_write.shutdown(Shutdown::Write);
    });
    let _ = io::copy(&mut server, &mut client);
    let _ = client.shutdown(Shutdown::Both);
    let _ = server.shutdown(Shutdown::Both);
    let _ = up.join();
    Ok(())
}

/// Reads an HTTP head (up to the blank line); returns it and whatever came after it.
fn read_head(s: &mut TcpStream) -> io::Result<(String, Vec<u8>)> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let rest = buf.split_off(end + 4);
            let head = String::from_utf8(buf)
                .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "HTTP head not UTF-8"))?;
            return Ok((head, rest));
        }
        if buf.len() > MAX_HEAD {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "HTTP head too long",
            ));
        }
        let n = s.read(&mut chunk)?;
        if n == 0 {
            return Err(io::ErrorKind::UnexpectedEof.into());
        }
        buf.extend_from_slice(&chunk[..n]);
    }
}

fn is_protocol_line(line: &str) -> bool {
    line.split_once(':')
        .is_some_and(|(name, _)| name.trim().eq_ignore_ascii_case("sec-websocket-protocol"))
}

/// Whether the head's `Sec-WebSocket-Protocol` lists `token`.
fn offers(head: &str, token: &str) -> bool {
    head.lines()
        .filter(|l| is_protocol_line(l))
        .filter_map(|l| l.split_once(':').map(|(_, v)| v))
        .flat_map(|v| v.split(','))
        .any(|t| t.trim() == token)
}

/// The head with `from` renamed `to` in its `Sec-WebSocket-Protocol` lines only.
fn rename_protocol(head: &str, from: &str, to: &str) -> String {
    head.split_inclusive("\r\n")
        .map(|line| {
            if !is_protocol_line(line) {
                return line.to_string();
            }
            let (name, value) = line.split_once(':').expect("a protocol line has a colon");
            let body = value.trim_end_matches("\r\n");
            let tokens: Vec<String> = body
                .split(',')
                .map(|t| {
                    if t.trim() == from {
                        to.to_string()
                    } else {
                        t.trim().to_string()
                    }
                })
                .collect();
            format!("{name}: {}\r\n", tokens.join(", "))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQ: &str = "GET / HTTP/1.1\r\nHost: x\r\nSec-WebSocket-Protocol: foxglove.websocket.v1\r\nUpgrade: websocket\r\n\r\n";

    #[test]
    fn the_old_name_is_offered_as_the_new_one_and_answered_back() {
        assert!(offers(REQ, OLD) && !offers(REQ, NEW));
        let new = rename_protocol(REQ, OLD, NEW);
        assert!(new.contains("Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n"));
        assert!(new.starts_with("GET / HTTP/1.1\r\nHost: x\r\n") && new.ends_with("\r\n\r\n"));
        let answer =
            "HTTP/1.1 101 Switching Protocols\r\nsec-websocket-protocol: foxglove.sdk.v1\r\n\r\n";
        assert!(
            rename_protocol(answer, NEW, OLD)
                .contains("sec-websocket-protocol: foxglove.websocket.v1\r\n")
        );
    }

    #[test]
    fn other_headers_and_tokens_are_left_alone() {
        let req = "GET / HTTP/1.1\r\nX-Note: foxglove.websocket.v1\r\nSec-WebSocket-Protocol: a, foxglove.websocket.v1\r\n\r\n";
        let new = rename_protocol(req, OLD, NEW);
        assert!(new.contains("X-Note: foxglove.websocket.v1\r\n"));
        assert!(new.contains("Sec-WebSocket-Protocol: a, foxglove.sdk.v1\r\n"));
    }
}
