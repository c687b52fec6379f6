//! The wgpu renderer: shadow pass from the key light, main pass (opaque, ground grid, the far
//! walls of cut-away links, the ghost's silhouette, the near walls of cut-away links as glass)
//! with MSAA 4× resolved to sRGB, or 1×, read back; FXAA filters the read-back 1× frame;
//! 2× supersampling draws the main pass twice, jittered, into two 1× targets, reads both back
//! and averages them in linear light on the CPU (a table lookup a channel: cheaper on lavapipe
//! than a blending pass) ([`Aa`]).
//!
//! The room ([`DrawList::fixed`]) does not move: its shadow map is drawn once and kept while
//! the room stays the same; each frame copies it and draws only the moving parts on top. Its
//! image is kept too ([`crate::background`]): while the camera stays put, a frame draws only
//! the region its moving parts and their shadows can change and takes the rest from the room's
//! image. Two
//! read-back buffers let a frame be submitted before the one before it is collected
//! ([`Renderer::submit`], [`Renderer::collect`]), so the copy-out of one frame overlaps the
//! rendering of the next.
//!
//! The ghost is one flat colour, blended once per sample (a stencil bit marks the samples it
//! has tinted), so overlapping ghost faces never stack. It is depth-tested against the opaque
//! scene after being pushed [`GHOST_PUSH_M`] back along the view ray: where it lies within that
//! of the twin's surface (the plants a few millimetres apart: nearly coplanar faces) the twin
//! wins every sample, and the ghost shows there in its fainter "behind" tone rather than in
//! depth-fighting stripes.

use std::collections::HashMap;

use bytemuck::{Pod, Zeroable};
use nalgebra::{Isometry3, Matrix3, Matrix4, Point3, Vector3};

use crate::aa::{Aa, FxaaScratch};
use crate::background::{dynamic_region, PixelRect, Plan, Projection, Region, RoomCache};
use crate::camera::Camera;
use crate::scene::{mesh, Shape};
use crate::RenderError;

const COLOR: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth24PlusStencil8;
/// 16 bits over the light's 39.9 m of depth: 0.6 mm steps, a hundredth of the 6 cm the
/// receivers' comparison leaves; half the bytes of 32-bit float to copy, write and sample.
const SHADOW_DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth16Unorm;
/// How far the ghost is pushed back along the view ray before its depth test, m.
pub const GHOST_PUSH_M: f32 = 0.02;
const SHADOW_SIZE: u32 = 2048;
/// Half the width of the key light's orthographic frustum, m.
const LIGHT_HALF_WIDTH_M: f64 = 9.0;
const SHAPES: [Shape; 3] = [Shape::Box, Shape::Cylinder, Shape::Sphere];
/// A mask vertex: x, y (normalised device coordinates), depth.
const MASK_VERTEX_BYTES: u32 = 12;

/// The adapter a renderer runs on.
#[derive(Debug, Clone, PartialEq)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {}, {})",
            self.name, self.backend, self.device_type, self.driver
        )
    }
}

/// One drawn instance of a unit mesh.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct Instance {
    model: [[f32; 4]; 4],
    normal: [[f32; 4]; 3],
    color: [f32; 4],
}

impl Instance {
    pub fn new(model: &Matrix4<f32>, normal: &Matrix3<f32>, color: [f32; 4]) -> Self {
        let c = |j: usize| [normal[(0, j)], normal[(1, j)], normal[(2, j)], 0.0];
        Self {
            model: std::array::from_fn(|j| {
                [model[(0, j)], model[(1, j)], model[(2, j)], model[(3, j)]]
            }),
            normal: [c(0), c(1), c(2)],
            color,
        }
    }

    /// The model matrix (unit shape to world).
    pub fn model_matrix(&self) -> Matrix4<f64> {
        Matrix4::from_fn(|i, j| self.model[j][i] as f64)
    }
}

