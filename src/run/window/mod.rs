//! The exhibition window: winit 0.30 event loop, keys, fullscreen, and a
//! render path that survives minimising, zero sizes and lost surfaces.

mod drill;
mod probe;

pub use probe::PROBE_ENV;

use crate::io::driver::{Driver, Step};
use crate::run::display::{Display, DisplayChoice};
use crate::run::panel::Panel;
use crate::{Error, Mode, Show};
use drill::drill_step;
use probe::Probe;
use render::{Gpu, ParticlePipeline, TextOverlay, UiLayer, WindowTarget};
use std::sync::Arc;
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, KeyEvent, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::monitor::MonitorHandle;
use winit::window::{Fullscreen, Window, WindowId};

/// Window options from the command line.
#[derive(Clone, Debug, Default)]
pub struct WindowOptions {
    /// Start fullscreen.
    pub fullscreen: bool,
    /// The display for fullscreen (the first when `None`, or when the one
    /// named is not there).
    pub display: Option<DisplayChoice>,
    /// Wait for vertical sync.
    pub vsync: bool,
    /// Quit after this many frames (tests, timed runs).
    pub frames: Option<u64>,
    /// Run the window drill: shrink to 1 x 1, minimise, restore, zero-size
    /// and lost-surface recovery, grow again (see [`drill_step`]).
    pub drill: bool,
    /// Open the tuning panel at start (T toggles it).
    pub panel: bool,
}

/// What a window run did, printed when it ends.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WindowReport {
    /// Frames stepped.
    pub frames: u64,
    /// Frames presented (fewer when minimised or the surface was lost).
    pub presented: u64,
    /// Particles at the end.
    pub particles: usize,
    /// Bodies spawned.
    pub spawns: u64,
    /// Number of the last frame that reached the screen.
    pub last_presented: u64,
    /// Graphics errors wgpu reported (logged, not fatal).
    pub gpu_errors: u64,
    /// Edits the tuning panel applied to the show.
    pub panel_edits: u64,
    /// Styles (`view.style`) that reached the screen, each counted once.
    pub styles: u32,
}

impl std::fmt::Display for WindowReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "window: frames={} presented={} last_presented={} particles={} spawns={} gpu_errors={} panel_edits={} styles={}",
            self.frames,
            self.presented,
            self.last_presented,
            self.particles,
            self.spawns,
            self.gpu_errors,
            self.panel_edits,
            self.styles
        )
    }
}

/// The window's GPU side.
pub(crate) struct Target {
    pub(crate) window: WindowTarget,
    pub(crate) gpu: Gpu,
    particles: ParticlePipeline,
    overlay: TextOverlay,
    ui: UiLayer,
}

struct App {
    show: Show,
    options: WindowOptions,
    target: Option<Target>,
    /// The clock, the inputs and the tape that step the show.
    driver: Driver,
    overlay: bool,
    last_overlay: Option<Instant>,
    render_ms: f32,
    report: WindowReport,
    /// A bit per style that reached the screen.
    styles_shown: u32,
    error: Option<Error>,
    /// When rendering panicked: the window is opened again at this time.
    reopen_at: Option<Instant>,
    /// A message for the overlay (config reloaded, or why not) and when it came.
    status: Option<(String, Instant)>,
    /// The tuning panel (made with the window).
    panel: Option<Panel>,
    /// Where the panel saves.
    panel_path: std::path::PathBuf,
    /// What the window test watches, when it asked ([`PROBE_ENV`]).
    probe: Option<Probe>,
}

