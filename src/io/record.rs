//! Record and replay: `--record DIR` keeps what a show needs to happen again,
//! `rutsubo replay DIR` makes it happen again. The simulation is the same bit for
//! bit for the same inputs, so a replay matches the recorded show frame for
//! frame; any report from an exhibition becomes a case to reproduce.
//!
//! A recording is a folder: `config.toml` (the effective configuration at the
//! start, `sph.solver` the method that ran: for `auto`, the one it chose) and `show.rec`, a gzip stream of one record per frame: the
//! wall-clock time the frame was given (the low-frame-rate rule reads it),
//! the verbs called before it ([`Event`]: keys, B and M included, OSC,
//! config reloads and the panel's edits, a new configuration as the keys
//! where it differs from the show's), and the silhouette it took when
//! capture had a new one (the grid's cells as a bit mask, then each object
//! cell's colour in bytes).
//!
//! Size: a 64x96 silhouette of one or two visitors is a few kB, a frame
//! without one 10 bytes, before compression; `--record-max-mb` (1024 by
//! default) stops the recording with a message when reached, and the show
//! goes on. A write error does the same.

use capture::{ObjectCell, Silhouette};
use flate2::Compression;
use flate2::read::GzDecoder;
use flate2::write::GzEncoder;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

use crate::Error;
use crate::config::{Config, ConfigChanges, Mode};
use crate::show::frame::Show;
use crate::show::journal::Event;

/// First bytes of `show.rec` once unpacked, with the format's version:
/// version 4 keeps the picture each jelly body was given.
const MAGIC: &[u8; 8] = b"RUTSREC4";

/// Version 3, still played (its bodies' pictures are their cells'
/// colours): B and M kept, a new configuration as its changed keys.
const MAGIC_V3: &[u8; 8] = b"RUTSREC3";

/// Version 2, still played: every new configuration whole, B and M not
/// kept.
const MAGIC_V2: &[u8; 8] = b"RUTSREC2";

/// Version 1, still played: as version 2, with a frame's events counted in
/// one byte (it dropped events beyond 255 a frame).
const MAGIC_V1: &[u8; 8] = b"RUTSREC1";

/// Event tags: 0 spawn, 1 clear, 2 mode, 3 pause, 4 a whole configuration
/// (every version), then those of version 3 and 4.
const TAG_RECALIBRATE: u8 = 5;
const TAG_MIRROR: u8 = 6;
const TAG_CHANGES: u8 = 7;
/// Version 4's: a picture, width and height (u32 each) then RGBA8.
const TAG_PICTURE: u8 = 8;

/// The largest picture a recording may hold [px a side]: four times a
/// slot's size, so a garbled size cannot reserve gigabytes.
const MAX_PICTURE_SIDE: u32 = 1536;

/// Counts the bytes that reach the file (after compression).
struct Counting<W> {
    inner: W,
    bytes: u64,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Writes a recording while the show runs.
pub struct Recorder {
    dir: PathBuf,
    out: Option<GzEncoder<Counting<BufWriter<File>>>>,
    cap_bytes: u64,
    frames: u64,
    scratch: Vec<u8>,
    /// Whether `config.toml` names the solver that ran.
    solver_noted: bool,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("dir", &self.dir)
            .field("frames", &self.frames)
            .field("bytes", &self.bytes())
            .finish()
    }
}

impl Recorder {
    /// Starts a recording of a show with `config` in `dir` (created; a
    /// recording already there is replaced), at most `cap_mb` megabytes.
    pub fn start(dir: &Path, config: &Config, cap_mb: u64) -> Result<Self, Error> {
        let fail = |source| Error::Record {
            dir: dir.to_path_buf(),
            source,
        };
        std::fs::create_dir_all(dir).map_err(fail)?;
        std::fs::write(dir.join("config.toml"), config.to_toml()).map_err(fail)?;
        let file = File::create(dir.join("show.rec")).map_err(fail)?;
        let mut out = GzEncoder::new(
            Counting {
                inner: BufWriter::new(file),
                bytes: 0,
            },
            Compression::default(),
        );
        out.write_all(MAGIC).map_err(fail)?;
        Ok(Self {
            dir: dir.to_path_buf(),
            out: Some(out),
            cap_bytes: cap_mb.saturating_mul(1 << 20),
            frames: 0,
            scratch: Vec::new(),
            solver_noted: false,
        })
    }

    /// Compressed bytes written so far.
    pub fn bytes(&self) -> u64 {
        self.out.as_ref().map_or(0, |o| o.get_ref().bytes)
    }

    /// Frames recorded.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Whether it still records (the cap or a write error ends it).
    pub fn recording(&self) -> bool {
        self.out.is_some()
    }

