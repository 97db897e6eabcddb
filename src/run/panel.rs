//! The tuning panel (T toggles it): sliders and switches over the tank for
//! what people tune on site, applied live as a config reload applies them
//! (validated first; a value the config refuses is shown, not applied), with
//! "save to the config file" and "revert". egui 0.37 draws it, through
//! `render::UiLayer`.
//!
//! Save writes only the keys the panel changed since it started or last
//! saved, into the file in place (`config_file`): the file's comments and
//! other keys stay, and `--set` overrides, keys, OSC and reloads are not
//! baked in.

use capture::Segmentation;
use springs::Stiffness;
use std::path::{Path, PathBuf};
use std::time::Instant;
use winit::window::Window;

use crate::config::file::SaveError;
use crate::config::{Config, ConfigChanges, ConfigError, Mode, ShadowStyle, SpawnPolicy};
use crate::show::frame::Show;

/// The panel's state between frames.
pub struct Panel {
    ctx: egui::Context,
    state: egui_winit::State,
    open: bool,
    /// What the widgets show and edit.
    draft: Config,
    /// What "revert" goes back to: the configuration at the start or at the
    /// last save.
    saved: Config,
    /// What the widgets changed since then.
    unsaved: Unsaved,
    path: PathBuf,
    message: Option<(String, Instant)>,
    primitives: Vec<egui::ClippedPrimitive>,
    textures: egui::TexturesDelta,
    pixels_per_point: f32,
    /// Edits applied to the show.
    pub applied: u64,
    /// Where the panel's first switch (touch) was drawn, for the window test.
    touch_at: Option<egui::Pos2>,
    save_at: Option<egui::Pos2>,
}

impl std::fmt::Debug for Panel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Panel")
            .field("open", &self.open)
            .field("applied", &self.applied)
            .finish_non_exhaustive()
    }
}

impl Panel {
    /// A closed panel for `window`, editing `config`; "save" writes `path`.
    pub fn new(window: &Window, config: &Config, path: PathBuf, open: bool) -> Self {
        let ctx = egui::Context::default();
        let state = egui_winit::State::new(
            ctx.clone(),
            egui::ViewportId::ROOT,
            window,
            Some(window.scale_factor() as f32),
            None,
            None,
        );
        Self {
            ctx,
            state,
            open,
            draft: config.clone(),
            saved: config.clone(),
            unsaved: Unsaved::default(),
            path,
            message: None,
            primitives: Vec::new(),
            textures: egui::TexturesDelta::default(),
            pixels_per_point: 1.0,
            applied: 0,
            touch_at: None,
            save_at: None,
        }
    }

    /// Whether it is shown.
    pub fn is_open(&self) -> bool {
        self.open
    }

    /// Shows or hides it.
    pub fn toggle(&mut self) {
        self.open = !self.open;
        log::info!("panel {}", if self.open { "opened" } else { "closed" });
    }

    /// True while a text field of the panel has the keyboard: the show's
    /// keys do not fire then.
    pub fn typing(&self) -> bool {
        self.open && self.ctx.text_edit_focused()
    }

    /// Hands a window event to egui; true when egui used it (a click on
    /// the panel, typing into a field).
    pub fn on_event(&mut self, window: &Window, event: &winit::event::WindowEvent) -> bool {
        let response = self.state.on_window_event(window, event);
        self.open && response.consumed
    }

