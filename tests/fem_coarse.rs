//! Coarse hexfem elements in bending (issue 14 item 3): incompatible-mode
//! composite cells against the fine level and Timoshenko, and the element
//! matrices' rigid-motion invariance and positivity. CPU, f64.

use voxframe::fem::{CoarseElement, HexModel, HexParams, Law, Region};
use voxframe::gpu::Exec;
use voxframe::voxel::{Material, VoxelGrid};

mod common;

use common::beam::{block, timoshenko};

/// Tip deflection of the `8n×n×n`-voxel cantilever (`common::beam`).
fn cantilever(n: usize, levels: u32, coarse: CoarseElement) -> f64 {
    common::beam::cantilever(n, levels, Law::Corotational, coarse).0
}

/// A level-`level` model of `g` without gravity.
fn model(g: &VoxelGrid, level: u32, coarse: CoarseElement) -> HexModel {
    let p = HexParams {
        levels: level,
        coarse,
        gravity: [0.0; 3],
        ..Default::default()
    };
    HexModel::build(&Exec::Cpu, g, &p).unwrap()
}

/// With `HEXFEM_COARSE_TABLE=1`: the cantilever table of
/// `docs/bench/hexfem_coarse.md` (every kind, 32×4×4 and 64×8×8, levels 0-3).
#[test]
fn table_cantilever() {
    if std::env::var("HEXFEM_COARSE_TABLE").is_err() {
        return;
    }
    let t = timoshenko();
    for n in [4usize, 8] {
        let d0 = cantilever(n, 0, CoarseElement::PlaneHats);
        eprintln!("n={n} L0 {d0:.5e} vs timo {:+.2}%", 100.0 * (d0 / t - 1.0));
        for l in 1..4u32 {
            for k in [
                CoarseElement::Trilinear,
                CoarseElement::Bubble,
                CoarseElement::PlaneHats,
            ] {
                let d = cantilever(n, l, k);
                eprintln!(
                    "n={n} L{l} {k:?}: {d:.5e} vs L0 {:+.2}% vs timo {:+.2}%",
                    100.0 * (d / d0 - 1.0),
                    100.0 * (d / t - 1.0)
                );
            }
        }
    }
}

/// Issue 14's targets on the 32×4×4 cantilever (the section is one level-2
/// cell, half a level-3 cell) and the 64×8×8 one (one level-3 cell): level 1
/// within 2 % of level 0, level 2 within 5 %, level 3 within 10 %, and the
/// coarse 64×8×8 levels within 5 % of Timoshenko. Trilinear composite cells
/// were −9 %, −33 % and −61 % off level 0 (−14 % and −36 % off Timoshenko).
#[test]
fn coarse_levels_bend() {
    let inc = CoarseElement::PlaneHats;
    let t = timoshenko();
    let d0 = cantilever(4, 0, inc);
    for (l, bound) in [(1, 0.02), (2, 0.05), (3, 0.10)] {
        let d = cantilever(4, l, inc);
        let e = d / d0 - 1.0;
        eprintln!(
            "32x4x4 level {l}: tip {d:.5e} m, {:+.2}% vs level 0",
            100.0 * e
        );
        assert!(e.abs() < bound, "level {l}: {:+.2}% vs level 0", 100.0 * e);
    }
    for l in [2, 3] {
        let d = cantilever(8, l, inc);
        let e = d / t - 1.0;
        eprintln!(
            "64x8x8 level {l}: tip {d:.5e} m, {:+.2}% vs Timoshenko",
            100.0 * e
        );
        assert!(
            e.abs() < 0.05,
            "level {l}: {:+.2}% vs Timoshenko",
            100.0 * e
        );
    }
    // The bound discriminates: the trilinear cells lock.
    let d = cantilever(4, 2, CoarseElement::Trilinear);
    assert!(
        d / d0 - 1.0 < -0.2,
        "trilinear level 2 no longer locks: {d} vs {d0}"
    );
}