/// What one frame draws.
#[derive(Debug, Clone, Default)]
pub struct DrawList {
    pub opaque: Vec<(Shape, Instance)>,
    /// The ideal plant: a flat silhouette of its colour, drawn after the opaque scene (no depth
    /// writes), alpha as given in front of the scene and a third of it behind.
    pub ghost: Vec<(Shape, Instance)>,
    /// Cut-away links: far walls opaque, near walls as glass of [`crate::GLASS_ALPHA`]; they
    /// cast no shadow.
    pub cutaway: Vec<(Shape, Instance)>,
    /// Opaque geometry that does not move (the room, the parts welded to it): drawn as `opaque`,
    /// but its shadow map is drawn once and reused while this list stays the same.
    pub fixed: Vec<(Shape, Instance)>,
    /// Ground grid height, m; `None` draws no ground.
    pub ground_z_m: Option<f64>,
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Globals {
    view_proj: [f32; 16],
    light_vp: [f32; 16],
    light_dir: [f32; 4],
    eye: [f32; 4],
    ground: [f32; 4],
    // x: how far the ghost is pushed back (m); y: the glass alpha
    params: [f32; 4],
}

struct GpuMesh {
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    count: u32,
    /// The unit shape's bounding box (min, max), its own frame.
    bounds: ([f64; 3], [f64; 3]),
}

/// An RGBA8 (sRGB) image.
pub type Frame = image::RgbaImage;

/// A headless renderer of a fixed size.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    pub adapter: AdapterSummary,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel: 4 (MSAA 4×, the default) or 1.
    pub samples: u32,
    pub aa: Aa,
    /// Width of the ground grid's lines, pixels (1; a supersampled reference scales it).
    pub grid_line_px: f32,
    /// Draw only the moving parts' region over a kept image of the room while the camera and
    /// the room stay the same ([`crate::background`]; on by default). Off, every frame is drawn
    /// whole: the same bytes, more time.
    pub room_cache: bool,
    room: RoomCache,
    /// Frames submitted, and the pixels they drew (the rest came from the kept room; the room's
    /// own draw, once per camera, is not counted).
    drawn: (u64, u64),
    fxaa: FxaaScratch,
    meshes: HashMap<Shape, GpuMesh>,
    opaque: wgpu::RenderPipeline,
    inside: wgpu::RenderPipeline,
    glass: wgpu::RenderPipeline,
    ghost_front: wgpu::RenderPipeline,
    ghost_behind: wgpu::RenderPipeline,
    ground: wgpu::RenderPipeline,
    mask: wgpu::RenderPipeline,
    shadow: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind: wgpu::BindGroup,
    shadow_bind: wgpu::BindGroup,
    shadow_view: wgpu::TextureView,
    shadow_tex: wgpu::Texture,
    fixed_shadow: wgpu::Texture,
    fixed_shadow_view: wgpu::TextureView,
    /// What the cached fixed shadow map was drawn from; `None`: not drawn yet.
    fixed_key: Option<Vec<u8>>,
    /// [`Aa::Ssaa2`]'s second, jittered pass; `None` in the other modes.
    second: Option<SecondPass>,
    msaa_view: wgpu::TextureView,
    depth_view: wgpu::TextureView,
    resolve: wgpu::Texture,
    resolve_view: wgpu::TextureView,
    readback: [wgpu::Buffer; 2],
    in_flight: [Option<MapWait>; 2],
    next_slot: usize,
}

/// The second pass of 2× supersampling: its globals (the other jitter), its 1× target (read
/// back after the first's), and the table that averages two sRGB codes in linear light.
struct SecondPass {
    globals: wgpu::Buffer,
    bind: wgpu::BindGroup,
    target: wgpu::Texture,
    view: wgpu::TextureView,
    average: Vec<u8>,
}

type MapWait = std::sync::mpsc::Receiver<Result<(), wgpu::BufferAsyncError>>;

/// A submitted frame, to be collected with [`Renderer::collect`].
#[must_use = "a submitted frame holds a read-back buffer until it is collected"]
#[derive(Debug)]
pub struct Pending {
    slot: usize,
    index: wgpu::SubmissionIndex,
    /// The part of the frame drawn and the room image the rest comes from. `None`: all of it
    /// drawn.
    over: Option<Over>,
}

/// A region drawn over a kept room image.
type Over = (Region, std::sync::Arc<Frame>);

type InstanceRanges = Option<(wgpu::Buffer, Vec<(Shape, u32, u32)>)>;

fn draw_instances(
    pass: &mut wgpu::RenderPass<'_>,
    meshes: &HashMap<Shape, GpuMesh>,
    pipe: &wgpu::RenderPipeline,
    inst: &InstanceRanges,
) {
    if let Some((buf, ranges)) = inst {
        pass.set_pipeline(pipe);
        pass.set_vertex_buffer(1, buf.slice(..));
        for (shape, a, b) in ranges {
            let m = &meshes[shape];
            pass.set_vertex_buffer(0, m.vertices.slice(..));
            pass.set_index_buffer(m.indices.slice(..), wgpu::IndexFormat::Uint32);
            pass.draw_indexed(0..m.count, 0, *a..*b);
        }
    }
}

fn instance_layout() -> wgpu::VertexBufferLayout<'static> {
    const ATTRS: [wgpu::VertexAttribute; 8] = wgpu::vertex_attr_array![
        2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4,
        6 => Float32x4, 7 => Float32x4, 8 => Float32x4, 9 => Float32x4
    ];
    wgpu::VertexBufferLayout {
        array_stride: std::mem::size_of::<Instance>() as u64,
        step_mode: wgpu::VertexStepMode::Instance,
        attributes: &ATTRS,
    }
}

fn vertex_layout() -> wgpu::VertexBufferLayout<'static> {
    const ATTRS: [wgpu::VertexAttribute; 2] =
        wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
    wgpu::VertexBufferLayout {
        array_stride: 24,
        step_mode: wgpu::VertexStepMode::Vertex,
        attributes: &ATTRS,
    }
}

impl Renderer {
    /// A renderer with MSAA 4× on the first adapter found: Vulkan first (lavapipe on CPU
    /// machines), GL as the fallback.
    pub fn new(width: u32, height: u32) -> Result<Self, RenderError> {
        Self::with_aa(width, height, Aa::Msaa4)
    }

