//! The speed-vs-error picture, drawn into an RGB buffer: one log-log panel per
//! scene (x: ms per step, y: relative L2 error), one colour per curve (model
//! family and backend), points of a curve joined in order of cost, the Pareto
//! front (no other configuration is both faster and more accurate) ringed in
//! black and joined by a dashed staircase; a legend panel names the colours.

use super::font;
use super::Entry;
use crate::error::Result;
use std::path::Path;

/// Errors at or above this (a diverged solve that did not say so) are counted
/// in the panel's corner instead of squashing the axis.
pub const OFF_SCALE: f64 = 10.0;

/// An RGB canvas.
pub struct Canvas {
    pub w: usize,
    pub h: usize,
    pub rgb: Vec<u8>,
}

const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [23, 190, 207],
];

impl Canvas {
    pub fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            rgb: vec![255; w * h * 3],
        }
    }
    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = 3 * (y as usize * self.w + x as usize);
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }
    /// Bresenham line; `dash` > 0 draws `dash` pixels on, `dash` off.
    pub fn line(&mut self, (x0, y0): (i64, i64), (x1, y1): (i64, i64), c: [u8; 3], dash: usize) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err, mut k) = (x0, y0, dx + dy, 0usize);
        loop {
            if dash == 0 || (k / dash) % 2 == 0 {
                self.set(x, y, c);
            }
            k += 1;
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }
    pub fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: [u8; 3]) {
        for j in y..y + h {
            for i in x..x + w {
                self.set(i, j, c);
            }
        }
    }
    pub fn ring(&mut self, cx: i64, cy: i64, r: f64, c: [u8; 3]) {
        let n = (8.0 * r) as usize;
        for k in 0..n {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            self.set(
                cx + (r * a.cos()).round() as i64,
                cy + (r * a.sin()).round() as i64,
                c,
            );
        }
    }
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: usize, c: [u8; 3]) {
        for (n, ch) in s.chars().enumerate() {
            let g = font::glyph(ch);
            let ox = x + (n * font::advance(scale)) as i64;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (1 << (4 - col)) != 0 {
                        self.rect(
                            ox + (col * scale) as i64,
                            y + (row * scale) as i64,
                            scale as i64,
                            scale as i64,
                            c,
                        );
                    }
                }
            }
        }
    }
}

/// Indices of the Pareto-optimal points (minimise both coordinates).
pub fn pareto(points: &[(f64, f64)]) -> Vec<usize> {
    (0..points.len())
        .filter(|&i| {
            !(0..points.len()).any(|j| {
                j != i
                    && points[j].0 <= points[i].0
                    && points[j].1 <= points[i].1
                    && (points[j].0 < points[i].0 || points[j].1 < points[i].1)
            })
        })
        .collect()
}

fn decades(lo: f64, hi: f64) -> (i32, i32) {
    let a = lo.log10().floor() as i32;
    let mut b = hi.log10().ceil() as i32;
    if b <= a {
        b = a + 1;
    }
    (a, b)
}

