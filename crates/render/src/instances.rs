//! What a frame's instances send to the device, as two vertex streams: the
//! positions (8 B an instance, every frame, or none where the simulation's
//! own buffer on the same device holds them) and the looks (radius and
//! colour, 8 B an instance, only where they changed).

use crate::buffers::InstanceBuffer;
use crate::pipeline::ParticleInstance;
use bytemuck::{Pod, Zeroable};

/// Positions the simulation left on the device, drawn in place of those of
/// instances `first..first + count`: `count` pairs of f32 from the start of
/// `buffer`, which must be on the renderer's own device (the caller's to
/// know: wgpu cannot tell two devices of two instances apart). They are
/// used only where the buffer allows `wgpu::BufferUsages::VERTEX`, holds
/// them all and the span lies within the frame's instances; else the
/// instances' own positions are drawn.
#[derive(Clone, Copy, Debug)]
pub struct DevicePositions<'a> {
    /// The positions, two f32 each, tank coordinates [m].
    pub buffer: &'a wgpu::Buffer,
    /// The first instance they stand for.
    pub first: usize,
    /// How many instances they stand for.
    pub count: usize,
}

/// A frame's instances, built on the CPU, and where some of them take their
/// positions from the device instead ([`DevicePositions`]).
#[derive(Clone, Copy, Debug)]
pub struct Instances<'a> {
    /// Every instance, in drawing order.
    pub all: &'a [ParticleInstance],
    /// Positions on the device for some of them.
    pub positions: Option<DevicePositions<'a>>,
}

impl<'a> From<&'a [ParticleInstance]> for Instances<'a> {
    fn from(all: &'a [ParticleInstance]) -> Self {
        Self {
            all,
            positions: None,
        }
    }
}

impl<'a, const N: usize> From<&'a [ParticleInstance; N]> for Instances<'a> {
    fn from(all: &'a [ParticleInstance; N]) -> Self {
        all.as_slice().into()
    }
}

impl<'a> From<&'a Vec<ParticleInstance>> for Instances<'a> {
    fn from(all: &'a Vec<ParticleInstance>) -> Self {
        all.as_slice().into()
    }
}

/// What an instance looks like: its second stream, beside its position.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
struct Look {
    radius: f32,
    color: [u8; 4],
}

/// The vertex layouts of the two streams, at locations 1 (the centre) and
/// 2, 3 (the radius and the colour).
pub(crate) const POSITION_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: 8,
    step_mode: wgpu::VertexStepMode::Instance,
    attributes: &wgpu::vertex_attr_array![1 => Float32x2],
};
pub(crate) const LOOK_LAYOUT: wgpu::VertexBufferLayout<'static> = wgpu::VertexBufferLayout {
    array_stride: std::mem::size_of::<Look>() as u64,
    step_mode: wgpu::VertexStepMode::Instance,
    attributes: &wgpu::vertex_attr_array![2 => Float32, 3 => Unorm8x4],
};

/// Instances `first..first + count`, drawn with their positions from
/// `positions` and their looks from `looks` (each slice's first item is
/// instance `first`'s).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Span<'a> {
    pub positions: wgpu::BufferSlice<'a>,
    pub looks: wgpu::BufferSlice<'a>,
    pub first: u32,
    pub count: u32,
}

/// A frame's instances as at most three spans: those before the ones whose
/// positions are on the device, those, and the ones after (or, where none
/// are on the device, all of them).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Spans<'a>([Option<Span<'a>>; 3]);

impl<'a> Spans<'a> {
    /// The spans that hold instances, in drawing order.
    pub fn iter(&self) -> impl Iterator<Item = &Span<'a>> {
        self.0.iter().flatten()
    }
}