    /// A renderer with anti-aliasing `aa` (`bench --render` on 2 lavapipe cores at 1280×720,
    /// the room kept: 2× supersampling at 1.6–2.0× MSAA 4×'s frame rate, FXAA at 0.6–0.8× no
    /// anti-aliasing's).
    pub fn with_aa(width: u32, height: u32, aa: Aa) -> Result<Self, RenderError> {
        if width == 0 || height == 0 || width > 8192 || height > 8192 {
            return Err(RenderError::Size(format!(
                "{width}x{height}: fix: give a size between 1x1 and 8192x8192, e.g. 1280x720"
            )));
        }
        let mut last_err = String::new();
        for backends in [wgpu::Backends::VULKAN, wgpu::Backends::GL] {
            let instance = wgpu::Instance::new(wgpu::InstanceDescriptor {
                backends,
                ..wgpu::InstanceDescriptor::new_without_display_handle()
            });
            match pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: wgpu::PowerPreference::HighPerformance,
                force_fallback_adapter: false,
                compatible_surface: None,
                ..Default::default()
            })) {
                Ok(adapter) => return Self::on(adapter, width, height, aa),
                Err(e) => last_err = format!("{backends:?}: {e}"),
            }
        }
        Err(RenderError::NoAdapter(last_err))
    }

    fn on(adapter: wgpu::Adapter, width: u32, height: u32, aa: Aa) -> Result<Self, RenderError> {
        let samples = aa.samples();
        let info = adapter.get_info();
        let adapter_summary = AdapterSummary {
            name: info.name.clone(),
            backend: format!("{:?}", info.backend),
            device_type: format!("{:?}", info.device_type),
            driver: format!("{} {}", info.driver, info.driver_info)
                .trim()
                .to_string(),
        };
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("cuetwin"),
            required_features: wgpu::Features::empty(),
            required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
            ..Default::default()
        }))
        .map_err(|e| RenderError::NoAdapter(format!("{adapter_summary}: {e}")))?;
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("cuetwin shader"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shader.wgsl").into()),
        });
        let mut meshes = HashMap::new();
        for shape in SHAPES {
            let (p, n, idx) = mesh(shape);
            let bounds = p
                .iter()
                .fold(([f64::INFINITY; 3], [-f64::INFINITY; 3]), |(lo, hi), v| {
                    (
                        std::array::from_fn(|k| lo[k].min(v[k] as f64)),
                        std::array::from_fn(|k| hi[k].max(v[k] as f64)),
                    )
                });
            let verts: Vec<[f32; 6]> = p
                .iter()
                .zip(&n)
                .map(|(a, b)| [a[0], a[1], a[2], b[0], b[1], b[2]])
                .collect();
            let vertices = wgpu::util::DeviceExt::create_buffer_init(
                &device,
                &wgpu::util::BufferInitDescriptor {
                    label: None,
                    contents: bytemuck::cast_slice(&verts),
                    usage: wgpu::BufferUsages::VERTEX,
                },
            );
            let indices = wgpu::util::DeviceExt::create_buffer_init(
                &device,
                &wgpu::util::BufferInitDescriptor {
                    label: None,
                    contents: bytemuck::cast_slice(&idx),
                    usage: wgpu::BufferUsages::INDEX,
                },
            );
            meshes.insert(
                shape,
                GpuMesh {
                    vertices,
                    indices,
                    count: idx.len() as u32,
                    bounds,
                },
            );
        }
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: std::mem::size_of::<Globals>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let tex = |label, w, h, format, samples, usage| {
            device.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        let att = wgpu::TextureUsages::RENDER_ATTACHMENT;
        let shadow_tex = tex(
            "shadow",
            SHADOW_SIZE,
            SHADOW_SIZE,
            SHADOW_DEPTH,
            1,
            att | wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
        );
        let shadow_view = shadow_tex.create_view(&Default::default());
        let fixed_shadow = tex(
            "fixed shadow",
            SHADOW_SIZE,
            SHADOW_SIZE,
            SHADOW_DEPTH,
            1,
            att | wgpu::TextureUsages::COPY_SRC,
        );
        let msaa = tex("msaa", width, height, COLOR, samples, att);
        let depth = tex("depth", width, height, DEPTH, samples, att);
        let resolve = tex(
            "resolve",
            width,
            height,
            COLOR,
            1,
            att | wgpu::TextureUsages::COPY_SRC,
        );
        let sampler = device.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let uniform_entry = wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("main"),
            entries: &[
                uniform_entry,
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        let shadow_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shadow"),
            entries: &[uniform_entry],
        });
        // the main pass's bindings: its globals, the shadow map and its comparison sampler
        let main_bind = |label: &str, globals: &wgpu::Buffer| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout: &layout,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: globals.as_entire_binding(),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(&shadow_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: wgpu::BindingResource::Sampler(&sampler),
                    },
                ],
            })
        };
        let bind = main_bind("main", &globals);
        let shadow_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shadow"),
            layout: &shadow_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let main_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("main"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let shadow_pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("shadow"),
            bind_group_layouts: &[Some(&shadow_layout)],
            immediate_size: 0,
        });
        let buffers = [Some(vertex_layout()), Some(instance_layout())];
        let depth_state = |write: bool| wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(write),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        };
        // the ghost: tints a sample only where the stencil is still clear, and marks it
        let once = wgpu::StencilFaceState {
            compare: wgpu::CompareFunction::NotEqual,
            fail_op: wgpu::StencilOperation::Keep,
            depth_fail_op: wgpu::StencilOperation::Keep,
            pass_op: wgpu::StencilOperation::Replace,
        };
        let ghost_state = |compare| wgpu::DepthStencilState {
            depth_compare: Some(compare),
            stencil: wgpu::StencilState {
                front: once,
                back: once,
                read_mask: 0xff,
                write_mask: 0xff,
            },
            ..depth_state(false)
        };
        let pipeline = |label: &str,
                        vs: &str,
                        fs: &str,
                        with_buffers: bool,
                        blend: Option<wgpu::BlendState>,
                        depth: wgpu::DepthStencilState,
                        cull: Option<wgpu::Face>| {
            let targets = [Some(wgpu::ColorTargetState {
                format: COLOR,
                blend,
                write_mask: wgpu::ColorWrites::ALL,
            })];
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(&main_layout),
                vertex: wgpu::VertexState {
                    module: &shader,
                    entry_point: Some(vs),
                    compilation_options: Default::default(),
                    buffers: if with_buffers { &buffers } else { &[] },
                },
                primitive: wgpu::PrimitiveState {
                    cull_mode: cull,
                    ..Default::default()
                },
                depth_stencil: Some(depth),
                multisample: wgpu::MultisampleState {
                    count: samples,
                    ..Default::default()
                },
                fragment: Some(wgpu::FragmentState {
                    module: &shader,
                    entry_point: Some(fs),
                    compilation_options: Default::default(),
                    targets: &targets,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let alpha = Some(wgpu::BlendState::ALPHA_BLENDING);
        // the unit meshes are closed and wind counter-clockwise seen from outside: culling
        // back faces leaves an opaque link's outside, culling front faces a cut-away link's far
        // walls. An opaque link's far walls never show from outside it, but drawn, each could
        // be shaded before the near wall that hides it (a fifth of the frame time on
        // lavapipe); a camera inside a link sees out through it. The mechanism's validator
        // refuses sizes ≤ 0, so no instance mirrors its mesh's winding.
        let opaque = pipeline(
            "opaque",
            "vs_main",
            "fs_main",
            true,
            None,
            depth_state(true),
            Some(wgpu::Face::Back),
        );
        let inside = pipeline(
            "inside",
            "vs_inside",
            "fs_main",
            true,
            None,
            depth_state(true),
            Some(wgpu::Face::Front),
        );
        let glass = pipeline(
            "glass",
            "vs_main",
            "fs_glass",
            true,
            alpha,
            depth_state(false),
            Some(wgpu::Face::Back),
        );
        let ghost_front = pipeline(
            "ghost in front",
            "vs_ghost",
            "fs_ghost_front",
            true,
            alpha,
            ghost_state(wgpu::CompareFunction::Less),
            None,
        );
        let ghost_behind = pipeline(
            "ghost behind",
            "vs_ghost",
            "fs_ghost_behind",
            true,
            alpha,
            ghost_state(wgpu::CompareFunction::Always),
            None,
        );
        let ground = pipeline(
            "ground",
            "vs_ground",
            "fs_ground",
            false,
            None,
            depth_state(true),
            None,
        );
        // a region's box and bands: background colour, the vertex's depth, stencil to the
        // reference (0)
        let clear = wgpu::StencilFaceState {
            compare: wgpu::CompareFunction::Always,
            fail_op: wgpu::StencilOperation::Keep,
            depth_fail_op: wgpu::StencilOperation::Keep,
            pass_op: wgpu::StencilOperation::Replace,
        };
        let mask = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("region mask"),
            layout: Some(&main_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_mask"),
                compilation_options: Default::default(),
                buffers: &[Some(wgpu::VertexBufferLayout {
                    array_stride: MASK_VERTEX_BYTES as u64,
                    step_mode: wgpu::VertexStepMode::Vertex,
                    attributes: &wgpu::vertex_attr_array![0 => Float32x3],
                })],
            },
            primitive: Default::default(),
            depth_stencil: Some(wgpu::DepthStencilState {
                depth_compare: Some(wgpu::CompareFunction::Always),
                stencil: wgpu::StencilState {
                    front: clear,
                    back: clear,
                    read_mask: 0xff,
                    write_mask: 0xff,
                },
                ..depth_state(true)
            }),
            multisample: wgpu::MultisampleState {
                count: samples,
                ..Default::default()
            },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs_mask"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: COLOR,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        let shadow = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow"),
            layout: Some(&shadow_pl),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: &buffers,
            },
            // the faces towards the light: of a closed convex mesh the nearest to it, so the map
            // holds what drawing both would, for half the texels
            primitive: wgpu::PrimitiveState {
                cull_mode: Some(wgpu::Face::Back),
                ..Default::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                bias: wgpu::DepthBiasState {
                    constant: 2,
                    slope_scale: 2.0,
                    clamp: 0.0,
                },
                format: SHADOW_DEPTH,
                ..depth_state(true)
            }),
            multisample: Default::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let readback = std::array::from_fn(|_| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                // one image a pass
                size: padded_row(width) as u64 * height as u64 * aa.jitter().len() as u64,
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        });
        let resolve_view = resolve.create_view(&Default::default());
        let second = (aa.jitter().len() == 2).then(|| {
            let target = tex(
                "second",
                width,
                height,
                COLOR,
                1,
                att | wgpu::TextureUsages::COPY_SRC,
            );
            let view = target.create_view(&Default::default());
            let globals = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("second globals"),
                size: std::mem::size_of::<Globals>() as u64,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            let bind = main_bind("second", &globals);
            SecondPass {
                globals,
                bind,
                target,
                view,
                average: crate::aa::average_table(),
            }
        });
        Ok(Self {
            adapter: adapter_summary,
            width,
            height,
            samples,
            aa,
            grid_line_px: 1.0,
            room_cache: true,
            room: RoomCache::default(),
            drawn: (0, 0),
            fxaa: FxaaScratch::default(),
            meshes,
            opaque,
            inside,
            glass,
            ghost_front,
            ghost_behind,
            ground,
            mask,
            shadow,
            globals,
            bind,
            shadow_bind,
            shadow_view,
            shadow_tex,
            fixed_shadow_view: fixed_shadow.create_view(&Default::default()),
            fixed_shadow,
            fixed_key: None,
            second,
            msaa_view: msaa.create_view(&Default::default()),
            depth_view: depth.create_view(&Default::default()),
            resolve_view,
            resolve,
            readback,
            in_flight: [None, None],
            next_slot: 0,
            device,
            queue,
        })
    }

    fn instances(&self, list: &[(Shape, Instance)]) -> InstanceRanges {
        if list.is_empty() {
            return None;
        }
        let mut sorted: Vec<Instance> = Vec::with_capacity(list.len());
        let mut ranges = Vec::new();
        for shape in SHAPES {
            let start = sorted.len() as u32;
            sorted.extend(list.iter().filter(|(s, _)| *s == shape).map(|(_, i)| *i));
            let end = sorted.len() as u32;
            if end > start {
                ranges.push((shape, start, end));
            }
        }
        let buf = wgpu::util::DeviceExt::create_buffer_init(
            &self.device,
            &wgpu::util::BufferInitDescriptor {
                label: Some("instances"),
                contents: bytemuck::cast_slice(&sorted),
                usage: wgpu::BufferUsages::VERTEX,
            },
        );
        Some((buf, ranges))
    }

    /// Renders one frame and reads it back.
    pub fn render(&mut self, camera: &Camera, draw: &DrawList) -> Result<Frame, RenderError> {
        let mut frame = Frame::new(self.width, self.height);
        let pending = self.submit(camera, draw)?;
        self.collect(pending, &mut frame)?;
        Ok(frame)
    }

    /// Submits one frame and starts its read-back; at most two are in flight, so the second
    /// renders while the first is collected.
    pub fn submit(&mut self, camera: &Camera, draw: &DrawList) -> Result<Pending, RenderError> {
        let slot = self.next_slot;
        if self.in_flight[slot].is_some() {
            return Err(RenderError::Gpu(
                "two frames in flight: collect one before submitting another".into(),
            ));
        }
        let over = self.plan_frame(camera, draw, slot)?;
        let region = over.as_ref().map(|(r, _)| r);
        let index = self.encode_frame(camera, draw, region, slot);
        self.drawn.0 += 1;
        self.drawn.1 += region.map_or(self.width as u64 * self.height as u64, Region::area);
        self.next_slot = 1 - slot;
        Ok(Pending { slot, index, over })
    }

    /// Waits for a submitted frame and copies it into `into` (resized if it is not this
    /// renderer's size; otherwise its buffer is reused).
    pub fn collect(&mut self, p: Pending, into: &mut Frame) -> Result<(), RenderError> {
        self.read_back(p.slot, p.index, p.over.as_ref(), into)?;
        if self.aa == Aa::Fxaa {
            crate::aa::fxaa(into, &mut self.fxaa);
        }
        Ok(())
    }

    /// The part of the frame to draw (`None`: all of it), drawing the room alone into read-back
    /// buffer `slot` first when the camera and the room have just repeated.
    fn plan_frame(
        &mut self,
        camera: &Camera,
        draw: &DrawList,
        slot: usize,
    ) -> Result<Option<Over>, RenderError> {
        if !self.room_cache {
            return Ok(None);
        }
        match self.room.plan(camera, draw, self.grid_line_px) {
            Plan::Whole => return Ok(None),
            Plan::DrawRoom(key) => {
                let room = DrawList {
                    fixed: draw.fixed.clone(),
                    ground_z_m: draw.ground_z_m,
                    ..Default::default()
                };
                let index = self.encode_frame(camera, &room, None, slot);
                let mut image = Frame::new(self.width, self.height);
                self.read_back(slot, index, None, &mut image)?;
                self.room.keep(key, image);
            }
            Plan::Reuse => {}
        }
        let vp = camera.projection(self.width as f64 / self.height as f64) * camera.view();
        let bounds = |s: Shape| self.meshes[&s].bounds;
        let texel_m = 2.0 * LIGHT_HALF_WIDTH_M / SHADOW_SIZE as f64;
        let projection = Projection {
            view_proj: &vp,
            width: self.width,
            height: self.height,
            light_dir: key_light().0,
            // the 2×2 filter's texels and a texel of rounding around the caster's, and the
            // receivers' 1 cm normal offset (twice)
            shadow_margin_m: 3.0 * texel_m + 0.02,
            bounds: &bounds,
        };
        Ok(dynamic_region(&projection, draw).zip(self.room.room()))
    }

    /// Encodes and submits `draw` (inside `region` only, when given; else all of it) and
    /// starts its read-back into buffer `slot`.
    fn encode_frame(
        &mut self,
        camera: &Camera,
        draw: &DrawList,
        region: Option<&Region>,
        slot: usize,
    ) -> wgpu::SubmissionIndex {
        let jitter = self.aa.jitter();
        let g = self.globals_for(camera, draw, jitter[0]);
        self.queue
            .write_buffer(&self.globals, 0, bytemuck::bytes_of(&g));
        if let (Some(second), Some(&j)) = (&self.second, jitter.get(1)) {
            let g = self.globals_for(camera, draw, j);
            self.queue
                .write_buffer(&second.globals, 0, bytemuck::bytes_of(&g));
        }
        let mut enc = self.device.create_command_encoder(&Default::default());
        // the moving parts' instances, uploaded once for both passes
        let moving = self.instances(&draw.opaque);
        self.encode_shadow(&mut enc, draw, &moving);
        let whole = Region::whole(self.width, self.height);
        let region = region.unwrap_or(&whole);
        let quads = self.mask_quads(region);
        let masked = (region, &quads);
        self.encode_main(&mut enc, draw, &moving, &self.bind, None, masked);
        if let Some(second) = &self.second {
            self.encode_main(
                &mut enc,
                draw,
                &moving,
                &second.bind,
                Some(&second.view),
                masked,
            );
        }
        self.encode_copy_out(&mut enc, slot, region.bbox);
        let index = self.queue.submit([enc.finish()]);
        let (tx, rx) = std::sync::mpsc::channel();
        self.readback[slot]
            .slice(..)
            .map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
        self.in_flight[slot] = Some(rx);
        index
    }

    /// Waits for read-back buffer `slot` and writes its image into `into`: the whole frame, or
    /// a region of it over a room image.
    fn read_back(
        &mut self,
        slot: usize,
        index: wgpu::SubmissionIndex,
        over: Option<&Over>,
        into: &mut Frame,
    ) -> Result<(), RenderError> {
        let gpu = |e: String| RenderError::Gpu(e);
        let rx = self.in_flight[slot]
            .take()
            .ok_or_else(|| gpu("frame collected twice".into()))?;
        self.device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: None,
            })
            .map_err(|e| gpu(e.to_string()))?;
        rx.recv()
            .map_err(|e| gpu(e.to_string()))?
            .map_err(|e| gpu(e.to_string()))?;
        let (w, h) = (self.width, self.height);
        if into.dimensions() != (w, h) {
            *into = Frame::new(w, h);
        }
        let whole = [self.whole()];
        let (bbox, bands) = match over {
            Some((r, room)) => {
                into.copy_from_slice(room);
                (r.bbox, r.bands.as_slice())
            }
            None => (whole[0], &whole[..]),
        };
        let buf = &self.readback[slot];
        // unmapped on every way out: a buffer left mapped fails the next copy into it
        let copied = (|| {
            let data = buf
                .slice(..)
                .get_mapped_range()
                .map_err(|e| gpu(e.to_string()))?;
            let stride = padded_row(bbox.w) as usize;
            let image = stride * bbox.h as usize;
            let out: &mut [u8] = into;
            // each band's pixels: (frame offset, read-back offset, bytes) a row
            let rows = bands.iter().flat_map(|b| {
                (b.y..b.y + b.h).map(move |y| {
                    let at = (y as usize * w as usize + b.x as usize) * 4;
                    let from = (y - bbox.y) as usize * stride + (b.x - bbox.x) as usize * 4;
                    (at, from, b.w as usize * 4)
                })
            });
            for (at, from, n) in rows.clone() {
                out[at..at + n].copy_from_slice(&data[from..from + n]);
            }
            if let Some(second) = &self.second {
                let data = &data[image..2 * image];
                for (at, from, n) in rows {
                    crate::aa::average_into(
                        &mut out[at..at + n],
                        &data[from..from + n],
                        &second.average,
                    );
                }
            }
            Ok(())
        })();
        buf.unmap();
        copied
    }

    /// The mean share of each frame's pixels drawn since this renderer was made (1: every
    /// frame whole; the rest was the kept room; the room's own draw, once per camera, left
    /// out); 0 before the first frame.
    pub fn drawn_fraction(&self) -> f64 {
        let px = self.width as f64 * self.height as f64;
        self.drawn.1 as f64 / (self.drawn.0.max(1) as f64 * px)
    }

    /// Two triangles for the region's box at depth 0 (where the bands leave gaps in it), then
    /// two a band at depth 1; normalised device coordinates.
    fn mask_quads(&self, region: &Region) -> wgpu::Buffer {
        let (w, h) = (self.width as f32, self.height as f32);
        let quad = |b: &PixelRect, z: f32| {
            let (x0, y0) = (2.0 * b.x as f32 / w - 1.0, 1.0 - 2.0 * b.y as f32 / h);
            let x1 = 2.0 * (b.x + b.w) as f32 / w - 1.0;
            let y1 = 1.0 - 2.0 * (b.y + b.h) as f32 / h;
            [
                [x0, y0, z],
                [x1, y0, z],
                [x1, y1, z],
                [x0, y0, z],
                [x1, y1, z],
                [x0, y1, z],
            ]
        };
        let gaps = region.area() < region.bbox.w as u64 * region.bbox.h as u64;
        let near = gaps.then(|| quad(&region.bbox, 0.0));
        let corners: Vec<[f32; 3]> = near
            .into_iter()
            .flatten()
            .chain(region.bands.iter().flat_map(|b| quad(b, 1.0)))
            .collect();
        wgpu::util::DeviceExt::create_buffer_init(
            &self.device,
            &wgpu::util::BufferInitDescriptor {
                label: Some("region bands"),
                contents: bytemuck::cast_slice(&corners),
                usage: wgpu::BufferUsages::VERTEX,
            },
        )
    }

    fn whole(&self) -> PixelRect {
        Region::whole(self.width, self.height).bbox
    }

    /// The frame's globals, its image shifted by `jitter` (pixels, x right, y down).
    fn globals_for(&self, camera: &Camera, draw: &DrawList, jitter: [f32; 2]) -> Globals {
        let (w, h) = (self.width, self.height);
        let vp = camera.projection(w as f64 / h as f64) * camera.view();
        let (light_dir, light_vp) = key_light();
        let mut g = Globals {
            view_proj: [0.0; 16],
            light_vp: [0.0; 16],
            light_dir: [
                light_dir.x as f32,
                light_dir.y as f32,
                light_dir.z as f32,
                0.0,
            ],
            eye: [
                camera.eye.x as f32,
                camera.eye.y as f32,
                camera.eye.z as f32,
                1.0,
            ],
            ground: [
                draw.ground_z_m.unwrap_or(0.0) as f32,
                1.0,
                self.grid_line_px,
                0.0,
            ],
            params: [
                GHOST_PUSH_M,
                crate::GLASS_ALPHA,
                2.0 * jitter[0] / w as f32,
                -2.0 * jitter[1] / h as f32,
            ],
        };
        g.view_proj.copy_from_slice(vp.cast::<f32>().as_slice());
        g.light_vp
            .copy_from_slice(light_vp.cast::<f32>().as_slice());
        g
    }

    /// The moving parts' shadows over the room's: the room's map is redrawn only when the
    /// room's instances change, then copied under the moving parts each frame.
    fn encode_shadow(
        &mut self,
        enc: &mut wgpu::CommandEncoder,
        draw: &DrawList,
        moving: &InstanceRanges,
    ) {
        if draw.fixed.is_empty() {
            self.shadow_pass(enc, &self.shadow_view, wgpu::LoadOp::Clear(1.0), moving);
            return;
        }
        let key = instances_key(&draw.fixed);
        if self.fixed_key.as_ref() != Some(&key) {
            let fixed = self.instances(&draw.fixed);
            let view = &self.fixed_shadow_view;
            self.shadow_pass(enc, view, wgpu::LoadOp::Clear(1.0), &fixed);
            self.fixed_key = Some(key);
        }
        let whole = |texture| wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        };
        enc.copy_texture_to_texture(
            whole(&self.fixed_shadow),
            whole(&self.shadow_tex),
            wgpu::Extent3d {
                width: SHADOW_SIZE,
                height: SHADOW_SIZE,
                depth_or_array_layers: 1,
            },
        );
        self.shadow_pass(enc, &self.shadow_view, wgpu::LoadOp::Load, moving);
    }

    fn shadow_pass(
        &self,
        enc: &mut wgpu::CommandEncoder,
        view: &wgpu::TextureView,
        load: wgpu::LoadOp<f32>,
        inst: &InstanceRanges,
    ) {
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("shadow"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view,
                depth_ops: Some(wgpu::Operations {
                    load,
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, &self.shadow_bind, &[]);
        draw_instances(&mut pass, &self.meshes, &self.shadow, inst);
    }

    /// The main pass with globals `bind`, into `target` (1×) or the frame's own targets, inside
    /// `region` (`quads`: its mask, [`Renderer::mask_quads`]).
    fn encode_main(
        &self,
        enc: &mut wgpu::CommandEncoder,
        draw: &DrawList,
        opaque: &InstanceRanges,
        bind: &wgpu::BindGroup,
        target: Option<&wgpu::TextureView>,
        (region, quads): (&Region, &wgpu::Buffer),
    ) {
        let fixed = self.instances(&draw.fixed);
        let ghost = self.instances(&draw.ghost);
        let cutaway = self.instances(&draw.cutaway);
        let msaa = self.samples > 1;
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("main"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: match target {
                    Some(t) => t,
                    None if msaa => &self.msaa_view,
                    None => &self.resolve_view,
                },
                depth_slice: None,
                resolve_target: msaa.then_some(&self.resolve_view),
                // the mask draws the background where the region is: a clear would write
                // every pixel of the frame. Every target is loaded and stored: wgpu zero-fills
                // a discarded texture before its next load (a clear pass of its own), and
                // lavapipe draws straight into memory, so a store costs nothing.
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Load,
                    store: wgpu::StoreOp::Store,
                }),
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_bind_group(0, bind, &[]);
        let b = region.bbox;
        pass.set_scissor_rect(b.x, b.y, b.w, b.h);
        // the box at the near plane, then the bands cleared: background, far, stencil 0
        pass.set_pipeline(&self.mask);
        pass.set_stencil_reference(0);
        pass.set_vertex_buffer(0, quads.slice(..));
        pass.draw(0..quads.size() as u32 / MASK_VERTEX_BYTES, 0..1);
        draw_instances(&mut pass, &self.meshes, &self.opaque, opaque);
        draw_instances(&mut pass, &self.meshes, &self.opaque, &fixed);
        if draw.ground_z_m.is_some() {
            pass.set_pipeline(&self.ground);
            pass.draw(0..6, 0..1);
        }
        draw_instances(&mut pass, &self.meshes, &self.inside, &cutaway);
        // in front of the scene first, so that where the ghost is hidden only the samples
        // left unmarked take the fainter tone
        pass.set_stencil_reference(1);
        draw_instances(&mut pass, &self.meshes, &self.ghost_front, &ghost);
        draw_instances(&mut pass, &self.meshes, &self.ghost_behind, &ghost);
        draw_instances(&mut pass, &self.meshes, &self.glass, &cutaway);
    }

    /// Rectangle `r` of the frame into read-back buffer `slot`, and the second pass's after it.
    fn encode_copy_out(&self, enc: &mut wgpu::CommandEncoder, slot: usize, r: PixelRect) {
        let stride = padded_row(r.w);
        let images = std::iter::once(&self.resolve).chain(self.second.as_ref().map(|s| &s.target));
        for (k, texture) in images.enumerate() {
            enc.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture,
                    mip_level: 0,
                    origin: wgpu::Origin3d {
                        x: r.x,
                        y: r.y,
                        z: 0,
                    },
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer: &self.readback[slot],
                    layout: wgpu::TexelCopyBufferLayout {
                        offset: k as u64 * stride as u64 * r.h as u64,
                        bytes_per_row: Some(stride),
                        rows_per_image: Some(r.h),
                    },
                },
                wgpu::Extent3d {
                    width: r.w,
                    height: r.h,
                    depth_or_array_layers: 1,
                },
            );
        }
    }
}

