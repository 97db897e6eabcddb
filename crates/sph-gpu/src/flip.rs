//! [`GpuFlip`]: the frame of sph-core's FLIP, each pass a compute kernel.
//!
//! A frame writes the particles (only where they differ from what the
//! device holds: [`crate::mirror`]), runs its substeps on the device (the
//! transfer to the grid, gravity and walls, the moving solid's pockets, the
//! pressure solve, the drift solve and separation in the last substep, the
//! transfer back with depth damping), and asks for the particles' state,
//! the frame's counters and the solves' iterations back. When they land is
//! the caller's choice ([`Readback`]): at the frame's end, waiting for the
//! device; at the next frame's start, so that a frame never waits for the
//! work it has just given (the show); or, the particles staying on the
//! device, only when settled (`simulate`'s dumps), the frame bringing back
//! its counters and the particles' largest speed. The solves run blocks of
//! iterations that stop themselves on the device once converged (see
//! `Device::solve`), so nothing else waits. The jelly's lattice runs on the
//! device; a coupling that does not describe itself
//! ([`sph_core::Coupling::lattice`]) moves its particles on the CPU, a wait
//! more a substep. Anything that goes wrong on the device hands the frame,
//! and every later one, to the CPU FLIP.

use glam::Vec2;
use sph_core::passes::{self, CoupledState};
use sph_core::solvers::flip::{self as cpu_flip, Flip};
use sph_core::{
    Counters, Coupling, Frame, FrameReport, KinematicSolid, Method, Params, Particles, REMOVED,
    Readback,
};
use std::time::{Duration, Instant};

use crate::device::{Compute, GpuError};
use crate::kernels::{Program, groups, shared_struct};
use crate::mirror::Mirror;

shared_struct! {
    /// The frame's constants, as `common.wgsl`'s `Sim`.
    struct Sim {
        nx: u32,
        ny: u32,
        n: u32,
        groups: u32,
        dx: f32,
        inv_dx: f32,
        dt: f32,
        flip_ratio: f32,
        gravity_x: f32,
        gravity_y: f32,
        width: f32,
        height: f32,
        friction: f32,
        max_speed: f32,
        spacing: f32,
        separation: f32,
        rest_fill: f32,
        drift_scale: f32,
        rest_density: f32,
        has_solid: u32,
        coupled: u32,
        damping: u32,
        damp_start: f32,
        damp_inv_ramp: f32,
        damp_rate: f32,
        _pad: [u32; 3],
    }
}

shared_struct! {
    /// A solve's constants, as `pcg.wgsl`'s `Solve`.
    struct SolveConstants {
        tolerance: f32,
        lane: u32,
        max_iterations: u32,
        pressure: u32,
    }
}

shared_struct! {
    /// A solve's progress, as `pcg.wgsl`'s `State`.
    struct SolveState {
        iterations: u32,
        converged: u32,
        rmax: f32,
        _pad: u32,
    }
}

shared_struct! {
    /// The jelly lattice's steps over a substep, as `jelly.wgsl`'s `Steps`.
    struct Steps {
        steps: u32,
        h: f32,
        soft: f32,
        compression: f32,
        stretch: f32,
        alpha: f32,
        dt: f32,
        members: u32,
        bands: u32,
        pieces: u32,
        _pad: [u32; 2],
    }
}

shared_struct! {
    /// The moving solid's field, as `solid.wgsl`'s `SolidGrid`.
    struct SolidGrid {
        origin: [f32; 2],
        cell: f32,
        cols: u32,
        rows: u32,
        inside: u32,
        _pad: [u32; 2],
    }
}

/// The frame's counters as the kernels leave them: the largest face speed
/// after the last projection (f32 bits), pressure iterations, unconverged
/// solves, particles the solid pushed out; where the particles stay on the
/// device, their largest speed (f32 bits) and how many are not finite
/// (`status.wgsl`); two words of padding.
const STATS: u64 = 32;

/// What the readback holds past the particles: the counters, then the
/// pressure solve's and the drift solve's last state.
const READBACK_TAIL: u64 = STATS + 2 * std::mem::size_of::<SolveState>() as u64;

/// The device's buffers for `capacity` particles on an `nx` x `ny` grid.
#[derive(Debug)]
struct Buffers {
    capacity: usize,
    nx: usize,
    ny: usize,
    sim: wgpu::Buffer,
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    ratio: wgpu::Buffer,
    dens: wgpu::Buffer,
    shift: wgpu::Buffer,
    list: wgpu::Buffer,
    u_sums: wgpu::Buffer,
    v_sums: wgpu::Buffer,
    fill_sums: wgpu::Buffer,
    counts: wgpu::Buffer,
    u_faces: wgpu::Buffer,
    v_faces: wgpu::Buffer,
    solid_u: wgpu::Buffer,
    solid_v: wgpu::Buffer,
    solid_cells: wgpu::Buffer,
    cell_data: wgpu::Buffer,
    /// Depth damping's surface above each cell.
    top: wgpu::Buffer,
    /// The pockets' flood, a flag a cell.
    open: wgpu::Buffer,
    phi: wgpu::Buffer,
    psi: wgpu::Buffer,
    r: wgpu::Buffer,
    p: wgpu::Buffer,
    ap: wgpu::Buffer,
    partial_pap: wgpu::Buffer,
    partial_a: wgpu::Buffer,
    partial_b: wgpu::Buffer,
    sep_counts: wgpu::Buffer,
    starts: wgpu::Buffer,
    cursor: wgpu::Buffer,
    block_sums: wgpu::Buffer,
    stats: wgpu::Buffer,
    /// The preconditioned residual.
    z: wgpu::Buffer,
    mg: Multigrid,
    /// The pressure solve's and the drift solve's constants and state.
    solves: [(wgpu::Buffer, wgpu::Buffer); 2],
    /// A solve iteration's indirect dispatch sizes ([`Gate`]), zero once
    /// the solve has converged, and what they are while it has not.
    gates: wgpu::Buffer,
    gate_sizes: wgpu::Buffer,
    readback: wgpu::Buffer,
}

/// The dispatch sizes a solve iteration takes from `Buffers::gates`.
#[derive(Clone, Copy, Debug)]
enum Gate {
    /// The grid's cells, for the conjugate gradients' kernels.
    Cells,
    /// Multigrid level `l`'s cells.
    Level(usize),
    /// One workgroup (the coarsest level's solve).
    One,
}

impl Gate {
    /// Where its three `u32`s lie in `Buffers::gates`, for `levels` levels.
    fn offset(self, levels: usize) -> u64 {
        let index = match self {
            Gate::Cells => 0,
            Gate::Level(l) => 1 + l,
            Gate::One => 1 + levels,
        };
        12 * index as u64
    }
}

/// Bytes the readback of `n` particles holds: positions and velocities,
/// and with `fields` their density and pressure, 8 bytes a particle each.
fn particles_back(n: usize, fields: bool) -> u64 {
    (2 + u64::from(fields)) * 8 * n as u64
}

impl Buffers {
    /// Records the copy of the first `n` particles' state (with `fields`,
    /// density and pressure too) to the start of the readback; returns its
    /// size (where what follows it goes).
    fn copy_particles_back(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        n: usize,
        fields: bool,
    ) -> u64 {
        let bytes = 8 * n as u64;
        let sources = [&self.pos, &self.vel, &self.dens];
        for (k, from) in sources.into_iter().take(2 + fields as usize).enumerate() {
            encoder.copy_buffer_to_buffer(from, 0, &self.readback, k as u64 * bytes, bytes);
        }
        particles_back(n, fields)
    }

    fn new(device: &wgpu::Device, capacity: usize, nx: usize, ny: usize) -> Self {
        use wgpu::util::DeviceExt;
        let storage = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let make = |label: &str, size: usize, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (size.max(16) as u64).next_multiple_of(16),
                usage,
                mapped_at_creation: false,
            })
        };
        let s = |label: &str, size: usize| make(label, size, storage);
        let cells = nx * ny;
        let (nu, nv) = ((nx + 1) * ny, nx * (ny + 1));
        let blocks = groups(cells) as usize;
        let mg = Multigrid::new(device, nx, ny);
        // Each gate's (x, y, z) workgroups while a solve moves, in
        // `Gate::offset`'s order.
        let gate_sizes: Vec<u32> = std::iter::once(groups(cells))
            .chain(mg.levels.iter().map(|level| groups(level.cells())))
            .chain([1])
            .flat_map(|x| [x, 1, 1])
            .collect();
        let solve = |name: &str| {
            (
                make(
                    name,
                    std::mem::size_of::<SolveConstants>(),
                    wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                ),
                s(name, 16),
            )
        };
        Self {
            capacity,
            nx,
            ny,
            sim: make(
                "sim",
                std::mem::size_of::<Sim>(),
                wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            ),
            // Also drawn from, on a device the renderer shares.
            pos: make("pos", 8 * capacity, storage | wgpu::BufferUsages::VERTEX),
            vel: s("vel", 8 * capacity),
            ratio: s("ratio", 4 * capacity),
            dens: s("dens", 8 * capacity),
            shift: s("shift", 8 * capacity),
            list: s("list", 4 * capacity),
            u_sums: s("u sums", 12 * nu),
            v_sums: s("v sums", 12 * nv),
            fill_sums: s("fill sums", 4 * cells),
            counts: s("counts", 4 * cells),
            u_faces: s("u faces", 16 * nu),
            v_faces: s("v faces", 16 * nv),
            solid_u: s("solid u", 8 * nu),
            solid_v: s("solid v", 8 * nv),
            solid_cells: s("solid cells", 4 * cells),
            cell_data: s("cell data", 16 * cells),
            top: s("surface", 4 * cells),
            open: s("flood", 4 * cells),
            phi: s("phi", 4 * cells),
            psi: s("psi", 4 * cells),
            r: s("r", 4 * cells),
            p: s("p", 4 * cells),
            ap: s("ap", 4 * cells),
            partial_pap: s("partial p.Ap", 4 * blocks),
            partial_a: s("partial a", 8 * blocks),
            partial_b: s("partial b", 8 * blocks),
            sep_counts: s("separation counts", 4 * cells),
            starts: s("starts", 4 * cells),
            cursor: s("cursor", 4 * cells),
            block_sums: s("block sums", 4 * blocks),
            stats: s("stats", STATS as usize),
            z: s("z", 4 * cells),
            mg,
            solves: [solve("pressure"), solve("drift")],
            gates: make(
                "gates",
                4 * gate_sizes.len(),
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT,
            ),
            gate_sizes: device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                label: Some("gate sizes"),
                contents: bytemuck::cast_slice(&gate_sizes),
                usage: wgpu::BufferUsages::STORAGE,
            }),
            readback: make(
                "readback",
                24 * capacity + READBACK_TAIL as usize,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
        }
    }
}

