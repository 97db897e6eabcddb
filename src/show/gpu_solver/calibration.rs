//! `auto`'s measurement: the CPU's FLIP and the GPU's, each on the same
//! standard scene for about a second, the faster chosen. The verdict is kept
//! in the user's cache folder per adapter, build and configuration, so a
//! restart does not measure again (`--recalibrate` does).

use serde::{Deserialize, Serialize};
use sph_core::{Params, Particles, Solver, SolverKind, scenario};
use sph_gpu::{Compute, GpuFlip};
use std::path::PathBuf;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Most particles of the standard scene (the show's cap where that is
/// lower): a software adapter measures it in a few seconds.
pub const SCENE_PARTICLES: usize = 20_000;

/// Each candidate's measuring time, past its first frame (which compiles,
/// allocates and warms up).
const BUDGET: Duration = Duration::from_secs(1);

/// Frames measured at least and at most.
const FRAMES: std::ops::RangeInclusive<usize> = 3..=120;

/// A candidate whose first measured frame takes this many times the
/// other's median is not measured further: the verdict is plain.
const CLEARLY_SLOWER: f64 = 4.0;

/// The frame the scene is stepped by [s].
const FRAME: f32 = 1.0 / 60.0;

/// Verdicts the cache file keeps (the newest).
const KEPT: usize = 32;

/// Set by `--recalibrate`: measure again, whatever the cache holds.
static RECALIBRATE: AtomicBool = AtomicBool::new(false);

/// This run measures `auto` again rather than reading the cache.
pub fn recalibrate() {
    RECALIBRATE.store(true, Ordering::SeqCst);
}

/// What `auto` measured: each candidate's median frame on the scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Measured {
    /// The CPU's FLIP [ms a frame].
    pub flip_ms: f64,
    /// The GPU's FLIP [ms a frame].
    pub gpu_flip_ms: f64,
    /// Particles of the scene.
    pub particles: usize,
    /// Read from the cache: measured on an earlier start.
    #[serde(skip)]
    pub cached: bool,
}

impl Measured {
    /// Whether the GPU's FLIP was the faster.
    pub fn gpu_wins(&self) -> bool {
        self.gpu_flip_ms < self.flip_ms
    }
}

/// What a verdict holds for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Key {
    adapter: String,
    build: String,
    /// A hash of the configuration and the scene's size.
    config: String,
}

/// One kept verdict.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Entry {
    #[serde(flatten)]
    key: Key,
    #[serde(flatten)]
    measured: Measured,
}

/// The cache file's contents.
#[derive(Debug, Default, Serialize, Deserialize)]
struct Kept {
    #[serde(default)]
    verdict: Vec<Entry>,
}

/// Verdicts this process already has, so that each tank does not read the
/// file again.
static KNOWN: Mutex<Vec<Entry>> = Mutex::new(Vec::new());

/// `auto`'s verdict on `compute` for a show of `params` at up to `cap`
/// particles: kept from an earlier start where one holds (and no
/// recalibration was asked for), else measured now and kept. `Err` says why
/// the GPU's FLIP could not be measured.
pub fn verdict_for(compute: &Compute, params: &Params, cap: usize) -> Result<Measured, String> {
    let n = cap.clamp(1, SCENE_PARTICLES);
    let key = Key {
        adapter: adapter_key(compute),
        build: build_key(),
        config: format!("{:016x}", fnv(format!("{params:?} {n}").as_bytes())),
    };
    // This process's own verdicts first (measured now, or read before).
    let known = KNOWN.lock().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = known.iter().find(|e| e.key == key) {
        return Ok(e.measured);
    }
    drop(known);
    if !RECALIBRATE.load(Ordering::SeqCst)
        && let Some(e) = read_kept().verdict.into_iter().find(|e| e.key == key)
    {
        let measured = Measured {
            cached: true,
            ..e.measured
        };
        remember(Entry { measured, ..e });
        return Ok(measured);
    }
    log::info!(
        "simulation: measuring flip and gpu-flip for sph.solver = \"auto\" (about {} s, once)",
        2 * BUDGET.as_secs()
    );
    let measured = measure(compute, params, n)?;
    let entry = Entry { key, measured };
    remember(entry.clone());
    keep(entry);
    Ok(measured)
}

/// Both FLIPs on the standard scene: a dam break of about `n` particles in
/// the show's tank.
fn measure(compute: &Compute, params: &Params, n: usize) -> Result<Measured, String> {
    let scene = standard_scene(params, n);
    let mut cpu = Solver::new(SolverKind::Flip);
    let flip_ms = median_frame(&mut cpu, scene.clone(), params, None);
    let gpu_flip = GpuFlip::new(compute.clone());
    if let Some(e) = gpu_flip.lost() {
        return Err(e.to_string());
    }
    let mut gpu = Solver::new(SolverKind::Flip);
    gpu.install(SolverKind::GpuFlip, Box::new(gpu_flip));
    let gpu_flip_ms = median_frame(&mut gpu, scene.clone(), params, Some(flip_ms));
    // A device that failed while measured handed its frames to the CPU,
    // whose stages then show.
    if gpu.counters.stage("pressure") > Duration::ZERO {
        return Err("the device failed while measured".into());
    }
    Ok(Measured {
        flip_ms,
        gpu_flip_ms,
        particles: scene.len(),
        cached: false,
    })
}

