//! GPU vs CPU for the primitives: reductions and the exclusive scan, at sizes that
//! are not powers of two and span many workgroups (and the 2-D dispatch path).

mod common;
use common::{gpu, Rng};
use voxframe::gpu::buffer;
use voxframe::prim::reduce::{reduce_cpu, Op, Reduce};
use voxframe::prim::scan::{scan_cpu, Scan};

#[test]
fn reductions_match_cpu() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(7);
    for &n in &[1usize, 3, 511, 513, 1000, 262_145, 1_000_003] {
        let x: Vec<f32> = (0..n)
            .map(|_| (rng.next_f64() * 2.0 - 0.5) as f32)
            .collect();
        let input = buffer::storage(&gpu, "x", &x);
        for op in [Op::Sum, Op::Max, Op::Min, Op::MinPositive] {
            let r = Reduce::new(&gpu, &input, n as u32, op)
                .unwrap()
                .run(&gpu)
                .unwrap() as f64;
            let c = reduce_cpu(&x, op);
            // Max/min are exact; the f32 pairwise sum has error ~ log2(n) ulps of
            // the running sums, bounded here by 1e-5 of the sum of |x|.
            let tol = match op {
                Op::Sum => 1e-5 * x.iter().map(|v| v.abs() as f64).sum::<f64>(),
                _ => 0.0,
            };
            assert!(
                r == c || (r - c).abs() <= tol,
                "n={n} {op:?}: gpu {r} cpu {c}"
            );
        }
    }
}

#[test]
fn scan_matches_cpu_exactly() {
    let Some(gpu) = gpu() else { return };
    let mut rng = Rng(11);
    // 512*512+1 needs three levels; 40M/512 > 65535 groups exercises the 2-D grid.
    for &n in &[1usize, 2, 511, 512, 513, 9_999, 262_145, 33_553_927] {
        let x: Vec<u32> = (0..n).map(|_| (rng.next_f64() * 4.0) as u32).collect();
        let input = buffer::storage(&gpu, "x", &x);
        let (g, total) = Scan::new(&gpu, &input, n as u32)
            .unwrap()
            .run(&gpu)
            .unwrap();
        let (c, ctotal) = scan_cpu(&x);
        assert_eq!(total, ctotal, "n={n} total");
        if let Some(k) = (0..n).find(|&k| g[k] != c[k]) {
            panic!("n={n}: first mismatch at {k}: gpu {} cpu {}", g[k], c[k]);
        }
    }
}