    /// Builds this frame's panel and applies what was changed to `show`.
    pub fn run(&mut self, window: &Window, show: &mut Show) {
        self.primitives.clear();
        if !self.open {
            return;
        }
        // Edits from elsewhere (keys, OSC, the file) show in the panel.
        if !self.ctx.egui_is_using_pointer() && !self.ctx.text_edit_focused() {
            self.draft = show.config().clone();
        }
        let raw = self.state.take_egui_input(window);
        let mut draft = std::mem::take(&mut self.draft);
        let before = draft.clone();
        let mut action = None;
        let mut touch_at = None;
        let mut save_at = None;
        let message = self
            .message
            .as_ref()
            .filter(|(_, at)| at.elapsed().as_secs_f32() < 8.0)
            .map(|(m, _)| m.clone());
        let output = self.ctx.run_pass(raw, |ctx| {
            egui::Window::new("Rutsubo tuning (T)")
                .default_pos([12.0, 64.0])
                .resizable(false)
                .show(ctx, |ui| {
                    let r = widgets(ui, &mut draft);
                    touch_at = Some(r.rect.center());
                    ui.separator();
                    ui.horizontal(|ui| {
                        let save = ui.button("Save to the config file");
                        save_at = Some(save.rect.center());
                        if save.clicked() {
                            action = Some(Action::Save);
                        }
                        if ui.button("Revert").clicked() {
                            action = Some(Action::Revert);
                        }
                    });
                    if let Some(m) = &message {
                        ui.label(m);
                    }
                });
        });
        self.touch_at = touch_at;
        self.save_at = save_at;
        self.state
            .handle_platform_output(window, output.platform_output);
        self.pixels_per_point = output.pixels_per_point;
        self.primitives = self.ctx.tessellate(output.shapes, output.pixels_per_point);
        // Kept until a frame that reached the screen uploaded them.
        self.textures.append(output.textures_delta);
        self.unsaved.note(&before, &draft);
        let reverted = match action {
            Some(Action::Save) => {
                self.save(&draft);
                None
            }
            Some(Action::Revert) => {
                draft = self.saved.clone();
                self.unsaved = Unsaved::default();
                Some(Ok(draft.clone()))
            }
            None => None,
        };
        // Most frames the widgets change nothing: nothing to apply.
        let wanted = reverted
            .or_else(|| (before != draft).then(|| own_edits(&before, &draft, show.config())));
        match wanted.map(|w| w.and_then(|c| c.validate().map(|()| c))) {
            Some(Ok(wanted)) if wanted != *show.config() => {
                show.apply_config(wanted.clone());
                self.applied += 1;
                draft = wanted;
            }
            Some(Err(e)) => self.message = Some((e.to_string(), Instant::now())),
            _ => {}
        }
        self.draft = draft;
    }

    /// Writes what the panel changed into the file; a save that fails
    /// says why and keeps the changes for the next try.
    fn save(&mut self, config: &Config) {
        let message = match save(&self.path, &mut self.unsaved, config) {
            Ok(keys) => {
                self.saved = config.clone();
                format!("saved to {} ({keys})", self.path.display())
            }
            Err(e) => format!("not saved to {}: {e}", self.path.display()),
        };
        log::warn!("panel: {message}");
        self.message = Some((message, Instant::now()));
    }

    /// Where, in physical pixels, the touch switch and the save button
    /// were last drawn (the window test clicks them with real X input).
    pub fn layout(&self) -> Option<[(f32, f32); 2]> {
        let ppp = self.pixels_per_point;
        let at = |p: egui::Pos2| (p.x * ppp, p.y * ppp);
        Some([at(self.touch_at?), at(self.save_at?)])
    }

    /// The frame [`Self::frame`] described was drawn (`shown`): its
    /// texture changes are uploaded and need not be kept.
    pub fn drawn(&mut self, shown: bool) {
        if shown {
            self.textures.clear();
        }
    }

    /// What to draw this frame, when the panel is open.
    pub fn frame(&self) -> Option<render::UiFrame<'_>> {
        (self.open || !self.textures.is_empty()).then_some(render::UiFrame {
            primitives: &self.primitives,
            textures: &self.textures,
            pixels_per_point: self.pixels_per_point,
        })
    }
}

impl Drop for Panel {
    fn drop(&mut self) {
        // The textures go with the window; nothing to upload any more.
        self.textures.clear();
    }
}

enum Action {
    Save,
    Revert,
}

/// The keys the widgets changed, each with its value before the first
/// change (at the start or at the last save).
#[derive(Clone, Debug, Default)]
struct Unsaved {
    before: ConfigChanges,
}

impl Unsaved {
    /// Takes note of what the widgets changed this frame, `from` to `to`.
    fn note(&mut self, from: &Config, to: &Config) {
        // Most frames change nothing: no need to compare key by key.
        if from == to {
            return;
        }
        // The keys that changed, with their values in `from`.
        if let Ok(old) = ConfigChanges::between(to, from) {
            self.before.extend_missing(&old);
        }
    }

    /// The keys whose value in `now` is not what it was before the panel
    /// first changed them (dragged back to where it was: not a change),
    /// with their values in `now`.
    fn changes(&self, now: &Config) -> Result<ConfigChanges, ConfigError> {
        let before = self.before.applied_to(now)?;
        ConfigChanges::between(&before, now)
    }
}