/// Draws one scene's panel at (`ox`, `oy`) of size `pw` × `ph`.
fn panel(
    c: &mut Canvas,
    ox: i64,
    oy: i64,
    pw: i64,
    ph: i64,
    title: &str,
    entries: &[&Entry],
    curves: &[String],
) {
    let (l, r, t, b) = (62, 12, 22, 34);
    let (x0, y0, x1, y1) = (ox + l, oy + t, ox + pw - r, oy + ph - b);
    let black = [0, 0, 0];
    let grey = [215, 215, 215];
    c.text(ox + l, oy + 6, title, 2, black);
    let pts: Vec<&Entry> = entries
        .iter()
        .copied()
        .filter(|e| e.ms_per_step > 0.0 && e.error_l2 > 0.0 && e.error_l2 < OFF_SCALE)
        .collect();
    let off = entries
        .iter()
        .filter(|e| e.error_l2 >= OFF_SCALE || (e.ms_per_step > 0.0 && e.error_l2.is_nan()))
        .count();
    if off > 0 {
        c.text(
            x1 - 200,
            oy + 8,
            &format!("{off} failed or off scale"),
            1,
            [200, 0, 0],
        );
    }
    c.line((x0, y1), (x1, y1), black, 0);
    c.line((x0, y0), (x0, y1), black, 0);
    if pts.is_empty() {
        c.text(x0 + 10, y0 + 20, "no finite points", 1, black);
        return;
    }
    let fold = |f: fn(&Entry) -> f64| {
        pts.iter()
            .map(|e| f(e))
            .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)))
    };
    let (xa, xb) = decades(fold(|e| e.ms_per_step).0, fold(|e| e.ms_per_step).1);
    let (ya, yb) = decades(fold(|e| e.error_l2).0, fold(|e| e.error_l2).1);
    let px = |ms: f64| {
        x0 + ((ms.log10() - xa as f64) / (xb - xa) as f64 * (x1 - x0) as f64).round() as i64
    };
    let py = |er: f64| {
        y1 - ((er.log10() - ya as f64) / (yb - ya) as f64 * (y1 - y0) as f64).round() as i64
    };
    for d in xa..=xb {
        let x = px(10f64.powi(d));
        c.line((x, y0), (x, y1 - 1), grey, 0);
        c.line((x, y1), (x, y1 + 4), black, 0);
        let s = format!("1e{d}");
        c.text(x - (s.len() as i64 * 3), y1 + 8, &s, 1, black);
    }
    for d in ya..=yb {
        let y = py(10f64.powi(d));
        c.line((x0 + 1, y), (x1, y), grey, 0);
        c.line((x0 - 4, y), (x0, y), black, 0);
        let s = format!("1e{d}");
        c.text(x0 - 8 - 6 * s.len() as i64, y - 3, &s, 1, black);
    }
    c.text(x1 - 66, y1 + 20, "ms / step", 1, black);
    c.text(ox + 4, y1 + 20, "y: rel. L2 error", 1, black);
    for (k, name) in curves.iter().enumerate() {
        let col = PALETTE[k % PALETTE.len()];
        let mut mine: Vec<&Entry> = pts.iter().copied().filter(|e| &e.curve == name).collect();
        mine.sort_by(|a, b| a.ms_per_step.total_cmp(&b.ms_per_step));
        for w in mine.windows(2) {
            c.line(
                (px(w[0].ms_per_step), py(w[0].error_l2)),
                (px(w[1].ms_per_step), py(w[1].error_l2)),
                col,
                0,
            );
        }
        for e in &mine {
            c.rect(px(e.ms_per_step) - 3, py(e.error_l2) - 3, 7, 7, col);
        }
    }
    let xy: Vec<(f64, f64)> = pts.iter().map(|e| (e.ms_per_step, e.error_l2)).collect();
    let mut front = pareto(&xy);
    front.sort_by(|&a, &b| xy[a].0.total_cmp(&xy[b].0));
    for w in front.windows(2) {
        let (a, b) = (xy[w[0]], xy[w[1]]);
        c.line((px(a.0), py(a.1)), (px(b.0), py(a.1)), black, 3);
        c.line((px(b.0), py(a.1)), (px(b.0), py(b.1)), black, 3);
    }
    for &i in &front {
        c.ring(px(xy[i].0), py(xy[i].1), 6.0, black);
        c.ring(px(xy[i].0), py(xy[i].1), 7.0, black);
    }
}

/// Writes the picture: a 2-column grid of scene panels and a legend.
pub fn write(path: &Path, entries: &[Entry], adapter: &str) -> Result<()> {
    let mut scenes: Vec<String> = Vec::new();
    let mut curves: Vec<String> = Vec::new();
    for e in entries {
        if !scenes.contains(&e.scene) {
            scenes.push(e.scene.clone());
        }
        if !curves.contains(&e.curve) {
            curves.push(e.curve.clone());
        }
    }
    let (pw, ph) = (520i64, 380i64);
    let rows = (scenes.len() + 2) / 2;
    let mut c = Canvas::new(2 * pw as usize, rows * ph as usize);
    for (k, s) in scenes.iter().enumerate() {
        let mine: Vec<&Entry> = entries.iter().filter(|e| &e.scene == s).collect();
        panel(
            &mut c,
            (k % 2) as i64 * pw,
            (k / 2) as i64 * ph,
            pw,
            ph,
            s,
            &mine,
            &curves,
        );
    }
    let k = scenes.len();
    let (lx, ly) = ((k % 2) as i64 * pw + 30, (k / 2) as i64 * ph + 30);
    c.text(lx, ly, "legend", 2, [0, 0, 0]);
    for (i, name) in curves.iter().enumerate() {
        let y = ly + 30 + 22 * i as i64;
        c.rect(lx, y, 14, 14, PALETTE[i % PALETTE.len()]);
        c.text(lx + 22, y, name, 2, [0, 0, 0]);
    }
    let y = ly + 40 + 22 * curves.len() as i64;
    c.ring(lx + 7, y + 7, 6.0, [0, 0, 0]);
    c.text(lx + 22, y + 4, "pareto front (dashed)", 1, [0, 0, 0]);
    let mut ad = adapter.to_string();
    ad.truncate(70);
    c.text(lx, y + 26, &ad, 1, [60, 60, 60]);
    c.text(
        lx,
        y + 40,
        "error vs finest hexfem or analytic",
        1,
        [60, 60, 60],
    );
    crate::render::slices::write_rgb(path, c.w, c.h, &c.rgb)
}
