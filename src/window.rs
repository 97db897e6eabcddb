//! The exhibition window: winit 0.30 event loop, keys, fullscreen, and a
//! render path that survives minimising, zero sizes and lost surfaces.

use crate::{Mode, Show};
use render::{Gpu, ParticlePipeline, WindowTarget};
use std::sync::Arc;
use std::time::Instant;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, KeyEvent, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{Key, NamedKey};
use winit::window::{Fullscreen, Window, WindowId};

/// Window options from the command line.
#[derive(Clone, Copy, Debug, Default)]
pub struct WindowOptions {
    /// Start fullscreen.
    pub fullscreen: bool,
    /// Monitor index for fullscreen.
    pub monitor: usize,
    /// Wait for vertical sync.
    pub vsync: bool,
}

struct App {
    show: Show,
    options: WindowOptions,
    target: Option<(WindowTarget, Gpu, ParticlePipeline)>,
    start: Instant,
    overlay: bool,
    last_title: Instant,
    error: Option<String>,
}

/// Runs the show in a window until quit. An error when no display exists.
pub fn run(show: Show, options: WindowOptions) -> Result<(), String> {
    let event_loop = EventLoop::new().map_err(|e| {
        format!("cannot open a window ({e}); with no display, use --headless --frames N --out DIR")
    })?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let mut app = App {
        show,
        options,
        target: None,
        start: Instant::now(),
        overlay: true,
        last_title: Instant::now(),
        error: None,
    };
    event_loop.run_app(&mut app).map_err(|e| e.to_string())?;
    app.error.map_or(Ok(()), Err)
}

impl App {
    fn fullscreen(&self, event_loop: &ActiveEventLoop) -> Option<Fullscreen> {
        let monitor = event_loop.available_monitors().nth(self.options.monitor);
        Some(Fullscreen::Borderless(monitor))
    }

    fn key(&mut self, event_loop: &ActiveEventLoop, key: &Key) {
        let show = &mut self.show;
        match key.as_ref() {
            Key::Named(NamedKey::Escape) | Key::Character("q") => event_loop.exit(),
            Key::Named(NamedKey::Space) => show.request_spawn(),
            Key::Character("c") => show.request_clear(),
            Key::Character("1") => show.config.show.mode = Mode::Water,
            Key::Character("2") => show.config.show.mode = Mode::Jelly,
            Key::Character("3") => show.config.show.mode = Mode::Mixed,
            Key::Character("b") => show.recalibrate(),
            Key::Character("m") => show.toggle_mirror(),
            Key::Character("p") => show.paused = !show.paused,
            Key::Character("o") => self.overlay = !self.overlay,
            Key::Character("f") => {
                if let Some((t, _, _)) = &self.target {
                    let full = if t.window.fullscreen().is_some() {
                        None
                    } else {
                        self.fullscreen(event_loop)
                    };
                    t.window.set_fullscreen(full);
                }
            }
            _ => {}
        }
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.target.is_some() {
            return;
        }
        let mut attrs = Window::default_attributes()
            .with_title("Rutsubo")
            .with_inner_size(winit::dpi::LogicalSize::new(1280, 720));
        if self.options.fullscreen {
            attrs = attrs.with_fullscreen(self.fullscreen(event_loop));
        }
        let made = event_loop
            .create_window(attrs)
            .map_err(|e| e.to_string())
            .and_then(|w| {
                WindowTarget::new(Arc::new(w), self.options.vsync).map_err(|e| e.to_string())
            });
        match made {
            Ok((target, gpu)) => {
                log::info!(
                    "rendering on {}; source: {}",
                    gpu.adapter_name(),
                    self.show.source_name()
                );
                let pipeline = ParticlePipeline::new(&gpu.device, target.format());
                self.target = Some((target, gpu, pipeline));
            }
            Err(e) => {
                self.error = Some(format!("cannot open the window: {e}"));
                event_loop.exit();
            }
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => {
                if let Some((t, gpu, _)) = &mut self.target {
                    t.resize(gpu, size.width, size.height);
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
            WindowEvent::RedrawRequested => {
                let now = self.start.elapsed().as_secs_f64();
                self.show.frame(now);
                let tank = [
                    self.show.config.sph.tank.width,
                    self.show.config.sph.tank.height,
                ];
                if let Some((t, gpu, pipeline)) = &mut self.target {
                    t.present(
                        gpu,
                        pipeline,
                        tank,
                        &self.show.config.view,
                        &self.show.instances,
                    );
                    if self.last_title.elapsed().as_secs_f32() > 0.5 {
                        self.last_title = Instant::now();
                        let title = if self.overlay {
                            format!("Rutsubo | {}", self.show.overlay())
                        } else {
                            "Rutsubo".into()
                        };
                        t.window.set_title(&title);
                        log::debug!("{}", self.show.overlay());
                    }
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some((t, _, _)) = &self.target {
            t.window.request_redraw();
        }
    }
}