/// The compiled programs.
#[derive(Debug)]
struct Programs {
    p2g: Program,
    grid: Program,
    pcg: Program,
    gate: Program,
    g2p: Program,
    separate: Program,
    coupled: Program,
    mg: Program,
    solid: Program,
    /// The solid's cells and faces on the MAC grid (`faces.wgsl`).
    faces: Program,
    jelly: Program,
    /// What the CPU needs of particles that stay on the device
    /// (`status.wgsl`).
    status: Program,
}

/// The entry points of each program's shader.
const PCG_ENTRIES: &[&str] = &[
    "start",
    "residual",
    "first",
    "apply",
    "update",
    "rz",
    "direction",
    "finish",
    "gradient",
];
const SEPARATE_ENTRIES: &[&str] = &[
    "count",
    "scan_blocks",
    "scan_sums",
    "scan_add",
    "scatter",
    "push",
    "apply_shift",
];
const JELLY_ENTRIES: &[&str] = &[
    "lattice_move",
    "lattice_bands_forward",
    "lattice_bands_backward",
    "lattice_seams_forward",
    "lattice_seams_backward",
    "lattice_finish",
    "lattice_match",
];
const MG_ENTRIES: &[&str] = &[
    "setup_fine",
    "setup_coarse",
    "load",
    "down",
    "relax",
    "coarsen",
    "coarsest",
    "prolong",
    "up",
    "store",
];

impl Programs {
    fn new(device: &wgpu::Device) -> Self {
        let program = |name, source, entries: &[&'static str], constants: &[(&str, f64)]| {
            Program::new(device, name, source, entries, constants)
        };
        // sph-core's constants the shaders share: the drift rule's, the
        // pockets' tie, the solid's sweep speed, the coarsest level's sweeps.
        let grid = [
            ("MAX_EXCESS", f64::from(cpu_flip::MAX_EXCESS)),
            (
                "CONTRACT_DEAD_BAND",
                f64::from(cpu_flip::CONTRACT_DEAD_BAND),
            ),
            ("SOLID_LEAK", f64::from(cpu_flip::SOLID_LEAK)),
        ];
        let sweep = [("SWEEP_SPEED", f64::from(sph_core::solid::SWEEP_SPEED))];
        let coarsest = [("COARSEST_SWEEPS", cpu_flip::poisson::COARSEST_SWEEPS as f64)];
        let solid = include_str!("../shaders/solid.wgsl");
        let jelly = concat!(
            include_str!("../shaders/solid.wgsl"),
            include_str!("../shaders/jelly.wgsl")
        );
        let faces = concat!(
            include_str!("../shaders/solid.wgsl"),
            include_str!("../shaders/faces.wgsl")
        );
        Self {
            p2g: program("p2g", include_str!("../shaders/p2g.wgsl"), &["p2g"], &[]),
            grid: program(
                "grid",
                include_str!("../shaders/grid.wgsl"),
                &["faces", "pockets", "cells", "surface"],
                &grid,
            ),
            pcg: program("pcg", include_str!("../shaders/pcg.wgsl"), PCG_ENTRIES, &[]),
            gate: program("gate", include_str!("../shaders/gate.wgsl"), &["gate"], &[]),
            g2p: program(
                "g2p",
                include_str!("../shaders/g2p.wgsl"),
                &["g2p", "walls"],
                &[],
            ),
            separate: program(
                "separate",
                include_str!("../shaders/separate.wgsl"),
                SEPARATE_ENTRIES,
                &[],
            ),
            coupled: program(
                "coupled",
                include_str!("../shaders/coupled.wgsl"),
                &["gather_positions", "gather_velocities", "scatter"],
                &[],
            ),
            solid: program("solid", solid, &["push"], &sweep),
            faces: program("faces", faces, &["cells", "faces"], &sweep),
            jelly: program("jelly", jelly, JELLY_ENTRIES, &sweep),
            status: program(
                "status",
                include_str!("../shaders/status.wgsl"),
                &["status"],
                &[],
            ),
            mg: program(
                "mg",
                include_str!("../shaders/mg.wgsl"),
                MG_ENTRIES,
                &coarsest,
            ),
        }
    }
}

/// The bind groups of one set of buffers.
#[derive(Debug)]
struct Binds {
    p2g: wgpu::BindGroup,
    grid: wgpu::BindGroup,
    /// The pressure solve's and the drift solve's, each with the partial
    /// sums of an iteration's start in one buffer and of its end in the
    /// other, and the other way round (every other iteration).
    pcg: [[wgpu::BindGroup; 2]; 2],
    /// Each solve's gate.
    gate: [wgpu::BindGroup; 2],
    g2p: wgpu::BindGroup,
    separate: wgpu::BindGroup,
    status: wgpu::BindGroup,
    /// One a multigrid level.
    mg: Vec<wgpu::BindGroup>,
}

impl Binds {
    fn new(device: &wgpu::Device, programs: &Programs, b: &Buffers) -> Self {
        Self {
            p2g: Self::p2g(device, &programs.p2g, b),
            grid: Self::grid(device, &programs.grid, b),
            pcg: Self::pcg(device, &programs.pcg, b),
            gate: [0, 1].map(|k| {
                programs.gate.bind(
                    device,
                    &[
                        ("sim", &b.sim),
                        ("state", &b.solves[k].1),
                        ("gates", &b.gates),
                        ("gate_sizes", &b.gate_sizes),
                    ],
                )
            }),
            g2p: Self::g2p(device, &programs.g2p, b),
            mg: Self::mg(device, &programs.mg, b),
            separate: Self::separate(device, &programs.separate, b),
            status: programs.status.bind(
                device,
                &[
                    ("sim", &b.sim),
                    ("pos", &b.pos),
                    ("vel", &b.vel),
                    ("stats", &b.stats),
                ],
            ),
        }
    }

    /// The transfer to the grid's: the particles, and the face and cell sums
    /// they add to.
    fn p2g(device: &wgpu::Device, p2g: &Program, b: &Buffers) -> wgpu::BindGroup {
        p2g.bind(
            device,
            &[
                ("sim", &b.sim),
                ("pos", &b.pos),
                ("vel", &b.vel),
                ("ratio", &b.ratio),
                ("u_sums", &b.u_sums),
                ("v_sums", &b.v_sums),
                ("fill_sums", &b.fill_sums),
                ("counts", &b.counts),
            ],
        )
    }

    /// The grid's: the sums, and the faces and cells made of them and of
    /// the solid.
    fn grid(device: &wgpu::Device, grid: &Program, b: &Buffers) -> wgpu::BindGroup {
        grid.bind(
            device,
            &[
                ("sim", &b.sim),
                ("u_sums", &b.u_sums),
                ("v_sums", &b.v_sums),
                ("fill_sums", &b.fill_sums),
                ("counts", &b.counts),
                ("u_faces", &b.u_faces),
                ("v_faces", &b.v_faces),
                ("solid_u", &b.solid_u),
                ("solid_v", &b.solid_v),
                ("solid_cells", &b.solid_cells),
                ("cell_data", &b.cell_data),
                ("top", &b.top),
                ("open", &b.open),
            ],
        )
    }

    /// The pressure solve's (unknown `phi`) and the drift solve's (`psi`),
    /// each with the partial sums both ways round.
    fn pcg(device: &wgpu::Device, pcg: &Program, b: &Buffers) -> [[wgpu::BindGroup; 2]; 2] {
        let bind = |k: usize, x: &wgpu::Buffer, old: &wgpu::Buffer, new: &wgpu::Buffer| {
            let (constants, state) = &b.solves[k];
            pcg.bind(
                device,
                &[
                    ("sim", &b.sim),
                    ("solve", constants),
                    ("u_faces", &b.u_faces),
                    ("v_faces", &b.v_faces),
                    ("cell_data", &b.cell_data),
                    ("x", x),
                    ("r", &b.r),
                    ("p", &b.p),
                    ("ap", &b.ap),
                    ("partial_pap", &b.partial_pap),
                    ("partial_old", old),
                    ("partial_new", new),
                    ("state", state),
                    ("solid_cells", &b.solid_cells),
                    ("stats", &b.stats),
                    ("z", &b.z),
                ],
            )
        };
        let (a, z) = (&b.partial_a, &b.partial_b);
        [
            [bind(0, &b.phi, a, z), bind(0, &b.phi, z, a)],
            [bind(1, &b.psi, a, z), bind(1, &b.psi, z, a)],
        ]
    }

    /// The transfer back's: the particles, and the faces, cells and pressure
    /// they read.
    fn g2p(device: &wgpu::Device, g2p: &Program, b: &Buffers) -> wgpu::BindGroup {
        g2p.bind(
            device,
            &[
                ("sim", &b.sim),
                ("pos", &b.pos),
                ("vel", &b.vel),
                ("u_faces", &b.u_faces),
                ("v_faces", &b.v_faces),
                ("cell_data", &b.cell_data),
                ("phi", &b.phi),
                ("dens", &b.dens),
                ("top", &b.top),
            ],
        )
    }

    /// The multigrid preconditioner's, one a level.
    fn mg(device: &wgpu::Device, mg: &Program, b: &Buffers) -> Vec<wgpu::BindGroup> {
        let m = &b.mg;
        m.uniforms
            .iter()
            .map(|level| {
                mg.bind(
                    device,
                    &[
                        ("sim", &b.sim),
                        ("level", level),
                        ("diag", &m.diag),
                        ("kx", &m.kx),
                        ("ky", &m.ky),
                        ("rhs", &m.rhs),
                        ("z", &m.z),
                        ("res", &m.res),
                        ("u_faces", &b.u_faces),
                        ("v_faces", &b.v_faces),
                        ("cell_data", &b.cell_data),
                        ("cg_r", &b.r),
                        ("cg_z", &b.z),
                    ],
                )
            })
            .collect()
    }