/// The show's configuration `now` with only what the panel's widgets changed
/// this frame (`before` to `after`) applied: a key, an OSC command or a
/// reload that changed something else meanwhile (during a slider's drag,
/// when the panel's draft is not refreshed) is kept, not undone.
fn own_edits(before: &Config, after: &Config, now: &Config) -> Result<Config, ConfigError> {
    if before == after {
        return Ok(now.clone());
    }
    ConfigChanges::between(before, after)?.applied_to(now)
}

/// Writes the changes `unsaved` holds, as they are in `config`, into the
/// config file at `path`, and forgets them; says which keys it wrote.
fn save(path: &Path, unsaved: &mut Unsaved, config: &Config) -> Result<String, SaveError> {
    config.validate()?;
    let changes = unsaved.changes(config)?;
    crate::config::file::write_changes(path, &changes)?;
    *unsaved = Unsaved::default();
    let keys: Vec<&str> = changes.iter().map(|(k, _)| k).collect();
    Ok(if keys.is_empty() {
        "nothing changed in the panel".into()
    } else {
        keys.join(", ")
    })
}

/// The widgets, a section each; returns the touch switch's response (its
/// place is logged for the window test).
fn widgets(ui: &mut egui::Ui, c: &mut Config) -> egui::Response {
    let touch = touch_widgets(ui, c);
    ui.separator();
    physics_widgets(ui, c);
    ui.separator();
    show_widgets(ui, c);
    ui.separator();
    look_widgets(ui, c);
    touch
}

/// The touch: the switch (returned), its strength, its shadow.
fn touch_widgets(ui: &mut egui::Ui, c: &mut Config) -> egui::Response {
    let touch = ui.checkbox(&mut c.show.touch, "visitors touch the water");
    ui.add(egui::Slider::new(&mut c.touch.strength, 0.0..=4.0).text("touch strength"));
    egui::ComboBox::from_label("touch shadow")
        .selected_text(format!("{:?}", c.touch.shadow).to_lowercase())
        .show_ui(ui, |ui| {
            for s in [ShadowStyle::Faint, ShadowStyle::Outline, ShadowStyle::Off] {
                ui.selectable_value(&mut c.touch.shadow, s, format!("{s:?}").to_lowercase());
            }
        });
    touch
}

/// The physics: the solver and its sliders, gravity, the jelly, the
/// colours' melting.
fn physics_widgets(ui: &mut egui::Ui, c: &mut Config) {
    // Each method says what it offers (sph_core's registry): a new solver
    // appears here without a line of the panel changing.
    ui.horizontal(|ui| {
        ui.label("solver");
        for method in sph_core::solver::registry() {
            ui.radio_value(&mut c.sph.solver, method.kind, method.name);
        }
    });
    for control in sph_core::solver::registration(c.sph.solver).controls {
        let (lo, hi) = control.range;
        let value = (control.value)(&mut c.sph);
        ui.add(egui::Slider::new(value, lo..=hi).text(control.label));
    }
    let mut g = -c.sph.gravity.y;
    if ui
        .add(egui::Slider::new(&mut g, 0.0..=20.0).text("gravity [m/s²]"))
        .changed()
    {
        c.sph.gravity.y = -g;
    }
    if let Stiffness::FrequencyHz(f) = &mut c.springs.stiffness {
        ui.add(egui::Slider::new(f, 5.0..=120.0).text("jelly stiffness [Hz]"));
    }
    ui.add(
        egui::Slider::new(&mut c.springs.shape_frequency_hz, 0.0..=20.0)
            .text("jelly shape [Hz] (0: links alone)"),
    );
    ui.add(egui::Slider::new(&mut c.sph.melt.rate, 0.0..=4.0).text("colour melt [1/s] (0: off)"));
}