/// Runs the show in a window, stepped by `driver` (its clock, inputs and
/// tape), until quit: a key, closing the window, Ctrl-C, `options.frames`,
/// or the end of the recording played. An error when no display exists.
pub fn run(show: Show, options: WindowOptions, driver: Driver) -> Result<WindowReport, Error> {
    let event_loop = EventLoop::new().map_err(Error::NoDisplay)?;
    event_loop.set_control_flow(ControlFlow::Poll);
    // The panel saves into the config file the show was started with.
    let panel_path = driver
        .config_path()
        .map_or_else(|| "rutsubo.toml".into(), |p| p.to_path_buf());
    let mut app = App {
        show,
        options,
        target: None,
        driver,
        overlay: true,
        last_overlay: None,
        render_ms: 0.0,
        report: WindowReport::default(),
        styles_shown: 0,
        error: None,
        reopen_at: None,
        status: None,
        panel: None,
        panel_path,
        probe: Probe::installed(),
    };
    event_loop.run_app(&mut app).map_err(Error::EventLoop)?;
    app.report.panel_edits = app.panel.as_ref().map_or(0, |p| p.applied);
    app.report.particles = app.show.particles().len();
    app.report.spawns = app.show.spawns();
    app.report.gpu_errors = app.target.as_ref().map_or(0, |t| t.gpu.errors());
    app.error.map_or(Ok(app.report), Err)
}

impl App {
    /// Fullscreen on the display the options name, said on stderr.
    fn fullscreen(&self, event_loop: &ActiveEventLoop) -> Option<Fullscreen> {
        let mut found = displays(event_loop);
        let list: Vec<Display> = found.iter().map(|(d, _)| d.clone()).collect();
        let pick = match &self.options.display {
            None => 0,
            Some(choice) => crate::run::display::choose(&list, choice).unwrap_or_else(|why| {
                log::warn!("{why}; fullscreen on the first display");
                0
            }),
        };
        if pick < found.len() {
            let (display, monitor) = found.swap_remove(pick);
            eprintln!("rutsubo: fullscreen on {display}");
            Some(Fullscreen::Borderless(Some(monitor)))
        } else {
            eprintln!("rutsubo: fullscreen on the current display (the system lists none)");
            Some(Fullscreen::Borderless(None))
        }
    }

    fn key(&mut self, event_loop: &ActiveEventLoop, key: &Key) {
        let show = &mut self.show;
        match key.as_ref() {
            Key::Named(NamedKey::Escape) | Key::Character("q") => event_loop.exit(),
            Key::Named(NamedKey::Space) => show.request_spawn(),
            Key::Character("c") => show.request_clear(),
            Key::Character("1") => show.set_mode(Mode::Water),
            Key::Character("2") => show.set_mode(Mode::Jelly),
            Key::Character("3") => show.set_mode(Mode::Mixed),
            Key::Character("b") => show.recalibrate(),
            Key::Character("m") => show.toggle_mirror(),
            Key::Character("p") => show.toggle_pause(),
            Key::Character("v") => {
                let mut config = show.config().clone();
                config.view.style = config.view.style.next();
                show.apply_config(config);
            }
            Key::Character("r") => self.reload(true),
            Key::Character("t") => {
                if let Some(p) = &mut self.panel {
                    p.toggle();
                }
            }
            Key::Character("o") => {
                self.overlay = !self.overlay;
                self.last_overlay = None;
            }
            Key::Character("f") => {
                if let Some(t) = &self.target {
                    let window = &t.window.window;
                    let full = if window.fullscreen().is_some() {
                        None
                    } else {
                        self.fullscreen(event_loop)
                    };
                    // No pointer over the picture in fullscreen.
                    window.set_cursor_visible(full.is_none());
                    window.set_fullscreen(full);
                }
            }
            _ => {}
        }
    }
}