    /// Separation's: the positions, the particles listed by cell, and the
    /// shifts.
    fn separate(device: &wgpu::Device, separate: &Program, b: &Buffers) -> wgpu::BindGroup {
        separate.bind(
            device,
            &[
                ("sim", &b.sim),
                ("pos", &b.pos),
                ("counts", &b.sep_counts),
                ("starts", &b.starts),
                ("cursor", &b.cursor),
                ("list", &b.list),
                ("block_sums", &b.block_sums),
                ("shift", &b.shift),
            ],
        )
    }
}

/// Cells of the coarsest multigrid level at most (one workgroup solves it).
const COARSEST_CELLS: usize = 256;

shared_struct! {
    /// One multigrid level's shape, as `mg.wgsl`'s `Level`.
    struct Level {
        nx: u32,
        ny: u32,
        off: u32,
        cnx: u32,
        cny: u32,
        coff: u32,
        omega: f32,
        _pad: u32,
    }
}

impl Level {
    fn cells(&self) -> usize {
        (self.nx * self.ny) as usize
    }
}

/// The multigrid preconditioner's levels, each level's arrays at its
/// offset in one buffer a quantity.
#[derive(Debug)]
struct Multigrid {
    levels: Vec<Level>,
    uniforms: Vec<wgpu::Buffer>,
    diag: wgpu::Buffer,
    kx: wgpu::Buffer,
    ky: wgpu::Buffer,
    rhs: wgpu::Buffer,
    z: wgpu::Buffer,
    res: wgpu::Buffer,
}

impl Multigrid {
    /// Levels from `nx` x `ny`, halved (rounding up) until one holds at
    /// most [`COARSEST_CELLS`].
    fn new(device: &wgpu::Device, nx: usize, ny: usize) -> Self {
        use wgpu::util::DeviceExt;
        let mut shapes = vec![(nx, ny)];
        while let Some(&(w, h)) = shapes.last()
            && w * h > COARSEST_CELLS
        {
            shapes.push((w.div_ceil(2), h.div_ceil(2)));
        }
        let mut offsets = vec![0];
        for (w, h) in &shapes {
            offsets.push(offsets.last().expect("one") + w * h);
        }
        let levels: Vec<Level> = (0..shapes.len())
            .map(|l| {
                let c = (l + 1).min(shapes.len() - 1);
                Level {
                    nx: shapes[l].0 as u32,
                    ny: shapes[l].1 as u32,
                    off: offsets[l] as u32,
                    cnx: shapes[c].0 as u32,
                    cny: shapes[c].1 as u32,
                    coff: offsets[c] as u32,
                    omega: cpu_flip::poisson::OMEGA,
                    _pad: 0,
                }
            })
            .collect();
        let uniforms = levels
            .iter()
            .map(|level| {
                device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("multigrid level"),
                    contents: bytemuck::bytes_of(level),
                    usage: wgpu::BufferUsages::UNIFORM,
                })
            })
            .collect();
        let total = *offsets.last().expect("one");
        let array = |label: &str| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (4 * total.max(4)) as u64,
                usage: wgpu::BufferUsages::STORAGE,
                mapped_at_creation: false,
            })
        };
        Self {
            levels,
            uniforms,
            diag: array("mg diag"),
            kx: array("mg kx"),
            ky: array("mg ky"),
            rhs: array("mg rhs"),
            z: array("mg z"),
            res: array("mg res"),
        }
    }
}

/// The particles a coupling moves: their indices and state on the device,
/// and the coupling's move of them on the CPU.
#[derive(Debug)]
struct Coupled {
    capacity: usize,
    index: wgpu::Buffer,
    state: wgpu::Buffer,
    /// Each coupled particle's position at the start of a lattice step.
    start: wgpu::Buffer,
    readback: wgpu::Buffer,
    bind: wgpu::BindGroup,
    sub: CoupledState,
    /// The moved state on its way back to the device.
    staged: Vec<[f32; 4]>,
}

/// What crosses the bus: bytes written to the device and read back, and
/// the waits for a readback (tallied through a frame, then handed to the
/// counters).
#[derive(Debug, Default)]
struct Bus {
    bytes: std::cell::Cell<u64>,
    waits: std::cell::Cell<u64>,
}

impl Bus {
    /// Writes `data` at the start of `buffer`, counted.
    fn write(&self, queue: &wgpu::Queue, buffer: &wgpu::Buffer, data: &[u8]) {
        self.write_at(queue, (buffer, 0), data);
    }

    /// Writes `data` into `buffer` from byte `at` on, counted (nothing
    /// where `data` is empty).
    fn write_at(&self, queue: &wgpu::Queue, (buffer, at): (&wgpu::Buffer, u64), data: &[u8]) {
        if !data.is_empty() {
            self.bytes.set(self.bytes.get() + data.len() as u64);
            queue.write_buffer(buffer, at, data);
        }
    }

    /// Makes `buffer`'s start hold `data`, writing only what differs from
    /// what `held` says it holds; counted.
    fn write_changes(
        &self,
        queue: &wgpu::Queue,
        (buffer, held): (&wgpu::Buffer, &mut Mirror),
        data: &[u8],
    ) {
        held.write(data, |at, bytes| {
            self.bytes.set(self.bytes.get() + bytes.len() as u64);
            queue.write_buffer(buffer, at, bytes);
        });
    }

    /// `bytes` asked back from the device.
    fn read(&self, bytes: u64) {
        self.bytes.set(self.bytes.get() + bytes);
    }

    /// A wait for the device, which had not answered when asked.
    fn blocked(&self) {
        self.waits.set(self.waits.get() + 1);
    }

    /// Adds the tally to `counters`, and starts again.
    fn hand_to(&self, counters: &mut Counters) {
        counters.bus_bytes += self.bytes.take();
        counters.device_waits += self.waits.take();
    }
}

/// The device side of the solver.
#[derive(Debug)]
struct Device {
    compute: Compute,
    programs: Programs,
    buffers: Option<(Buffers, Binds)>,
    coupled: Option<Coupled>,
    /// The moving solid's field on the device, while there is one.
    solid: Option<SolidField>,
    /// The jelly's lattice on the device, while a coupling describes one.
    jelly: Option<Jelly>,
    /// What crossed the bus this frame.
    bus: Bus,
    /// The largest face speed after the last frame's last projection, on
    /// the grid of that frame.
    grid_speed: Option<f32>,
    /// Iterations the last pressure and drift solves took (none yet on
    /// this grid).
    last_iterations: [Option<u32>; 2],
    /// Each particle's density over rest, uploaded a frame.
    ratio: Vec<f32>,
    /// What the device holds of the buffers written each frame.
    held: Held,
    /// Whether the particles' density and pressure come back each frame.
    keep_density_and_pressure: bool,
    /// How long a readback waits before the device is taken as hung.
    watchdog: Duration,
    /// When the particles come back.
    readback: Readback,
    /// The last frame's readback, on its way.
    in_flight: Option<InFlight>,
    /// The particles on the device that the CPU has not seen, where a
    /// frame brought none back ([`Readback::WhenAsked`]).
    behind: Option<Behind>,
    /// The largest speed of those particles after the last frame, and how
    /// many of them are not finite.
    status: (f32, u32),
    /// How many particles' positions the last frame left in the buffers,
    /// in the CPU's order of them; none where that frame did not run here
    /// or the particles moved on the CPU since.
    positioned: Option<usize>,
}

/// The particles of a frame that the CPU has not seen: `n` of them, and
/// where they went on the CPU since.
#[derive(Debug)]
struct Behind {
    n: usize,
    moved: Moved,
    /// The frame's parameters, for the guard.
    params: Params,
}

/// A readback on its way to the CPU, landed at the end of its frame, at the
/// start of the next or when settled ([`Readback`]): the particles'
/// positions and velocities (and their density and pressure) where it
/// carries them, then the frame's counters where it carries those.
#[derive(Debug)]
struct InFlight {
    /// The particles of its frame, in that frame's order.
    n: usize,
    /// Whether it carries the particles, and their density and pressure.
    particles: bool,
    fields: bool,
    /// Whether it carries the frame's counters and the solves' states.
    status: bool,
    /// The frame's parameters, for the guard.
    params: Params,
    mapping: Mapping,
    /// Where its particles went since it was made.
    moved: Moved,
}

/// Where the particles of a readback went between its frame and its
/// landing.
#[derive(Debug, PartialEq)]
enum Moved {
    /// Each where it was.
    Not,
    /// Particle `old` to `remap[old]`, or removed ([`REMOVED`]).
    To(Vec<u32>),
    /// Replaced by others: none of it lands.
    Replaced,
}

impl Moved {
    /// After a further move: `remap`, or (`None`) a replacement.
    fn then(&mut self, remap: Option<&[u32]>) {
        *self = match (std::mem::replace(self, Self::Not), remap) {
            (Self::Replaced, _) | (_, None) => Self::Replaced,
            (Self::Not, Some(remap)) => Self::To(remap.to_vec()),
            (Self::To(mut first), Some(remap)) => {
                for at in &mut first {
                    *at = remap.get(*at as usize).copied().unwrap_or(REMOVED);
                }
                Self::To(first)
            }
        };
    }

    /// Where particle `old` is now, if it is.
    fn at(&self, old: usize) -> Option<usize> {
        match self {
            Self::Not => Some(old),
            Self::To(remap) => remap
                .get(old)
                .filter(|&&new| new != REMOVED)
                .map(|&new| new as usize),
            Self::Replaced => None,
        }
    }
}

/// A readback's mapping, asked for and not yet waited for.
#[derive(Debug)]
struct Mapping {
    size: u64,
    /// The submission whose end it waits for.
    after: wgpu::SubmissionIndex,
    answer: std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>,
}

impl Mapping {
    /// Asks for `buffer`'s first `size` bytes to be mapped once the
    /// submission `after` is done (counted on `bus`); nothing waits yet.
    fn ask(bus: &Bus, buffer: &wgpu::Buffer, size: u64, after: wgpu::SubmissionIndex) -> Self {
        bus.read(size);
        let (tx, answer) = std::sync::mpsc::channel();
        buffer
            .slice(..size)
            .map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
        Self {
            size,
            after,
            answer,
        }
    }

