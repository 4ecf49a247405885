//! Figures: paths in pixel coordinates, and a trajectory's path, speed and acceleration
//! over time. PNG files are written atomically (temporary file, then rename).

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;

use crate::{Error, Trajectory};

/// DejaVu Sans Mono (Bitstream Vera licence, `assets/DejaVu-LICENSE.txt`), embedded so
/// figures render the same on any machine, with no system font lookup.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSansMono.ttf");

/// Registers the embedded font as plotters' "sans-serif"; idempotent. Call before drawing
/// text with plotters from outside this module.
pub fn register_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        // The bytes are a valid TrueType font, so this cannot fail at run time.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One curve of a path panel.
#[derive(Clone, Debug)]
pub struct Curve {
    /// Legend text.
    pub label: String,
    /// Points (x right, y down).
    pub points: Vec<[f64; 2]>,
    /// RGB colour.
    pub color: (u8, u8, u8),
    /// Mark the first point (the pen's start).
    pub mark_start: bool,
}

/// The first two coordinates of each row of an n × d point matrix, for a [`Curve`].
pub fn xy_points(m: &nalgebra::DMatrix<f64>) -> Vec<[f64; 2]> {
    (0..m.nrows()).map(|i| [m[(i, 0)], m[(i, 1)]]).collect()
}

/// A titled panel of curves drawn in image coordinates (y down, equal axes).
#[derive(Clone, Debug)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Curves, drawn in order.
    pub curves: Vec<Curve>,
    /// Draw y growing downwards, as in images (false for plane coordinates).
    pub y_down: bool,
}

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::Plot(e.to_string())
}

/// Renders into memory, encodes the PNG with `image` (not plotters' own encoder, which would
/// bring a second version of `image`) and writes it atomically (`files::write_atomic`).
fn atomic_png(
    out: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> Result<(), Error>,
) -> Result<(), Error> {
    register_font();
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        draw(&root)?;
        root.present().map_err(|e| plot_err(format!("{}: {e}", out.display())))?;
    }
    let mut png = Vec::new();
    // Paeth for every row, not the encoder's default adaptive choice (which tries all five
    // filters on each row): on a 960×504 overlay 1.3 ms against 6.2 ms, the file 2 % larger.
    let (fast, paeth) = (image::codecs::png::CompressionType::Fast, image::codecs::png::FilterType::Paeth);
    let encoder = image::codecs::png::PngEncoder::new_with_quality(&mut png, fast, paeth);
    image::ImageEncoder::write_image(encoder, &rgb, size.0, size.1, image::ExtendedColorType::Rgb8).map_err(|e| plot_err(format!("{}: {e}", out.display())))?;
    files::write_atomic(out, &png).map_err(plot_err)
}

/// Draws `panels` side by side, each `cell` pixels square, into the PNG file `out`.
pub fn paths_png(out: &Path, panels: &[Panel], cell: u32) -> Result<(), Error> {
    let cols = panels.len().max(1) as u32;
    atomic_png(out, (cell * cols, cell + 40), |root| {
        let areas = root.split_evenly((1, cols as usize));
        for (panel, area) in panels.iter().zip(areas) {
            draw_paths(&area, panel)?;
        }
        Ok(())
    })
}

fn draw_paths(area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>, panel: &Panel) -> Result<(), Error> {
    let all = panel.curves.iter().flat_map(|c| c.points.iter());
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in all {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if !lo[0].is_finite() {
        (lo, hi) = ([0.0; 2], [1.0; 2]);
    }
    // Equal axes: a square window around the data.
    let half = (0.55 * (hi[0] - lo[0]).max(hi[1] - lo[1])).max(1e-9);
    let c = [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1])];
    let y_range = if panel.y_down { (c[1] + half)..(c[1] - half) } else { (c[1] - half)..(c[1] + half) };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(22)
        .y_label_area_size(40)
        .build_cartesian_2d(c[0] - half..c[0] + half, y_range)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .light_line_style(WHITE)
        .label_style(("sans-serif", 11))
        .x_label_formatter(&|v| tick(*v))
        .y_label_formatter(&|v| tick(*v))
        .draw()
        .map_err(plot_err)?;
    for curve in &panel.curves {
        let color = RGBColor(curve.color.0, curve.color.1, curve.color.2);
        let series = chart.draw_series(LineSeries::new(curve.points.iter().map(|p| (p[0], p[1])), color.stroke_width(2))).map_err(plot_err)?;
        // A curve without a label (a further piece of one already named) has no legend entry.
        if !curve.label.is_empty() {
            series.label(curve.label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
        }
        if let (true, Some(p)) = (curve.mark_start, curve.points.first()) {
            chart.draw_series(std::iter::once(Circle::new((p[0], p[1]), 4, color.filled()))).map_err(plot_err)?;
            chart.draw_series(arrowheads(&curve.points).into_iter().map(|a| PathElement::new(a, color.stroke_width(2)))).map_err(plot_err)?;
        }
    }
    chart.configure_series_labels().label_font(("sans-serif", 11)).background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(plot_err)?;
    Ok(())
}

