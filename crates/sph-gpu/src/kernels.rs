//! Compute programs: a WGSL file (after `common.wgsl`), its bind group
//! layout read from the source itself (naga's reflection gives each
//! binding's name, number and kind), and a pipeline per entry point.
//! Buffers bind by the names the shader gives them, so two buffers of one
//! type cannot swap places unseen; the constants both sides share reach the
//! shader as its `override` declarations, from the Rust constants.

use std::collections::HashMap;

/// One WGSL file's pipelines, sharing one bind group layout.
#[derive(Debug)]
pub(crate) struct Program {
    name: &'static str,
    layout: wgpu::BindGroupLayout,
    /// Each binding's name in the shader, and its number.
    bindings: Vec<(String, u32)>,
    pipelines: HashMap<&'static str, wgpu::ComputePipeline>,
}

pub(crate) const COMMON: &str = include_str!("../shaders/common.wgsl");

/// `source` after the common part, parsed. The shaders are part of the
/// build (a test parses every one), so a parse error is a bug.
pub(crate) fn module(name: &str, source: &str) -> (String, naga::Module) {
    let text = format!("{COMMON}\n{source}");
    let module = naga::front::wgsl::parse_str(&text)
        .unwrap_or_else(|e| panic!("shader {name}: {}", e.emit_to_string(&text)));
    (text, module)
}

/// The bind group entries of `module`'s group 0, with their names.
fn reflect_bindings(module: &naga::Module) -> Vec<(String, wgpu::BindGroupLayoutEntry)> {
    let mut out: Vec<_> = module
        .global_variables
        .iter()
        .filter_map(|(_, var)| {
            let binding = var.binding.as_ref().filter(|b| b.group == 0)?;
            let ty = match var.space {
                naga::AddressSpace::Uniform => wgpu::BufferBindingType::Uniform,
                naga::AddressSpace::Storage { access } => wgpu::BufferBindingType::Storage {
                    read_only: !access.contains(naga::StorageAccess::STORE),
                },
                _ => return None,
            };
            let entry = wgpu::BindGroupLayoutEntry {
                binding: binding.binding,
                visibility: wgpu::ShaderStages::COMPUTE,
                ty: wgpu::BindingType::Buffer {
                    ty,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            };
            Some((var.name.clone().unwrap_or_default(), entry))
        })
        .collect();
    out.sort_by_key(|(_, e)| e.binding);
    out
}

impl Program {
    /// Compiles `source` after the common part, with a pipeline for each
    /// of `entries` and the shader's `override` constants set to
    /// `constants` (name, value).
    pub(crate) fn new(
        device: &wgpu::Device,
        name: &'static str,
        source: &str,
        entries: &[&'static str],
        constants: &[(&str, f64)],
    ) -> Self {
        let (text, reflected) = module(name, source);
        let bindings = reflect_bindings(&reflected);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(name),
            source: wgpu::ShaderSource::Wgsl(text.into()),
        });
        let layout_entries: Vec<_> = bindings.iter().map(|(_, e)| *e).collect();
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
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants,
                        ..Default::default()
                    },
                    cache: None,
                });
                (entry, pipeline)
            })
            .collect();
        Self {
            name,
            layout,
            bindings: bindings.into_iter().map(|(n, e)| (n, e.binding)).collect(),
            pipelines,
        }
    }

    /// A bind group of `buffers`, each bound where the shader declares its
    /// name. Every binding of the shader takes one, and every name given
    /// is the shader's: anything else is a bug, and panics naming it.
    pub(crate) fn bind(
        &self,
        device: &wgpu::Device,
        buffers: &[(&str, &wgpu::Buffer)],
    ) -> wgpu::BindGroup {
        for (given, _) in buffers {
            assert!(
                self.bindings.iter().any(|(n, _)| n == given),
                "shader {} has no binding `{given}`",
                self.name
            );
        }
        let entries: Vec<_> = self
            .bindings
            .iter()
            .map(|(name, binding)| {
                let buffer = buffers
                    .iter()
                    .find(|(given, _)| given == name)
                    .unwrap_or_else(|| panic!("shader {}: no buffer for `{name}`", self.name))
                    .1;
                wgpu::BindGroupEntry {
                    binding: *binding,
                    resource: buffer.as_entire_binding(),
                }
            })
            .collect();
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(self.name),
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

/// Declares a `#[repr(C)]` struct a shader shares, with its fields' names
/// and offsets (`FIELDS`), which the layout test holds against the WGSL
/// struct of the same name.
macro_rules! shared_struct {
    ($(#[$meta:meta])* struct $name:ident { $($(#[$fmeta:meta])* $field:ident: $ty:ty,)* }) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Clone, Copy, Debug, Default, bytemuck::Pod, bytemuck::Zeroable)]
        struct $name {
            $($(#[$fmeta])* $field: $ty,)*
        }
        impl $name {
            /// Each field's name and byte offset.
            #[cfg(test)]
            const FIELDS: &[(&str, usize)] =
                &[$((stringify!($field), std::mem::offset_of!($name, $field)),)*];
        }
    };
}
pub(crate) use shared_struct;