    /// Hands the mapped bytes to `read` and unmaps `buffer`, waiting for
    /// the device only where it has not answered yet (a wait counted on
    /// `bus`); a device that has not answered after `watchdog` is marked
    /// failed, as hung.
    fn read(
        self,
        (compute, bus, watchdog): (&Compute, &Bus, Duration),
        buffer: &wgpu::Buffer,
        read: impl FnOnce(&[u8]),
    ) -> Result<(), GpuError> {
        let lost = |e: String| {
            compute.fail(e.clone());
            GpuError::Lost(e)
        };
        compute
            .device
            .poll(wgpu::PollType::Poll)
            .map_err(|e| lost(e.to_string()))?;
        let answer = match self.answer.try_recv() {
            Ok(answer) => answer,
            Err(_) => {
                bus.blocked();
                let wait = wgpu::PollType::Wait {
                    submission_index: Some(self.after),
                    timeout: Some(watchdog),
                };
                compute.device.poll(wait).map_err(|e| match e {
                    wgpu::PollError::Timeout => {
                        compute.fail(format!("no answer in {watchdog:?}"));
                        GpuError::Hung(watchdog)
                    }
                    e => lost(e.to_string()),
                })?;
                self.answer.recv().map_err(|e| lost(e.to_string()))?
            }
        };
        answer.map_err(|e| lost(e.to_string()))?;
        compute.check()?;
        {
            let slice = buffer.slice(..self.size);
            let data = slice.get_mapped_range().map_err(|e| lost(e.to_string()))?;
            read(&data);
        }
        buffer.unmap();
        Ok(())
    }
}

/// What the device holds of the buffers the CPU writes each frame, so that
/// a frame writes only what changed: the particles as they were read back
/// (a settled tank's go back as they came), their density ratios, the
/// solid's field (the same until the camera's next frame).
#[derive(Debug, Default)]
struct Held {
    pos: Mirror,
    vel: Mirror,
    ratio: Mirror,
    phi: Mirror,
    field_vel: Mirror,
}

/// FLIP on the GPU: sph-core's FLIP frame in compute shaders. On a device
/// that fails (lost, an error), this frame and every later one run on the
/// CPU FLIP it keeps, from the particles as the frame found them.
#[derive(Debug)]
pub struct GpuFlip {
    device: Option<Device>,
    cpu: Flip,
    /// Why the device was given up, once it was.
    lost: Option<GpuError>,
}

impl GpuFlip {
    /// A solver on `compute`'s device (its programs compiled now).
    pub fn new(compute: Compute) -> Self {
        let programs = Programs::new(&compute.device);
        let lost = compute.check().err();
        Self {
            device: Some(Device {
                compute,
                programs,
                buffers: None,
                coupled: None,
                solid: None,
                jelly: None,
                bus: Bus::default(),
                grid_speed: None,
                last_iterations: [None; 2],
                ratio: Vec::new(),
                held: Held::default(),
                keep_density_and_pressure: true,
                watchdog: WATCHDOG,
                readback: Readback::EachFrame,
                in_flight: None,
                behind: None,
                status: (0.0, 0),
                positioned: None,
            }),
            cpu: Flip::default(),
            lost,
        }
    }

    /// How long a readback waits for the device before the device is taken
    /// as hung ([`WATCHDOG`] unless set).
    pub fn set_watchdog(&mut self, watchdog: Duration) {
        if let Some(device) = &mut self.device {
            device.watchdog = watchdog;
        }
    }

    /// Why the frames run on the CPU now, if they do.
    pub fn lost(&self) -> Option<&GpuError> {
        self.lost.as_ref()
    }

    /// The device it runs on, while it does.
    pub fn compute(&self) -> Option<&Compute> {
        self.device.as_ref().map(|d| &d.compute)
    }

    /// The buffer that holds the last frame's positions, two f32 a particle
    /// (a vertex buffer too), and how many particles it holds, in the
    /// CPU's order of them: what a renderer on the same device draws
    /// without the positions crossing the bus. `None` where the last frame
    /// did not run on the device, or particles were removed or reordered
    /// since (until the next frame); particles added since come after
    /// those it holds.
    pub fn positions(&self) -> Option<(&wgpu::Buffer, usize)> {
        let device = self.device.as_ref().filter(|_| self.lost.is_none())?;
        let (buffers, _) = device.buffers.as_ref()?;
        Some((&buffers.pos, device.positioned?))
    }

    /// Gives the device up for `e`: this frame and every later one run on
    /// the CPU, from the particles as the CPU holds them.
    fn give_up(&mut self, e: GpuError) {
        log::error!("{e}; the simulation goes on on the CPU, every particle kept");
        self.lost = Some(e);
        self.device = None;
    }
}

impl Method for GpuFlip {
    fn step_frame(&mut self, mut frame: Frame<'_>, counters: &mut Counters) -> FrameReport {
        if self.lost.is_none()
            && let Some(device) = &mut self.device
        {
            match device.step_frame(frame.reborrow(), counters) {
                Ok(report) => return report,
                Err(e) => self.give_up(e),
            }
        }
        self.cpu.step_frame(frame, counters)
    }

    fn keep_density_and_pressure(&mut self, keep: bool) {
        if let Some(device) = &mut self.device {
            device.keep_density_and_pressure = keep;
        }
    }

    fn set_readback(&mut self, readback: Readback) {
        if let Some(device) = &mut self.device {
            device.readback = readback;
        }
    }

    fn settle(&mut self, particles: &mut Particles, counters: &mut Counters) {
        if self.lost.is_none()
            && let Some(device) = &mut self.device
        {
            let landed = device
                .land(particles, counters)
                .and_then(|_| device.catch_up(particles, counters));
            device.bus.hand_to(counters);
            if let Err(e) = landed {
                self.give_up(e);
            }
        }
    }

    fn moved(&mut self, remap: Option<&[u32]>) {
        if let Some(device) = &mut self.device {
            device.positioned = None;
            let flight = device.in_flight.as_mut().map(|f| &mut f.moved);
            for moved in flight
                .into_iter()
                .chain(device.behind.as_mut().map(|b| &mut b.moved))
            {
                moved.then(remap);
            }
        }
    }

    fn reordered(&mut self, remap: &[u32]) {
        self.moved(Some(remap));
    }

    fn as_any(&self) -> Option<&dyn std::any::Any> {
        Some(self)
    }
}

/// How long a readback waits for the device before it takes the device as
/// hung and the frames go on on the CPU: far longer than a frame of a device
/// that works (a software adapter's 20,000-particle frame takes a third of a
/// second), short enough that the show does not stand still for long.
pub const WATCHDOG: Duration = Duration::from_secs(5);

impl Device {
    fn step_frame(
        &mut self,
        frame: Frame<'_>,
        counters: &mut Counters,
    ) -> Result<FrameReport, GpuError> {
        let Frame {
            particles,
            params,
            dt: frame_dt,
            coupling,
            solid,
        } = frame;
        self.compute.check()?;
        self.positioned = None;
        // The last frame's particles, where they are still on their way
        // (the guard then runs on them with those added since).
        let mut landed = self.land(particles, counters)?;
        let (nx, ny, dx) = cpu_flip::grid_for(params);
        let n = particles.len();
        // The CPU's copy brought up to the device's where it is behind and
        // particles were removed since, some are not finite, or the
        // device's buffers are made anew.
        if let Some(behind) = &self.behind
            && (behind.moved != Moved::Not || self.status.1 > 0 || !self.fits(n, nx, ny))
        {
            self.catch_up(particles, counters)?;
            landed = true;
        }
        let report = match &self.behind {
            None => {
                if !landed {
                    passes::walls_and_guard(particles, params, counters);
                }
                cpu_flip::plan(particles, params, (dx, self.grid_speed), frame_dt)
            }
            Some(behind) => {
                // Only those added since are the CPU's to guard, and their
                // speed joins that of the device's.
                let added = behind.n.min(n);
                passes::walls_and_guard_from(particles, added, params, counters);
                let speed = particles.vel()[added..]
                    .iter()
                    .map(|v| v.length())
                    .fold(self.status.0, f32::max);
                cpu_flip::plan_at(speed, params, (dx, self.grid_speed), frame_dt)
            }
        };
        self.fit(n, nx, ny);
        if n == 0 || report.substeps == 0 {
            self.bus.hand_to(counters);
            return Ok(report);
        }
        let t = Instant::now();
        coupling.prepare(particles);
        let coupled = coupling.coupled().len();
        self.upload(particles, params, (nx, ny, dx), report.dt, solid, coupled);
        if coupled > 0 {
            self.fit_coupled(coupling.coupled());
        }
        // The jelly on the device where the coupling describes itself.
        let lattice = self.fit_lattice(&*coupling, params, report.dt, solid);
        let (buffers, _) = self.buffers.as_ref().expect("fitted");
        let mut encoder = self
            .compute
            .device
            .create_command_encoder(&Default::default());
        encoder.clear_buffer(&buffers.stats, 0, None);
        if solid.is_some() {
            self.encode_faces(&mut encoder);
        }
        for k in 0..report.substeps {
            counters.count_substep(n);
            let last = k + 1 == report.substeps;
            encoder = self.substep(encoder, (n, coupled), (last, solid.is_some()), params)?;
            if last {
                self.encode_separation(&mut encoder, n, params);
            }
            if let Some(steps) = lattice {
                self.encode_lattice(&mut encoder, coupled, steps);
            } else if coupled > 0 {
                // The coupled particles' move, by the coupling, on the CPU.
                encoder = self.move_coupled(encoder, (coupling, solid), params, report.dt)?;
            }
            if solid.is_some() {
                self.encode_push_out(&mut encoder, n);
            }
        }
        if coupled > 0 || solid.is_some() {
            // The walls once more after the jelly's or the solid's move,
            // which came after the separation's walls: the device holds
            // what the CPU's guard makes of the frame, inside the tank
            // (what is drawn from it, and what the next frame starts from
            // however the particles come back).
            self.encode_walls(&mut encoder, n);
        }
        let (buffers, binds) = self.buffers.as_ref().expect("fitted");
        // The readback: positions, velocities, (density and pressure,)
        // then the counters and the solves' states; or, where the
        // particles stay on the device, what the CPU must know of them.
        let carried = self.readback != Readback::WhenAsked;
        let fields = carried && self.keep_density_and_pressure;
        let tail = if carried {
            buffers.copy_particles_back(&mut encoder, n, fields)
        } else {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(self.programs.status.pipeline("status"));
            pass.set_bind_group(0, &binds.status, &[]);
            pass.dispatch_workgroups(groups(n), 1, 1);
            0
        };
        encoder.copy_buffer_to_buffer(&buffers.stats, 0, &buffers.readback, tail, STATS);
        let state = std::mem::size_of::<SolveState>() as u64;
        for (k, (_, solve)) in buffers.solves.iter().enumerate() {
            let at = tail + STATS + k as u64 * state;
            encoder.copy_buffer_to_buffer(solve, 0, &buffers.readback, at, state);
        }
        let after = self.compute.queue.submit([encoder.finish()]);
        let mapping = Mapping::ask(&self.bus, &buffers.readback, tail + READBACK_TAIL, after);
        self.in_flight = Some(InFlight {
            n,
            particles: carried,
            fields,
            status: true,
            params: *params,
            mapping,
            moved: Moved::Not,
        });
        self.positioned = Some(n);
        counters.lap("gpu", t);
        if self.readback == Readback::EachFrame {
            self.land(particles, counters)?;
        }
        self.bus.hand_to(counters);
        Ok(report)
    }

