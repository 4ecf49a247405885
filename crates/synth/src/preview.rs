//! A dataset's `preview.png`: a grid of samples with their paths drawn over the images.

use crate::schema::Array;
use crate::{Dataset, Error};

impl Dataset {
    /// A PNG grid of up to 32 samples (evenly spread), 3× magnified, paths drawn over images.
    pub fn preview_png(&self) -> Result<Vec<u8>, Error> {
        const ZOOM: usize = 3;
        const COLS: usize = 8;
        let n = self.len();
        let shown: Vec<usize> = (0..n.min(32)).map(|k| k * n / n.min(32)).collect();
        let size = self.manifest.image_size;
        let images = self.u8(Array::Images)?;
        let offsets = self.i32(Array::Offsets)?;
        let cell = size * ZOOM + 4;
        let rows = shown.len().div_ceil(COLS).max(1);
        let (w, h) = (cell * COLS.min(shown.len().max(1)), cell * rows);
        let mut rgb = vec![40u8; w * h * 3];
        let scale = 255.0 / self.manifest.pixel_max as f32;
        for (k, &i) in shown.iter().enumerate() {
            let (ox, oy) = ((k % COLS) * cell + 2, (k / COLS) * cell + 2);
            for y in 0..size * ZOOM {
                for x in 0..size * ZOOM {
                    let v = (images[i * size * size + (y / ZOOM) * size + x / ZOOM] as f32 * scale) as u8;
                    let at = ((oy + y) * w + ox + x) * 3;
                    rgb[at..at + 3].copy_from_slice(&[v, v, v]);
                }
            }
            let path = self.path(i)?;
            let (dx, dy) = (offsets[2 * i] as f64, offsets[2 * i + 1] as f64);
            let mut plot = |px: f64, py: f64, color: [u8; 3], r: isize| {
                let (cx, cy) = (((px + dx) * ZOOM as f64) as isize, ((py + dy) * ZOOM as f64) as isize);
                for yy in cy - r..=cy + r {
                    for xx in cx - r..=cx + r {
                        if xx >= 0 && yy >= 0 && (xx as usize) < size * ZOOM && (yy as usize) < size * ZOOM {
                            let at = ((oy + yy as usize) * w + ox + xx as usize) * 3;
                            rgb[at..at + 3].copy_from_slice(&color);
                        }
                    }
                }
            };
            for r in 0..path.nrows() {
                plot(path[(r, 0)], path[(r, 1)], [230, 40, 40], 0);
            }
            plot(path[(0, 0)], path[(0, 1)], [40, 220, 60], 2);
        }
        let mut out = Vec::new();
        image::write_buffer_with_format(&mut std::io::Cursor::new(&mut out), &rgb, w as u32, h as u32, image::ExtendedColorType::Rgb8, image::ImageFormat::Png)
            .map_err(|e| Error::Internal(e.to_string()))?;
        Ok(out)
    }
}