impl App {
    /// One frame: step the show, draw it with the overlay, present.
    fn redraw(&mut self, event_loop: &ActiveEventLoop) {
        match self.driver.step(&mut self.show) {
            Ok(Step::Stepped) => {}
            Ok(Step::TapeEnded) => {
                log::warn!("the recording ends after {} frames", self.driver.frames());
                event_loop.exit();
            }
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
        self.report.frames = self.driver.frames();
        // A window destroyed under us makes winit panic (X11 errors are
        // unwrapped); so may a driver. Drop the window and open a new one in a
        // second, unless the window was closed, which ends the show.
        let drawn = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| self.draw()));
        if let Err(panic) = drawn {
            let msg = crate::show::panic::message(&*panic);
            log::error!("rendering panicked ({msg}); opening the window again");
            let dead = self.target.take();
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| drop(dead)));
            self.reopen_at = Some(Instant::now() + std::time::Duration::from_secs(1));
        }
        if self.options.frames.is_some_and(|n| self.report.frames >= n) {
            event_loop.exit();
        }
    }

    /// Draws the frame and the overlay, presents, runs the drill step.
    fn draw(&mut self) {
        let Some(t) = &mut self.target else { return };
        // The overlay's text changes twice a second, so it can be read.
        if self
            .last_overlay
            .is_none_or(|l| l.elapsed().as_secs_f32() > 0.5)
        {
            self.last_overlay = Some(Instant::now());
            let [first, second] = self.show.overlay_lines();
            let third = format!("{second} | render {:.1} ms", self.render_ms);
            let scale = (t.window.window.inner_size().height / 540).clamp(1, 4);
            // A reload's message stays ten seconds, overlay or not.
            self.status = self
                .status
                .take()
                .filter(|(_, at)| at.elapsed().as_secs_f32() < 10.0);
            let status = self.status.as_ref().map(|(m, _)| m.as_str());
            let mut lines = Vec::new();
            if self.overlay {
                lines.extend([first.as_str(), third.as_str(), KEYS]);
            }
            lines.extend(status);
            t.overlay.set_text(&lines, scale);
            log::debug!("{first} | {third}");
        }
        let tank = [
            self.show.config().sph.tank.width,
            self.show.config().sph.tank.height,
        ];
        if let Some(panel) = &mut self.panel {
            panel.run(&t.window.window, &mut self.show);
            if let Some(probe) = &mut self.probe {
                probe.panel(panel);
            }
        }
        let ui = self.panel.as_ref().and_then(|p| p.frame());
        let t0 = Instant::now();
        self.show.set_pictures(&t.gpu, &mut t.particles);
        let shown = t.window.present(
            &t.gpu,
            &mut t.particles,
            Some(&mut t.overlay),
            tank,
            &self.show.config().view,
            self.show.drawn(),
            ui.as_ref().map(|f| (&mut t.ui, f)),
        );
        let drew_ui = ui.is_some() && shown;
        if let Some(panel) = &mut self.panel {
            panel.drawn(drew_ui);
        }
        self.render_ms = t0.elapsed().as_secs_f32() * 1e3;
        if shown {
            if self.report.presented == 0
                && let Some(probe) = &self.probe
            {
                probe.presenting();
            }
            self.report.presented += 1;
            let style = self.show.config().view.style;
            if self.styles_shown & (1 << style as u32) == 0 {
                self.styles_shown |= 1 << style as u32;
                self.report.styles += 1;
                if let Some(probe) = &self.probe {
                    probe.style_shown(style.name());
                }
            }
            self.report.last_presented = self.report.frames;
        }
        if self.options.drill {
            drill_step(t, self.report.frames);
        }
    }

    /// Takes the config file's new state, when it changed (or at once when
    /// `now`): a bad edit is logged and shown, and the show goes on as it was.
    fn reload(&mut self, now: bool) {
        if let Some(message) = self.driver.reload(&mut self.show, now) {
            self.status = Some((message, Instant::now()));
            self.last_overlay = None;
        }
    }

    /// Opens the window and its GPU side; failing that, ends the run with
    /// the error.
    fn open(&mut self, event_loop: &ActiveEventLoop) {
        let mut attrs = Window::default_attributes()
            .with_title("Rutsubo")
            .with_inner_size(winit::dpi::LogicalSize::new(1280, 720));
        if self.options.fullscreen {
            attrs = attrs.with_fullscreen(self.fullscreen(event_loop));
        }
        let made = event_loop
            .create_window(attrs)
            .map_err(Error::Window)
            .and_then(|w| {
                // No pointer over the picture in fullscreen.
                w.set_cursor_visible(!self.options.fullscreen);
                let wanted = crate::show::gpu_solver::solver_limits;
                WindowTarget::new(Arc::new(w), self.options.vsync, &wanted)
                    .map_err(Error::WindowSurface)
            });
        match made {
            Ok((window, gpu)) => {
                log::info!(
                    "rendering on {}; source: {}",
                    gpu.adapter_name(),
                    self.show.source_name()
                );
                self.show.share_device(&gpu);
                let particles = ParticlePipeline::new(&gpu.device, window.format());
                let overlay = TextOverlay::new(&gpu.device, window.format());
                let ui = UiLayer::new(&gpu.device, window.format());
                // A reopened window keeps the panel's state but needs its
                // input state anew.
                let open = self.panel.as_ref().is_some_and(|p| p.is_open())
                    || (self.panel.is_none() && self.options.panel);
                self.panel = Some(Panel::new(
                    &window.window,
                    self.show.config(),
                    self.panel_path.clone(),
                    open,
                ));
                self.target = Some(Target {
                    window,
                    gpu,
                    particles,
                    overlay,
                    ui,
                });
            }
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
            }
        }
    }
}