    /// Whether the buffers fit `n` particles on an `nx` x `ny` grid.
    fn fits(&self, n: usize, nx: usize, ny: usize) -> bool {
        self.buffers
            .as_ref()
            .is_some_and(|(b, _)| b.capacity >= n && (b.nx, b.ny) == (nx, ny))
    }

    /// Brings the CPU's particles up to the device's, where they are
    /// behind: the device's read back (a wait) and landed where the
    /// particles went since.
    fn catch_up(
        &mut self,
        particles: &mut Particles,
        counters: &mut Counters,
    ) -> Result<(), GpuError> {
        let Some(Behind { n, moved, params }) = self.behind.take() else {
            return Ok(());
        };
        if moved == Moved::Replaced {
            // None of the device's particles is on the CPU any more.
            self.held = Held::default();
            return Ok(());
        }
        let (buffers, _) = self.buffers.as_ref().expect("fitted while behind");
        let fields = self.keep_density_and_pressure;
        let mut encoder = self
            .compute
            .device
            .create_command_encoder(&Default::default());
        let size = buffers.copy_particles_back(&mut encoder, n, fields);
        let after = self.compute.queue.submit([encoder.finish()]);
        self.in_flight = Some(InFlight {
            n,
            particles: true,
            fields,
            status: false,
            params,
            mapping: Mapping::ask(&self.bus, &buffers.readback, size, after),
            moved,
        });
        self.land(particles, counters).map(|_| ())
    }

    /// Lands the readback on its way, where there is one: the particles'
    /// state where it carries it (at their new indices, where they moved
    /// since; a particle added since keeps its own), then the guard, which
    /// parks what the device left non-finite (the device kept the walls and
    /// the solid every substep); the frame's counters and the solves'
    /// states where it carries those. Returns whether it carried the
    /// particles.
    fn land(
        &mut self,
        particles: &mut Particles,
        counters: &mut Counters,
    ) -> Result<bool, GpuError> {
        let Some(flight) = self.in_flight.take() else {
            return Ok(false);
        };
        let t = Instant::now();
        let (buffers, _) = self.buffers.as_ref().expect("fitted with the flight");
        let InFlight {
            n,
            particles: carried,
            fields,
            status,
            params,
            mapping,
            moved,
        } = flight;
        let bytes = 8 * n;
        let tail = if carried {
            particles_back(n, fields) as usize
        } else {
            0
        };
        let mut stats = [0u32; STATS as usize / 4];
        let mut solves = [SolveState::default(); 2];
        let state = std::mem::size_of::<SolveState>();
        let held = &mut self.held;
        let watchdog = self.watchdog;
        mapping.read(
            (&self.compute, &self.bus, watchdog),
            &buffers.readback,
            |data| {
                if carried && moved == Moved::Replaced {
                    // What the device holds is none of the particles now.
                    *held = Held::default();
                } else if carried {
                    held.pos.hold(&data[..bytes]);
                    held.vel.hold(&data[bytes..2 * bytes]);
                    let floats: &[f32] = bytemuck::cast_slice(&data[..tail]);
                    let (p, rest) = floats.split_at(2 * n);
                    let (v, d) = rest.split_at(2 * n);
                    let (pos, vel, density, pressure) = particles.state_mut();
                    for old in 0..n {
                        let Some(i) = moved.at(old).filter(|&i| i < pos.len()) else {
                            continue;
                        };
                        pos[i] = Vec2::new(p[2 * old], p[2 * old + 1]);
                        vel[i] = Vec2::new(v[2 * old], v[2 * old + 1]);
                        if fields {
                            (density[i], pressure[i]) = (d[2 * old], d[2 * old + 1]);
                        }
                    }
                }
                if status {
                    let tail = &data[tail..];
                    stats.copy_from_slice(bytemuck::cast_slice(&tail[..STATS as usize]));
                    for (k, solve) in solves.iter_mut().enumerate() {
                        let at = STATS as usize + k * state;
                        *solve = bytemuck::pod_read_unaligned(&tail[at..at + state]);
                    }
                }
            },
        )?;
        if status {
            // The blocks of the next frame's solves (the drift solve's
            // state is its last substep's, as is the pressure's).
            self.last_iterations = solves.map(|s| Some(s.iterations));
            self.grid_speed = Some(f32::from_bits(stats[0]));
            counters.pressure_iterations += stats[1] as u64;
            counters.pressure_unconverged += stats[2] as u64;
            counters.touched += stats[3] as u64;
            self.status = (f32::from_bits(stats[4]), stats[5]);
        }
        let t = counters.lap("gpu", t);
        if !carried {
            self.behind = Some(Behind { n, moved, params });
            return Ok(false);
        }
        self.behind = None;
        passes::walls_and_guard(particles, &params, counters);
        counters.lap("walls", t);
        Ok(true)
    }

    /// Buffers for `n` particles on an `nx` x `ny` grid (kept while they
    /// fit; the pressure's warm start is lost with a new grid).
    fn fit(&mut self, n: usize, nx: usize, ny: usize) {
        if !self.fits(n, nx, ny) {
            let capacity = n.next_power_of_two().max(1024);
            let device = &self.compute.device;
            let buffers = Buffers::new(device, capacity, nx, ny);
            let binds = Binds::new(device, &self.programs, &buffers);
            self.buffers = Some((buffers, binds));
            self.held = Held::default();
            self.coupled = None;
            self.solid = None;
            self.jelly = None;
            self.grid_speed = None;
            self.last_iterations = [None; 2];
        }
    }

