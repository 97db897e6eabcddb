//! Rutsubo's command line: the exhibition (no subcommand), and a
//! subcommand for each other mode (`render`, `replay`, `soak`, `simulate`,
//! `list-cameras`, `print-config`).

use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use rutsubo::io::driver::{Clock, Driver, Tape};
use rutsubo::run::headless::Output;
use rutsubo::run::window::WindowOptions;
use rutsubo::{CaptureMode, Config, Error, Show};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(
    version,
    about = "Visitors become water and jelly: real-time SPH media art",
    long_about = "Visitors become water and jelly: real-time SPH media art.\n\n\
        With no subcommand, runs the exhibition in a window (the options below); \
        the subcommands run the other modes."
)]
struct Cli {
    #[command(flatten)]
    config: ConfigArgs,
    #[command(flatten)]
    show: ShowArgs,
    #[command(flatten)]
    window: WindowArgs,
    /// Run the window drill (resizes, minimise, surface loss) and report.
    #[arg(long, hide = true)]
    drill: bool,
    /// Open the tuning panel at start (T toggles it in the window).
    #[arg(long)]
    panel: bool,
    #[command(subcommand)]
    command: Option<Command>,
}

/// The configuration, for every mode.
#[derive(Args, Debug)]
struct ConfigArgs {
    /// TOML config file.
    #[arg(long, global = true)]
    config: Option<PathBuf>,
    /// Override one config key: --set sph.wcsph.viscosity=3.0 (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE", global = true)]
    sets: Vec<String>,
    /// Measure again which FLIP is faster for sph.solver = "auto" (the
    /// verdict is kept per adapter, build and configuration).
    #[arg(long, global = true)]
    recalibrate: bool,
}

/// The live show: where frames come from, what they become, the inputs.
#[derive(Args, Debug)]
struct ShowArgs {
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
    /// Remote control over OSC on this UDP address: PORT (on 127.0.0.1) or
    /// HOST:PORT. Off unless given.
    #[arg(long, value_name = "ADDR")]
    osc: Option<String>,
    /// Send the show's events (spawned, cleared, reset, fps and particles
    /// every second) as OSC to this UDP address: PORT (on 127.0.0.1) or
    /// HOST:PORT. Off unless given.
    #[arg(long, value_name = "ADDR")]
    osc_out: Option<String>,
    /// Record the show into this folder (config + every silhouette taken,
    /// compressed), to play it again with `rutsubo replay DIR`.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// Stop recording when the recording reaches this size [MB].
    #[arg(long, default_value_t = 1024)]
    record_max_mb: u64,
}

/// The window: where and how it shows.
#[derive(Args, Debug)]
struct WindowArgs {
    /// Fullscreen on the display --display names.
    #[arg(long)]
    fullscreen: bool,
    /// The display for --fullscreen: its name (`rutsubo list-displays`
    /// lists them; a name still finds it when the displays come up in
    /// another order) or its index. The first when not given.
    #[arg(long, alias = "monitor", value_name = "NAME|INDEX")]
    display: Option<String>,
    /// Do not wait for vertical sync.
    #[arg(long)]
    no_vsync: bool,
    /// Close the window by itself after this many frames.
    #[arg(long)]
    frames: Option<u32>,
}