/// Symmetric elimination of a 24×24 matrix: `None` when it is not positive
/// semi-definite (a pivot below −1e-9 `scale`, or a
/// vanishing pivot whose row does not vanish), else its nullity.
fn nullity(k: &[f64], scale: f64) -> Option<usize> {
    let mut a = k.to_vec();
    let mut zero = 0;
    for i in 0..24 {
        let piv = a[i * 24 + i];
        if piv < -1e-9 * scale {
            return None;
        }
        if piv <= 1e-9 * scale {
            if (i..24).any(|j| a[i * 24 + j].abs() > 1e-7 * scale) {
                return None;
            }
            zero += 1;
            continue;
        }
        for r in i + 1..24 {
            let f = a[r * 24 + i] / piv;
            for c in i..24 {
                a[r * 24 + c] -= f * a[i * 24 + c];
            }
        }
    }
    Some(zero)
}

/// Whether `k + shift I` (24×24) has a Cholesky factorisation.
fn positive_definite(k: &[f64], shift: f64) -> bool {
    let mut a = k.to_vec();
    (0..24).for_each(|i| a[i * 24 + i] += shift);
    for i in 0..24 {
        let piv = a[i * 24 + i];
        if piv.is_nan() || piv <= 0.0 {
            return false;
        }
        for r in i + 1..24 {
            let f = a[r * 24 + i] / piv;
            for c in i..24 {
                a[r * 24 + c] -= f * a[i * 24 + c];
            }
        }
    }
    true
}

/// Every coarse element, full or partial, of a block with per-voxel Young's
/// moduli over four decades: `K` is symmetric, annihilates the six rigid motions
/// of its corners and nothing else (nullity 6), is positive semi-definite, and
/// is softer than the trilinear cell (`K_tri − K ⪰ −1e-9 ‖K‖`: the
/// bubbles enlarge the space the energy is minimised over).
#[test]
fn coarse_elements_are_rigid_invariant_and_positive() {
    let mut g = block([13, 10, 9], 0.01, 1e6);
    let mut s = 7u64;
    for i in 0..g.len() {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let young = 10f64.powf(4.0 + 4.0 * ((s >> 11) as f64 / (1u64 << 53) as f64));
        g.set(
            i,
            Material {
                density: 1000.0,
                young,
                poisson: 0.3,
            },
            1,
        );
    }
    for level in 1..4 {
        let build = |coarse| model(&g, level, coarse);
        let (mi, mt) = (
            build(CoarseElement::PlaneHats),
            build(CoarseElement::Trilinear),
        );
        let size = mi.size;
        for e in 0..mi.element_count() {
            let k = &mi.matrices.stiffness[e * 576..(e + 1) * 576];
            let kt = &mt.matrices.stiffness[e * 576..(e + 1) * 576];
            let scale = (0..24).map(|i| k[i * 24 + i]).fold(0.0f64, f64::max);
            for r in 0..24 {
                for c in 0..24 {
                    assert!((k[r * 24 + c] - k[c * 24 + r]).abs() <= 1e-12 * scale);
                }
            }
            for mode in 0..6 {
                let mut w = [0.0; 24];
                for n in 0..8 {
                    let x = voxframe::fem::hex::corner(n).map(|c| c * size);
                    let d = match mode {
                        0..=2 => std::array::from_fn(|a| if a == mode { 1.0 } else { 0.0 }),
                        3 => [0.0, -x[2], x[1]],
                        4 => [x[2], 0.0, -x[0]],
                        _ => [-x[1], x[0], 0.0],
                    };
                    w[3 * n..3 * n + 3].copy_from_slice(&d);
                }
                let worst = (0..24)
                    .map(|r| (0..24).map(|c| k[r * 24 + c] * w[c]).sum::<f64>().abs())
                    .fold(0.0f64, f64::max);
                assert!(
                    worst <= 1e-9 * scale * size.max(1.0),
                    "level {level} element {e} mode {mode}: {worst:e}"
                );
            }
            assert_eq!(nullity(k, scale), Some(6), "level {level} element {e}");
            let diff: Vec<f64> = kt.iter().zip(k).map(|(a, b)| a - b).collect();
            assert!(
                positive_definite(&diff, 1e-9 * scale),
                "level {level} element {e}: stiffer than trilinear"
            );
        }
        eprintln!("level {level}: {} elements checked", mi.element_count());
    }
}