/// A water column in the left half of `params`' tank, about `n` particles.
fn standard_scene(params: &Params, n: usize) -> Particles {
    let s = params.particle_spacing;
    let width = 0.5 * params.tank.width;
    let height = (n as f32 * s * s / width).min(0.9 * params.tank.height);
    scenario::dam_break(params, width, height)
}

/// The median frame of `solver` on `particles` [ms], after one frame
/// unmeasured, over [`BUDGET`]; cut short where its first frame is
/// [`CLEARLY_SLOWER`] than `against` [ms].
fn median_frame(
    solver: &mut Solver,
    mut particles: Particles,
    params: &Params,
    against: Option<f64>,
) -> f64 {
    solver.step_frame(&mut particles, params, FRAME);
    let start = Instant::now();
    let mut times = Vec::new();
    while times.len() < *FRAMES.end() && (times.len() < *FRAMES.start() || start.elapsed() < BUDGET)
    {
        let t = Instant::now();
        solver.step_frame(&mut particles, params, FRAME);
        times.push(t.elapsed().as_secs_f64() * 1e3);
        if times.len() == 1 && against.is_some_and(|other| times[0] > CLEARLY_SLOWER * other) {
            break;
        }
    }
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

fn remember(entry: Entry) {
    let mut known = KNOWN.lock().unwrap_or_else(|e| e.into_inner());
    known.retain(|e| e.key != entry.key);
    known.push(entry);
}

/// The adapter as the verdict holds for it: its name, driver and backend.
fn adapter_key(compute: &Compute) -> String {
    let info = &compute.info;
    format!(
        "{} | {} {} | {:?}",
        info.name, info.driver, info.driver_info, info.backend
    )
}

/// This build: the version and the executable's size and time.
fn build_key() -> String {
    let stamp = std::env::current_exe()
        .and_then(std::fs::metadata)
        .map(|m| {
            let time = m
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_secs());
            format!("{} bytes, {time}", m.len())
        })
        .unwrap_or_default();
    format!("{} ({stamp})", env!("CARGO_PKG_VERSION"))
}

/// The cache file: `$RUTSUBO_CACHE_DIR`, else the user's cache folder
/// (`$XDG_CACHE_HOME`, `~/.cache`, `%LOCALAPPDATA%`), then
/// `rutsubo/solver.toml`.
pub fn cache_file() -> Option<PathBuf> {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(dir) = var("RUTSUBO_CACHE_DIR") {
        return Some(dir.join("solver.toml"));
    }
    let base = var("XDG_CACHE_HOME")
        .or_else(|| var("HOME").map(|h| h.join(".cache")))
        .or_else(|| var("LOCALAPPDATA"))?;
    Some(base.join("rutsubo").join("solver.toml"))
}

/// The kept verdicts; none where the file is missing or unreadable (said
/// once in the log: it is only a cache).
fn read_kept() -> Kept {
    let Some(path) = cache_file() else {
        return Kept::default();
    };
    match std::fs::read_to_string(&path) {
        Ok(text) => toml::from_str(&text).unwrap_or_else(|e| {
            log::warn!(
                "{}: not a solver cache ({e}); measuring again",
                path.display()
            );
            Kept::default()
        }),
        Err(_) => Kept::default(),
    }
}

/// Adds `entry` to the cache file (replacing one for the same key), written
/// whole to a new file and moved into place.
fn keep(entry: Entry) {
    let Some(path) = cache_file() else {
        return;
    };
    let mut kept = read_kept();
    kept.verdict.retain(|e| e.key != entry.key);
    kept.verdict.push(entry);
    let excess = kept.verdict.len().saturating_sub(KEPT);
    kept.verdict.drain(..excess);
    let write = || -> std::io::Result<()> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let text = toml::to_string(&kept).map_err(std::io::Error::other)?;
        let header = "# sph.solver = \"auto\": the faster FLIP, measured once per adapter, \
                      build and configuration (rutsubo --recalibrate measures again)\n";
        let tmp = path.with_extension(format!("toml.{}", std::process::id()));
        std::fs::write(&tmp, format!("{header}{text}"))?;
        std::fs::rename(&tmp, &path)
    };
    if let Err(e) = write() {
        log::warn!("{}: cannot keep the solver's verdict ({e})", path.display());
    }
}

/// FNV-1a, 64 bits: a key that is the same on every run (std's hasher is
/// seeded per process).
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

/// `n` with a comma between each three digits: 20,000.
pub fn thousands(n: usize) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (k, c) in digits.chars().enumerate() {
        if k > 0 && (digits.len() - k).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}
