//! The two kinds of GPU buffer every pipeline here uses: one uniform block
//! for the vertex and fragment stages (group 0, binding 0) and a growable
//! instance buffer written in place.

use std::marker::PhantomData;

/// A uniform buffer for both stages, with its layout and bind group.
#[derive(Debug)]
pub(crate) struct Uniform {
    pub layout: wgpu::BindGroupLayout,
    pub buffer: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
}

impl Uniform {
    /// A uniform block of `size` bytes.
    pub fn new(device: &wgpu::Device, label: &str, size: u64) -> Self {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(label),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: buffer.as_entire_binding(),
            }],
        });
        Self {
            layout,
            buffer,
            bind_group,
        }
    }

    /// A pipeline layout with only this uniform block.
    pub fn pipeline_layout(&self, device: &wgpu::Device, label: &str) -> wgpu::PipelineLayout {
        device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(label),
            bind_group_layouts: &[Some(&self.layout)],
            immediate_size: 0,
        })
    }
}

/// A vertex buffer of `T` that grows geometrically, so a growing tank
/// reallocates rarely, and is otherwise written in place: whole, in spans,
/// or only where its items changed.
#[derive(Debug)]
pub(crate) struct InstanceBuffer<T> {
    pub buffer: wgpu::Buffer,
    capacity: usize,
    label: &'static str,
    /// Bytes written into it so far.
    pub written: u64,
    /// What it holds, where it is written only by [`Self::write_changed`]
    /// (empty after it grew: nothing is known to be there).
    held: Vec<T>,
    _item: PhantomData<T>,
}

impl<T: bytemuck::Pod + PartialEq> InstanceBuffer<T> {
    pub fn new(device: &wgpu::Device, label: &'static str, capacity: usize) -> Self {
        Self {
            buffer: Self::allocate(device, label, capacity),
            capacity,
            label,
            written: 0,
            held: Vec::new(),
            _item: PhantomData,
        }
    }

    fn allocate(device: &wgpu::Device, label: &str, capacity: usize) -> wgpu::Buffer {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: (capacity * std::mem::size_of::<T>()) as u64,
            // Vertices, or the indices of a mesh over them.
            usage: wgpu::BufferUsages::VERTEX
                | wgpu::BufferUsages::INDEX
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        })
    }

    /// Items the buffer holds before it must grow.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Grows the buffer (its items lost) where `len` items do not fit.
    pub fn reserve(&mut self, device: &wgpu::Device, len: usize) {
        if len > self.capacity {
            self.capacity = len.next_power_of_two();
            self.buffer = Self::allocate(device, self.label, self.capacity);
            self.held.clear();
        }
    }

    /// Writes `items` from item `start` on (the buffer holds them: see
    /// [`Self::reserve`]).
    pub fn write_at(&mut self, queue: &wgpu::Queue, start: usize, items: &[T]) {
        if !items.is_empty() {
            let bytes = bytemuck::cast_slice(items);
            self.written += bytes.len() as u64;
            let offset = (start * std::mem::size_of::<T>()) as u64;
            queue.write_buffer(&self.buffer, offset, bytes);
        }
    }

    /// Uploads `items`, growing the buffer first when they do not fit.
    pub fn write(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, items: &[T]) {
        self.reserve(device, items.len());
        self.write_at(queue, 0, items);
    }

    /// Uploads `items` as [`Self::write`] does, but only the span from the
    /// first to the last that differs from what the buffer holds: items the
    /// same frame after frame cross once.
    pub fn write_changed(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, items: &[T]) {
        self.reserve(device, items.len());
        let same = |(i, item): &(usize, &T)| self.held.get(*i) == Some(*item);
        let mut changed = items.iter().enumerate().filter(|x| !same(x));
        let Some((first, _)) = changed.next() else {
            return;
        };
        let last = changed.last().map_or(first, |(i, _)| i);
        self.write_at(queue, first, &items[first..=last]);
        self.held.clear();
        self.held.extend_from_slice(items);
    }
}

/// A sampler that filters linearly, without mipmaps: what the liquid's
/// field and the picture atlas are read with.
pub(crate) fn linear_sampler(device: &wgpu::Device, label: &str) -> wgpu::Sampler {
    device.create_sampler(&wgpu::SamplerDescriptor {
        label: Some(label),
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        ..Default::default()
    })
}
