//! Rutsubo's command line: the exhibition (default), headless rendering,
//! `simulate`, and `--print-config`.

use clap::{CommandFactory, Parser, Subcommand};
use rutsubo::{CaptureMode, Config, Show};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Visitors become water and jelly: real-time SPH media art"
)]
struct Cli {
    /// Frame source: `camera`, `camera:N`, `demo`, or a folder / GIF of frames.
    #[arg(long, default_value = "camera")]
    source: String,
    /// Material of new bodies (overrides show.mode).
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// Pixelization grid, e.g. 64x96 (overrides capture.cols / capture.rows).
    #[arg(long)]
    grid: Option<String>,
    /// Tank size in metres, e.g. 3.84x2.56 (overrides sph.tank).
    #[arg(long)]
    tank: Option<String>,
    /// TOML config file.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Override one config key: --set sph.wcsph.viscosity=3.0 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", global = true)]
    sets: Vec<String>,
    /// Fullscreen on monitor --monitor.
    #[arg(long)]
    fullscreen: bool,
    /// Monitor index for --fullscreen.
    #[arg(long, default_value_t = 0)]
    monitor: usize,
    /// Do not wait for vertical sync.
    #[arg(long)]
    no_vsync: bool,
    /// Render without a window to PNG files.
    #[arg(
        long,
        requires = "out",
        conflicts_with_all = ["fullscreen", "panel", "no_vsync", "drill"]
    )]
    headless: bool,
    /// Frames to run: with --headless (default 600), or in the window, which
    /// then closes by itself.
    #[arg(long)]
    frames: Option<u32>,
    /// Write every Nth frame with --headless.
    #[arg(long, default_value_t = 1)]
    every: u32,
    /// Output folder for --headless.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Image size for --headless, e.g. 960x640.
    #[arg(long, default_value = "960x640")]
    size: String,
    /// Remote control over OSC on this UDP address: PORT (on 127.0.0.1) or
    /// HOST:PORT. Off unless given.
    #[arg(long, value_name = "ADDR")]
    osc: Option<String>,
    /// Record the show into this folder (config + every silhouette taken,
    /// compressed), to play it again with --replay.
    #[arg(long, value_name = "DIR", conflicts_with = "replay")]
    record: Option<PathBuf>,
    /// Stop recording when the recording reaches this size [MB].
    #[arg(long, default_value_t = 1024)]
    record_max_mb: u64,
    /// Play a recording made with --record (window, or --headless), frame
    /// for frame as it was shown.
    #[arg(long, value_name = "DIR")]
    replay: Option<PathBuf>,
    /// Open the tuning panel at start (T toggles it in the window).
    #[arg(long)]
    panel: bool,
    /// List the cameras (index, name, formats) and exit.
    #[arg(long, exclusive = true)]
    list_cameras: bool,
    /// Camera resolution to ask for, e.g. 1280x720 (the nearest offered is
    /// used and logged).
    #[arg(long, default_value = "640x480")]
    camera_size: String,
    /// Camera frame rate to ask for.
    #[arg(long, default_value_t = 30)]
    camera_fps: u32,
    /// Frame rate of image sequences.
    #[arg(long, default_value_t = 30.0)]
    sequence_fps: f64,
    /// Run the window drill (resizes, minimise, surface loss) and report.
    #[arg(long, hide = true)]
    drill: bool,
    /// Print the effective config as TOML, each key with its meaning, unit
    /// and allowed values as comments, and exit.
    #[arg(long, conflicts_with_all = ["headless", "record", "replay", "fullscreen", "panel"])]
    print_config: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the show headless as fast as possible for minutes of show time,
    /// checking it all along; prints one `soak:` line, fails on a problem.
    Soak {
        /// Show time to run [min].
        #[arg(long, default_value_t = 60.0)]
        minutes: f32,
        /// Render offscreen every Nth frame (0: never).
        #[arg(long, default_value_t = 30)]
        render_every: u32,
    },
    /// Run a scenario with the configured solver, without rendering, and dump CSVs.
    Simulate {
        /// dam-break, settled-tank, block or collapse-box (overrides scenario.kind).
        #[arg(long)]
        scenario: Option<String>,
        /// Particle count (sizes the scenario and the tank).
        #[arg(long)]
        particles: Option<usize>,
        /// Simulated seconds.
        #[arg(long, default_value_t = 1.0)]
        seconds: f32,
        /// Seconds between dumps (0: only the last state).
        #[arg(long, default_value_t = 0.0)]
        dump_every: f32,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
}

