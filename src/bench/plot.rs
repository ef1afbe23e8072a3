//! The speed-vs-error picture, drawn with `plotters` into an RGB buffer (bitmap
//! backend) and written as PNG: one log-log panel per scene (x: ms per step, y:
//! relative L2 error), one colour per curve (model family and backend), points
//! of a curve joined in order of cost, the Pareto front (no other configuration
//! is both faster and more accurate) ringed in black and joined by a dashed
//! staircase; a legend panel names the colours. Text uses DejaVu Sans Mono
//! (`assets/fonts`, Bitstream Vera licence), bundled and registered at run
//! time, so no system font is needed.

use super::Entry;
use crate::error::{Error, Result};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::Path;

/// Errors at or above this (a diverged solve that did not say so) are counted
/// in the panel's corner instead of squashing the axis.
pub const OFF_SCALE: f64 = 10.0;

const FONT: &str = "voxframe-sans";
static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSansMono.ttf");

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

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

/// Whole decades around `[lo, hi]`, at least one.
fn decades(lo: f64, hi: f64) -> (f64, f64) {
    let a = lo.log10().floor();
    let b = hi.log10().ceil().max(a + 1.0);
    (10f64.powf(a), 10f64.powf(b))
}

fn font(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().color(&BLACK)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;
type Drawn = std::result::Result<(), String>;

/// Draws one scene's panel.
fn panel(area: &Area, title: &str, entries: &[&Entry], curves: &[String]) -> Drawn {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let pts: Vec<&Entry> = entries
        .iter()
        .copied()
        .filter(|e| e.ms_per_step > 0.0 && e.error_l2 > 0.0 && e.error_l2 < OFF_SCALE)
        .collect();
    let off = entries
        .iter()
        .filter(|e| e.error_l2 >= OFF_SCALE || (e.ms_per_step > 0.0 && e.error_l2.is_nan()))
        .count();
    let (w, _) = area.dim_in_pixel();
    if off > 0 {
        let red = font(13).color(&RGBColor(200, 0, 0));
        let msg = format!("{off} failed or off scale");
        area.draw_text(&msg, &red, (w as i32 - 190, 8))
            .map_err(|x| e(&x))?;
    }
    if pts.is_empty() {
        area.draw_text(title, &font(18), (60, 6))
            .map_err(|x| e(&x))?;
        area.draw_text("no finite points", &font(14), (70, 40))
            .map_err(|x| e(&x))?;
        return Ok(());
    }
    let range = |f: fn(&Entry) -> f64| {
        let (lo, hi) = pts
            .iter()
            .map(|e| f(e))
            .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
        decades(lo, hi)
    };
    let (xa, xb) = range(|e| e.ms_per_step);
    let (ya, yb) = range(|e| e.error_l2);
    let mut chart = ChartBuilder::on(area)
        .caption(title, font(18))
        .margin(8)
        .x_label_area_size(36)
        .y_label_area_size(58)
        .build_cartesian_2d((xa..xb).log_scale(), (ya..yb).log_scale())
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .x_desc("ms / step")
        .y_desc("rel. L2 error")
        .label_style(font(12))
        .axis_desc_style(font(13))
        .x_label_formatter(&|v| format!("{v:.0e}"))
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(|x| e(&x))?;
    for (k, name) in curves.iter().enumerate() {
        let col = PALETTE[k % PALETTE.len()];
        let mut mine: Vec<(f64, f64)> = pts
            .iter()
            .filter(|e| &e.curve == name)
            .map(|e| (e.ms_per_step, e.error_l2))
            .collect();
        mine.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(mine.iter().copied(), col.stroke_width(2)))
            .map_err(|x| e(&x))?;
        chart
            .draw_series(mine.iter().map(|&p| Circle::new(p, 4, col.filled())))
            .map_err(|x| e(&x))?;
    }
    let xy: Vec<(f64, f64)> = pts.iter().map(|e| (e.ms_per_step, e.error_l2)).collect();
    let mut front = pareto(&xy);
    front.sort_by(|&a, &b| xy[a].0.total_cmp(&xy[b].0));
    let mut stairs = Vec::new();
    for w in front.windows(2) {
        let (a, b) = (xy[w[0]], xy[w[1]]);
        stairs.extend([a, (b.0, a.1)]);
    }
    if let Some(&last) = front.last() {
        stairs.push(xy[last]);
    }
    chart
        .draw_series(DashedLineSeries::new(stairs, 6, 4, BLACK.stroke_width(1)))
        .map_err(|x| e(&x))?;
    chart
        .draw_series(
            front
                .iter()
                .map(|&i| Circle::new(xy[i], 7, BLACK.stroke_width(2))),
        )
        .map_err(|x| e(&x))?;
    Ok(())
}

/// The legend panel: curve colours, the front's marker, the adapter.
fn legend(area: &Area, curves: &[String], adapter: &str) -> Drawn {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (lx, ly) = (30, 30);
    area.draw_text("legend", &font(18), (lx, ly))
        .map_err(|x| e(&x))?;
    for (i, name) in curves.iter().enumerate() {
        let y = ly + 32 + 22 * i as i32;
        let col = PALETTE[i % PALETTE.len()];
        area.draw(&Rectangle::new([(lx, y), (lx + 14, y + 14)], col.filled()))
            .map_err(|x| e(&x))?;
        area.draw_text(name, &font(15), (lx + 22, y))
            .map_err(|x| e(&x))?;
    }
    let y = ly + 42 + 22 * curves.len() as i32;
    area.draw(&Circle::new((lx + 7, y + 7), 7, BLACK.stroke_width(2)))
        .map_err(|x| e(&x))?;
    area.draw_text("pareto front (dashed)", &font(13), (lx + 22, y + 1))
        .map_err(|x| e(&x))?;
    let grey = font(12).color(&RGBColor(60, 60, 60));
    let ad: String = adapter.chars().take(70).collect();
    area.draw_text(&ad, &grey, (lx, y + 26))
        .map_err(|x| e(&x))?;
    area.draw_text("error vs finest hexfem or analytic", &grey, (lx, y + 42))
        .map_err(|x| e(&x))?;
    Ok(())
}

/// Draws the picture into an RGB buffer of `w` × `h`: a 2-column grid of scene
/// panels and a legend.
pub fn draw(entries: &[Entry], adapter: &str) -> std::result::Result<(u32, u32, Vec<u8>), String> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    if !REGISTERED.get_or_init(|| register_font(FONT, FontStyle::Normal, FONT_BYTES).is_ok()) {
        return Err("the bundled font does not load".into());
    }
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
    let (pw, ph) = (520u32, 380u32);
    let rows = (scenes.len() + 2) / 2;
    let (w, h) = (2 * pw, rows as u32 * ph);
    let mut rgb = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let cells = root.split_evenly((rows, 2));
        for (k, s) in scenes.iter().enumerate() {
            let mine: Vec<&Entry> = entries.iter().filter(|e| &e.scene == s).collect();
            panel(&cells[k], s, &mine, &curves)?;
        }
        legend(&cells[scenes.len()], &curves, adapter)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok((w, h, rgb))
}

/// Writes the picture as a PNG (through [`crate::io::write_atomic`]).
pub fn write(path: &Path, entries: &[Entry], adapter: &str) -> Result<()> {
    let (w, h, rgb) = draw(entries, adapter).map_err(|e| Error::io(path, e))?;
    crate::render::slices::write_rgb(path, w as usize, h as usize, &rgb)
}