/// A grayscale image with curves drawn over it in its pixel coordinates (x right, y down,
/// origin at the top-left corner of the top-left pixel).
#[derive(Clone, Debug)]
pub struct ImagePanel {
    /// Title above the panel.
    pub title: String,
    /// Image width in pixels.
    pub width: usize,
    /// Image height in pixels.
    pub height: usize,
    /// Row-major gray values, `width × height`.
    pub pixels: Vec<u8>,
    /// Curves, drawn in order over the image.
    pub curves: Vec<Curve>,
}

/// Draws `panels` in a grid of `cols` columns, each cell `cell` pixels wide and as tall as the
/// tallest panel's shape needs, into the PNG `out`, every image in its own aspect.
/// Each screen pixel shows the maximum of the image pixels under it, so thin bright strokes
/// survive the reduction of an image larger than the cell.
pub fn image_grid_png(out: &Path, panels: &[ImagePanel], cols: usize, cell: u32) -> Result<(), Error> {
    let cols = cols.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(cols).max(1);
    // Cells as tall as the tallest panel's shape needs at this width (a row of 480×320
    // photos gets 320 px under its titles, not a square); a panel of another shape is
    // letterboxed in its cell.
    let tallest = panels.iter().map(|p| p.height as f64 / p.width.max(1) as f64).fold(0.0, f64::max).clamp(0.1, 10.0);
    let height = (cell as f64 * tallest).round() as u32;
    atomic_png(out, (cell * cols as u32, (height + 24) * rows as u32), |root| {
        for (panel, area) in panels.iter().zip(root.split_evenly((rows, cols))) {
            draw_image_panel(&area, panel)?;
        }
        Ok(())
    })
}

/// `panel`'s image at `size` (width, height) screen pixels: each screen pixel takes the
/// maximum of the image pixels under it (at least the one its top-left corner falls in).
fn screen_pixels(panel: &ImagePanel, size: (usize, usize)) -> Vec<u8> {
    let (w, h) = (panel.width, panel.height);
    let span = |t: usize, n: usize, of: usize| {
        let a = (t * n / of).min(n - 1);
        a..((t + 1) * n / of).clamp(a + 1, n)
    };
    // The columns' spans once, not once per screen pixel (a 480 px cell is a quarter of a
    // million screen pixels); every span holds at least one pixel, so the maximum starts at 0.
    // Per screen row, the rows under it are reduced to one line first, then each column span
    // of that line; a screen row under the same image rows as the one before is a copy.
    let col_spans: Vec<std::ops::Range<usize>> = (0..size.0).map(|tx| span(tx, w, size.0)).collect();
    let mut out = Vec::with_capacity(size.0 * size.1);
    let mut line = vec![0u8; w];
    let mut previous = None;
    for ty in 0..size.1 {
        let rows = span(ty, h, size.1);
        if previous.as_ref() == Some(&rows) {
            out.extend_from_within(out.len() - size.0..);
            continue;
        }
        line.fill(0);
        for row in panel.pixels[rows.start * w..rows.end * w].chunks_exact(w) {
            line.iter_mut().zip(row).for_each(|(m, &v)| *m = (*m).max(v));
        }
        out.extend(col_spans.iter().map(|cols| line[cols.clone()].iter().fold(0u8, |m, &v| m.max(v))));
        previous = Some(rows);
    }
    out
}