/// Bytes a read-back row of `width` pixels takes (rows of a copy are 256-byte aligned).
fn padded_row(width: u32) -> u32 {
    (width * 4).div_ceil(256) * 256
}

/// The key light's direction (front left, above) and its view-projection: an orthographic
/// frustum around the machine. World-fixed, so the room's shadow map stays valid.
fn key_light() -> (Vector3<f64>, Matrix4<f64>) {
    let light_dir = Vector3::new(-0.45, 0.35, -1.0).normalize();
    let centre = Point3::new(0.0, 0.0, 1.0);
    let light_eye = centre - light_dir * 15.0;
    let light_view = Isometry3::look_at_rh(&light_eye, &centre, &Vector3::x()).to_homogeneous();
    let r = LIGHT_HALF_WIDTH_M;
    let (n, f) = (0.1, 40.0);
    #[rustfmt::skip]
    let ortho = Matrix4::new(
        1.0 / r, 0.0, 0.0, 0.0,
        0.0, 1.0 / r, 0.0, 0.0,
        0.0, 0.0, -1.0 / (f - n), -n / (f - n),
        0.0, 0.0, 0.0, 1.0,
    );
    (light_dir, ortho * light_view)
}

/// What a fixed shadow map is drawn from: the shapes and instances, byte for byte.
pub(crate) fn instances_key(list: &[(Shape, Instance)]) -> Vec<u8> {
    let mut key = Vec::with_capacity(list.len() * (1 + std::mem::size_of::<Instance>()));
    for (shape, inst) in list {
        key.push(*shape as u8);
        key.extend_from_slice(bytemuck::bytes_of(inst));
    }
    key
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::CameraSpec;

    /// Whether each triangle of a placed box winds counter-clockwise in normalised device
    /// coordinates (a front face, kept by culling back faces) exactly when its outward normal
    /// points towards the viewer (`towards`: from a world point to the viewer, unit or not).
    fn fronts_face_the_viewer(vp: &Matrix4<f64>, towards: &dyn Fn(&Point3<f64>) -> Vector3<f64>) {
        let (p, _, idx) = mesh(Shape::Box);
        let pose = Isometry3::new(Vector3::new(0.3, -0.2, 1.1), Vector3::new(0.4, -0.3, 0.7));
        let m =
            pose.to_homogeneous() * Matrix4::new_nonuniform_scaling(&Vector3::new(1.6, 1.0, 0.4));
        let world = |k: u32| {
            let q = p[k as usize];
            m.transform_point(&Point3::new(q[0] as f64, q[1] as f64, q[2] as f64))
        };
        for t in idx.chunks(3) {
            let w = [world(t[0]), world(t[1]), world(t[2])];
            let ndc = w.map(|c| {
                let h = vp * c.to_homogeneous();
                [h.x / h.w, h.y / h.w]
            });
            let area = (ndc[1][0] - ndc[0][0]) * (ndc[2][1] - ndc[0][1])
                - (ndc[2][0] - ndc[0][0]) * (ndc[1][1] - ndc[0][1]);
            let normal = (w[1] - w[0]).cross(&(w[2] - w[0]));
            let centre = Point3::from((w[0].coords + w[1].coords + w[2].coords) / 3.0);
            let facing = normal.dot(&towards(&centre));
            if facing.abs() > 1e-9 {
                assert_eq!(
                    area > 0.0,
                    facing > 0.0,
                    "triangle {t:?}: area {area}, facing {facing}"
                );
            }
        }
    }

    /// The shadow pass and the opaque pass cull back faces: what they keep must be the faces
    /// towards the key light and towards the camera.
    #[test]
    fn culling_back_faces_keeps_the_faces_towards_the_key_light_and_the_camera() {
        let (light_dir, light_vp) = key_light();
        fronts_face_the_viewer(&light_vp, &|_| -light_dir);
        for spec in [CameraSpec::Iso, CameraSpec::Side, CameraSpec::Top] {
            let camera = spec.camera(Point3::new(0.0, 0.0, 1.5));
            let vp = camera.projection(16.0 / 9.0) * camera.view();
            fronts_face_the_viewer(&vp, &|c| camera.eye - c);
        }
    }
}
