//! Embedding voxframe in a wgpu application: the application makes its own
//! device, hands it to voxframe, steps a scene, and draws the deformed surface
//! with its own render pipeline straight from voxframe's vertex buffer.
//!
//! ```sh
//! cargo run --release --example embed [-- SCENE.toml] [--steps N] [--out DIR]
//! ```
//! Headless: N steps (default 100), one frame rendered offscreen into
//! `DIR/embed.png` (default: the working directory), ms/step printed.

use std::sync::Arc;
use voxframe::app::{build_model, init};
use voxframe::gpu::{counters, required_limits, Exec, Gpu};
use voxframe::render::mesh::{view_projection, View};
use voxframe::scene::Scene;

const SHADER: &str = r#"
@group(0) @binding(0) var<uniform> mvp: mat4x4<f32>;
struct V { @builtin(position) clip: vec4<f32>, @location(0) world: vec3<f32> }
@vertex fn vs(@location(0) p: vec3<f32>) -> V {
    return V(mvp * vec4<f32>(p, 1.0), p);
}
@fragment fn fs(v: V) -> @location(0) vec4<f32> {
    // Flat normal from screen-space derivatives: no normal buffer needed.
    let n = normalize(cross(dpdx(v.world), dpdy(v.world)));
    let k = 0.3 + 0.7 * abs(dot(n, normalize(vec3<f32>(0.3, 0.5, 1.0))));
    return vec4<f32>(vec3<f32>(0.85, 0.45, 0.42) * k, 1.0);
}
"#;
const W: u32 = 768; // 768 × 4 bytes is a multiple of the 256-byte copy row alignment
const H: u32 = 576;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |f: &str| {
        args.iter()
            .position(|a| a == f)
            .map(|i| args[i + 1].clone())
    };
    let steps: usize = flag("--steps")
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(100);
    let out = std::path::PathBuf::from(flag("--out").unwrap_or_else(|| ".".into()));
    let scene_path = args
        .iter()
        .find(|a| a.ends_with(".toml"))
        .cloned()
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/assets/steak.toml").into());

    // 1. The application's own device, with the limits voxframe documents.
    let inst =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle().with_env());
    let adapter = pollster::block_on(inst.request_adapter(&Default::default()))?;
    let desc = wgpu::DeviceDescriptor {
        required_limits: required_limits(&adapter.limits(), None),
        ..Default::default()
    };
    let (device, queue) = pollster::block_on(adapter.request_device(&desc))?;
    // 2. Handed to voxframe (cheap clones of the same device and queue).
    let gpu = Arc::new(Gpu::from_device(
        device.clone(),
        queue.clone(),
        adapter.get_info(),
    )?);
    let exec = Exec::Gpu(gpu.clone());

    // 3. The scene, stepped on the shared device.
    let scene = Scene::from_file(std::path::Path::new(&scene_path))?;
    let mut prepared = init(&scene, &exec)?;
    let surface = prepared.surface.visual.clone();
    let mut sim = build_model(&scene, &exec, &mut prepared, &surface.positions)?;
    let before = counters::snapshot();
    let t = std::time::Instant::now();
    for _ in 0..steps {
        sim.step(scene.solver.mode)?;
    }
    device.poll(wgpu::PollType::wait_indefinitely())?;
    let ms = t.elapsed().as_secs_f64() * 1e3 / steps.max(1) as f64;
    let spent = counters::snapshot().since(&before);

    // Frame the deformed body: displacements of a few surface points (a small
    // state readback, not the vertices).
    sim.sync()?;
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    let every = surface.positions.len().div_ceil(256).max(1);
    for p in surface.positions.iter().step_by(every) {
        let d = sim.displacement(p.map(|x| x as f64)).unwrap_or([0.0; 3]);
        for a in 0..3 {
            lo[a] = lo[a].min(p[a] + d[a] as f32);
            hi[a] = hi[a].max(p[a] + d[a] as f32);
        }
    }
    let bounds = (lo, hi);
    // 4. Vertices from voxframe's buffer (n × vec4, stride 16); a model that
    //    deforms on the host (hexfem, CPU path) gets them uploaded instead.
    let uploaded;
    let (vbuf, stride) = match sim.surface_vertices() {
        Some(b) => (b, 16),
        None => {
            let p: Vec<[f32; 3]> = sim.deform(&surface.positions);
            uploaded = upload(&device, &p, wgpu::BufferUsages::VERTEX);
            (&uploaded, 12)
        }
    };
    let ibuf = upload(&device, &surface.triangles, wgpu::BufferUsages::INDEX);
    let mvp = view_projection(bounds, View::Iso, W as f32 / H as f32).to_cols_array();
    let ubuf = upload(&device, &mvp, wgpu::BufferUsages::UNIFORM);

    // 5. The application's own pipeline and an offscreen target.
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("embed"),
        source: wgpu::ShaderSource::Wgsl(SHADER.into()),
    });
    let attrs = wgpu::vertex_attr_array![0 => Float32x3];
    let pipe = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("embed"),
        layout: None,
        vertex: wgpu::VertexState {
            module: &module,
            entry_point: Some("vs"),
            compilation_options: Default::default(),
            buffers: &[Some(wgpu::VertexBufferLayout {
                array_stride: stride,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &attrs,
            })],
        },
        primitive: Default::default(),
        depth_stencil: Some(wgpu::DepthStencilState {
            format: wgpu::TextureFormat::Depth32Float,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: Default::default(),
            bias: Default::default(),
        }),
        multisample: Default::default(),
        fragment: Some(wgpu::FragmentState {
            module: &module,
            entry_point: Some("fs"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::TextureFormat::Rgba8Unorm.into())],
        }),
        multiview_mask: None,
        cache: None,
    });
    let target = |format, usage| {
        device.create_texture(&wgpu::TextureDescriptor {
            label: None,
            size: wgpu::Extent3d {
                width: W,
                height: H,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format,
            usage,
            view_formats: &[],
        })
    };
    let color = target(
        wgpu::TextureFormat::Rgba8Unorm,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
    );
    let depth = target(
        wgpu::TextureFormat::Depth32Float,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    );
    let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: None,
        layout: &pipe.get_bind_group_layout(0),
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: ubuf.as_entire_binding(),
        }],
    });
    let image = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("embed image"),
        size: (W * H * 4) as u64,
        usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
        mapped_at_creation: false,
    });
    let mut enc = device.create_command_encoder(&Default::default());
    {
        let (cv, dv) = (
            color.create_view(&Default::default()),
            depth.create_view(&Default::default()),
        );
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("embed"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: &cv,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::WHITE),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &dv,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&pipe);
        pass.set_bind_group(0, &bind, &[]);
        pass.set_vertex_buffer(0, vbuf.slice(..));
        pass.set_index_buffer(ibuf.slice(..), wgpu::IndexFormat::Uint32);
        pass.draw_indexed(0..3 * surface.triangles.len() as u32, 0, 0..1);
    }
    enc.copy_texture_to_buffer(
        color.as_image_copy(),
        wgpu::TexelCopyBufferInfo {
            buffer: &image,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(W * 4),
                rows_per_image: Some(H),
            },
        },
        wgpu::Extent3d {
            width: W,
            height: H,
            depth_or_array_layers: 1,
        },
    );
    queue.submit([enc.finish()]);

    // 6. The picture (the one readback of the frame: its pixels).
    image.map_async(wgpu::MapMode::Read, .., |r| r.expect("map the image"));
    device.poll(wgpu::PollType::wait_indefinitely())?;
    let rgba = image.get_mapped_range(..)?.to_vec();
    let rgb: Vec<u8> = rgba.chunks(4).flat_map(|p| [p[0], p[1], p[2]]).collect();
    std::fs::create_dir_all(&out)?;
    voxframe::render::slices::write_rgb(&out.join("embed.png"), W as usize, H as usize, &rgb)?;
    println!(
        "embed: '{}' on {}: {steps} steps at {ms:.2} ms/step; {:.1} readbacks/step ({} bytes), vertices {} -> {}",
        scene.name,
        gpu.info.name,
        spent.readbacks as f64 / steps.max(1) as f64,
        spent.bytes_read / steps.max(1) as u64,
        if stride == 16 { "drawn from voxframe's buffer" } else { "uploaded (host-deformed model)" },
        out.join("embed.png").display()
    );
    Ok(())
}

fn upload<T: bytemuck::Pod>(
    d: &wgpu::Device,
    data: &[T],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    use wgpu::util::DeviceExt;
    d.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: None,
        contents: bytemuck::cast_slice(data),
        usage,
    })
}
