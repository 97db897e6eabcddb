//! Remote control over OSC (Open Sound Control), as lighting desks, show
//! controllers and tablets speak it: a UDP listener on its own thread turns
//! packets into [`Command`]s the frame loop takes without waiting.
//!
//! | address | arguments | does |
//! | --- | --- | --- |
//! | `/rutsubo/spawn` | | spawns a body at the next frame |
//! | `/rutsubo/clear` | | clears the tank |
//! | `/rutsubo/mode` | `water`, `jelly` or `mixed` | material of the next bodies |
//! | `/rutsubo/pause` | none (toggle), or 1 / 0, true / false | pauses or resumes |
//! | `/rutsubo/style` | a style's name (`hexagons`, `liquid`, `picture`: [`render::DrawStyle`]) | how the particles are drawn (`view.style`) |
//! | `/rutsubo/set` | key, value (or one `key=value` string) | any config key, validated as `--set` is |
//!
//! Bundles are opened. A malformed packet, an unknown address or a bad value
//! is logged (the first at once, then at most one line every ten seconds
//! with how many were left out) and never stops the show.
//!
//! The other way (`--osc-out HOST:PORT`), a [`Publisher`] tells a show
//! controller what the show did, one message each, after the frame it
//! happened in:
//!
//! | address | arguments | when |
//! | --- | --- | --- |
//! | `/rutsubo/spawned` | particles after it (int) | a body was spawned |
//! | `/rutsubo/cleared` | why: `key`, `particle cap` (string) | the tank was cleared |
//! | `/rutsubo/reset` | why: `low frame rate`, `panic` (string) | the tank was cleared by the low-frame-rate rule, or started afresh after a caught panic |
//! | `/rutsubo/fps` | frames a second (float) | every second of show time |
//! | `/rutsubo/particles` | particles (int) | every second of show time |
//!
//! Sending never waits: a message the system cannot take at once is
//! dropped, and a failure is logged as the listener's problems are.

mod listen;
mod publish;

pub use listen::Listener;
pub use publish::{Publisher, events};

use rosc::{OscMessage, OscPacket, OscType};
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crate::Error;
use crate::config::reference::or_list;
use crate::config::{ConfigError, Mode};
use crate::show::frame::Show;

/// What a message asks the show to do.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Spawn a body at the next frame.
    Spawn,
    /// Clear the tank.
    Clear,
    /// Material of the next bodies.
    Mode(Mode),
    /// Pause (`Some(true)`), resume (`Some(false)`) or toggle (`None`).
    Pause(Option<bool>),
    /// One `key=value`, as `--set` takes it.
    Set(String),
}