    /// Device buffers for the coupled particles `index`, written now.
    fn fit_coupled(&mut self, index: &[u32]) {
        let (buffers, _) = self.buffers.as_ref().expect("fitted");
        let device = &self.compute.device;
        let fits = self
            .coupled
            .as_ref()
            .is_some_and(|c| c.capacity >= index.len());
        if !fits {
            let capacity = index.len().next_power_of_two();
            let make = |size: usize, usage: wgpu::BufferUsages| {
                device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("coupled"),
                    size: size as u64,
                    usage,
                    mapped_at_creation: false,
                })
            };
            let storage = wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC;
            let index = make(4 * capacity, storage);
            let state = make(16 * capacity, storage);
            let start = make(8 * capacity, storage);
            let readback = make(
                16 * capacity,
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            );
            let bind = self.programs.coupled.bind(
                device,
                &[
                    ("sim", &buffers.sim),
                    ("pos", &buffers.pos),
                    ("vel", &buffers.vel),
                    ("index", &index),
                    ("state", &state),
                ],
            );
            // The jelly's bind group names the old state buffer.
            if let Some(jelly) = &mut self.jelly {
                jelly.bind = None;
            }
            self.coupled = Some(Coupled {
                capacity,
                index,
                state,
                start,
                readback,
                bind,
                sub: CoupledState::default(),
                staged: Vec::new(),
            });
        }
        let c = self.coupled.as_ref().expect("made");
        self.bus
            .write(&self.compute.queue, &c.index, bytemuck::cast_slice(index));
    }

    /// Writes the frame's constants, the particles, their density ratios
    /// and the solid's field.
    fn upload(
        &mut self,
        particles: &Particles,
        params: &Params,
        (nx, ny, dx): (usize, usize, f32),
        dt: f32,
        solid: Option<&KinematicSolid>,
        coupled: usize,
    ) {
        let (buffers, _) = self.buffers.as_ref().expect("fitted");
        let (queue, bus) = (&self.compute.queue, &self.bus);
        let cells = nx * ny;
        let damping = params.depth_damping;
        let sim = Sim {
            nx: nx as u32,
            ny: ny as u32,
            n: particles.len() as u32,
            groups: groups(cells),
            dx,
            inv_dx: 1.0 / dx,
            dt,
            flip_ratio: params.flip.flip_ratio,
            gravity_x: params.gravity.x,
            gravity_y: params.gravity.y,
            width: params.tank.width,
            height: params.tank.height,
            friction: params.wall_friction,
            max_speed: params.max_speed,
            spacing: params.particle_spacing,
            separation: 0.5 * params.flip.separation,
            rest_fill: (dx / params.particle_spacing).powi(2),
            drift_scale: dx * dx * params.flip.drift_compensation,
            rest_density: params.rest_density,
            has_solid: solid.is_some() as u32,
            coupled: coupled as u32,
            damping: damping.enabled as u32,
            damp_start: damping.start_depth,
            damp_inv_ramp: 1.0 / (damping.full_depth - damping.start_depth),
            damp_rate: -dt / damping.half_life,
            _pad: [0; 3],
        };
        bus.write(queue, &buffers.sim, bytemuck::bytes_of(&sim));
        let tolerance = params.flip.pressure_tolerance * dx * dx;
        for (k, (constants, ..)) in buffers.solves.iter().enumerate() {
            let c = SolveConstants {
                tolerance: if k == 0 { tolerance / dt } else { tolerance },
                lane: 1 + k as u32,
                max_iterations: params.flip.max_iterations,
                pressure: (k == 0) as u32,
            };
            bus.write(queue, constants, bytemuck::bytes_of(&c));
        }
        let held = &mut self.held;
        if let Some(behind) = &self.behind {
            // The device's own particles are newer than the CPU's: only
            // those added since go up.
            let added = behind.n.min(particles.len());
            let at = 8 * added as u64;
            let pos = bytemuck::cast_slice(&particles.pos()[added..]);
            bus.write_at(queue, (&buffers.pos, at), pos);
            let vel = bytemuck::cast_slice(&particles.vel()[added..]);
            bus.write_at(queue, (&buffers.vel, at), vel);
        } else {
            let pos = bytemuck::cast_slice(particles.pos());
            bus.write_changes(queue, (&buffers.pos, &mut held.pos), pos);
            let vel = bytemuck::cast_slice(particles.vel());
            bus.write_changes(queue, (&buffers.vel, &mut held.vel), vel);
        }
        let ratio = &mut self.ratio;
        ratio.clear();
        ratio.extend(
            particles
                .kind()
                .iter()
                .map(|&m| params.material(m).density_ratio),
        );
        let ratio = bytemuck::cast_slice(ratio);
        bus.write_changes(queue, (&buffers.ratio, &mut held.ratio), ratio);
        if let Some(solid) = solid {
            self.upload_field(Some(solid));
        }
    }

    /// The solid's cells and faces on the MAC grid, from its field (once a
    /// frame, before the substeps: the field is the frame's).
    fn encode_faces(&self, encoder: &mut wgpu::CommandEncoder) {
        let (b, _) = self.buffers.as_ref().expect("fitted");
        let field = self.solid.as_ref().expect("uploaded");
        let faces = (b.nx + 1) * b.ny + b.nx * (b.ny + 1);
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_bind_group(0, &field.faces, &[]);
        pass.set_pipeline(self.programs.faces.pipeline("cells"));
        pass.dispatch_workgroups(groups(b.nx * b.ny), 1, 1);
        pass.set_pipeline(self.programs.faces.pipeline("faces"));
        pass.dispatch_workgroups(groups(faces), 1, 1);
    }

    /// One substep's passes up to the transfer back (and the drift solve
    /// in the `last`), recorded after what `encoder` holds; returns the
    /// encoder the frame goes on in.
    fn substep(
        &mut self,
        mut encoder: wgpu::CommandEncoder,
        (n, coupled): (usize, usize),
        (last, solid): (bool, bool),
        params: &Params,
    ) -> Result<wgpu::CommandEncoder, GpuError> {
        {
            let (b, binds) = self.buffers.as_ref().expect("fitted");
            let p = &self.programs;
            let (cells, faces) = (b.nx * b.ny, (b.nx + 1) * b.ny + b.nx * (b.ny + 1));
            for buffer in [&b.u_sums, &b.v_sums, &b.fill_sums, &b.counts] {
                encoder.clear_buffer(buffer, 0, None);
            }
            // The largest face speed is the last substep's.
            encoder.clear_buffer(&b.stats, 0, Some(4));
            let mut pass = encoder.begin_compute_pass(&Default::default());
            let surface =
                params
                    .depth_damping
                    .enabled
                    .then_some((&p.grid, "surface", &binds.grid, b.nx));
            // One workgroup floods the pockets (256 items: one group).
            let pockets = solid.then_some((&p.grid, "pockets", &binds.grid, 256));
            for (program, entry, bind, items) in [
                (&p.p2g, "p2g", &binds.p2g, n),
                (&p.grid, "faces", &binds.grid, faces),
            ]
            .into_iter()
            .chain(pockets)
            .chain([(&p.grid, "cells", &binds.grid, cells)])
            .chain(surface)
            {
                pass.set_pipeline(program.pipeline(entry));
                pass.set_bind_group(0, bind, &[]);
                pass.dispatch_workgroups(groups(items), 1, 1);
            }
            drop(pass);
            let mut pass = encoder.begin_compute_pass(&Default::default());
            self.setup_multigrid(&mut pass);
        }
        self.solve(&mut encoder, 0, params.flip.max_iterations);
        if last && params.flip.drift_compensation > 0.0 {
            self.solve(&mut encoder, 1, params.flip.max_iterations);
        }
        {
            let (_, binds) = self.buffers.as_ref().expect("fitted");
            let mut pass = encoder.begin_compute_pass(&Default::default());
            if let Some(c) = &self.coupled
                && coupled > 0
            {
                // Where the coupled particles start the substep, before
                // the transfer moves them: their move is the coupling's.
                pass.set_pipeline(self.programs.coupled.pipeline("gather_positions"));
                pass.set_bind_group(0, &c.bind, &[]);
                pass.dispatch_workgroups(groups(coupled), 1, 1);
            }
            pass.set_pipeline(self.programs.g2p.pipeline("g2p"));
            pass.set_bind_group(0, &binds.g2p, &[]);
            pass.dispatch_workgroups(groups(n), 1, 1);
        }
        Ok(encoder)
    }

    /// Solve `k` (0 pressure, 1 drift) to its tolerance in at most
    /// `max_iterations`, and its gradient applied to the faces, with no
    /// wait: a block of iterations is recorded, twice as many as the last
    /// solve of the kind took and 16 more (all `max_iterations` when there
    /// was none), each gated on the device ([`Gate`]) so those past
    /// convergence do nothing. A solve that needs more than its block stops
    /// there, counted as unconverged, and the next frame's block is larger.
    fn solve(&self, encoder: &mut wgpu::CommandEncoder, k: usize, max_iterations: u32) {
        let (b, binds) = self.buffers.as_ref().expect("fitted");
        let pcg = &self.programs.pcg;
        let (cells, faces) = (b.nx * b.ny, (b.nx + 1) * b.ny + b.nx * (b.ny + 1));
        let block = self.last_iterations[k]
            .map_or(max_iterations, |last| (2 * last + 16).min(max_iterations));
        let cells_gate = Gate::Cells.offset(b.mg.levels.len());
        // `size` workgroups, or those the gates give the conjugate
        // gradients' kernels.
        let run =
            |pass: &mut wgpu::ComputePass<'_>, entry: &str, parity: usize, size: Option<u32>| {
                pass.set_pipeline(pcg.pipeline(entry));
                pass.set_bind_group(0, &binds.pcg[k][parity], &[]);
                match size {
                    Some(size) => pass.dispatch_workgroups(size, 1, 1),
                    None => pass.dispatch_workgroups_indirect(&b.gates, cells_gate),
                }
            };
        let gate = |pass: &mut wgpu::ComputePass<'_>| {
            pass.set_pipeline(self.programs.gate.pipeline("gate"));
            pass.set_bind_group(0, &binds.gate[k], &[]);
            pass.dispatch_workgroups(1, 1, 1);
        };
        let mut pass = encoder.begin_compute_pass(&Default::default());
        run(&mut pass, "start", 0, Some(groups(cells)));
        run(&mut pass, "residual", 0, Some(groups(cells)));
        gate(&mut pass);
        self.precondition(&mut pass);
        // Writes the partial sums iteration 0 starts from.
        run(&mut pass, "first", 1, None);
        for i in 0..block {
            let parity = (i % 2) as usize;
            gate(&mut pass);
            run(&mut pass, "apply", parity, None);
            run(&mut pass, "update", parity, None);
            self.precondition(&mut pass);
            run(&mut pass, "rz", parity, None);
            run(&mut pass, "direction", parity, None);
        }
        run(&mut pass, "finish", 0, Some(1));
        run(&mut pass, "gradient", 0, Some(groups(faces)));
    }

    /// The multigrid levels' operators from the pressure matrix of this
    /// substep (the drift solve shares it).
    fn setup_multigrid(&self, pass: &mut wgpu::ComputePass<'_>) {
        let (b, binds) = self.buffers.as_ref().expect("fitted");
        let mg = &self.programs.mg;
        let levels = &b.mg.levels;
        pass.set_pipeline(mg.pipeline("setup_fine"));
        pass.set_bind_group(0, &binds.mg[0], &[]);
        pass.dispatch_workgroups(groups(levels[0].cells()), 1, 1);
        for l in 0..levels.len() - 1 {
            pass.set_pipeline(mg.pipeline("setup_coarse"));
            pass.set_bind_group(0, &binds.mg[l], &[]);
            pass.dispatch_workgroups(groups(levels[l + 1].cells()), 1, 1);
        }
    }

    /// One V-cycle: conjugate gradients' r in, z out.
    fn precondition(&self, pass: &mut wgpu::ComputePass<'_>) {
        let (b, binds) = self.buffers.as_ref().expect("fitted");
        let mg = &self.programs.mg;
        let levels = b.mg.levels.len();
        let coarsest = levels - 1;
        // Sized by the gates: nothing once the solve has converged.
        let mut run = |entry: &str, l: usize, size: Gate| {
            pass.set_pipeline(mg.pipeline(entry));
            pass.set_bind_group(0, &binds.mg[l], &[]);
            pass.dispatch_workgroups_indirect(&b.gates, size.offset(levels));
        };
        // The sweeps past the first, down and up (the CPU's multigrid's).
        let more = cpu_flip::poisson::SWEEPS - 1;
        run("load", 0, Gate::Level(0));
        for l in 0..coarsest {
            run("down", l, Gate::Level(l));
            for _ in 0..more {
                run("relax", l, Gate::Level(l));
                run("up", l, Gate::Level(l));
            }
            run("coarsen", l, Gate::Level(l + 1));
        }
        run("coarsest", coarsest, Gate::One);
        for l in (0..coarsest).rev() {
            run("prolong", l, Gate::Level(l));
            run("up", l, Gate::Level(l));
            for _ in 0..more {
                run("relax", l, Gate::Level(l));
                run("up", l, Gate::Level(l));
            }
        }
        run("store", 0, Gate::Level(0));
    }

    /// Writes the solid's field (buffers made to fit it, kept while it
    /// fits); with no solid, a field with nothing inside.
    fn upload_field(&mut self, solid: Option<&KinematicSolid>) {
        let none = KinematicSolid::default();
        let solid = solid.unwrap_or(&none);
        let (cols, rows, cell, origin) = solid.layout();
        let cells = (cols * rows).max(1);
        let fits = self.solid.as_ref().is_some_and(|f| f.cells >= cells);
        if !fits {
            let (buffers, _) = self.buffers.as_ref().expect("fitted");
            if let Some(jelly) = &mut self.jelly {
                jelly.bind = None;
            }
            self.solid = Some(SolidField::new(
                &self.compute.device,
                (&self.programs.solid, &self.programs.faces),
                buffers,
                cells.next_power_of_two(),
            ));
            self.held.phi.forget();
            self.held.field_vel.forget();
        }
        let field = self.solid.as_ref().expect("made");
        let grid = SolidGrid {
            origin: origin.to_array(),
            cell,
            cols: cols as u32,
            rows: rows as u32,
            inside: solid.inside_cells() as u32,
            _pad: [0; 2],
        };
        let (queue, bus) = (&self.compute.queue, &self.bus);
        bus.write(queue, &field.grid, bytemuck::bytes_of(&grid));
        let held = &mut self.held;
        let phi = bytemuck::cast_slice(solid.distances());
        bus.write_changes(queue, (&field.phi, &mut held.phi), phi);
        let vel = bytemuck::cast_slice(solid.velocities());
        bus.write_changes(queue, (&field.vel, &mut held.field_vel), vel);
    }

    /// The coupling's lattice on the device where it describes one
    /// ([`sph_core::Coupling::lattice`]): written when it changed, its steps
    /// over a substep of `dt` each frame, its bind group made when a buffer
    /// it names is new; returns the
    /// steps a substep takes, or `None` (the coupling moves its particles
    /// on the CPU).
    fn fit_lattice(
        &mut self,
        coupling: &dyn sph_core::Coupling,
        params: &Params,
        dt: f32,
        solid: Option<&KinematicSolid>,
    ) -> Option<u32> {
        let (lattice, steps) = coupling.lattice(params.particle_mass(), dt)?;
        if steps.steps == 0 || coupling.coupled().is_empty() {
            return None;
        }
        if solid.is_none() {
            // The push-out of the lattice's steps reads the field: empty.
            self.upload_field(None);
        }
        let device = &self.compute.device;
        let fits = self.jelly.as_ref().is_some_and(|j| j.fits(lattice));
        if !fits {
            self.jelly = Some(Jelly::new(device, lattice));
        }
        let jelly = self.jelly.as_mut().expect("made");
        let (queue, bus) = (&self.compute.queue, &self.bus);
        if jelly.generation != Some(lattice.generation) {
            jelly.write((queue, bus), lattice);
        }
        let uniform = Steps {
            steps: steps.steps,
            h: steps.h,
            soft: steps.soft,
            compression: steps.compression,
            stretch: steps.stretch,
            alpha: steps.alpha,
            dt,
            members: lattice.members.len() as u32,
            bands: lattice.bands.len() as u32,
            pieces: lattice.pieces.len() as u32,
            _pad: [0; 2],
        };
        bus.write(queue, &jelly.steps, bytemuck::bytes_of(&uniform));
        jelly.counts = (
            lattice.members.len(),
            lattice.bands.len(),
            lattice.pieces.len(),
        );
        if jelly.bind.is_some() {
            return Some(steps.steps);
        }
        // Made again only with a buffer it names.
        let (b, _) = self.buffers.as_ref().expect("fitted");
        let (c, field) = (self.coupled.as_ref()?, self.solid.as_ref()?);
        jelly.bind = Some(self.programs.jelly.bind(
            device,
            &[
                ("sim", &b.sim),
                ("solid", &field.grid),
                ("pos", &b.pos),
                ("vel", &b.vel),
                ("field", &field.phi),
                ("field_vel", &field.vel),
                ("stats", &b.stats),
                ("lattice", &jelly.steps),
                ("state", &c.state),
                ("members", &jelly.members),
                ("shape", &jelly.shape),
                ("links", &jelly.links),
                ("bands", &jelly.bands),
                ("pieces", &jelly.pieces),
                ("start", &c.start),
            ],
        ));
        Some(steps.steps)
    }

    /// One substep of the jelly's lattice on the device, after the
    /// transfer and separation: the coupled particles' velocities gathered
    /// beside their positions from before the transfer, `steps` short
    /// steps, the shape matching, and the coupled particles written back.
    fn encode_lattice(&self, encoder: &mut wgpu::CommandEncoder, coupled: usize, steps: u32) {
        let (c, jelly) = (
            self.coupled.as_ref().expect("fitted"),
            self.jelly.as_ref().expect("fitted"),
        );
        let bind = jelly.bind.as_ref().expect("bound");
        let (members, bands, pieces) = jelly.counts;
        let mut pass = encoder.begin_compute_pass(&Default::default());
        let coupled_pass = |pass: &mut wgpu::ComputePass<'_>, entry: &str| {
            pass.set_pipeline(self.programs.coupled.pipeline(entry));
            pass.set_bind_group(0, &c.bind, &[]);
            pass.dispatch_workgroups(groups(coupled), 1, 1);
        };
        coupled_pass(&mut pass, "gather_velocities");
        let run = |pass: &mut wgpu::ComputePass<'_>, entry: &str, items: usize| {
            pass.set_pipeline(self.programs.jelly.pipeline(entry));
            pass.set_bind_group(0, bind, &[]);
            pass.dispatch_workgroups(groups(items), 1, 1);
        };
        for step in 0..steps {
            let forward = step % 2 == 0;
            run(&mut pass, "lattice_move", members);
            if forward {
                run(&mut pass, "lattice_bands_forward", bands);
                run(&mut pass, "lattice_seams_forward", pieces);
            } else {
                run(&mut pass, "lattice_seams_backward", pieces);
                run(&mut pass, "lattice_bands_backward", bands);
            }
            run(&mut pass, "lattice_finish", members);
        }
        run(&mut pass, "lattice_match", pieces);
        coupled_pass(&mut pass, "scatter");
    }

    /// The solid's push-out of every particle inside it, at a substep's end.
    fn encode_push_out(&self, encoder: &mut wgpu::CommandEncoder, n: usize) {
        let field = self.solid.as_ref().expect("uploaded");
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(self.programs.solid.pipeline("push"));
        pass.set_bind_group(0, &field.bind, &[]);
        pass.dispatch_workgroups(groups(n), 1, 1);
    }

    /// Separation, in the last substep, and the walls after it.
    fn encode_separation(&self, encoder: &mut wgpu::CommandEncoder, n: usize, params: &Params) {
        if params.flip.separation <= 0.0 {
            return;
        }
        let (b, binds) = self.buffers.as_ref().expect("fitted");
        let program = &self.programs.separate;
        let cells = b.nx * b.ny;
        encoder.clear_buffer(&b.sep_counts, 0, None);
        encoder.clear_buffer(&b.cursor, 0, None);
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_bind_group(0, &binds.separate, &[]);
        for (entry, size) in [
            ("count", groups(n)),
            ("scan_blocks", groups(cells)),
            ("scan_sums", 1),
            ("scan_add", groups(cells)),
            ("scatter", groups(n)),
            ("push", groups(n)),
            ("apply_shift", groups(n)),
        ] {
            pass.set_pipeline(program.pipeline(entry));
            pass.dispatch_workgroups(size, 1, 1);
        }
        drop(pass);
        self.encode_walls(encoder, n);
    }

    /// The walls and the speed limit on every particle.
    fn encode_walls(&self, encoder: &mut wgpu::CommandEncoder, n: usize) {
        let (_, binds) = self.buffers.as_ref().expect("fitted");
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(self.programs.g2p.pipeline("walls"));
        pass.set_bind_group(0, &binds.g2p, &[]);
        pass.dispatch_workgroups(groups(n), 1, 1);
    }

    /// Reads the coupled particles back after the transfer and separation
    /// (their positions from before the transfer, their velocities from
    /// after), moves them by the coupling from there (as the CPU FLIP
    /// does: drift compensation and separation leave them alone), and
    /// writes them back; returns the encoder the substep goes on in.
    fn move_coupled(
        &mut self,
        mut encoder: wgpu::CommandEncoder,
        (coupling, solid): (&mut dyn Coupling, Option<&KinematicSolid>),
        params: &Params,
        dt: f32,
    ) -> Result<wgpu::CommandEncoder, GpuError> {
        let c = self.coupled.as_mut().expect("fitted");
        let m = coupling.coupled().len();
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(self.programs.coupled.pipeline("gather_velocities"));
            pass.set_bind_group(0, &c.bind, &[]);
            pass.dispatch_workgroups(groups(m), 1, 1);
        }
        encoder.copy_buffer_to_buffer(&c.state, 0, &c.readback, 0, 16 * m as u64);
        let after = self.compute.queue.submit([encoder.finish()]);
        let sub = &mut c.sub;
        Mapping::ask(&self.bus, &c.readback, 16 * m as u64, after).read(
            (&self.compute, &self.bus, self.watchdog),
            &c.readback,
            |data| {
                let state: &[[f32; 4]] = bytemuck::cast_slice(data);
                sub.pos.clear();
                sub.vel.clear();
                for s in state {
                    sub.pos.push(Vec2::new(s[0], s[1]));
                    sub.vel.push(Vec2::new(s[2], s[3]));
                }
            },
        )?;
        let bounds = sph_core::Bounds {
            solid,
            tank: Vec2::new(params.tank.width, params.tank.height),
        };
        coupling.advance(
            &mut sub.pos,
            &mut sub.vel,
            params.particle_mass(),
            dt,
            &bounds,
        );
        c.staged.clear();
        c.staged.extend(
            sub.pos
                .iter()
                .zip(&sub.vel)
                .map(|(x, v)| [x.x, x.y, v.x, v.y]),
        );
        self.bus.write(
            &self.compute.queue,
            &c.state,
            bytemuck::cast_slice(&c.staged),
        );
        let mut encoder = self
            .compute
            .device
            .create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            pass.set_pipeline(self.programs.coupled.pipeline("scatter"));
            pass.set_bind_group(0, &c.bind, &[]);
            pass.dispatch_workgroups(groups(m), 1, 1);
        }
        Ok(encoder)
    }
}

