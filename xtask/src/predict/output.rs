//! `predict`'s figures and trajectory files: the image with the strokes drawn on it, and a
//! trajectory as CSV, JSON and a profile plot.

use std::path::Path;

use robot::plot::{Curve, ImagePanel};

use experiments::fsutil::write_atomic;

/// The image with every digit's strokes drawn on it, numbered digit.stroke in reading and
/// writing order, each start marked; a small single digit gets a second panel zoomed onto it.
pub fn overlay(out: &Path, file: &Path, loaded: &im2path::Loaded, reading: &im2path::Reading) -> anyhow::Result<()> {
    let gray = &loaded.gray;
    let (w, h) = (gray.width, gray.height);
    let pixels: Vec<u8> = gray.data.iter().map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect();
    let colours = [(214, 39, 40), (31, 119, 180), (44, 160, 44), (255, 127, 14), (148, 103, 189), (140, 86, 75)];
    let several = reading.digits.len() > 1;
    let mut curves = Vec::new();
    for (d, digit) in reading.digits.iter().enumerate() {
        let label = digit.label.map_or("?".to_string(), |l| l.digit.to_string());
        for (k, s) in digit.strokes.iter().enumerate() {
            curves.push(Curve {
                label: if several { format!("digit {} ({label}) stroke {}", d + 1, k + 1) } else { format!("stroke {}", k + 1) },
                points: robot::plot::xy_points(&(&s.path_px * loaded.scale)),
                color: colours[(curves.len()) % colours.len()],
                mark_start: true,
            });
        }
    }
    let inverted = reading.digits.first().is_some_and(|d| d.traced.ink == nets::Ink::DarkInk);
    let panel = ImagePanel { title: format!("{} ({w}×{h}{})", file.display(), if inverted { ", dark ink" } else { "" }), width: w, height: h, pixels, curves };
    let mut panels = vec![panel];
    if let [digit] = reading.digits.as_slice()
        && let Some(c) = digit.traced.crop.filter(|c| c.side < 0.5 * w.min(h) as f64)
    {
        panels.push(zoomed(&panels[0], c, &format!("zoom: the {:.0} px square around the digit", c.side / loaded.scale)));
    }
    robot::plot::image_grid_png(out, &panels, panels.len(), 480)?;
    Ok(())
}

/// The part of `panel` inside `crop` (clipped to the image), its curves shifted with it.
fn zoomed(panel: &ImagePanel, crop: locate::Crop, title: &str) -> ImagePanel {
    let x0 = crop.origin[0].floor().clamp(0.0, panel.width as f64 - 1.0) as usize;
    let y0 = crop.origin[1].floor().clamp(0.0, panel.height as f64 - 1.0) as usize;
    let x1 = ((crop.origin[0] + crop.side).ceil() as usize).clamp(x0 + 1, panel.width);
    let y1 = ((crop.origin[1] + crop.side).ceil() as usize).clamp(y0 + 1, panel.height);
    let pixels = (y0..y1).flat_map(|y| (x0..x1).map(move |x| (x, y))).map(|(x, y)| panel.pixels[y * panel.width + x]).collect();
    let curves = panel.curves.iter().map(|c| Curve { points: c.points.iter().map(|p| [p[0] - x0 as f64, p[1] - y0 as f64]).collect(), ..c.clone() }).collect();
    ImagePanel { title: title.into(), width: x1 - x0, height: y1 - y0, pixels, curves }
}

/// Writes `NAME.trajectory.{csv,json,png}` into `out`.
pub fn write_trajectory_files(out: &Path, name: &str, trajectory: &robot::Trajectory, t: f64, dt: f64, frame_id: &str) -> anyhow::Result<()> {
    let mut csv = Vec::new();
    robot::export::write_csv(trajectory, &mut csv)?;
    let files = ["csv", "json", "png"].map(|ext| out.join(format!("{name}.trajectory.{ext}")));
    write_atomic(&files[0], &csv)?;
    write_atomic(&files[1], serde_json::to_string_pretty(&robot::export::to_json(trajectory, frame_id))?.as_bytes())?;
    robot::plot::trajectory_png(&files[2], trajectory)?;
    println!("trajectory: T = {t:.3} s, {} samples at {dt} s → {}", trajectory.len(), files.map(|f| f.display().to_string()).join(", "));
    Ok(())
}
