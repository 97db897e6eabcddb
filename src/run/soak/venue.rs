//! What a venue throws at a running show, for the soak: a show controller's
//! OSC packets (good ones, wrong ones and bytes that are no OSC at all) over
//! the loopback to the show's real listener, a technician's edits of the
//! config file (good values, values out of range, broken TOML, the file gone
//! for a moment) taken by the real reload, and clears. All at random times
//! drawn from a seed, so a soak that failed runs the same way again.

use crate::config::ConfigWatch;
use crate::io::osc::Listener;
use crate::{Config, Error};
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::path::PathBuf;

/// Config edits the venue tries: a key and values for it, as TOML. Some are
/// out of range or of the wrong kind on purpose (the reload must refuse
/// them and keep the running config); `sph.solver` swaps the method mid-show.
const EDITS: &[(&str, &[&str])] = &[
    (
        "view.style",
        &[
            "\"liquid\"",
            "\"picture\"",
            "\"hexagons\"",
            "\"watercolour\"",
        ],
    ),
    ("view.highlight", &["0.0", "0.6", "-1.0"]),
    ("show.spawn_interval", &["1.5", "3.0", "-2.0"]),
    ("springs.tear_strain", &["1.2", "1.5", "2.5", "0.0"]),
    (
        "springs.stiffness.frequency_hz",
        &["60.0", "80.0", "100.0", "-5.0"],
    ),
    ("sph.flip.flip_ratio", &["0.9", "0.97", "2.0"]),
    (
        "sph.solver",
        &["\"flip\"", "\"wcsph\"", "\"auto\"", "\"lbm\""],
    ),
    ("touch.strength", &["0.5", "1.0", "\"strong\""]),
    ("show.spawn_intervall", &["2.0"]),
];

/// OSC messages the controller sends, as (address, arguments).
fn messages() -> Vec<(&'static str, Vec<rosc::OscType>)> {
    use rosc::OscType::{Float, Int, String as Str};
    let styles = render::DrawStyle::ALL
        .iter()
        .map(|s| ("/rutsubo/style", vec![Str(s.name().into())]));
    let mut all = vec![
        ("/rutsubo/spawn", vec![]),
        ("/rutsubo/spawn", vec![Int(3)]),
        ("/rutsubo/clear", vec![]),
        ("/rutsubo/mode", vec![Str("water".into())]),
        ("/rutsubo/mode", vec![Str("jelly".into())]),
        ("/rutsubo/mode", vec![Str("lava".into())]),
    ];
    all.extend(styles);
    all.extend([
        ("/rutsubo/set", vec![Str("view.highlight=0.3".into())]),
        (
            "/rutsubo/set",
            vec![Str("springs.tear_strain".into()), Float(1.4)],
        ),
        (
            "/rutsubo/set",
            vec![Str("show.spawn_interval".into()), Float(f32::NAN)],
        ),
        ("/rutsubo/set", vec![Str("sph.flip.cfl".into()), Int(-3)]),
        ("/rutsubo/set", vec![Str("no.such.key=1".into())]),
        ("/rutsubo/pause", vec![Str("maybe".into())]),
        ("/rutsubo/launch", vec![]),
    ]);
    all
}

/// What the venue did, for the soak's line.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct VenueCounts {
    /// OSC packets sent (garbage included).
    pub osc_sent: u64,
    /// Config file edits saved (refused ones included).
    pub edits: u64,
    /// Reloads that took the file.
    pub reloads: u64,
    /// Reloads that refused it and kept the running config.
    pub reloads_refused: u64,
    /// Clears asked for directly.
    pub clears: u64,
}

/// The venue: a sender, the config file it edits, a seeded generator.
#[derive(Debug)]
pub struct Venue {
    socket: UdpSocket,
    to: SocketAddr,
    dir: PathBuf,
    file: PathBuf,
    base: toml::Table,
    rng: u64,
    resume_at: Option<u64>,
    counts: VenueCounts,
}

/// A listener for the show and a config file to watch, made by
/// [`Venue::open`].
pub type Inputs = (Listener, ConfigWatch);

impl Venue {
    /// A venue for a show running `config` (with `sets` on top), its
    /// messages going to a new listener on the loopback and its edits to a
    /// config file in a fresh temporary folder.
    pub fn open(config: &Config, sets: &[String], seed: u64) -> Result<(Self, Inputs), Error> {
        let any = SocketAddr::from((Ipv4Addr::LOCALHOST, 0));
        let listener = Listener::bind(any)?;
        let socket = UdpSocket::bind(any).map_err(|source| Error::Osc { addr: any, source })?;
        let dir = std::env::temp_dir().join(format!("rutsubo-soak-{}", std::process::id()));
        let file = dir.join("config.toml");
        let text = config.to_toml();
        let io = |source| Error::File {
            path: file.clone(),
            source,
        };
        std::fs::create_dir_all(&dir).map_err(io)?;
        std::fs::write(&file, &text).map_err(io)?;
        let base = toml::from_str(&text).unwrap_or_default();
        let watch = ConfigWatch::new(&file, sets, std::time::Duration::ZERO);
        let venue = Self {
            socket,
            to: listener.local_addr(),
            dir,
            file,
            base,
            rng: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            resume_at: None,
            counts: VenueCounts::default(),
        };
        Ok((venue, (listener, watch)))
    }