impl Command {
    /// The subcommand as typed.
    fn name(&self) -> &'static str {
        match self {
            Command::Soak { .. } => "soak",
            Command::Simulate { .. } => "simulate",
        }
    }
}

/// `--mode` on the command line; the CLI's own type, so that the show's
/// `Mode` carries no clap trait. Spelled as `show.mode` is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum ModeArg {
    /// Every body is water.
    Water,
    /// Every body is jelly.
    Jelly,
    /// Bodies alternate between water and jelly.
    Mixed,
}

fn pair<T: std::str::FromStr>(flag: &str, s: &str) -> Result<(T, T), String> {
    let (a, b) = s
        .split_once('x')
        .ok_or_else(|| format!("{flag} {s}: expected AxB"))?;
    match (a.trim().parse(), b.trim().parse()) {
        (Ok(a), Ok(b)) => Ok((a, b)),
        _ => Err(format!("{flag} {s}: expected two numbers AxB")),
    }
}

/// `--size WxH`, each side 1..=16384 px (the device may allow less: the
/// offscreen target checks its own limits before it is made).
fn image_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h): (u32, u32) = pair("--size", s)?;
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(format!(
            "--size {s}: each side must lie in 1..=16384 pixels"
        ));
    }
    Ok((w, h))
}

fn run(cli: Cli) -> Result<(), String> {
    let mut sets = cli.sets.clone();
    if let Some(mode) = cli.mode {
        sets.push(format!(
            "show.mode=\"{}\"",
            format!("{mode:?}").to_lowercase()
        ));
    }
    if let Some(g) = &cli.grid {
        let (c, r): (u32, u32) = pair("--grid", g)?;
        sets.extend([format!("capture.cols={c}"), format!("capture.rows={r}")]);
    }
    if let Some(t) = &cli.tank {
        let (w, h): (f32, f32) = pair("--tank", t)?;
        sets.extend([
            format!("sph.tank.width={w:?}"),
            format!("sph.tank.height={h:?}"),
        ]);
    }
    if let Some(Command::Simulate {
        scenario: Some(s), ..
    }) = &cli.command
    {
        sets.push(format!("scenario.kind=\"{s}\""));
    }
    if let Some(Command::Simulate {
        particles: Some(n), ..
    }) = &cli.command
    {
        sets.push(format!("scenario.particles={n}"));
    }
    let config = Config::load(cli.config.as_deref(), &sets).map_err(|e| e.to_string())?;
    if cli.list_cameras {
        print!("{}", rutsubo::list_cameras()?);
        return Ok(());
    }
    if cli.print_config {
        print!("{}", rutsubo::reference::annotate(&config.to_toml()));
        return Ok(());
    }
    if let Some(Command::Simulate {
        seconds,
        dump_every,
        out,
        ..
    }) = &cli.command
    {
        println!(
            "{}",
            rutsubo::simulate::run(&config, *seconds, *dump_every, out)?
        );
        return Ok(());
    }
    if let Some(Command::Soak {
        minutes,
        render_every,
    }) = &cli.command
    {
        let options = rutsubo::soak::SoakOptions {
            minutes: *minutes,
            render_every: *render_every,
            ..Default::default()
        };
        let report = rutsubo::soak::run(config, options)?;
        println!("{report}");
        let failures = report.failures();
        return if failures.is_empty() {
            Ok(())
        } else {
            Err(format!("soak failed: {}", failures.join("; ")))
        };
    }
    if let Some(dir) = &cli.replay {
        return replay(&cli, dir);
    }
    let mut recorder = match &cli.record {
        Some(dir) => {
            let r = rutsubo::record::Recorder::start(dir, &config, cli.record_max_mb)?;
            eprintln!("rutsubo: recording into {}", dir.display());
            Some(r)
        }
        None => None,
    };
    let mut osc = match &cli.osc {
        Some(spec) => Some(rutsubo::osc::Listener::bind(rutsubo::osc::address(spec)?)?),
        None => None,
    };
    if let Some(o) = &osc {
        eprintln!("rutsubo: OSC on {}", o.local_addr());
    }
    let (cw, ch) = pair::<u32>("--camera-size", &cli.camera_size)?;
    let (source, live) =
        rutsubo::open_source(&cli.source, cli.sequence_fps, (cw, ch, cli.camera_fps))?;
    let fallback: Option<Box<dyn capture::FrameSource>> =
        live.then(|| Box::new(capture::DemoSource::default()) as _);
    if cli.headless {
        let out = cli.out.expect("clap requires --out with --headless");
        let size = image_size(&cli.size)?;
        // Inline capture: a headless run is the same, frame for frame, every time.
        let mut show = Show::new(config, source, fallback, CaptureMode::Inline);
        show.keep_journal(recorder.is_some());
        eprintln!("rutsubo: source: {}", show.source_name());
        let frames = cli.frames.unwrap_or(600);
        let driver = rutsubo::headless::Driver::Live {
            osc: osc.as_mut(),
            recorder: recorder.as_mut(),
        };
        let written = rutsubo::headless::run(&mut show, frames, cli.every, &out, size, driver)?;
        println!(
            "wrote {} frames to {} ({} particles at the end)",
            written.len(),
            out.display(),
            show.particles().len()
        );
        return Ok(());
    }
    let options = window_options(&cli, true);
    let mut show = Show::new(config, source, fallback, CaptureMode::Thread);
    show.keep_journal(recorder.is_some());
    eprintln!("rutsubo: source: {}", show.source_name());
    // Saved edits of the config file reach the running show.
    let watch = cli.config.as_deref().map(|path| {
        rutsubo::config::ConfigWatch::new(path, &sets, std::time::Duration::from_secs(1))
    });
    let tape = recorder.map_or(rutsubo::window::Tape::None, rutsubo::window::Tape::Record);
    let report = rutsubo::window::run(show, options, watch, osc, tape)?;
    println!("{report}");
    Ok(())
}