fn draw_image_panel(area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>, panel: &ImagePanel) -> Result<(), Error> {
    let (w, h) = (panel.width, panel.height);
    if panel.pixels.len() != w * h || w * h == 0 {
        return Err(plot_err(format!("panel {:?}: {} pixels for a {w}×{h} image", panel.title, panel.pixels.len())));
    }
    // The image keeps its shape: the plotting area is the largest of the image's aspect that
    // fits under the title, centred (a 480×320 photo was stretched to the square cell).
    let below = area.titled(&panel.title, ("sans-serif", 14)).map_err(plot_err)?;
    let (aw, ah) = below.dim_in_pixel();
    let (fw, fh) = (aw.saturating_sub(8) as f64, ah.saturating_sub(8) as f64);
    let scale = (fw / w as f64).min(fh / h as f64);
    let (mx, my) = (((fw - scale * w as f64) / 2.0) as u32, ((fh - scale * h as f64) / 2.0) as u32);
    let mut chart = ChartBuilder::on(&below)
        .margin_left(4 + mx)
        .margin_right(4 + mx)
        .margin_top(4 + my)
        .margin_bottom(4 + my)
        .build_cartesian_2d(0.0..w as f64, h as f64..0.0)
        .map_err(plot_err)?;
    let (xs, ys) = chart.plotting_area().get_pixel_range();
    let size = ((xs.end - xs.start).max(1) as usize, (ys.end - ys.start).max(1) as usize);
    let rgb = screen_pixels(panel, size).iter().flat_map(|&v| [v; 3]).collect();
    // One bitmap at the plotting area's own resolution: drawing the image as one rectangle per
    // pixel block took most of a 200 px photo's overlay.
    let bitmap = BitMapElement::with_owned_buffer((0.0, 0.0), (size.0 as u32, size.1 as u32), rgb).ok_or_else(|| plot_err("image panel buffer"))?;
    chart.draw_series(std::iter::once(bitmap)).map_err(plot_err)?;
    for curve in &panel.curves {
        let color = RGBColor(curve.color.0, curve.color.1, curve.color.2);
        chart.draw_series(LineSeries::new(curve.points.iter().map(|p| (p[0], p[1])), color.stroke_width(2))).map_err(plot_err)?;
        if let (true, Some(p)) = (curve.mark_start, curve.points.first()) {
            chart.draw_series(std::iter::once(Circle::new((p[0], p[1]), 4, color.filled()))).map_err(plot_err)?;
            chart.draw_series(arrowheads(&curve.points).into_iter().map(|a| PathElement::new(a, color.stroke_width(2)))).map_err(plot_err)?;
        }
    }
    Ok(())
}

/// Arrowheads showing the direction of travel at a quarter and three quarters of the way
/// along `points` (by index): two strokes 25° either side of the backward direction, 8 % of
/// the path's extent long.
pub fn arrowheads(points: &[[f64; 2]]) -> Vec<Vec<(f64, f64)>> {
    let n = points.len();
    if n < 8 {
        return Vec::new();
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for k in 0..2 {
            (lo[k], hi[k]) = (lo[k].min(p[k]), hi[k].max(p[k]));
        }
    }
    let size = 0.08 * (hi[0] - lo[0]).hypot(hi[1] - lo[1]);
    let step = (n / 50).max(1);
    [n / 4, 3 * n / 4]
        .iter()
        .filter_map(|&i| {
            let (a, b) = (points[i.saturating_sub(step)], points[(i + step).min(n - 1)]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            (len > 1e-12 && size > 0.0).then(|| {
                let back = (-dx / len, -dy / len);
                let tip = (points[i][0], points[i][1]);
                let side = |angle: f64| {
                    let (c, s) = (angle.cos(), angle.sin());
                    (tip.0 + size * (c * back.0 - s * back.1), tip.1 + size * (s * back.0 + c * back.1))
                };
                vec![side(25f64.to_radians()), tip, side(-25f64.to_radians())]
            })
        })
        .collect()
}

/// Tick labels with as few digits as the value needs (plotters' default of one decimal
/// more than the step is noisy at pixel scale).
fn tick(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.to_string() }
}