    /// What it did so far.
    pub fn counts(&self) -> VenueCounts {
        self.counts
    }

    /// The next number of the generator (xorshift64*).
    fn next(&mut self) -> u64 {
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    /// What the venue does before frame `frame` (one of `per_second` a
    /// second of show time): about one OSC packet a second, an edit of the
    /// config file every 10 s, a clear every 90 s, each at random. Returns
    /// whether the file was just written, so the show should look at it.
    pub fn before_frame(&mut self, frame: u64, per_second: u64, show: &mut crate::Show) -> bool {
        if self.resume_at == Some(frame) {
            self.resume_at = None;
            self.send("/rutsubo/pause", vec![rosc::OscType::Bool(false)]);
        }
        let chance = |per_s: u64, v: &mut Self| v.next().is_multiple_of(per_s * per_second);
        if chance(1, self) {
            self.send_random(frame, per_second);
        }
        if chance(90, self) {
            self.counts.clears += 1;
            show.request_clear();
        }
        chance(10, self) && self.edit()
    }

    /// Counts what the show said of a reload.
    pub fn reloaded(&mut self, message: Option<&str>) {
        match message {
            Some(m) if m.starts_with("config reloaded") => self.counts.reloads += 1,
            Some(_) => self.counts.reloads_refused += 1,
            None => {}
        }
    }

    fn send_random(&mut self, frame: u64, per_second: u64) {
        let pick = self.below(16);
        match pick {
            // Bytes that are no OSC packet.
            0 => {
                let len = 1 + self.below(64);
                let junk: Vec<u8> = (0..len).map(|_| self.next() as u8).collect();
                self.send_bytes(&junk);
            }
            // A pause of one to three seconds; the resume is sent then.
            1 if self.resume_at.is_none() => {
                self.resume_at = Some(frame + per_second * (1 + self.below(3) as u64));
                self.send("/rutsubo/pause", vec![rosc::OscType::Bool(true)]);
            }
            _ => {
                let all = messages();
                let (addr, args) = all[self.below(all.len())].clone();
                self.send(addr, args);
            }
        }
    }

    fn send(&mut self, addr: &str, args: Vec<rosc::OscType>) {
        let packet = rosc::OscPacket::Message(rosc::OscMessage {
            addr: addr.to_string(),
            args,
        });
        if let Ok(bytes) = rosc::encoder::encode(&packet) {
            self.send_bytes(&bytes);
        }
    }

    fn send_bytes(&mut self, bytes: &[u8]) {
        self.counts.osc_sent += 1;
        if let Err(e) = self.socket.send_to(bytes, self.to) {
            log::warn!("soak: cannot send to the show's listener: {e}");
        }
    }

    /// Saves one edit of the config file: a key set to one of its values,
    /// broken TOML, or the file removed (what an editor saving it does for
    /// a moment). Returns whether there is a file to look at.
    fn edit(&mut self) -> bool {
        self.counts.edits += 1;
        let text = match self.below(12) {
            0 => {
                let _ = std::fs::remove_file(&self.file);
                return false;
            }
            1 => format!("{}\n[show\nspawn_interval = \n", self.text()),
            _ => {
                let (key, values) = EDITS[self.below(EDITS.len())];
                let value = values[self.below(values.len())];
                let mut table = self.base.clone();
                set(&mut table, key, value);
                toml::to_string(&table).unwrap_or_default()
            }
        };
        if let Err(e) = std::fs::write(&self.file, text) {
            log::warn!("soak: cannot write {}: {e}", self.file.display());
            return false;
        }
        true
    }

    fn text(&self) -> String {
        toml::to_string(&self.base).unwrap_or_default()
    }
}

impl Drop for Venue {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Sets the dotted `key` of `table` to the TOML `value`, making the tables
/// on the way.
fn set(table: &mut toml::Table, key: &str, value: &str) {
    let Ok(parsed) = toml::from_str::<toml::Table>(&format!("v = {value}")) else {
        return;
    };
    let Some(value) = parsed.get("v").cloned() else {
        return;
    };
    let mut parts: Vec<&str> = key.split('.').collect();
    let last = parts.pop().unwrap_or(key);
    let mut node = table;
    for part in parts {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(next) = entry.as_table_mut() else {
            return;
        };
        node = next;
    }
    node.insert(last.to_string(), value);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_edit_sets_a_nested_key_and_leaves_the_rest() {
        let mut t: toml::Table = toml::from_str("[a]\nb = 1\nc = 2\n").unwrap();
        set(&mut t, "a.b", "5");
        set(&mut t, "x.y.z", "\"q\"");
        assert_eq!(t["a"]["b"].as_integer(), Some(5));
        assert_eq!(t["a"]["c"].as_integer(), Some(2));
        assert_eq!(t["x"]["y"]["z"].as_str(), Some("q"));
    }

    #[test]
    fn the_same_seed_draws_the_same_venue() {
        let config = Config::default();
        let (mut a, _) = Venue::open(&config, &[], 7).unwrap();
        let first: Vec<u64> = (0..5).map(|_| a.next()).collect();
        drop(a);
        let (mut b, _) = Venue::open(&config, &[], 7).unwrap();
        let second: Vec<u64> = (0..5).map(|_| b.next()).collect();
        assert_eq!(first, second);
    }
}