/// A coupling's lattice on the device ([`sph_core::Lattice`]), buffers made
/// to fit it and written when its generation changes.
#[derive(Debug)]
struct Jelly {
    /// The lattice's generation written, if any.
    generation: Option<u64>,
    /// Members, links, bands and pieces the buffers hold.
    capacity: (usize, usize, usize, usize),
    /// Members, bands and pieces of the lattice written.
    counts: (usize, usize, usize),
    steps: wgpu::Buffer,
    members: wgpu::Buffer,
    shape: wgpu::Buffer,
    links: wgpu::Buffer,
    bands: wgpu::Buffer,
    pieces: wgpu::Buffer,
    bind: Option<wgpu::BindGroup>,
}

impl Jelly {
    fn new(device: &wgpu::Device, lattice: &sph_core::Lattice) -> Self {
        let sizes = |l: &sph_core::Lattice| {
            let grown = |n: usize| n.next_power_of_two().max(64);
            (
                grown(l.members.len()),
                grown(l.links.len()),
                grown(l.bands.len()),
                grown(l.pieces.len()),
            )
        };
        let capacity = sizes(lattice);
        let make = |label: &str, size: usize, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let storage = wgpu::BufferUsages::STORAGE;
        let (m, l, b, p) = capacity;
        Self {
            generation: None,
            capacity,
            counts: (0, 0, 0),
            steps: make(
                "lattice steps",
                std::mem::size_of::<Steps>(),
                wgpu::BufferUsages::UNIFORM,
            ),
            members: make("lattice members", 4 * m, storage),
            shape: make("lattice shape", 8 * m, storage),
            links: make("lattice links", 16 * l, storage),
            bands: make("lattice bands", 16 * b, storage),
            pieces: make("lattice pieces", 32 * p, storage),
            bind: None,
        }
    }

