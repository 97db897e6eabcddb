//! The config reference: every key's meaning, unit and allowed values, which
//! `rutsubo print-config` writes as TOML comments above each key and its
//! default. `tests/config/config_reference.rs` fails when this table and the
//! config's keys disagree.

/// One key of the config file.
#[derive(Clone, Copy, Debug)]
pub struct KeyDoc {
    /// The dotted key, as `--set` takes it.
    pub key: &'static str,
    pub meaning: &'static str,
    /// SI unit, or "" for a pure number, a switch or a name.
    pub unit: &'static str,
    /// The values the config accepts (its validation's rule).
    pub range: Allowed,
}

/// The values a key accepts: a rule, or the names of the kinds an enum
/// declares (listed from the declaration, so a new kind is documented
/// where it is declared).
#[derive(Clone, Copy, Debug)]
pub enum Allowed {
    /// A rule in words, e.g. `> 0`.
    Rule(&'static str),
    /// Made from the declaration of the names it lists.
    Listed(fn() -> String),
}

impl Allowed {
    /// As the reference writes it.
    pub fn text(&self) -> std::borrow::Cow<'static, str> {
        match self {
            Allowed::Rule(rule) => (*rule).into(),
            Allowed::Listed(list) => list().into(),
        }
    }
}

/// `a, b or c`.
pub fn or_list(items: impl IntoIterator<Item = String>) -> String {
    let items: Vec<String> = items.into_iter().collect();
    match items.split_last() {
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

/// `sph.solver`'s values: `auto`, then every registered method.
fn solvers() -> String {
    let auto = "\"auto\" (the default: the faster of flip and gpu-flip, measured at the first start \
                and kept per adapter, build and configuration; --recalibrate measures again)";
    or_list(
        std::iter::once(auto.to_string())
            .chain(sph_core::solver::registry().map(|r| format!("\"{}\" ({})", r.name, r.about))),
    )
}

/// `view.style`'s values: every drawing style.
fn styles() -> String {
    or_list(
        render::DrawStyle::ALL
            .iter()
            .map(|s| format!("\"{}\" ({})", s.name(), s.about())),
    )
}

const fn k(
    key: &'static str,
    meaning: &'static str,
    unit: &'static str,
    range: &'static str,
) -> KeyDoc {
    KeyDoc {
        key,
        meaning,
        unit,
        range: Allowed::Rule(range),
    }
}

/// A key whose values are the names of an enum's kinds.
const fn listed(key: &'static str, meaning: &'static str, list: fn() -> String) -> KeyDoc {
    KeyDoc {
        key,
        meaning,
        unit: "",
        range: Allowed::Listed(list),
    }
}

/// Every key, in the order `rutsubo print-config` writes them. Keys of another
/// variant than the default's (`springs.stiffness.spring_constant`) are
/// listed too.
pub const KEYS: &[KeyDoc] = &[
    listed("sph.solver", "which solver runs", solvers),
    k(
        "sph.particle_spacing",
        "distance between neighbouring particles when spawned; one camera cell becomes one particle",
        "m",
        "> 0",
    ),
    k(
        "sph.support_radius",
        "radius of every SPH kernel, also the neighbour grid's cell",
        "m",
        "1 to 4 times sph.particle_spacing",
    ),
    k(
        "sph.rest_density",
        "density of water at rest",
        "kg/m² (2D)",
        "> 0",
    ),
    k(
        "sph.gravity",
        "body force per unit mass [x, y]; [0, -1.5] is the paper's slow motion",
        "m/s²",
        "finite",
    ),
    k(
        "sph.kernel_norm",
        "kernel constants",
        "",
        "\"two-d\" (correct 2D densities) or \"three-d\" (the paper's)",
    ),
    k(
        "sph.wall_friction",
        "factor on the tangential velocity of a particle that hits a wall",
        "",
        "0 (sticks) ..= 1 (frictionless)",
    ),
    k(
        "sph.max_speed",
        "divergence guard: faster particles are slowed to this",
        "m/s",
        "> 0",
    ),
    k(
        "sph.tank.width",
        "inner width of the tank",
        "m",
        "> 0 (with height, at most 64 million neighbour cells)",
    ),
    k("sph.tank.height", "inner height of the tank", "m", "> 0"),
    k(
        "sph.depth_damping.enabled",
        "damp speeds deep under the surface (the paper's section 2.5.2)",
        "",
        "true or false",
    ),
    k(
        "sph.depth_damping.start_depth",
        "depth below the surface where damping begins",
        "m",
        ">= 0",
    ),
    k(
        "sph.depth_damping.full_depth",
        "depth where damping is at full strength",
        "m",
        "> start_depth",
    ),
    k(
        "sph.depth_damping.half_life",
        "time in which full damping halves a particle's speed",
        "s",
        "> 0",
    ),
    k(
        "sph.time_stepping.max_substeps",
        "most substeps a frame; past it the substeps grow longer, so the show never slows",
        "",
        "1 ..= 1000",
    ),
    k(
        "sph.wcsph.pressure_stiffness",
        "stiffness k of the equation of state, eq. (3): sets the speed of sound and the compression",
        "m²/s²",
        "> 0",
    ),
    k(
        "sph.wcsph.clamp_negative_pressure",
        "clamp negative pressures to zero (no pull at free surfaces)",
        "",
        "true or false",
    ),
    k(
        "sph.wcsph.pressure_form",
        "discretisation of the pressure force, eq. (4)",
        "",
        "\"symmetric\" (conserves momentum) or \"difference\" (the paper's)",
    ),
    k(
        "sph.wcsph.wall_compensation",
        "count the walls as fluid at rest in the density sums",
        "",
        "true or false",
    ),
    k(
        "sph.wcsph.cfl",
        "a substep lets sound travel at most this fraction of the support radius",
        "",
        "(0, 1]",
    ),
    k(
        "sph.wcsph.viscosity",
        "viscosity μ, eq. (5) (FLIP's is 1 - sph.flip.flip_ratio)",
        "kg/s (2D)",
        ">= 0",
    ),
    k(
        "sph.flip.cell_size",
        "edge of a pressure grid cell",
        "particle spacings",
        "1 ..= 4 (at most 16 million cells)",
    ),
    k(
        "sph.flip.flip_ratio",
        "share of FLIP against PIC in a particle's new velocity; lower is calmer, more viscous",
        "",
        "0 ..= 1",
    ),
    k(
        "sph.flip.cfl",
        "a substep moves no particle further than this",
        "grid cells",
        "(0, 5]",
    ),
    k(
        "sph.flip.pressure_tolerance",
        "the pressure solve stops when no cell's volume changes by more than this fraction a substep",
        "",
        "(0, 0.1]",
    ),
    k(
        "sph.flip.max_iterations",
        "most conjugate-gradient iterations of one pressure solve",
        "",
        "1 ..= 10000",
    ),
    k(
        "sph.flip.drift_compensation",
        "fraction of a cell's excess density pushed out a substep (0: off)",
        "",
        "0 ..= 1",
    ),
    k(
        "sph.flip.separation",
        "fraction of the overlap of too-close particles removed a frame (0: off)",
        "",
        "0 ..= 1",
    ),
    k(
        "sph.flip.jelly_density",
        "density of jelly over water's: above 1 a body sinks, below 1 it floats",
        "",
        "0.2 ..= 5",
    ),
    k(
        "sph.melt.rate",
        "how fast the water's colours melt together where it mixes (panel: colour melt); jelly keeps its own",
        "1/s",
        "0 (off) ..= 100",
    ),
    k(
        "sph.melt.mixing_speed",
        "how much faster or slower than the water around it a particle must move to mix fully; water at rest or moving as one keeps its colours",
        "m/s",
        "(0, 100]",
    ),
    k(
        "sph.melt.reach",
        "how far a colour melts across at once: the width of the cells whose particles meet (at least sph.support_radius)",
        "m",
        "(0, 1]",
    ),
    k(
        "springs.link_radius",
        "link every pair of one jelly body closer than this at spawn (1.5: the 8-neighbourhood)",
        "particle spacings",
        "1 ..= 2",
    ),
    k(
        "springs.tear_strain",
        "a link stretched by more than this fraction of its rest length breaks (0: never)",
        "",
        ">= 0",
    ),
    k(
        "springs.max_stretch",
        "strain limit: a link stretched by this fraction of its rest length holds like a rope",
        "",
        "> 0",
    ),
    k(
        "springs.max_compression",
        "strain limit: a link squeezed by this fraction of its rest length holds like a rod",
        "",
        "0 < x < 1",
    ),
    k(
        "springs.shape_frequency_hz",
        "how fast a jelly body springs back to its shape as a whole (shape matching; 0: off)",
        "Hz",
        ">= 0",
    ),
    k(
        "springs.stiffness.frequency_hz",
        "jelly stiffness as the frequency two linked particles would oscillate at (replaces spring_constant)",
        "Hz",
        "> 0",
    ),
    k(
        "springs.stiffness.spring_constant",
        "jelly stiffness as the paper's k, eq. (9): in a config file's [springs.stiffness], instead of frequency_hz",
        "N/m (2D)",
        "> 0",
    ),
    k(
        "capture.cols",
        "cells across the pixelized picture (the paper: 64)",
        "",
        "1 ..= 1024",
    ),
    k(
        "capture.rows",
        "cells down (the paper: 96)",
        "",
        "1 ..= 1024",
    ),
    k(
        "capture.threshold",
        "white-wall rule: a cell is a visitor where red, green and blue are all below this",
        "",
        "0 ..= 1",
    ),
    k(
        "capture.segmentation",
        "how a visitor is told from the room",
        "",
        "\"white-wall\" (the paper's), \"calibrated\" (against a captured empty scene: key B) or \"person\" (a neural network finds people)",
    ),
    k(
        "capture.background_tolerance",
        "calibrated rule: largest per-channel difference still counted as wall",
        "",
        "0 ..= 1",
    ),
    k(
        "capture.background_adapt_rate",
        "calibrated rule: while nobody is there, the background follows the scene at this rate (0: never)",
        "per frame",
        "0 ..= 1",
    ),
    k(
        "capture.person_smoothing",
        "person rule: weight of the earlier frames in a cell's probability, against flicker (0: this frame only)",
        "",
        "0 ..< 1",
    ),
    k(
        "capture.person_confidence",
        "person rule: least mean probability over a body's cells for it to be a person",
        "",
        "0 ..= 1",
    ),
    k(
        "capture.person_min_area",
        "person rule: least fraction of the grid a body covers for it to be a visitor",
        "",
        "0 ..= 1",
    ),
    k(
        "capture.min_neighbours",
        "a visitor cell with fewer visitor cells among its 8 neighbours is noise",
        "",
        "0 ..= 8",
    ),
    k(
        "capture.mirror",
        "flip left and right, so the screen acts as a mirror (key M)",
        "",
        "true or false",
    ),
    k(
        "capture.presence_min_cells",
        "someone is present when at least this many visitor cells remain",
        "cells",
        ">= 0",
    ),
    k(
        "view.background",
        "inside of the tank",
        "RGBA",
        "each 0 ..= 1",
    ),
    k(
        "view.margin",
        "outside the tank (letterbox bars)",
        "RGBA",
        "each 0 ..= 1",
    ),
    k(
        "view.outline",
        "tank outline colour",
        "RGBA",
        "each 0 ..= 1",
    ),
    k(
        "view.outline_width",
        "tank outline width (0: none)",
        "m",
        ">= 0",
    ),
    listed(
        "view.style",
        "how the particles are drawn (panel, key V, OSC /rutsubo/style)",
        styles,
    ),
    k(
        "view.highlight",
        "the liquid style's surface highlight: how far the water's rim is lightened towards white",
        "",
        "0 (none) ..= 1",
    ),
    k(
        "show.mode",
        "material of new bodies (keys 1, 2, 3)",
        "",
        "\"water\", \"jelly\" or \"mixed\"",
    ),
    k(
        "show.spawn",
        "when a body is spawned",
        "",
        "\"interval\" (every spawn_interval while someone is there), \"arrival\" or \"key\"",
    ),
    k(
        "show.spawn_interval",
        "time between spawns with the interval rule",
        "s",
        "> 0",
    ),
    k(
        "show.spawn_margin",
        "top of a spawned body below the tank's top",
        "m",
        ">= 0",
    ),
    k(
        "show.reset_fps",
        "clear the tank when the frame rate stays below this (0: never)",
        "fps",
        ">= 0",
    ),
    k("show.reset_after", "... for this long", "s", "> 0"),
    k(
        "show.particle_cap",
        "most particles in the tank: a spawn that would pass it clears first",
        "particles",
        "1 ..= 2000000",
    ),
    k("show.frame_dt", "simulated time a frame", "s", "(0, 0.1]"),
    k(
        "show.source_timeout",
        "after this long without a good camera frame the show runs the demo",
        "s",
        "> 0",
    ),
    k(
        "show.particle_radius",
        "drawn hexagon radius",
        "particle spacings",
        "> 0",
    ),
    k(
        "show.touch",
        "the visitor's live shadow pushes the water (settings in [touch])",
        "",
        "true or false",
    ),
    k(
        "show.threads",
        "threads the simulation runs on, a pool of its own beside capture's (0: one a core, or RAYON_NUM_THREADS where set)",
        "",
        "0 ..= 256",
    ),
    k(
        "show.display",
        "the display fullscreen goes on: its name as `rutsubo list-displays` prints it (found again when the displays come up in another order) or its index; --display overrides it",
        "",
        "\"\" (the first), a name such as \"HDMI-1\", or an index",
    ),
    k(
        "show.fullscreen",
        "open fullscreen on show.display without --fullscreen",
        "",
        "true or false",
    ),
    k(
        "touch.strength",
        "how much of the shadow's speed the water takes (0: a still wall that only displaces)",
        "",
        "0 ..= 4",
    ),
    k(
        "touch.base",
        "the camera frame's bottom row this high above the tank floor",
        "m",
        "-10 ..= 10",
    ),
    k(
        "touch.smoothing",
        "time constant of the shadow's velocity estimate (0: none)",
        "s",
        "0 ..= 5",
    ),
    k(
        "touch.max_speed",
        "fastest the shadow is taken to move",
        "m/s",
        "0 ..= 50",
    ),
    k(
        "touch.shadow",
        "how the shadow is drawn",
        "",
        "\"faint\", \"outline\" or \"off\"",
    ),
    k(
        "touch.shadow_opacity",
        "opacity of the drawn shadow",
        "",
        "0 ..= 1",
    ),
    k(
        "touch.shadow_color",
        "colour of the drawn shadow",
        "RGB",
        "each 0 ..= 1",
    ),
    k(
        "scenario.kind",
        "the set-up `rutsubo simulate` runs",
        "",
        "\"dam-break\", \"settled-tank\", \"block\" or \"collapse-box\"",
    ),
    k(
        "scenario.particles",
        "particle count; the sizes and the tank follow from it (0: the sizes below)",
        "particles",
        ">= 0",
    ),
    k(
        "scenario.column_width",
        "dam break: the water column's width",
        "m",
        "> 0",
    ),
    k(
        "scenario.column_height",
        "dam break: the water column's height",
        "m",
        "> 0",
    ),
    k(
        "scenario.fill_depth",
        "settled tank: the water's depth",
        "m",
        "> 0",
    ),
];

/// Every leaf key of `config` as it prints, dotted (`show.mode`), in print
/// order: the keys the reference documents.
pub fn config_keys(config: &crate::Config) -> Vec<String> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut Vec<String>) {
        for (name, value) in table {
            let key = if prefix.is_empty() {
                name.clone()
            } else {
                format!("{prefix}.{name}")
            };
            match value {
                toml::Value::Table(inner) => walk(&key, inner, out),
                _ => out.push(key),
            }
        }
    }
    let table: toml::Table = toml::from_str(&config.to_toml()).unwrap_or_default();
    let mut out = Vec::new();
    walk("", &table, &mut out);
    out
}