/// Writes the path, the speed `‖ẏ‖` and the acceleration `‖ÿ‖` over time of a
/// trajectory (2-D or 3-D; a 3-D path is drawn in its first two coordinates).
/// Trajectories in metres are drawn in millimetres.
pub fn trajectory_png(out: &Path, trajectory: &Trajectory) -> Result<(), Error> {
    let (u, k) = match trajectory.unit {
        crate::Unit::M => ("mm", 1000.0),
        crate::Unit::Px => ("px", 1.0),
    };
    let path: Vec<[f64; 2]> = (0..trajectory.len()).map(|i| [k * trajectory.position[(i, 0)], k * trajectory.position[(i, 1)]]).collect();
    let norm = |m: &nalgebra::DMatrix<f64>| -> Vec<(f64, f64)> { (0..m.nrows()).map(|i| (trajectory.t[i], k * m.row(i).norm())).collect() };
    let (speed, accel) = (norm(&trajectory.velocity), norm(&trajectory.acceleration));
    atomic_png(out, (1200, 420), |root| {
        let areas = root.split_evenly((1, 3));
        let panel = Panel { title: format!("path [{u}]"), curves: pen_curves(&path, &trajectory.pen_down), y_down: trajectory.unit == crate::Unit::Px };
        draw_paths(&areas[0], &panel)?;
        for (area, series, title) in [(&areas[1], &speed, format!("speed [{u}/s]")), (&areas[2], &accel, format!("acceleration [{u}/s^2]"))] {
            let t_max = trajectory.duration().max(1e-9);
            let y_max = series.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-12) * 1.05;
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 16))
                .margin(8)
                .x_label_area_size(22)
                .y_label_area_size(48)
                .build_cartesian_2d(0.0..t_max, 0.0..y_max)
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .light_line_style(WHITE)
                .x_desc("t [s]")
                .label_style(("sans-serif", 11))
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .draw()
                .map_err(plot_err)?;
            chart.draw_series(LineSeries::new(series.iter().copied(), RED.stroke_width(2))).map_err(plot_err)?;
        }
        Ok(())
    })
}

/// `path` as curves, one per run of samples with the pen down (blue, the first marking the
/// start and every one its direction) or up (gray, the moves between strokes), each run
/// joined to the next at their shared sample; the first run of each kind names it.
fn pen_curves(path: &[[f64; 2]], pen_down: &[bool]) -> Vec<Curve> {
    let mut curves: Vec<Curve> = Vec::new();
    let (mut named_down, mut named_up) = (false, false);
    let mut start = 0;
    while start < path.len() {
        let down = pen_down.get(start).copied().unwrap_or(true);
        let end = (start..path.len()).find(|&i| pen_down.get(i).copied().unwrap_or(true) != down).unwrap_or(path.len());
        let named = if down { &mut named_down } else { &mut named_up };
        let label = if std::mem::replace(named, true) { String::new() } else { (if down { "pen down" } else { "pen up" }).into() };
        // From the sample before the run (where the previous one ended) to its last.
        let points = path[start.saturating_sub(1)..end].to_vec();
        let color = if down { (31, 119, 180) } else { (170, 170, 170) };
        curves.push(Curve { label, points, color, mark_start: down });
        start = end;
    }
    curves
}

/// One named series of a line chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// (x, y) points.
    pub points: Vec<(f64, f64)>,
    /// RGB colour.
    pub color: (u8, u8, u8),
}

/// The scale of a chart's y axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum YScale {
    /// Evenly spaced values.
    Linear,
    /// Evenly spaced powers of ten; points with y ≤ 0 are left out.
    Log,
}