    /// Whether `lattice` fits the buffers.
    fn fits(&self, lattice: &sph_core::Lattice) -> bool {
        let (m, l, b, p) = self.capacity;
        lattice.members.len() <= m
            && lattice.links.len() <= l
            && lattice.bands.len() <= b
            && lattice.pieces.len() <= p
    }

    /// Writes `lattice` into the buffers.
    fn write(&mut self, (queue, bus): (&wgpu::Queue, &Bus), lattice: &sph_core::Lattice) {
        bus.write(queue, &self.members, bytemuck::cast_slice(&lattice.members));
        let shape: Vec<[f32; 2]> = lattice.shape.iter().map(|q| q.to_array()).collect();
        bus.write(queue, &self.shape, bytemuck::cast_slice(&shape));
        let links: Vec<[u32; 4]> = lattice
            .links
            .iter()
            .map(|&(a, b, rest)| [a, b, rest.to_bits(), 0])
            .collect();
        bus.write(queue, &self.links, bytemuck::cast_slice(&links));
        let bands: Vec<[u32; 4]> = lattice
            .bands
            .iter()
            .map(|(m, l)| [m.start, m.end, l.start, l.end])
            .collect();
        bus.write(queue, &self.bands, bytemuck::cast_slice(&bands));
        let pieces: Vec<[u32; 4]> = lattice
            .pieces
            .iter()
            .flat_map(|p| {
                [
                    [p.members.start, p.members.end, p.bands.start, p.bands.end],
                    [p.seams.start, p.seams.end, 0, 0],
                ]
            })
            .collect();
        bus.write(queue, &self.pieces, bytemuck::cast_slice(&pieces));
        self.generation = Some(lattice.generation);
    }
}

/// The moving solid's distance field and velocities on the device.
#[derive(Debug)]
struct SolidField {
    /// Cells the buffers hold.
    cells: usize,
    grid: wgpu::Buffer,
    phi: wgpu::Buffer,
    vel: wgpu::Buffer,
    bind: wgpu::BindGroup,
    /// The bind group of `faces.wgsl`: the field's and the MAC grid's.
    faces: wgpu::BindGroup,
}

impl SolidField {
    fn new(
        device: &wgpu::Device,
        (program, faces): (&Program, &Program),
        b: &Buffers,
        cells: usize,
    ) -> Self {
        let make = |label: &str, size: usize, usage: wgpu::BufferUsages| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: size as u64,
                usage: usage | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let grid = make(
            "solid grid",
            std::mem::size_of::<SolidGrid>(),
            wgpu::BufferUsages::UNIFORM,
        );
        let phi = make("solid field", 4 * cells, wgpu::BufferUsages::STORAGE);
        let vel = make("solid velocity", 8 * cells, wgpu::BufferUsages::STORAGE);
        let field = [
            ("sim", &b.sim),
            ("solid", &grid),
            ("pos", &b.pos),
            ("vel", &b.vel),
            ("field", &phi),
            ("field_vel", &vel),
            ("stats", &b.stats),
        ];
        let bind = program.bind(device, &field);
        let on_grid = [
            ("solid_cells", &b.solid_cells),
            ("solid_u", &b.solid_u),
            ("solid_v", &b.solid_v),
        ];
        let faces = faces.bind(device, &[&field[..], &on_grid[..]].concat());
        Self {
            cells,
            grid,
            phi,
            vel,
            bind,
            faces,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernels;

    /// (name, offset) of each member of WGSL struct `name` in `text` (a
    /// whole module), and its size.
    fn layout_in(text: &str, name: &str) -> (Vec<(String, usize)>, usize) {
        let module = naga::front::wgsl::parse_str(text).expect("the shader parses");
        module
            .types
            .iter()
            .find_map(|(_, ty)| match (&ty.name, &ty.inner) {
                (Some(n), naga::TypeInner::Struct { members, span }) if n == name => {
                    let fields = members
                        .iter()
                        .map(|m| (m.name.clone().unwrap_or_default(), m.offset as usize))
                        .collect();
                    Some((fields, *span as usize))
                }
                _ => None,
            })
            .unwrap_or_else(|| panic!("no WGSL struct {name}"))
    }

    /// [`layout_in`] a shader's `source` after the common part.
    fn wgsl_layout(source: &str, name: &str) -> (Vec<(String, usize)>, usize) {
        layout_in(&kernels::module(name, source).0, name)
    }

    /// Whether a Rust struct's fields and size are the WGSL struct's, the
    /// padding's names aside.
    fn same_layout(
        rust: &[(&str, usize)],
        size: usize,
        (wgsl, span): (Vec<(String, usize)>, usize),
    ) -> Result<(), String> {
        let named = |n: &str| !n.starts_with('_');
        let rust: Vec<(String, usize)> = rust
            .iter()
            .filter(|(n, _)| named(n))
            .map(|(n, o)| (n.to_string(), *o))
            .collect();
        let wgsl: Vec<_> = wgsl.into_iter().filter(|(n, _)| named(n)).collect();
        if rust != wgsl {
            return Err(format!("fields differ:\n Rust {rust:?}\n WGSL {wgsl:?}"));
        }
        if size != span {
            return Err(format!("Rust {size} bytes, WGSL {span}"));
        }
        Ok(())
    }

    /// Moves compose: a removal then a reorder take each particle where
    /// the two together put it; a replacement leaves none to land.
    #[test]
    fn moves_since_a_readback_compose() {
        let mut moved = Moved::Not;
        assert_eq!(moved.at(3), Some(3));
        // 0 1 2 3 4 -> 2 and 4 removed -> 0 1 3 at 0 1 2.
        moved.then(Some(&[0, 1, REMOVED, 2, REMOVED]));
        // Reversed: 0 1 2 -> 2 1 0.
        moved.then(Some(&[2, 1, 0]));
        let at: Vec<_> = (0..6).map(|i| moved.at(i)).collect();
        assert_eq!(at, [Some(2), Some(1), None, Some(0), None, None]);
        moved.then(None);
        assert_eq!(moved, Moved::Replaced);
        moved.then(Some(&[0]));
        assert_eq!(moved.at(0), None);
    }

    #[test]
    fn the_structs_the_shaders_share_have_one_layout() {
        let size = std::mem::size_of::<Sim>();
        same_layout(Sim::FIELDS, size, wgsl_layout("", "Sim")).expect("Sim");
        let pcg = include_str!("../shaders/pcg.wgsl");
        let (rust, size) = (SolveConstants::FIELDS, size_of::<SolveConstants>());
        same_layout(rust, size, wgsl_layout(pcg, "Solve")).expect("Solve");
        let (rust, size) = (SolveState::FIELDS, size_of::<SolveState>());
        same_layout(rust, size, wgsl_layout(pcg, "State")).expect("State");
        let gate = include_str!("../shaders/gate.wgsl");
        same_layout(rust, size, wgsl_layout(gate, "State")).expect("gate's State");
        let mg = include_str!("../shaders/mg.wgsl");
        same_layout(Level::FIELDS, size_of::<Level>(), wgsl_layout(mg, "Level")).expect("Level");
        let jelly = concat!(
            include_str!("../shaders/solid.wgsl"),
            include_str!("../shaders/jelly.wgsl")
        );
        same_layout(
            Steps::FIELDS,
            size_of::<Steps>(),
            wgsl_layout(jelly, "Steps"),
        )
        .expect("Steps");
        let solid = include_str!("../shaders/solid.wgsl");
        let (rust, size) = (SolidGrid::FIELDS, size_of::<SolidGrid>());
        same_layout(rust, size, wgsl_layout(solid, "SolidGrid")).expect("SolidGrid");
    }

    #[test]
    fn a_field_on_one_side_only_fails_the_layout_test() {
        // One more field in Rust, where WGSL has padding.
        let mut rust = Sim::FIELDS.to_vec();
        let pad = rust.pop().expect("padding");
        rust.extend([("extra", pad.1), ("_pad", pad.1 + 4)]);
        let size = size_of::<Sim>();
        assert!(same_layout(&rust, size, wgsl_layout("", "Sim")).is_err());
        // One more field in WGSL, in place of padding.
        let common = kernels::COMMON.replace("_pad0: u32,", "extra: u32,");
        assert_ne!(common, kernels::COMMON);
        assert!(same_layout(Sim::FIELDS, size, layout_in(&common, "Sim")).is_err());
    }

    #[test]
    fn every_shader_parses_and_binds_the_frame_constants_first() {
        for (name, source) in [
            ("p2g", include_str!("../shaders/p2g.wgsl")),
            ("grid", include_str!("../shaders/grid.wgsl")),
            ("pcg", include_str!("../shaders/pcg.wgsl")),
            ("gate", include_str!("../shaders/gate.wgsl")),
            ("g2p", include_str!("../shaders/g2p.wgsl")),
            ("separate", include_str!("../shaders/separate.wgsl")),
            ("coupled", include_str!("../shaders/coupled.wgsl")),
            ("mg", include_str!("../shaders/mg.wgsl")),
            ("solid", include_str!("../shaders/solid.wgsl")),
            ("status", include_str!("../shaders/status.wgsl")),
            (
                "jelly",
                concat!(
                    include_str!("../shaders/solid.wgsl"),
                    include_str!("../shaders/jelly.wgsl")
                ),
            ),
            (
                "faces",
                concat!(
                    include_str!("../shaders/solid.wgsl"),
                    include_str!("../shaders/faces.wgsl")
                ),
            ),
        ] {
            let (_, module) = kernels::module(name, source);
            let sim = module
                .global_variables
                .iter()
                .find_map(|(_, v)| (v.name.as_deref() == Some("sim")).then_some(v.binding));
            let binding = sim.flatten().expect("sim is bound");
            assert_eq!((binding.group, binding.binding), (0, 0), "{name}");
        }
    }
}