/// The entry for `key`.
pub fn doc(key: &str) -> Option<&'static KeyDoc> {
    KEYS.iter().find(|d| d.key == key)
}

/// `toml` (a config as `toml::to_string_pretty` writes it) with each key's
/// entry as comments above it: what `rutsubo print-config` prints. A key without
/// an entry gets none (the reference's test fails on it).
pub fn annotate(toml: &str) -> String {
    let mut out = String::from(
        "# Rutsubo's configuration: every key with its default. Pass a file with\n\
         # --config FILE, or one key with --set key=value. Units are SI in 2D.\n\n",
    );
    let mut table = String::new();
    // Inside a value written over several lines (an array).
    let mut open = false;
    for line in toml.lines() {
        let t = line.trim();
        if !open && t.starts_with('[') && t.ends_with(']') {
            table = t.trim_matches(['[', ']']).to_string();
        } else if !open && let Some((name, value)) = t.split_once(" = ") {
            let key = if table.is_empty() {
                name.to_string()
            } else {
                format!("{table}.{name}")
            };
            if let Some(d) = doc(&key) {
                out.push_str(&format!("# {}\n", d.meaning));
                let unit = if d.unit.is_empty() {
                    String::new()
                } else {
                    format!("unit: {}; ", d.unit)
                };
                out.push_str(&format!("# {unit}allowed: {}\n", d.range.text()));
            }
            open = value.ends_with('[');
        } else if open && t == "]" {
            open = false;
        }
        out.push_str(line);
        out.push('\n');
    }
    out
}
