//! Compute programs: a WGSL file (after `common.wgsl`), its bind group
//! layout (binding 0 the frame's uniform, then the file's own, in order),
//! and a pipeline per entry point.

use std::collections::HashMap;

/// What a binding holds.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Slot {
    Uniform,
    Storage,
}

/// One WGSL file's pipelines, sharing one bind group layout.
#[derive(Debug)]
pub(crate) struct Program {
    layout: wgpu::BindGroupLayout,
    pipelines: HashMap<&'static str, wgpu::ComputePipeline>,
}

const COMMON: &str = include_str!("../shaders/common.wgsl");

impl Program {
    /// Compiles `source` after the common part, with bindings `slots`
    /// (index = binding) and a pipeline for each of `entries`.
    pub(crate) fn new(
        device: &wgpu::Device,
        name: &str,
        source: &str,
        slots: &[Slot],
        entries: &[&'static str],
    ) -> Self {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(format!("{COMMON}\n{source}").into()),
        });
        let layout_entries: Vec<_> = slots
            .iter()
            .enumerate()
            .map(|(binding, slot)| wgpu::BindGroupLayoutEntry {
                binding: binding as u32,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty: match slot {
                        Slot::Uniform => wgpu::BufferBindingType::Uniform,
                        Slot::Storage => wgpu::BufferBindingType::Storage { read_only: false },
                    },
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            })
            .collect();
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some(name),
            entries: &layout_entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some(name),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipelines = entries
            .iter()
            .map(|&entry| {
                let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(entry),
                    layout: Some(&pipeline_layout),
                    module: &module,
                    entry_point: Some(entry),
                    compilation_options: Default::default(),
                    cache: None,
                });
                (entry, pipeline)
            })
            .collect();
        Self { layout, pipelines }
    }

    /// A bind group of `buffers`, binding i the i-th.
    pub(crate) fn bind(&self, device: &wgpu::Device, buffers: &[&wgpu::Buffer]) -> wgpu::BindGroup {
        let entries: Vec<_> = buffers
            .iter()
            .enumerate()
            .map(|(binding, buffer)| wgpu::BindGroupEntry {
                binding: binding as u32,
                resource: buffer.as_entire_binding(),
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: None,
            layout: &self.layout,
            entries: &entries,
        })
    }

    /// The pipeline of entry point `entry`.
    pub(crate) fn pipeline(&self, entry: &str) -> &wgpu::ComputePipeline {
        &self.pipelines[entry]
    }
}

/// Workgroups of 256 threads that cover `items`.
pub(crate) fn groups(items: usize) -> u32 {
    items.div_ceil(256).max(1) as u32
}