/// Pictures written instead of shown.
#[derive(Args, Debug)]
struct OutArgs {
    /// Write every Nth frame (and the last).
    #[arg(long, default_value_t = 1)]
    every: u32,
    /// Image size, e.g. 960x640.
    #[arg(long, default_value = "960x640")]
    size: String,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the show without a window and write its frames as PNG files.
    Render {
        #[command(flatten)]
        show: ShowArgs,
        /// Frames to run.
        #[arg(long, default_value_t = 600)]
        frames: u32,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        #[command(flatten)]
        output: OutArgs,
    },
    /// Play a recording made with --record, frame for frame as it was
    /// shown: in a window, or as PNG files with --out.
    Replay {
        /// The recording's folder.
        recording: PathBuf,
        /// Write the frames as PNG files into this folder instead of showing them.
        #[arg(long, conflicts_with_all = ["fullscreen", "display", "no_vsync"])]
        out: Option<PathBuf>,
        #[command(flatten)]
        window: WindowArgs,
        #[command(flatten)]
        output: OutArgs,
    },
    /// Run the show headless as fast as possible for minutes of show time,
    /// checking it all along; prints one `soak:` line, fails on a problem.
    Soak {
        /// Show time to run [min].
        #[arg(long, default_value_t = 60.0)]
        minutes: f32,
        /// Render offscreen every Nth frame (0: never).
        #[arg(long, default_value_t = 30)]
        render_every: u32,
        /// Seed of the random OSC packets, config edits and clears.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// Run a scenario with the configured solver, without rendering, and dump CSVs.
    Simulate {
        /// dam-break, settled-tank, block or collapse-box (overrides
        /// scenario.kind); or visitor-drop or visitor-splash: the demo's
        /// whole visitor as jelly, dropped where the show spawns it onto the
        /// floor or into a pool (its length head to feet, frame by frame, goes
        /// to OUT/lengths.csv).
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
    /// List the cameras (index, name, formats).
    ListCameras,
    /// List the displays (index, name, size, position) for --display.
    ListDisplays,
    /// Print the effective config as TOML, each key with its meaning, unit
    /// and allowed values as comments.
    PrintConfig,
}

/// Flags that became subcommands, and what to type instead.
const RETIRED_FLAGS: [(&str, &str); 5] = [
    ("--headless", "rutsubo render --out DIR"),
    ("--replay", "rutsubo replay DIR"),
    ("--list-cameras", "rutsubo list-cameras"),
    ("--list-displays", "rutsubo list-displays"),
    ("--print-config", "rutsubo print-config"),
];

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

fn pair<T: std::str::FromStr>(flag: &'static str, s: &str) -> Result<(T, T), Error> {
    let bad = |reason| Error::Arg {
        flag,
        value: s.to_string(),
        reason,
    };
    let (a, b) = s.split_once('x').ok_or_else(|| bad("expected AxB"))?;
    match (a.trim().parse(), b.trim().parse()) {
        (Ok(a), Ok(b)) => Ok((a, b)),
        _ => Err(bad("expected two numbers AxB")),
    }
}

/// `--size WxH`, each side 1..=16384 px (the device may allow less: the
/// offscreen target checks its own limits before it is made).
fn image_size(s: &str) -> Result<(u32, u32), Error> {
    let (w, h): (u32, u32) = pair("--size", s)?;
    if !(1..=16384).contains(&w) || !(1..=16384).contains(&h) {
        return Err(Error::Arg {
            flag: "--size",
            value: s.to_string(),
            reason: "each side must lie in 1..=16384 pixels",
        });
    }
    Ok((w, h))
}

/// The `--set` overrides the show's own flags stand for, after the user's.
fn show_sets(show: &ShowArgs, sets: &mut Vec<String>) -> Result<(), Error> {
    if let Some(mode) = show.mode {
        let name = format!("{mode:?}").to_lowercase();
        sets.push(format!("show.mode=\"{name}\""));
    }
    if let Some(g) = &show.grid {
        let (c, r): (u32, u32) = pair("--grid", g)?;
        sets.extend([format!("capture.cols={c}"), format!("capture.rows={r}")]);
    }
    if let Some(t) = &show.tank {
        let (w, h): (f32, f32) = pair("--tank", t)?;
        sets.extend([
            format!("sph.tank.width={w:?}"),
            format!("sph.tank.height={h:?}"),
        ]);
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), Error> {
    if cli.config.recalibrate {
        rutsubo::show::gpu_solver::calibration::recalibrate();
    }
    let mut sets = cli.config.sets.clone();
    let file = cli.config.config.as_deref();
    match &cli.command {
        None => show_sets(&cli.show, &mut sets)?,
        Some(Command::Render { show, .. }) => show_sets(show, &mut sets)?,
        Some(Command::Simulate {
            scenario,
            particles,
            ..
        }) => {
            let sph_scenario = scenario
                .iter()
                .filter(|s| rutsubo::show::visitor::VisitorScene::parse(s).is_none());
            sets.extend(sph_scenario.map(|s| format!("scenario.kind=\"{s}\"")));
            sets.extend(particles.iter().map(|n| format!("scenario.particles={n}")));
        }
        _ => {}
    }
    let load = || Config::load(file, &sets);
    match cli.command {
        None => exhibition(&cli.show, &cli.window, cli.panel, cli.drill, file, &sets),
        Some(Command::Render {
            show,
            frames,
            out,
            output,
        }) => render(&show, load()?, frames, out, &output),
        Some(Command::Replay {
            recording,
            out,
            window,
            output,
        }) => replay(&recording, out, &window, &output),
        Some(Command::Soak {
            minutes,
            render_every,
            seed,
        }) => {
            let options = rutsubo::run::soak::SoakOptions {
                minutes,
                render_every,
                seed,
                ..Default::default()
            };
            let report = rutsubo::run::soak::run(load()?, &sets, options)?;
            println!("{report}");
            let failures = report.failures();
            if failures.is_empty() {
                Ok(())
            } else {
                Err(Error::Soak(failures))
            }
        }
        Some(Command::Simulate {
            scenario,
            seconds,
            dump_every,
            out,
            ..
        }) => {
            let visitor = scenario
                .as_deref()
                .and_then(rutsubo::show::visitor::VisitorScene::parse);
            let summary = match visitor {
                Some(scene) => {
                    rutsubo::run::simulate::visitor(&load()?, scene, seconds, dump_every, &out)?
                }
                None => rutsubo::run::simulate::run(&load()?, seconds, dump_every, &out)?,
            };
            println!("{summary}");
            Ok(())
        }
        Some(Command::ListDisplays) => {
            print!(
                "{}",
                rutsubo::run::display::listing(&rutsubo::run::window::list_displays()?)
            );
            Ok(())
        }
        Some(Command::ListCameras) => {
            print!("{}", rutsubo::io::source::list_cameras()?);
            Ok(())
        }
        Some(Command::PrintConfig) => {
            print!(
                "{}",
                rutsubo::config::reference::annotate(&load()?.to_toml())
            );
            Ok(())
        }
    }
}

/// The live show's source (with the demo to fall back on when a camera
/// fails), remote control and recording, as `show` asks.
struct Live {
    source: Box<dyn capture::FrameSource>,
    fallback: Option<Box<dyn capture::FrameSource>>,
    osc: Option<rutsubo::io::osc::Listener>,
    osc_out: Option<rutsubo::io::osc::Publisher>,
    tape: Tape,
}

impl Live {
    fn open(show: &ShowArgs, config: &Config) -> Result<Self, Error> {
        let tape = match &show.record {
            Some(dir) => {
                let r = rutsubo::io::record::Recorder::start(dir, config, show.record_max_mb)?;
                eprintln!("rutsubo: recording into {}", dir.display());
                Tape::Record(r)
            }
            None => Tape::None,
        };
        let osc = match &show.osc {
            Some(spec) => Some(rutsubo::io::osc::Listener::bind(
                rutsubo::io::osc::address(spec)?,
            )?),
            None => None,
        };
        if let Some(o) = &osc {
            eprintln!("rutsubo: OSC on {}", o.local_addr());
        }
        let osc_out = match &show.osc_out {
            Some(spec) => Some(rutsubo::io::osc::Publisher::connect(
                rutsubo::io::osc::address_of("--osc-out", spec)?,
            )?),
            None => None,
        };
        if let Some(o) = &osc_out {
            eprintln!("rutsubo: OSC events to {}", o.peer());
        }
        let (cw, ch) = pair::<u32>("--camera-size", &show.camera_size)?;
        let (source, live) = rutsubo::io::source::open_source(
            &show.source,
            show.sequence_fps,
            (cw, ch, show.camera_fps),
        )?;
        let fallback = live.then(|| Box::new(capture::DemoSource::default()) as _);
        Ok(Self {
            source,
            fallback,
            osc,
            osc_out,
            tape,
        })
    }

    /// The show on this source, capture as `mode` says, and its driver.
    fn start(self, config: Config, mode: CaptureMode, clock: Clock) -> (Show, Driver) {
        let mut show = Show::new(config, self.source, self.fallback, mode);
        show.keep_journal(matches!(self.tape, Tape::Record(_)));
        eprintln!("rutsubo: source: {}", show.source_name());
        if let Some(choice) = show.solver_choice() {
            eprintln!("rutsubo: {choice}");
        }
        let driver = Driver::new(clock)
            .with_osc(self.osc)
            .with_osc_out(self.osc_out)
            .with_tape(self.tape);
        (show, driver)
    }
}

/// No subcommand: the exhibition, in a window.
fn exhibition(
    args: &ShowArgs,
    window: &WindowArgs,
    panel: bool,
    drill: bool,
    file: Option<&std::path::Path>,
    sets: &[String],
) -> Result<(), Error> {
    let config = Config::load(file, sets)?;
    let options = window_options(window, &config.show, panel, drill);
    let (show, driver) =
        Live::open(args, &config)?.start(config, CaptureMode::Thread, Clock::real());
    // Saved edits of the config file reach the running show.
    let watch =
        file.map(|path| rutsubo::config::ConfigWatch::new(path, sets, Duration::from_secs(1)));
    let report = rutsubo::run::window::run(show, options, driver.with_watch(watch))?;
    println!("{report}");
    Ok(())
}

/// `render`: the live show, headless, at a fixed 60 fps clock with capture
/// inline, so that it is the same frame for frame every time.
fn render(
    args: &ShowArgs,
    config: Config,
    frames: u32,
    out: PathBuf,
    output: &OutArgs,
) -> Result<(), Error> {
    let output = headless_output(out, output)?;
    let live = Live::open(args, &config)?;
    let (mut show, mut driver) =
        live.start(config, CaptureMode::Inline, Clock::Fixed { rate: 60.0 });
    let written = rutsubo::run::headless::run(&mut show, &mut driver, u64::from(frames), &output)?;
    println!(
        "wrote {} frames to {} ({} particles at the end)",
        written.paths.len(),
        output.dir.display(),
        show.particles().len()
    );
    let c = show.tank().counters();
    let per_frame = |v: u64| v as f64 / c.frames.max(1) as f64;
    println!(
        "summary: frames={} spawns={} particles={} substeps={} bus_bytes_per_frame={:.0} waits_per_frame={:.2} drawing_bytes_per_frame={:.0}",
        c.frames,
        show.spawns(),
        show.particles().len(),
        c.substeps,
        per_frame(c.bus_bytes),
        per_frame(c.device_waits),
        written.drawing_bytes as f64 / written.paths.len().max(1) as f64,
    );
    Ok(())
}

fn headless_output(dir: PathBuf, output: &OutArgs) -> Result<Output, Error> {
    Ok(Output {
        dir,
        every: output.every,
        size: image_size(&output.size)?,
    })
}

/// The window's options from the command line, over the config's
/// `show.fullscreen` and `show.display`.
fn window_options(
    window: &WindowArgs,
    show: &rutsubo::ShowParams,
    panel: bool,
    drill: bool,
) -> WindowOptions {
    let configured = Some(show.display.as_str()).filter(|d| !d.trim().is_empty());
    WindowOptions {
        fullscreen: window.fullscreen || show.fullscreen,
        display: window
            .display
            .as_deref()
            .or(configured)
            .map(rutsubo::run::display::DisplayChoice::parse),
        vsync: !window.no_vsync,
        frames: window.frames.map(u64::from),
        drill,
        panel,
    }
}

/// `replay DIR`: the recording's config and frames, in a window or as PNGs.
fn replay(
    dir: &std::path::Path,
    out: Option<PathBuf>,
    window: &WindowArgs,
    output: &OutArgs,
) -> Result<(), Error> {
    let (config, replay) = rutsubo::io::record::Replay::open(dir)?;
    let source = Box::new(rutsubo::io::record::NoCamera);
    let options = window_options(window, &config.show, false, false);
    let recorded = config.sph.solver;
    let mut show = Show::new(config, source, None, CaptureMode::Inline);
    if !recorded.is_met_by(show.solver_kind()) {
        eprintln!(
            "rutsubo: the recording ran {}, which cannot run here; replaying on {}: the \
             frames will differ from the recorded show's",
            sph_core::solver::registration(recorded).name,
            sph_core::solver::registration(show.solver_kind()).name
        );
    }
    let mut driver = Driver::new(Clock::real()).with_tape(Tape::Replay(replay));
    let Some(out) = out else {
        let report = rutsubo::run::window::run(show, options, driver)?;
        println!("{report}");
        return Ok(());
    };
    let output = headless_output(out, output)?;
    let frames = window.frames.map_or(u64::MAX, u64::from);
    let written = rutsubo::run::headless::run(&mut show, &mut driver, frames, &output)?;
    println!(
        "replayed {} frames, wrote {} to {} ({} particles at the end)",
        driver.frames(),
        written.paths.len(),
        output.dir.display(),
        show.particles().len()
    );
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
        Err(e) => return fail(&Error::from(e)),
    }
    refuse_retired_flags();
    let matches = Cli::command().get_matches();
    refuse_exhibition_flags(&matches);
    let cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if needs_no_display(&cli) {
        skip_display_probe();
    }
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    // Ctrl-C (and SIGTERM) ask the loops to finish their frame and exit with 0.
    if let Err(e) = ctrlc::set_handler(rutsubo::request_quit) {
        log::warn!("cannot install the Ctrl-C handler: {e}");
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(&e),
    }
}

/// Prints `error` once, with the causes its text does not already hold.
fn fail(error: &Error) -> ExitCode {
    eprintln!("rutsubo: {}", rutsubo::error::report(error));
    ExitCode::FAILURE
}

/// A flag that became a subcommand is refused with what to type instead
/// (clap alone would only call it unknown).
fn refuse_retired_flags() {
    let args = std::env::args().skip(1).take_while(|a| a != "--");
    for arg in args {
        let flag = arg.split('=').next().unwrap_or_default();
        if let Some((_, instead)) = RETIRED_FLAGS.iter().find(|(f, _)| *f == flag) {
            Cli::command()
                .error(
                    clap::error::ErrorKind::UnknownArgument,
                    format!("{flag} is now a subcommand: {instead}"),
                )
                .exit();
        }
    }
}

/// The exhibition's own flags (all but `--config` and `--set`) go with no
/// subcommand: given with one, they are refused, naming both, instead of
/// being ignored.
fn refuse_exhibition_flags(matches: &clap::ArgMatches) {
    let Some((name, _)) = matches.subcommand() else {
        return;
    };
    let cli = Cli::command();
    let given = cli
        .get_arguments()
        .filter(|a| !a.is_global_set())
        .find(|a| {
            matches.value_source(a.get_id().as_str())
                == Some(clap::parser::ValueSource::CommandLine)
        });
    if let Some(arg) = given {
        let flag = arg.get_long().unwrap_or_else(|| arg.get_id().as_str());
        Cli::command()
            .error(
                clap::error::ErrorKind::ArgumentConflict,
                format!("--{flag} goes with the exhibition (no subcommand), not with '{name}'"),
            )
            .exit();
    }
}

/// Whether the mode draws nowhere or only offscreen.
fn needs_no_display(cli: &Cli) -> bool {
    match &cli.command {
        None => false,
        Some(Command::Replay { out, .. }) => out.is_some(),
        Some(_) => true,
    }
}

/// Mesa's Vulkan device-selection layer looks for a Wayland display to rank
/// the adapters by, and with no `XDG_RUNTIME_DIR` prints an error each time
/// it looks. A run that shows nothing has no display to rank by: the layer
/// is switched off for it (`NODEVICE_SELECT`), unless the user set it.
#[allow(unsafe_code)]
fn skip_display_probe() {
    if std::env::var_os("NODEVICE_SELECT").is_none() {
        // SAFETY: called from main before any other thread exists (the
        // logger and the Ctrl-C handler come after), so nothing reads the
        // environment meanwhile.
        unsafe { std::env::set_var("NODEVICE_SELECT", "1") };
    }
}