/// The streams' buffers. The looks are kept in two buffers, those of the
/// instances whose positions are on the device (or, where none are, of
/// all) and those of the rest (the shadow's), so that a shadow that grows
/// or shrinks does not move the particles' looks, which then stay as they
/// were uploaded.
#[derive(Debug)]
pub(crate) struct Streams {
    positions: InstanceBuffer<[f32; 2]>,
    looks: [InstanceBuffer<Look>; 2],
    /// The frame's own positions and the two buffers' looks, split out of
    /// its instances (kept to reuse their room).
    scratch: (Vec<[f32; 2]>, [Vec<Look>; 2]),
}

impl Streams {
    pub fn new(device: &wgpu::Device, capacity: usize) -> Self {
        Self {
            positions: InstanceBuffer::new(device, "particle positions", capacity),
            looks: [
                InstanceBuffer::new(device, "particle looks", capacity),
                InstanceBuffer::new(device, "other looks", 1024),
            ],
            scratch: Default::default(),
        }
    }

    /// Instances the buffers hold before they must grow.
    pub fn capacity(&self) -> usize {
        self.positions.capacity().min(self.looks[0].capacity())
    }

    /// Bytes written to the device so far.
    pub fn written(&self) -> u64 {
        self.positions.written + self.looks[0].written + self.looks[1].written
    }

    /// Uploads `instances`: the looks where they changed, the positions
    /// but where the device holds them (see [`DevicePositions`]). Returns
    /// the spans to draw them by.
    pub fn upload<'a>(
        &'a mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        instances: Instances<'a>,
    ) -> Spans<'a> {
        let all = instances.all;
        let on_device = instances.positions.filter(|p| {
            p.first + p.count <= all.len()
                && (p.count * 8) as u64 <= p.buffer.size()
                && p.buffer.usage().contains(wgpu::BufferUsages::VERTEX)
        });
        let inside = on_device.map_or(0..all.len(), |p| p.first..p.first + p.count);
        let (positions, [looks_in, looks_out]) = &mut self.scratch;
        let look = |p: &ParticleInstance| Look {
            radius: p.radius,
            color: p.color,
        };
        looks_in.clear();
        looks_in.extend(all[inside.clone()].iter().map(look));
        looks_out.clear();
        looks_out.extend(
            all[..inside.start]
                .iter()
                .chain(&all[inside.end..])
                .map(look),
        );
        self.looks[0].write_changed(device, queue, looks_in);
        self.looks[1].write_changed(device, queue, looks_out);
        // The positions the device does not hold, at their instances.
        self.positions.reserve(device, all.len());
        let own = match on_device {
            Some(_) => [0..inside.start, inside.end..all.len()],
            None => [0..all.len(), all.len()..all.len()],
        };
        for range in own {
            positions.clear();
            positions.extend(all[range.clone()].iter().map(|p| p.pos));
            self.positions.write_at(queue, range.start, positions);
        }
        // Where each span's positions and looks lie.
        const POSITION: u64 = 8;
        const LOOK: u64 = std::mem::size_of::<Look>() as u64;
        let (len, start, end) = (all.len() as u64, inside.start as u64, inside.end as u64);
        let (own_positions, looks) = (&self.positions.buffer, &self.looks);
        let span =
            |positions: wgpu::BufferSlice<'a>, looks: wgpu::BufferSlice<'a>, first, count| {
                (count > 0).then_some(Span {
                    positions,
                    looks,
                    first: first as u32,
                    count: count as u32,
                })
            };
        let rest = |first: u64, count: u64, at: u64| {
            span(
                own_positions.slice(first * POSITION..(first + count) * POSITION),
                looks[1].buffer.slice(at * LOOK..(at + count) * LOOK),
                first,
                count,
            )
        };
        let middle = match on_device {
            Some(p) => p.buffer.slice(..(end - start) * POSITION),
            None => own_positions.slice(start * POSITION..end * POSITION),
        };
        Spans([
            rest(0, start, 0),
            span(
                middle,
                looks[0].buffer.slice(..(end - start) * LOOK),
                start,
                end - start,
            ),
            rest(end, len - end, start),
        ])
    }
}