/// The bench's three-material bar (thirds of E = 1e5, 1e6, 2e5 Pa, ν = 0,
/// clamped over its first voxel layer, one margin voxel around it) through the
/// scene path: relative L2 error of the probes against the analytic solution,
/// within 5 % at every level (issue 14) with the default plane hats. It was
/// 20 % at level 2 and 58 % at level 3 when the coarse lattice sat on the grid
/// origin (the clamp, ending inside a coarse cell, held the whole cell) and
/// probes read the trilinear corner field. The table of every kind and level
/// with `HEXFEM_COARSE_TABLE=1`.
#[test]
fn bar_scene_within_5_percent_at_every_level() {
    use voxframe::bench::{measure, scenes};
    let v = scenes::three_material_bar(0.01, 0.005).unwrap();
    let an = v.analytic.clone().unwrap();
    let table = std::env::var("HEXFEM_COARSE_TABLE").is_ok();
    let kinds = [
        CoarseElement::PlaneHats,
        CoarseElement::Bubble,
        CoarseElement::Trilinear,
    ];
    for k in if table { &kinds[..] } else { &kinds[..1] } {
        for level in 0..4 {
            let mut s = v.scene.clone();
            s.model.levels = level;
            s.model.coarse = *k;
            let t = measure::Timing {
                settle: 0,
                measure: 1,
            };
            let m = measure::measure(&s, &Exec::Cpu, t, 0).unwrap();
            assert!(m.solve_error.is_none(), "{:?}", m.solve_error);
            let (e, _) = measure::errors(&m.probes, &an);
            eprintln!("three-material bar scene, {k:?} level {level}: error {e:.3e}");
            if *k == CoarseElement::PlaneHats {
                assert!(e < 0.05, "level {level}: {e}");
            }
        }
    }
}

/// The three-material bar on a grid aligned with it, clamped on the face
/// x = 0 only: every probe within 5 % of the analytic solution at every level
/// with the default plane hats (9.0 % at level 2 and 13.5 % at level 3 when
/// probes read the trilinear corner field, which cannot show the kink at a
/// material interface inside a cell). `HEXFEM_COARSE_TABLE=1` prints every
/// kind and probe.
#[test]
fn bar_aligned_within_5_percent_at_every_level() {
    use voxframe::fem::Load;
    let table = std::env::var("HEXFEM_COARSE_TABLE").is_ok();
    let young = |x: f64| {
        if x < 0.1 {
            1e5
        } else if x < 0.2 {
            1e6
        } else {
            2e5
        }
    };
    let mut g = VoxelGrid::empty([30, 3, 3], 0.01, [0.0; 3]);
    for i in 0..g.len() {
        let x = g.centre(i)[0];
        g.set(
            i,
            Material {
                density: 1000.0,
                young: young(x),
                poisson: 0.0,
            },
            1,
        );
    }
    let compl = |x: f64| {
        (0..4000)
            .map(|i| 1.0 / young((i as f64 + 0.5) * x / 4000.0) * x / 4000.0)
            .sum::<f64>()
    };
    let sigma = 0.09 / (0.03 * 0.03);
    let kinds = [
        CoarseElement::PlaneHats,
        CoarseElement::Bubble,
        CoarseElement::Trilinear,
    ];
    for k in if table { &kinds[..] } else { &kinds[..1] } {
        for level in 0..4 {
            let p = HexParams {
                levels: level,
                coarse: *k,
                gravity: [0.0; 3],
                fixed: vec![Region::Box {
                    min: [-1.0; 3],
                    max: [1e-9, 1.0, 1.0],
                }],
                loads: vec![Load {
                    min: [0.29, -1.0, -1.0],
                    max: [0.3, 1.0, 1.0],
                    force: [0.09, 0.0, 0.0],
                }],
                ..Default::default()
            };
            let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
            m.solve_static().unwrap();
            let (mut worst, mut corners) = (0.0f64, 0.0f64);
            for x in [0.05, 0.1, 0.15, 0.2, 0.25, 0.28] {
                let p = [x, 0.015, 0.015];
                let d = m.probe(p).unwrap()[0];
                // The trilinear corner field alone (what probes read before).
                let (e, w) = m.locate(p).unwrap();
                let nodes = m.topology().elements[e].nodes;
                let dc: f64 = (0..8).map(|k| w[k] * m.u[3 * nodes[k] as usize]).sum();
                if table {
                    eprintln!(
                        "    x {x}: {d:.4e} (corners {dc:.4e}) vs {:.4e}",
                        sigma * compl(x)
                    );
                }
                worst = worst.max((d / (sigma * compl(x)) - 1.0).abs());
                corners = corners.max((dc / (sigma * compl(x)) - 1.0).abs());
            }
            eprintln!(
                "aligned bar {k:?} level {level}: worst probe {:.2} % (corner field {:.2} %)",
                100.0 * worst,
                100.0 * corners
            );
            if *k == CoarseElement::PlaneHats {
                assert!(worst < 0.05, "level {level}: {worst}");
            }
        }
    }
}

