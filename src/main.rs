//! The `voxframe` command line: run, prepare, demo, info, bench, view.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;
use voxframe::gpu::BackendChoice;

#[derive(Parser)]
#[command(
    name = "voxframe",
    version,
    about = "GPU-first simulation of heterogeneous voxel solids (frames, hexahedral FEM)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Simulate a scene and write report.json (and meshes) into DIR.
    Run {
        scene: PathBuf,
        #[arg(long, default_value = "out")]
        out: PathBuf,
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        /// Override [solver] steps.
        #[arg(long)]
        steps: Option<usize>,
        /// Also write surface_<step>.obj every N steps.
        #[arg(long)]
        every: Option<usize>,
        /// Write PNG renders of the rest and final states.
        #[arg(long)]
        png: bool,
        /// Also write VTK files for ParaView: maps.vti, surface_<step>.vtp, mesh_<step>.vtu, series.pvd.
        #[arg(long)]
        vtk: bool,
    },
    /// Build the voxel maps and each stage's fields, write them as .mhd/.raw and PNG slices.
    Prepare {
        scene: PathBuf,
        #[arg(long, default_value = "out")]
        out: PathBuf,
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        /// Also write maps.vti, surface_00000.vtp and series.pvd for ParaView.
        #[arg(long)]
        vtk: bool,
    },
    /// Run the embedded default scene (a T-bone steak) end to end.
    Demo {
        #[arg(long, default_value = "demo-out")]
        out: PathBuf,
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        #[arg(long)]
        steps: Option<usize>,
    },
    /// List the GPU adapters wgpu finds (honours WGPU_BACKEND).
    Info,
    /// Open SCENE in a window: orbit, pull the body with the mouse, play and step.
    #[cfg(feature = "viewer")]
    View {
        scene: PathBuf,
        /// auto simulates on the window's adapter unless it is a software one.
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        /// Start playing at once.
        #[arg(long)]
        play: bool,
        /// Quit after N frames, printing the mean frame and step times.
        #[arg(long)]
        frames: Option<usize>,
        /// Write the last frame (panel included) to this PNG (default: after 60 frames).
        #[arg(long)]
        screenshot: Option<PathBuf>,
    },
    /// Speed against error on the validation scenes: bench.json, bench.md, speed_vs_error.png.
    Bench {
        #[arg(long)]
        quick: bool,
        #[arg(long, default_value = "bench-out")]
        out: PathBuf,
        /// cpu, gpu, or auto (CPU and, when an adapter exists, GPU).
        #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
        backend: BackendChoice,
        /// Also run the stability cases at full size.
        #[arg(long)]
        stability: bool,
        /// The device matrix instead (steak table 6.1, SofaCUDA beam, dragon
        /// init, marching cubes, LDI) on one backend: device.json + device.md.
        #[arg(long)]
        device: bool,
    },
}

fn main() -> ExitCode {
    // User errors are Results; a panic is a bug, but still gets one line.
    std::panic::set_hook(Box::new(|info| {
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        eprintln!(
            "voxframe: internal error: {}{at}",
            msg.lines().next().unwrap_or("")
        );
    }));
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Info => voxframe::app::info(),
        #[cfg(feature = "viewer")]
        Cmd::View {
            scene,
            backend,
            play,
            frames,
            screenshot,
        } => voxframe::view::window::run(voxframe::view::window::ViewOptions {
            scene,
            backend,
            play,
            frames: frames.or(screenshot.as_ref().map(|_| 60)),
            screenshot,
        }),
        Cmd::Run {
            scene,
            out,
            backend,
            steps,
            every,
            png,
            vtk,
        } => voxframe::app::run_file(
            &scene,
            &out,
            backend,
            voxframe::app::RunOptions {
                steps,
                every,
                png,
                maps: None,
                backend_reason: None,
                vtk,
            },
        ),
        Cmd::Prepare {
            scene,
            out,
            backend,
            vtk,
        } => voxframe::app::prepare_file(&scene, &out, backend, vtk),
        Cmd::Bench {
            quick,
            out,
            backend,
            device: true,
            ..
        } => voxframe::bench::device::run(&voxframe::bench::device::DeviceOptions {
            quick,
            cpu: backend == BackendChoice::Cpu,
            out,
            ..Default::default()
        })
        .map(|r| {
            let met = r.rows.iter().filter(|x| x.met() == Some(true)).count();
            let aimed = r.rows.iter().filter(|x| x.met().is_some()).count();
            println!(
                "bench --device: {} rows in {:.1} s on {}; {met} of {aimed} targets met",
                r.rows.len(),
                r.seconds,
                r.adapter
            )
        }),
        Cmd::Bench {
            quick,
            out,
            backend,
            stability,
            ..
        } => voxframe::bench::run(&voxframe::bench::BenchOptions {
            quick,
            out,
            backends: match backend {
                BackendChoice::Auto => vec![BackendChoice::Cpu, BackendChoice::Auto],
                b => vec![b],
            },
            stability,
            ..Default::default()
        })
        .map(|r| {
            println!(
                "bench: {} entries in {:.1} s ({})",
                r.entries.len(),
                r.seconds,
                r.adapter
            )
        }),
        Cmd::Demo {
            out,
            backend,
            steps,
        } => voxframe::app::demo(&out, backend, steps),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("voxframe: error: {e}");
            ExitCode::FAILURE
        }
    }
}