    /// Records the frame `show` just took at wall-clock time `wall`: the
    /// verbs called before it and the silhouette it took, if new.
    pub fn record(&mut self, wall: f64, show: &mut Show) {
        if !std::mem::replace(&mut self.solver_noted, true) {
            self.note_solver(show.solver_kind());
        }
        let events = show.take_journal();
        let Some(out) = &mut self.out else { return };
        self.scratch.clear();
        encode_frame(&mut self.scratch, wall, &events, show.fresh_silhouette());
        let result = out.write_all(&self.scratch);
        self.frames += 1;
        let why = match result {
            Err(e) => Some(format!("cannot write ({e})")),
            Ok(()) if out.get_ref().bytes >= self.cap_bytes => Some(format!(
                "reached the --record-max-mb cap of {} MB after {} frames",
                self.cap_bytes >> 20,
                self.frames
            )),
            Ok(()) => None,
        };
        if let Some(why) = why {
            log::error!(
                "recording into {} stopped: {why}; the show goes on",
                self.dir.display()
            );
            self.finish();
        }
    }

    /// Writes the method that ran as `sph.solver` into the recording's
    /// configuration (for `auto`, what it chose here), so that a replay
    /// runs the same one.
    fn note_solver(&self, ran: sph_core::SolverKind) {
        let path = self.dir.join("config.toml");
        let note = || -> Result<(), String> {
            let text = std::fs::read_to_string(&path).map_err(|e| e.to_string())?;
            let mut doc: toml_edit::DocumentMut = text.parse().map_err(|e| format!("{e}"))?;
            doc["sph"]["solver"] = toml_edit::value(sph_core::solver::registration(ran).name);
            std::fs::write(&path, doc.to_string()).map_err(|e| e.to_string())
        };
        if let Err(e) = note() {
            log::warn!("{}: cannot note the solver that ran ({e})", path.display());
        }
    }

    /// Ends the recording (flushes what is buffered). Also done on drop.
    pub fn finish(&mut self) {
        if let Some(out) = self.out.take() {
            let done = out.finish().and_then(|mut c| c.flush());
            if let Err(e) = done {
                log::error!("recording into {}: {e}", self.dir.display());
            }
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.finish();
    }
}

fn encode_frame(b: &mut Vec<u8>, wall: f64, events: &[Event], sil: Option<&Silhouette>) {
    b.extend_from_slice(&wall.to_le_bytes());
    b.extend_from_slice(&(events.len() as u32).to_le_bytes());
    for e in events {
        match e {
            Event::Spawn => b.push(0),
            Event::Clear => b.push(1),
            Event::Mode(m) => b.extend_from_slice(&[
                2,
                match m {
                    Mode::Water => 0,
                    Mode::Jelly => 1,
                    Mode::Mixed => 2,
                },
            ]),
            Event::Pause => b.push(3),
            Event::Config(c) => push_text(b, 4, &c.to_toml()),
            Event::Changes(c) => push_text(b, TAG_CHANGES, &c.to_toml()),
            Event::Recalibrate => b.push(TAG_RECALIBRATE),
            Event::Mirror => b.push(TAG_MIRROR),
            Event::Picture(p) => {
                b.push(TAG_PICTURE);
                b.extend_from_slice(&p.width.to_le_bytes());
                b.extend_from_slice(&p.height.to_le_bytes());
                b.extend_from_slice(&p.rgba);
            }
        }
    }
    let Some(s) = sil else {
        b.push(0);
        return;
    };
    b.push(1);
    b.extend_from_slice(&s.cols.to_le_bytes());
    b.extend_from_slice(&s.rows.to_le_bytes());
    b.push(s.present as u8);
    b.extend_from_slice(&s.changed_cells.to_le_bytes());
    let n = (s.cols * s.rows) as usize;
    let start = b.len();
    b.resize(start + n.div_ceil(8), 0);
    for c in &s.cells {
        let i = (c.row * s.cols + c.col) as usize;
        b[start + i / 8] |= 1 << (i % 8);
    }
    for c in &s.cells {
        b.extend(c.color.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8));
    }
}

/// An event's tag, then `text` with its length.
fn push_text(b: &mut Vec<u8>, tag: u8, text: &str) {
    b.push(tag);
    b.extend_from_slice(&(text.len() as u32).to_le_bytes());
    b.extend_from_slice(text.as_bytes());
}

/// One recorded frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRecord {
    /// The wall-clock time the frame was given [s].
    pub wall: f64,
    /// The verbs called before it.
    pub events: Vec<Event>,
    /// The silhouette it took, when capture had a new one.
    pub silhouette: Option<Silhouette>,
}