/// A generic line chart (used for training loss curves).
pub fn line_chart_png(out: &Path, title: &str, x_label: &str, series: &[Series], y_scale: YScale) -> Result<(), Error> {
    let log_y = y_scale == YScale::Log;
    let pts = || series.iter().flat_map(|s| s.points.iter()).filter(|p| p.0.is_finite() && p.1.is_finite() && (!log_y || p.1 > 0.0));
    let x_max = pts().map(|p| p.0).fold(1.0, f64::max);
    let x_min = pts().map(|p| p.0).fold(x_max, f64::min).min(x_max - 1e-9);
    let y_max = pts().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let y_min = pts().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let (y_min, y_max) = if y_min.is_finite() { (y_min, y_max.max(y_min * 1.0001 + 1e-12)) } else { (0.1, 1.0) };
    atomic_png(out, (800, 480), |root| {
        let mut builder = ChartBuilder::on(root);
        builder.caption(title, ("sans-serif", 18)).margin(12).x_label_area_size(36).y_label_area_size(64);
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .light_line_style(WHITE)
                    .x_desc(x_label)
                    .label_style(("sans-serif", 12))
                    .x_label_formatter(&|v| tick(*v))
                    .draw()
                    .map_err(plot_err)?;
                for s in series {
                    let color = RGBColor(s.color.0, s.color.1, s.color.2);
                    chart
                        .draw_series(LineSeries::new(s.points.iter().copied().filter(|p| !log_y || p.1 > 0.0), color.stroke_width(2)))
                        .map_err(plot_err)?
                        .label(s.label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color.stroke_width(2)));
                }
                chart.configure_series_labels().label_font(("sans-serif", 12)).background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(plot_err)?;
            }};
        }
        if log_y {
            draw!(builder.build_cartesian_2d(x_min..x_max, (y_min * 0.9..y_max * 1.1).log_scale()).map_err(plot_err)?);
        } else {
            draw!(builder.build_cartesian_2d(x_min..x_max, y_min..y_max).map_err(plot_err)?);
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel(width: usize, height: usize, pixels: Vec<u8>) -> ImagePanel {
        ImagePanel { title: String::new(), width, height, pixels, curves: Vec::new() }
    }

    /// A 3:2 photo gets a 3:2 cell, and beside a square one each is drawn in its own shape:
    /// the image's gray square (a third of the photo's width, half its height) lands on the
    /// screen as tall as it is wide.
    #[test]
    fn images_keep_their_shape_in_the_grid() {
        let dir = std::env::temp_dir().join(format!("im2path-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let photo = panel(30, 20, (0..600).map(|i| if (10..20).contains(&(i % 30)) && (5..15).contains(&(i / 30)) { 200 } else { 0 }).collect());
        let out = dir.join("grid.png");
        image_grid_png(&out, std::slice::from_ref(&photo), 1, 300).unwrap();
        assert_eq!(image::image_dimensions(&out).unwrap(), (300, 200 + 24));
        image_grid_png(&out, &[photo, panel(10, 10, vec![0; 100])], 2, 300).unwrap();
        let img = image::open(&out).unwrap().to_luma8();
        assert_eq!(img.dimensions(), (600, 300 + 24));
        let bright: Vec<(u32, u32)> = img.enumerate_pixels().filter(|(x, _, p)| *x < 300 && p.0[0] == 200).map(|(x, y, _)| (x, y)).collect();
        let span = |v: Vec<u32>| v.iter().max().unwrap() - v.iter().min().unwrap() + 1;
        let (w, h) = (span(bright.iter().map(|p| p.0).collect()), span(bright.iter().map(|p| p.1).collect()));
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(w.abs_diff(h) <= 2 && w > 80, "the square is {w}×{h} on the screen");
    }

    #[test]
    fn an_image_is_enlarged_pixel_by_pixel_and_reduced_to_each_blocks_brightest() {
        // 2 × 2 to 4 × 4: each pixel becomes a 2 × 2 block.
        let small = panel(2, 2, vec![10, 20, 30, 40]);
        assert_eq!(screen_pixels(&small, (4, 4)), vec![10, 10, 20, 20, 10, 10, 20, 20, 30, 30, 40, 40, 30, 30, 40, 40]);
        // 4 × 2 to 2 × 1: the brightest of each 2 × 2 block (a thin bright stroke survives).
        let wide = panel(4, 2, vec![0, 0, 0, 9, 0, 200, 0, 0]);
        assert_eq!(screen_pixels(&wide, (2, 1)), vec![200, 9]);
        // 3 × 1 to 2 × 1: every image pixel lands under some screen pixel.
        let odd = panel(3, 1, vec![1, 7, 3]);
        assert_eq!(screen_pixels(&odd, (2, 1)), vec![1, 7]);
    }
}