/// The window's options from the command line; a replay (`live` false)
/// runs no drill and starts with the panel closed.
fn window_options(cli: &Cli, live: bool) -> rutsubo::window::WindowOptions {
    rutsubo::window::WindowOptions {
        fullscreen: cli.fullscreen,
        monitor: cli.monitor,
        vsync: !cli.no_vsync,
        frames: cli.frames.map(u64::from),
        drill: live && cli.drill,
        panel: live && cli.panel,
    }
}

/// `--replay DIR`: the recording's config and frames, in a window or headless.
fn replay(cli: &Cli, dir: &std::path::Path) -> Result<(), String> {
    let (config, mut replay) = rutsubo::record::Replay::open(dir)?;
    let source = Box::new(rutsubo::record::NoCamera);
    if cli.headless {
        let out = cli
            .out
            .clone()
            .expect("clap requires --out with --headless");
        let size = image_size(&cli.size)?;
        let mut show = Show::new(config, source, None, CaptureMode::Inline);
        let frames = cli.frames.unwrap_or(u32::MAX);
        let driver = rutsubo::headless::Driver::Replay(&mut replay);
        let written = rutsubo::headless::run(&mut show, frames, cli.every, &out, size, driver)?;
        println!(
            "replayed {} frames, wrote {} to {} ({} particles at the end)",
            replay.frames(),
            written.len(),
            out.display(),
            show.particles().len()
        );
        return Ok(());
    }
    let options = window_options(cli, false);
    let show = Show::new(config, source, None, CaptureMode::Inline);
    let tape = rutsubo::window::Tape::Replay(replay);
    let report = rutsubo::window::run(show, options, None, None, tape)?;
    println!("{report}");
    Ok(())
}

fn main() -> ExitCode {
    // First, and alone: on a processor older than the build's target the
    // rest of the program may use instructions it lacks.
    if !sph_core::simd::cpu_supported() {
        sph_core::simd::refuse_old_cpu();
    }
    run_main()
}

#[inline(never)]
fn run_main() -> ExitCode {
    match sph_core::simd::init() {
        Ok(path) if path != sph_core::simd::Path::best() => {
            eprintln!("rutsubo: vector path {path} ({})", sph_core::simd::ENV);
        }
        Ok(_) => {}
        Err(e) => {
            eprintln!("rutsubo: {e}");
            return ExitCode::FAILURE;
        }
    }
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    // Ctrl-C (and SIGTERM) ask the loops to finish their frame and exit with 0.
    if let Err(e) = ctrlc::set_handler(rutsubo::request_quit) {
        log::warn!("cannot install the Ctrl-C handler: {e}");
    }
    let cli = Cli::parse();
    // A flag that ends the program at once (listing, printing) does not go
    // with a mode of running it: refused as clap refuses conflicting flags.
    if let Some(command) = &cli.command
        && (cli.list_cameras || cli.print_config)
    {
        let flag = if cli.list_cameras {
            "--list-cameras"
        } else {
            "--print-config"
        };
        Cli::command()
            .error(
                clap::error::ErrorKind::ArgumentConflict,
                format!(
                    "{flag} cannot be used with the subcommand '{}'",
                    command.name()
                ),
            )
            .exit();
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rutsubo: {e}");
            ExitCode::FAILURE
        }
    }
}
