//! Accuracy of the frame model through the whole pipeline (placement, shape
//! functions, fixed-region pins, `[[load]]` regions through `Jᵀ`, probes), on
//! the three-material bar of the bench (E = 1e5 | 1e6 | 2e5 Pa in thirds,
//! ν = 0, clamped over the first voxel layer, end traction; exact solution
//! `u(x) = σ ∫ dx/E` from the clamp).
//!
//! Regression: the weight maps keep `max_influences` frames per voxel and
//! differentiate only those, so a frame entering at the next voxel had no
//! gradient here and `F` missed part of the displayed field's strain; with the
//! clamp held only at its frame, the model was ever softer as frames were
//! added (bench: 25% error with 4 frames, 230% with 16).

use voxframe::app;
use voxframe::gpu::Exec;
use voxframe::scene::Scene;

const L: f64 = 0.3;
const FORCE: f64 = 0.09;

fn scene_text(h: f64, section: f64, frames: u32, ip: &str, end_frame: bool) -> String {
    let n = (section / h).round();
    let c = 0.5 * section;
    let user = if end_frame {
        format!("[[frame]]\npoint = [{}, {c}, {c}]\n", L - 0.5 * h)
    } else {
        String::new()
    };
    format!(
        "name = \"bar\"\n[volume]\nshape = \"box\"\nsize = [{L}, {section}, {section}]\nvoxel = {h}\n\
         [material]\nyoung = 1e5\npoisson = 0.0\ndensity = 1000.0\n\
         [[material.region]]\nbox = [[0.1, 0.0, 0.0], [0.2, {section}, {section}]]\nyoung = 1e6\n\
         [[material.region]]\nbox = [[0.2, 0.0, 0.0], [0.3, {section}, {section}]]\nyoung = 2e5\n\
         [model]\nkind = \"frames\"\nframe_type = \"affine\"\nframes = {frames}\nintegration_points = {ip}\n\
         [surface]\nsmooth_iterations = 0\n\
         [solver]\nmode = \"static\"\ngravity = [0.0, 0.0, 0.0]\nresidual_tolerance = 1e-9\ncg_tolerance = 1e-10\ncg_iterations = 4000\n\
         [[fixed]]\nbox = [[0.0, 0.0, 0.0], [{h}, {section}, {section}]]\n\
         [[load]]\nbox = [[{}, 0.0, 0.0], [{L}, {section}, {section}]]\nforce = [{FORCE}, 0.0, 0.0]\n{user}",
        L - h
    ) + &format!("# {n} voxels across\n")
}

fn exact(h: f64, x: f64, area: f64) -> f64 {
    let e = |x: f64| {
        if x < 0.1 {
            1e5
        } else if x < 0.2 {
            1e6
        } else {
            2e5
        }
    };
    let x0 = h;
    let m = 3000;
    let dx = (x - x0) / m as f64;
    (0..m)
        .map(|i| dx / e(x0 + (i as f64 + 0.5) * dx))
        .sum::<f64>()
        * FORCE
        / area
}

/// Relative L2 error of the x displacement at voxel centres along the axis.
fn bar_error(h: f64, section: f64, frames: u32, ip: &str, end_frame: bool) -> f64 {
    let text = scene_text(h, section, frames, ip, end_frame);
    let scene = Scene::from_str(&text, "<bar>").unwrap();
    let exec = Exec::Cpu;
    let mut p = app::init(&scene, &exec).unwrap();
    let sh =
        app::frames::shapes(&scene, &exec, &p.grid, &p.lame.compliance, &mut p.stages).unwrap();
    let mut sim = app::frames::FrameSim::build(&scene, &exec, &p.grid, sh, &[]).unwrap();
    let rep = sim.model.solve_static().unwrap();
    if !rep.converged {
        eprintln!("h {h} section {section} n {frames} {ip}: NOT CONVERGED {rep:?}");
        return f64::NAN;
    }
    let c = 0.5 * section;
    let (mut num, mut den) = (0.0, 0.0);
    let nx = (L / h).round() as usize;
    for k in 1..nx {
        let x = (k as f64 + 0.5) * h;
        let u = sim.model.probe([x, c, c]).unwrap()[0] - x;
        let ue = exact(h, x, section * section);
        num += (u - ue).powi(2);
        den += ue * ue;
    }
    let err = (num / den).sqrt();
    eprintln!(
        "h {h}, section {section}, {frames} frames (end frame {end_frame}), ip {ip}: L2 error {:.2}%",
        err * 100.0
    );
    err
}

/// One voxel across (1-D weights): two affine frames, at the clamp and the
/// loaded end, give the exact profile within 2%, and more frames (placed
/// automatically) stay within 2%.
/// The bench's bar (3 × 3 voxels across), per-voxel integration, an affine
/// frame at the clamp and one at the loaded end, more placed automatically:
/// the error falls as frames are added, 2 → 3 → 5 → 9 (each at most 5% above
/// the previous one, and 9 frames within 3%), where it used to grow with the
/// frame count. With 2 frames the error (8.8%) is not the 1-D 2%: point
/// frames give weights that vary across the section (distance is radial),
/// whose lateral gradients add shear to a pure stretch.
#[test]
fn bar_error_falls_with_frame_count() {
    let e: Vec<f64> = [2, 3, 5, 9]
        .iter()
        .map(|&n| bar_error(0.01, 0.03, n, "\"voxels\"", true))
        .collect();
    for k in 1..e.len() {
        assert!(e[k] <= e[k - 1] * 1.05, "not falling: {e:?}");
    }
    assert!(e[0] < 0.12, "2 frames: {e:?}");
    assert!(e[3] < 0.03, "9 frames: {e:?}");
}

/// Same bar, frames placed by the pipeline alone (as the bench does): every
/// count from 4 to 16 stays within 15% (it was 25% at 4 and 230% at 16).
#[test]
fn bar_placed_frames_bounded_error() {
    for n in [4, 8, 16] {
        let e = bar_error(0.01, 0.03, n, "\"voxels\"", false);
        assert!(e < 0.15, "{n} frames: {:.2}%", e * 100.0);
    }
}
