//! The other way: the show's events sent to a show controller
//! (`--osc-out`), one message each, never waiting.

use rosc::{OscMessage, OscPacket, OscType};
use std::net::{SocketAddr, UdpSocket};

use std::time::Duration;

use super::{OscError, RateLimited};
use crate::Error;
use crate::show::frame::FramePanic;
use crate::show::view::FrameStats;

/// Sends the show's events to one address over UDP (`--osc-out`).
#[derive(Debug)]
pub struct Publisher {
    socket: UdpSocket,
    to: SocketAddr,
    /// Show time of the next `/rutsubo/fps` and `/rutsubo/particles` [s].
    next_report: Option<f64>,
    problems: RateLimited,
    /// Messages sent so far.
    pub sent: u64,
    /// Messages dropped so far (the system could not take them at once, or
    /// refused them).
    pub dropped: u64,
}

impl Publisher {
    /// Sends to `to` from a free port of the matching family.
    pub fn connect(to: SocketAddr) -> Result<Self, Error> {
        let fail = |source| Error::OscOut { addr: to, source };
        let any: SocketAddr = if to.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(any).map_err(fail)?;
        socket.set_nonblocking(true).map_err(fail)?;
        Ok(Self {
            socket,
            to,
            next_report: None,
            problems: RateLimited {
                every: Duration::from_secs(10),
                last: None,
                held: 0,
            },
            sent: 0,
            dropped: 0,
        })
    }

    /// Where it sends.
    pub fn peer(&self) -> SocketAddr {
        self.to
    }

    /// Sends what the frame at show time `wall` did: its `stats`, or the
    /// panic it was started afresh after.
    pub fn after_frame(&mut self, wall: f64, stats: &FrameStats, panicked: Option<&FramePanic>) {
        let report = self.next_report.is_none_or(|at| wall >= at);
        if report {
            // Once a second of show time, on a grid of whole seconds from
            // the first frame.
            let due = *self.next_report.get_or_insert(wall);
            self.next_report = Some(due + (wall - due).floor() + 1.0);
        }
        for message in events(stats, panicked, report) {
            self.send(message);
        }
    }

    fn send(&mut self, message: OscMessage) {
        let address = message.addr.clone();
        let bytes = match rosc::encoder::encode(&OscPacket::Message(message)) {
            Ok(bytes) => bytes,
            Err(e) => {
                log::warn!("osc: cannot encode {address}: {e}");
                self.dropped += 1;
                return;
            }
        };
        match self.socket.send_to(&bytes, self.to) {
            Ok(_) => self.sent += 1,
            Err(source) => {
                self.dropped += 1;
                if source.kind() != std::io::ErrorKind::WouldBlock {
                    self.problems.log(&OscError::Send {
                        address,
                        to: self.to,
                        source,
                    });
                }
            }
        }
    }
}

/// The messages a frame's `stats` (or its caught panic) make, with the
/// once-a-second report when `report`.
pub fn events(stats: &FrameStats, panicked: Option<&FramePanic>, report: bool) -> Vec<OscMessage> {
    let message = |addr: &str, arg: OscType| OscMessage {
        addr: addr.into(),
        args: vec![arg],
    };
    let count = |n: usize| OscType::Int(i32::try_from(n).unwrap_or(i32::MAX));
    let mut out = Vec::new();
    if panicked.is_some() {
        // The frame's stats are the last good frame's: only the reset is news.
        out.push(message("/rutsubo/reset", OscType::String("panic".into())));
    } else {
        match stats.cleared {
            Some(why @ "low frame rate") => {
                out.push(message("/rutsubo/reset", OscType::String(why.into())));
            }
            Some(why) => out.push(message("/rutsubo/cleared", OscType::String(why.into()))),
            None => {}
        }
        if stats.spawned {
            out.push(message("/rutsubo/spawned", count(stats.particles)));
        }
    }
    if report {
        out.push(message("/rutsubo/fps", OscType::Float(stats.fps)));
        out.push(message("/rutsubo/particles", count(stats.particles)));
    }
    out
}