/// With `HEXFEM_COARSE_TABLE=1`: `tests/fem_plate.rs`'s plate at level 3, every
/// kind (`HEXFEM_STEPS=n` load steps), where the incompatible modes stall the
/// static Newton at contrast 1e6 in one load step.
#[test]
fn table_plate_level3() {
    if std::env::var("HEXFEM_COARSE_TABLE").is_err() {
        return;
    }
    let h = 1e-3;
    for contrast in [1e4, 1e6] {
        let g = voxframe::bench::fixtures::contrast_plate(contrast);
        let face = voxframe::scene::Load {
            region: voxframe::scene::Region::Box {
                min: [0.048 - 1e-6, -1.0, -1.0],
                max: [0.048 + 1e-6, 1.0, 1.0],
            },
            force: [5e3 * 12.0 * 2.0 * h * h, 0.0, 0.0],
        };
        for k in [
            CoarseElement::Trilinear,
            CoarseElement::Bubble,
            CoarseElement::PlaneHats,
        ] {
            let p = HexParams {
                levels: 3,
                coarse: k,
                gravity: [0.0; 3],
                fixed: vec![Region::Box {
                    min: [-1.0; 3],
                    max: [1e-6, 1.0, 1.0],
                }],
                node_forces: face.node_forces(&g).unwrap(),
                ..Default::default()
            };
            let mut p = p;
            if let Ok(s) = std::env::var("HEXFEM_STEPS") {
                p.statics.load_steps = s.parse().unwrap();
            }
            let mut m = HexModel::build(&Exec::Cpu, &g, &p).unwrap();
            let r = m.solve_static();
            let d = m.probe([0.048, 0.006, 0.001]).unwrap()[0];
            eprintln!(
                "plate {contrast:e} L3 {k:?}: end {d:.5e} {:?}",
                r.map(|r| (r.newton_iterations, r.residual))
            );
        }
    }
}

/// Patch test per element, full and partial cells: on a homogeneous block whose
/// cells do not align with its faces, `K u = K_tri u` for an affine corner field
/// `u` (the Taylor-shifted modes take no work from a constant stress), so the
/// coarse levels reproduce constant strain as the trilinear cells do.
#[test]
fn coarse_elements_pass_the_patch_test() {
    let g = block([13, 10, 9], 0.01, 1e6);
    let a = [
        [2e-3, 1e-3, -5e-4],
        [3e-4, -1e-3, 7e-4],
        [-2e-4, 6e-4, 1.5e-3],
    ];
    for level in 1..4 {
        let build = |coarse| model(&g, level, coarse);
        let mt = build(CoarseElement::Trilinear);
        for kind in [CoarseElement::Bubble, CoarseElement::PlaneHats] {
            let m = build(kind);
            let mut worst = 0.0f64;
            for e in 0..m.element_count() {
                let mut w = [0.0; 24];
                for n in 0..8 {
                    let x = voxframe::fem::hex::corner(n).map(|c| c * m.size);
                    for r in 0..3 {
                        w[3 * n + r] = (0..3).map(|c| a[r][c] * x[c]).sum::<f64>();
                    }
                }
                let prod = |k: &[f64]| -> Vec<f64> {
                    (0..24)
                        .map(|r| (0..24).map(|c| k[r * 24 + c] * w[c]).sum())
                        .collect()
                };
                let ki = prod(&m.matrices.stiffness[e * 576..(e + 1) * 576]);
                let kt = prod(&mt.matrices.stiffness[e * 576..(e + 1) * 576]);
                let scale = kt.iter().fold(0.0f64, |s, v| s.max(v.abs()));
                let diff = ki
                    .iter()
                    .zip(&kt)
                    .fold(0.0f64, |s, (x, y)| s.max((x - y).abs()));
                worst = worst.max(diff / scale);
            }
            eprintln!(
                "patch level {level} {kind:?}: max |K u − K_tri u| / max |K_tri u| = {worst:.1e}"
            );
            assert!(worst < 1e-10, "level {level} {kind:?}: {worst:e}");
        }
    }
}