/// Reads a recording back.
pub struct Replay {
    path: PathBuf,
    input: Box<dyn Read + Send>,
    frames: u64,
    /// The format's version (1 to 4).
    version: u8,
}

impl std::fmt::Debug for Replay {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Replay")
            .field("path", &self.path)
            .field("frames", &self.frames)
            .finish()
    }
}

/// A recorded configuration (`config`, read from `table`) as the build that
/// recorded it ran: one written before the water's colours melted together
/// (no `[sph.melt]`) replays with melting off, so that it replays as shown.
fn as_recorded(table: &toml::Table, mut config: Config) -> Config {
    if table.get("sph").and_then(|s| s.get("melt")).is_none() {
        config.sph.melt.rate = 0.0;
    }
    config
}

impl Replay {
    /// Opens the recording in `dir`: its configuration and its frames.
    pub fn open(dir: &Path) -> Result<(Config, Self), Error> {
        let config_path = dir.join("config.toml");
        let config =
            Config::load(Some(&config_path), &[]).map_err(|source| Error::ReplayConfig {
                dir: dir.to_path_buf(),
                source,
            })?;
        let table = std::fs::read_to_string(&config_path)
            .ok()
            .and_then(|text| toml::from_str(&text).ok())
            .unwrap_or_default();
        let config = as_recorded(&table, config);
        let path = dir.join("show.rec");
        let fail = |source| Error::Replay {
            path: path.clone(),
            frame: None,
            source,
        };
        let file = File::open(&path).map_err(fail)?;
        let input = GzDecoder::new(BufReader::new(file));
        Ok((config, Self::from_stream(path, Box::new(input))?))
    }