/// Why a message was refused; its text is the line the log gets.
#[derive(Debug, thiserror::Error)]
pub enum OscError {
    /// Bytes that are no OSC packet.
    #[error("not an OSC packet ({0})")]
    NotOsc(#[source] rosc::OscError),
    /// An address that is none of the table's.
    #[error("unknown address {0}")]
    UnknownAddress(String),
    /// Arguments the address does not take.
    #[error("{address} takes {takes}")]
    Arguments {
        /// The message's address.
        address: String,
        /// What it takes.
        takes: std::borrow::Cow<'static, str>,
    },
    /// A mode that is none of the three.
    #[error("/rutsubo/mode {0:?}: expected water, jelly or mixed")]
    UnknownMode(String),
    /// A value `--set` could not read (as rosc shows it).
    #[error("/rutsubo/set: cannot use the value {0}")]
    Value(String),
    /// A `key=value` the configuration refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An event that could not be sent (`--osc-out`).
    #[error("cannot send {address} to {to}: {source}")]
    Send {
        /// The event's address.
        address: String,
        /// Where it was to go.
        to: SocketAddr,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
}

/// The commands in one UDP packet, or why it was refused.
pub fn parse(packet: &[u8]) -> Result<Vec<Command>, OscError> {
    let (_, packet) = rosc::decoder::decode_udp(packet).map_err(OscError::NotOsc)?;
    let mut out = Vec::new();
    collect(packet, &mut out)?;
    Ok(out)
}

fn collect(packet: OscPacket, out: &mut Vec<Command>) -> Result<(), OscError> {
    match packet {
        OscPacket::Message(m) => out.push(command(&m)?),
        OscPacket::Bundle(b) => {
            for p in b.content {
                collect(p, out)?;
            }
        }
    }
    Ok(())
}

fn command(m: &OscMessage) -> Result<Command, OscError> {
    let args = &m.args;
    let takes = |takes: &'static str| OscError::Arguments {
        address: m.addr.clone(),
        takes: takes.into(),
    };
    let no_args = |c: Command| {
        if args.is_empty() {
            Ok(c)
        } else {
            Err(takes("no arguments"))
        }
    };
    match m.addr.as_str() {
        "/rutsubo/spawn" => no_args(Command::Spawn),
        "/rutsubo/clear" => no_args(Command::Clear),
        "/rutsubo/mode" => match args.as_slice() {
            [OscType::String(s)] => match s.as_str() {
                "water" => Ok(Command::Mode(Mode::Water)),
                "jelly" => Ok(Command::Mode(Mode::Jelly)),
                "mixed" => Ok(Command::Mode(Mode::Mixed)),
                other => Err(OscError::UnknownMode(other.to_string())),
            },
            _ => Err(takes("one string: water, jelly or mixed")),
        },
        "/rutsubo/pause" => match args.as_slice() {
            [] => Ok(Command::Pause(None)),
            [OscType::Bool(b)] => Ok(Command::Pause(Some(*b))),
            [OscType::Int(i)] => Ok(Command::Pause(Some(*i != 0))),
            [OscType::Float(f)] => Ok(Command::Pause(Some(*f != 0.0))),
            _ => Err(takes("nothing (toggle), or 1 / 0")),
        },
        "/rutsubo/style" => match args.as_slice() {
            [OscType::String(s)] => Ok(Command::Set(format!("view.style={s}"))),
            _ => Err(OscError::Arguments {
                address: m.addr.clone(),
                takes: format!(
                    "one string: {}",
                    or_list(render::DrawStyle::ALL.iter().map(|s| s.name().to_string()))
                )
                .into(),
            }),
        },
        "/rutsubo/set" => match args.as_slice() {
            [OscType::String(kv)] if kv.contains('=') => Ok(Command::Set(kv.clone())),
            [OscType::String(key), value] => {
                Ok(Command::Set(format!("{key}={}", value_text(value)?)))
            }
            _ => Err(takes("a key and a value, or one key=value string")),
        },
        other => Err(OscError::UnknownAddress(other.to_string())),
    }
}

/// An OSC argument as `--set` would read it.
fn value_text(v: &OscType) -> Result<String, OscError> {
    Ok(match v {
        OscType::Int(i) => i.to_string(),
        OscType::Long(i) => i.to_string(),
        OscType::Float(f) if f.is_finite() => format!("{f:?}"),
        OscType::Double(f) if f.is_finite() => format!("{f:?}"),
        OscType::Bool(b) => b.to_string(),
        OscType::String(s) => s.clone(),
        other => return Err(OscError::Value(format!("{other:?}"))),
    })
}

/// Does `command` to the show; an error names what was refused.
pub fn apply(show: &mut Show, command: Command) -> Result<(), OscError> {
    match command {
        Command::Spawn => show.request_spawn(),
        Command::Clear => show.request_clear(),
        Command::Mode(m) => show.set_mode(m),
        Command::Pause(want) => {
            if want.is_none_or(|p| p != show.paused()) {
                show.toggle_pause();
            }
        }
        Command::Set(kv) => {
            let config = show.config().with_set(&kv)?;
            show.apply_config(config);
        }
    }
    Ok(())
}

/// The address `--osc` names: `PORT` (on 127.0.0.1) or `HOST:PORT`.
pub fn address(spec: &str) -> Result<SocketAddr, Error> {
    address_of("--osc", spec)
}

/// The address `flag` names: `PORT` (on 127.0.0.1) or `HOST:PORT`.
pub fn address_of(flag: &'static str, spec: &str) -> Result<SocketAddr, Error> {
    let spec = spec.trim();
    let full = if spec.parse::<u16>().is_ok() {
        format!("127.0.0.1:{spec}")
    } else {
        spec.to_string()
    };
    full.parse().map_err(|_| Error::Arg {
        flag,
        value: spec.to_string(),
        reason: "expected PORT or HOST:PORT, e.g. 127.0.0.1:9000",
    })
}

/// Logs problems: the first at once, then one line every `every` with how
/// many were left out in between.
#[derive(Debug)]
struct RateLimited {
    every: Duration,
    last: Option<Instant>,
    held: u64,
}

impl RateLimited {
    fn log(&mut self, what: &OscError) {
        let now = Instant::now();
        if self.last.is_some_and(|t| now - t < self.every) {
            self.held += 1;
            return;
        }
        if self.held > 0 {
            log::warn!(
                "osc: {what} ({} more problems since the last report)",
                self.held
            );
        } else {
            log::warn!("osc: {what}");
        }
        self.last = Some(now);
        self.held = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn packet(addr: &str, args: Vec<OscType>) -> Vec<u8> {
        rosc::encoder::encode(&OscPacket::Message(OscMessage {
            addr: addr.into(),
            args,
        }))
        .unwrap()
    }

    #[test]
    fn every_address_parses_and_bad_ones_are_named() {
        assert_eq!(
            parse(&packet("/rutsubo/spawn", vec![])).unwrap(),
            [Command::Spawn]
        );
        assert_eq!(
            parse(&packet("/rutsubo/clear", vec![])).unwrap(),
            [Command::Clear]
        );
        assert_eq!(
            parse(&packet(
                "/rutsubo/mode",
                vec![OscType::String("mixed".into())]
            ))
            .unwrap(),
            [Command::Mode(Mode::Mixed)]
        );
        assert_eq!(
            parse(&packet("/rutsubo/pause", vec![])).unwrap(),
            [Command::Pause(None)]
        );
        assert_eq!(
            parse(&packet("/rutsubo/pause", vec![OscType::Int(0)])).unwrap(),
            [Command::Pause(Some(false))]
        );
        assert_eq!(
            parse(&packet(
                "/rutsubo/set",
                vec![
                    OscType::String("show.spawn_interval".into()),
                    OscType::Float(2.5)
                ]
            ))
            .unwrap(),
            [Command::Set("show.spawn_interval=2.5".into())]
        );
        assert_eq!(
            parse(&packet(
                "/rutsubo/set",
                vec![OscType::String("show.mode=water".into())]
            ))
            .unwrap(),
            [Command::Set("show.mode=water".into())]
        );
        assert_eq!(
            parse(&packet(
                "/rutsubo/style",
                vec![OscType::String("hexagons".into())]
            ))
            .unwrap(),
            [Command::Set("view.style=hexagons".into())]
        );
        let err = parse(&packet("/rutsubo/style", vec![OscType::Int(2)])).unwrap_err();
        assert_eq!(
            err.to_string(),
            "/rutsubo/style takes one string: hexagons, liquid or picture"
        );
        let err = parse(&packet(
            "/rutsubo/mode",
            vec![OscType::String("lava".into())],
        ))
        .unwrap_err()
        .to_string();
        assert!(err.contains("lava") && err.contains("water"), "{err}");
        assert!(
            parse(&packet("/other", vec![]))
                .unwrap_err()
                .to_string()
                .contains("/other")
        );
        let err = parse(&packet("/rutsubo/spawn", vec![OscType::Int(1)])).unwrap_err();
        assert_eq!(err.to_string(), "/rutsubo/spawn takes no arguments");
        assert!(
            parse(b"garbage")
                .unwrap_err()
                .to_string()
                .contains("not an OSC packet")
        );
        assert!(parse(&[]).is_err());
    }

    #[test]
    fn addresses_default_to_localhost() {
        assert_eq!(address("9000").unwrap(), "127.0.0.1:9000".parse().unwrap());
        assert_eq!(
            address("127.0.0.1:9001").unwrap(),
            "127.0.0.1:9001".parse().unwrap()
        );
        assert!(
            address("nine")
                .unwrap_err()
                .to_string()
                .contains("--osc nine")
        );
    }
}
