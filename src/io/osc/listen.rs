//! The listener: a UDP socket read on its own thread, its packets parsed
//! there and taken by the frame loop without waiting.

use std::net::{SocketAddr, UdpSocket};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::time::Duration;

use super::{Command, OscError, RateLimited, apply, parse};
use crate::Error;
use crate::show::frame::Show;

/// A UDP socket read on its own thread; [`Listener::poll`] takes what
/// arrived without waiting. Dropping it stops the thread within a
/// tenth of a second.
#[derive(Debug)]
pub struct Listener {
    rx: Receiver<Result<Command, OscError>>,
    addr: SocketAddr,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    problems: RateLimited,
    /// Commands refused so far (malformed, unknown, bad value).
    pub refused: u64,
    /// Commands done so far.
    pub done: u64,
}

impl Listener {
    /// Listens on `addr` (port 0: any free port).
    pub fn bind(addr: SocketAddr) -> Result<Self, Error> {
        let fail = |source| Error::Osc { addr, source };
        let socket = UdpSocket::bind(addr).map_err(fail)?;
        let addr = socket.local_addr().map_err(fail)?;
        socket
            .set_read_timeout(Some(Duration::from_millis(100)))
            .map_err(fail)?;
        let (tx, rx) = channel();
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let stopped = stop.clone();
        std::thread::Builder::new()
            .name("osc".into())
            .spawn(move || receive(socket, tx, &stopped))
            .map_err(fail)?;
        Ok(Self {
            rx,
            addr,
            stop,
            problems: RateLimited {
                every: Duration::from_secs(10),
                last: None,
                held: 0,
            },
            refused: 0,
            done: 0,
        })
    }

    /// Where it listens.
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Does to `show` every command that arrived since the last poll; never
    /// waits. Problems are logged, rate-limited.
    pub fn poll(&mut self, show: &mut Show) {
        loop {
            let item = match self.rx.try_recv() {
                Ok(item) => item,
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
            };
            match item.and_then(|c| apply(show, c)) {
                Ok(()) => self.done += 1,
                Err(e) => {
                    self.refused += 1;
                    self.problems.log(&e);
                }
            }
        }
    }
}

impl Drop for Listener {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
    }
}

fn receive(
    socket: UdpSocket,
    tx: Sender<Result<Command, OscError>>,
    stop: &std::sync::atomic::AtomicBool,
) {
    let mut buf = vec![0u8; 65536];
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        let n = match socket.recv_from(&mut buf) {
            Ok((n, _)) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                continue;
            }
            Err(e) => {
                // A transient socket error (ICMP port unreachable on some
                // systems); wait a moment and go on.
                log::debug!("osc: {e}");
                std::thread::sleep(Duration::from_millis(10));
                continue;
            }
        };
        let items = match parse(&buf[..n]) {
            Ok(commands) => commands.into_iter().map(Ok).collect(),
            Err(e) => vec![Err(e)],
        };
        for item in items {
            if tx.send(item).is_err() {
                return;
            }
        }
    }
}