    /// The frames of a recording's stream as it is once uncompressed
    /// (`path` names it in errors): its first eight bytes say its version.
    pub fn from_stream(path: PathBuf, mut input: Box<dyn Read + Send>) -> Result<Self, Error> {
        let fail = |source| Error::Replay {
            path: path.clone(),
            frame: None,
            source,
        };
        let mut magic = [0u8; 8];
        input.read_exact(&mut magic).map_err(fail)?;
        let version = match &magic {
            MAGIC => 4,
            MAGIC_V3 => 3,
            MAGIC_V2 => 2,
            MAGIC_V1 => 1,
            _ => {
                return Err(fail(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    "not a Rutsubo recording (or another version)",
                )));
            }
        };
        Ok(Self {
            path,
            input,
            frames: 0,
            version,
        })
    }

    /// Frames read so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The next frame, `None` at the end; an error names the file and the
    /// frame where the recording is broken (a recording cut short by a
    /// crash ends at its last whole frame).
    pub fn next_frame(&mut self) -> Result<Option<FrameRecord>, Error> {
        let mut wall = [0u8; 8];
        match self.input.read_exact(&mut wall) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(None),
            Err(e) => return Err(self.broken(e)),
        }
        let record = self.read_rest(f64::from_le_bytes(wall));
        match record {
            Ok(r) => {
                self.frames += 1;
                Ok(Some(r))
            }
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                log::warn!(
                    "recording {}: frame {}: cut short; ending at the last whole frame",
                    self.path.display(),
                    self.frames
                );
                Ok(None)
            }
            Err(e) => Err(self.broken(e)),
        }
    }

    /// The error for the frame being read.
    fn broken(&self, source: std::io::Error) -> Error {
        Error::Replay {
            path: self.path.clone(),
            frame: Some(self.frames),
            source,
        }
    }

    fn read_rest(&mut self, wall: f64) -> std::io::Result<FrameRecord> {
        let bad =
            |what: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, what.to_string());
        let r = &mut self.input;
        let version = self.version;
        let n_events = if version == 1 {
            u32::from(read_u8(r)?)
        } else {
            read_u32(r)?
        };
        // Grown as events are read: a garbled count must not reserve gigabytes.
        let mut events = Vec::with_capacity(n_events.min(64) as usize);
        for _ in 0..n_events {
            events.push(match read_u8(r)? {
                0 => Event::Spawn,
                1 => Event::Clear,
                2 => Event::Mode(match read_u8(r)? {
                    0 => Mode::Water,
                    1 => Mode::Jelly,
                    2 => Mode::Mixed,
                    _ => return Err(bad("unknown mode")),
                }),
                3 => Event::Pause,
                4 => {
                    let table: toml::Table =
                        toml::from_str(&read_text(r)?).map_err(|e| bad(&format!("config: {e}")))?;
                    let config: Config =
                        (table.clone().try_into()).map_err(|e| bad(&format!("config: {e}")))?;
                    Event::Config(Box::new(as_recorded(&table, config)))
                }
                TAG_RECALIBRATE if version >= 3 => Event::Recalibrate,
                TAG_MIRROR if version >= 3 => Event::Mirror,
                TAG_CHANGES if version >= 3 => Event::Changes(
                    ConfigChanges::from_toml(&read_text(r)?)
                        .map_err(|e| bad(&format!("config changes: {e}")))?,
                ),
                TAG_PICTURE if version >= 4 => {
                    let (width, height) = (read_u32(r)?, read_u32(r)?);
                    let sides = 1..=MAX_PICTURE_SIDE;
                    if !sides.contains(&width) || !sides.contains(&height) {
                        return Err(bad("picture size"));
                    }
                    let mut rgba = vec![0u8; (width * height * 4) as usize];
                    r.read_exact(&mut rgba)?;
                    Event::Picture(Box::new(capture::Picture {
                        width,
                        height,
                        rgba,
                    }))
                }
                _ => return Err(bad("unknown event")),
            });
        }
        let silhouette = match read_u8(r)? {
            0 => None,
            1 => {
                let cols = read_u32(r)?;
                let rows = read_u32(r)?;
                if cols == 0 || rows == 0 || cols > 4096 || rows > 4096 {
                    return Err(bad("silhouette size"));
                }
                let present = read_u8(r)? != 0;
                let changed_cells = read_u32(r)?;
                let mut mask = vec![0u8; ((cols * rows) as usize).div_ceil(8)];
                r.read_exact(&mut mask)?;
                let mut cells = Vec::new();
                for i in 0..(cols * rows) as usize {
                    if mask[i / 8] & (1 << (i % 8)) != 0 {
                        let mut rgb = [0u8; 3];
                        r.read_exact(&mut rgb)?;
                        cells.push(ObjectCell {
                            col: i as u32 % cols,
                            row: i as u32 / cols,
                            color: rgb.map(|v| v as f32 / 255.0),
                        });
                    }
                }
                Some(Silhouette {
                    cols,
                    rows,
                    cells,
                    present,
                    changed_cells,
                    ..Silhouette::default()
                })
            }
            _ => return Err(bad("silhouette flag")),
        };
        Ok(FrameRecord {
            wall,
            events,
            silhouette,
        })
    }

    /// Plays the next frame on `show`: the recorded verbs, the recorded
    /// silhouette, the frame at the recorded time. False at the end.
    pub fn step(&mut self, show: &mut Show) -> Result<bool, Error> {
        let Some(record) = self.next_frame()? else {
            return Ok(false);
        };
        for event in record.events {
            match event {
                Event::Spawn => show.request_spawn(),
                Event::Clear => show.request_clear(),
                Event::Mode(m) => show.set_mode(m),
                Event::Pause => show.toggle_pause(),
                Event::Config(c) => {
                    show.apply_config(*c);
                }
                Event::Changes(c) => {
                    // The changes were taken against the recorded show's
                    // configuration, which this show has now too.
                    let config = c.applied_to(show.config()).map_err(|e| {
                        let why = format!("config changes: {e}");
                        self.broken(std::io::Error::new(std::io::ErrorKind::InvalidData, why))
                    })?;
                    show.apply_config(config);
                }
                Event::Recalibrate => show.recalibrate(),
                Event::Mirror => show.toggle_mirror(),
                Event::Picture(p) => show.feed_picture(*p),
            }
        }
        if let Some(s) = record.silhouette {
            show.feed_silhouette(s);
        }
        let _ = show.frame_guarded(record.wall);
        Ok(true)
    }
}

fn read_u8(r: &mut impl Read) -> std::io::Result<u8> {
    let mut b = [0u8; 1];
    r.read_exact(&mut b)?;
    Ok(b[0])
}

fn read_u32(r: &mut impl Read) -> std::io::Result<u32> {
    let mut b = [0u8; 4];
    r.read_exact(&mut b)?;
    Ok(u32::from_le_bytes(b))
}

/// A text counted in four bytes (a configuration, or its changes).
fn read_text(r: &mut impl Read) -> std::io::Result<String> {
    let bad = |what: &str| std::io::Error::new(std::io::ErrorKind::InvalidData, what.to_string());
    let len = read_u32(r)? as usize;
    if len > 1 << 24 {
        return Err(bad("config record too long"));
    }
    let mut text = vec![0u8; len];
    r.read_exact(&mut text)?;
    String::from_utf8(text).map_err(|_| bad("config not UTF-8"))
}

/// A frame source that never has a frame: what a replaying show's capture
/// is given (the silhouettes come from the recording).
#[derive(Debug, Default)]
pub struct NoCamera;

impl capture::FrameSource for NoCamera {
    fn name(&self) -> String {
        "replay".into()
    }
    fn frame_at(&mut self, _time: f64) -> Result<Option<capture::Frame>, capture::CaptureError> {
        Ok(None)
    }
}