/// The keys, on the overlay's last line.
const KEYS: &str = "Space spawn | C clear | 1 water 2 jelly 3 mixed | B background | M mirror | T panel | R reload config | P pause | V style | O overlay | F fullscreen | Q quit";

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.target.is_none() {
            self.open(event_loop);
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        if let (Some(panel), Some(t)) = (&mut self.panel, &self.target) {
            panel.on_event(&t.window.window, &event);
            // Typing into a field of the panel is not a key of the show.
            if panel.typing() && matches!(event, WindowEvent::KeyboardInput { .. }) {
                return;
            }
        }
        match event {
            // Closed by the window manager, or destroyed from outside.
            WindowEvent::CloseRequested | WindowEvent::Destroyed => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if let Some(t) = &mut self.target {
                    t.window.resize(&t.gpu, size.width, size.height);
                }
            }
            WindowEvent::KeyboardInput {
                event:
                    KeyEvent {
                        logical_key,
                        state: ElementState::Pressed,
                        ..
                    },
                ..
            } => self.key(event_loop, &logical_key),
            WindowEvent::RedrawRequested => self.redraw(event_loop),
            WindowEvent::Focused(true) => self.probe.iter().for_each(Probe::focused),
            WindowEvent::CursorMoved { position, .. } => {
                if let Some(probe) = &self.probe {
                    probe.pointer(position.x, position.y);
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        self.reload(false);
        if crate::quit_requested() {
            event_loop.exit();
        } else if let Some(t) = &self.target {
            t.window.window.request_redraw();
        } else if self.reopen_at.is_some_and(|at| Instant::now() >= at) {
            self.reopen_at = None;
            self.open(event_loop);
        }
    }
}

/// The displays the system lists, in its order, with their handles.
fn displays(event_loop: &ActiveEventLoop) -> Vec<(Display, MonitorHandle)> {
    event_loop
        .available_monitors()
        .enumerate()
        .map(|(index, monitor)| {
            let (size, position) = (monitor.size(), monitor.position());
            let display = Display {
                index,
                name: monitor.name().unwrap_or_else(|| format!("display {index}")),
                size: (size.width, size.height),
                position: (position.x, position.y),
            };
            (display, monitor)
        })
        .collect()
}

/// The displays the system lists (`rutsubo list-displays`); an error when
/// there is no display server to ask.
pub fn list_displays() -> Result<Vec<Display>, Error> {
    struct Lister(Vec<Display>);
    impl ApplicationHandler for Lister {
        fn resumed(&mut self, event_loop: &ActiveEventLoop) {
            self.0 = displays(event_loop).into_iter().map(|(d, _)| d).collect();
            event_loop.exit();
        }
        fn window_event(&mut self, _: &ActiveEventLoop, _: WindowId, _: WindowEvent) {}
    }
    let event_loop = EventLoop::new().map_err(Error::NoDisplay)?;
    let mut lister = Lister(Vec::new());
    event_loop.run_app(&mut lister).map_err(Error::EventLoop)?;
    Ok(lister.0)
}