/// The show: what bodies are made of, when they come, how many.
fn show_widgets(ui: &mut egui::Ui, c: &mut Config) {
    ui.horizontal(|ui| {
        ui.label("bodies");
        ui.radio_value(&mut c.show.mode, Mode::Water, "water");
        ui.radio_value(&mut c.show.mode, Mode::Jelly, "jelly");
        ui.radio_value(&mut c.show.mode, Mode::Mixed, "mixed");
    });
    ui.horizontal(|ui| {
        ui.label("spawn");
        ui.radio_value(&mut c.show.spawn, SpawnPolicy::Interval, "interval");
        ui.radio_value(&mut c.show.spawn, SpawnPolicy::Arrival, "arrival");
        ui.radio_value(&mut c.show.spawn, SpawnPolicy::Key, "key");
    });
    ui.add(egui::Slider::new(&mut c.show.spawn_interval, 0.5..=30.0).text("spawn interval [s]"));
    ui.add(
        egui::Slider::new(&mut c.show.particle_cap, 1000..=400_000)
            .logarithmic(true)
            .text("particle cap"),
    );
    ui.add(egui::Slider::new(&mut c.show.particle_radius, 0.3..=1.5).text("particle size"));
}

/// Capture and the picture: threshold, segmentation rule, mirror, colours, style.
fn look_widgets(ui: &mut egui::Ui, c: &mut Config) {
    ui.add(egui::Slider::new(&mut c.capture.threshold, 0.0..=1.0).text("capture threshold"));
    ui.horizontal(|ui| {
        ui.label("visitors by");
        ui.radio_value(
            &mut c.capture.segmentation,
            Segmentation::WhiteWall,
            "white wall",
        );
        ui.radio_value(
            &mut c.capture.segmentation,
            Segmentation::Calibrated,
            "calibrated",
        );
        ui.radio_value(&mut c.capture.segmentation, Segmentation::Person, "person");
    });
    ui.checkbox(&mut c.capture.mirror, "mirror");
    ui.horizontal(|ui| {
        ui.label("tank colour");
        let mut rgb = [
            c.view.background[0],
            c.view.background[1],
            c.view.background[2],
        ];
        if ui.color_edit_button_rgb(&mut rgb).changed() {
            c.view.background[..3].copy_from_slice(&rgb);
        }
        ui.label("shadow colour");
        ui.color_edit_button_rgb(&mut c.touch.shadow_color);
    });
    ui.horizontal(|ui| {
        ui.label("style");
        for &style in render::DrawStyle::ALL {
            ui.radio_value(&mut c.view.style, style, style.name());
        }
    });
    if c.view.style.layers().liquid {
        ui.add(egui::Slider::new(&mut c.view.highlight, 0.0..=1.0).text("surface highlight"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A slider dragged while a key changed the mode and OSC the style: the
    /// show takes the slider's value and keeps the other two.
    #[test]
    fn the_panel_applies_only_what_its_widgets_changed() {
        let before = Config::default();
        let mut after = before.clone();
        after.view.highlight = 0.7;
        let mut now = before.clone();
        now.show.mode = crate::Mode::Water;
        now.view.style = render::DrawStyle::Hexagons;
        let applied = own_edits(&before, &after, &now).unwrap();
        assert_eq!(applied.view.highlight, 0.7);
        assert_eq!(applied.show.mode, crate::Mode::Water);
        assert_eq!(applied.view.style, render::DrawStyle::Hexagons);
        assert_eq!(own_edits(&before, &before, &now).unwrap(), now);
    }

    /// A config file as a technician keeps it: comments, a key the panel
    /// does not show, a section the panel leaves alone.
    const FILE: &str = r#"# Rutsubo at the gallery, winter hours.

[show]
# Slower at night.
spawn_interval = 3.0 # seconds
mode = "water"

[sph.flip]
flip_ratio = 0.9 # keep it lively
max_iterations = 80
"#;

    fn dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rutsubo-save-{name}-{}", std::process::id()));
        std::fs::remove_dir_all(&dir).ok();
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// What the widgets do to `config` in a few frames of the panel.
    fn edit(unsaved: &mut Unsaved, config: &mut Config, change: impl FnOnce(&mut Config)) {
        let before = config.clone();
        change(config);
        unsaved.note(&before, config);
    }

    #[test]
    fn save_writes_the_changed_keys_in_place_and_keeps_the_rest() {
        let dir = dir("in-place");
        let path = dir.join("show.toml");
        std::fs::write(&path, FILE).unwrap();
        let sets = ["show.particle_cap=20000".to_string()];
        let start = Config::load(Some(&path), &sets).unwrap();
        assert_eq!(start.show.particle_cap, 20_000);
        let mut config = start.clone();
        let mut unsaved = Unsaved::default();
        edit(&mut unsaved, &mut config, |c| c.show.touch = false);
        edit(&mut unsaved, &mut config, |c| c.show.spawn_interval = 2.5);
        // A slider dragged away and back: no change to save.
        edit(&mut unsaved, &mut config, |c| c.sph.flip.flip_ratio = 0.7);
        edit(&mut unsaved, &mut config, |c| c.sph.flip.flip_ratio = 0.9);
        // Sections the file does not have yet.
        edit(&mut unsaved, &mut config, |c| c.touch.strength = 1.7);
        edit(&mut unsaved, &mut config, |c| {
            c.springs.stiffness = springs::Stiffness::FrequencyHz(42.0);
        });
        edit(&mut unsaved, &mut config, |c| c.sph.wcsph.viscosity = 3.0);
        let keys = save(&path, &mut unsaved, &config).unwrap();
        assert_eq!(
            keys,
            "show.spawn_interval, show.touch, sph.wcsph.viscosity, \
             springs.stiffness.frequency_hz, touch.strength"
        );
        let text = std::fs::read_to_string(&path).unwrap();
        for kept in [
            "# Rutsubo at the gallery, winter hours.",
            "# Slower at night.\nspawn_interval = 2.5 # seconds\n",
            "mode = \"water\"",
            "flip_ratio = 0.9 # keep it lively\nmax_iterations = 80\n",
        ] {
            assert!(text.contains(kept), "{kept:?} lost:\n{text}");
        }
        for written in [
            "touch = false",
            "[touch]\nstrength = 1.7\n",
            "[springs.stiffness]\nfrequency_hz = 42.0\n",
            "[sph.wcsph]\nviscosity = 3.0\n",
        ] {
            assert!(text.contains(written), "{written:?} not written:\n{text}");
        }
        assert!(
            !text.contains("particle_cap") && !text.contains("[springs]\n"),
            "more than the changes written:\n{text}"
        );
        // The file and the same --set give the panel's configuration.
        assert_eq!(Config::load(Some(&path), &sets).unwrap(), config);
        // Saved: nothing is left to save.
        assert_eq!(
            save(&path, &mut unsaved, &config).unwrap(),
            "nothing changed in the panel"
        );
        assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn save_makes_a_missing_file_with_the_changed_keys_alone() {
        let dir = dir("new");
        let path = dir.join("rutsubo.toml");
        let mut config = Config::default();
        let mut unsaved = Unsaved::default();
        edit(&mut unsaved, &mut config, |c| c.sph.flip.cfl = 3.0);
        edit(&mut unsaved, &mut config, |c| c.capture.mirror = false);
        save(&path, &mut unsaved, &config).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "[capture]\nmirror = false\n\n[sph.flip]\ncfl = 3.0\n");
        assert_eq!(Config::load(Some(&path), &[]).unwrap(), config);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_save_that_fails_says_why_and_loses_nothing() {
        let dir = dir("fails");
        let path = dir.join("show.toml");
        let broken = "[show\nspawn_interval = 3.0\n";
        std::fs::write(&path, broken).unwrap();
        let mut config = Config::default();
        let mut unsaved = Unsaved::default();
        edit(&mut unsaved, &mut config, |c| c.show.touch = false);
        let e = save(&path, &mut unsaved, &config).unwrap_err().to_string();
        assert!(e.contains("not valid TOML"), "{e}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), broken);
        // A file that names a key of an earlier version: it would not load.
        std::fs::write(&path, "[sph]\nviscosity = 1.0\n").unwrap();
        let e = save(&path, &mut unsaved, &config).unwrap_err().to_string();
        assert!(
            e.contains("would not load") && e.contains("sph.wcsph.viscosity"),
            "{e}"
        );
        // A folder that does not exist.
        let nowhere = dir.join("gone").join("show.toml");
        let e = save(&nowhere, &mut unsaved, &config)
            .unwrap_err()
            .to_string();
        assert!(!e.is_empty());
        // The edit was kept: saved once the file is mended.
        std::fs::write(&path, "[show]\nmode = \"water\"\n").unwrap();
        assert_eq!(save(&path, &mut unsaved, &config).unwrap(), "show.touch");
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(text, "[show]\nmode = \"water\"\ntouch = false\n");
        std::fs::remove_dir_all(&dir).ok();
    }
}
