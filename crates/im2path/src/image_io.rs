//! The one image decoder: PNG or JPEG by content, checked from the header before decoding,
//! colour to gray, alpha onto white paper, downscaled over `nets::MAX_PIXELS` (and, for the
//! search for every digit, over `ReadOptions::max_pixels`) by the area average; a large JPEG
//! is first decoded at a reduced size in the DCT domain.

use std::path::Path;

use crate::Error;

/// Largest image decoded at all (64 megapixels, 256 MB as gray f32); larger ones are refused.
pub const MAX_DECODE_PIXELS: u64 = 64_000_000;

/// Largest image file read (1 GiB; a 64-megapixel PNG of 16-bit RGBA is half of it): the
/// file is read into memory once, before its header is looked at.
pub const MAX_FILE_BYTES: u64 = 1 << 30;

/// An input image as the networks see it.
#[derive(Debug)]
pub struct Loaded {
    /// Values in [0, 1], as the file has them (`nets::trace` decides the polarity).
    pub gray: locate::Gray,
    /// Network pixels per input pixel: 1, or less when the image was downscaled.
    pub scale: f64,
    /// The file's own size, pixels (width, height).
    pub original: (u32, u32),
}

/// Reads an image for the networks. The format comes from the content, not the extension;
/// the size is checked from the header before decoding (refused over [`MAX_DECODE_PIXELS`],
/// downscaled to `nets::MAX_PIXELS` above it by the area average, which [`Loaded::scale`]
/// records); an alpha channel is composited onto white (paper). The file is read once.
pub fn load_image(path: &Path) -> Result<Loaded, Error> {
    load_image_within(path, nets::MAX_PIXELS)
}

/// [`load_image`], downscaled to at most `max_pixels` (at most `nets::MAX_PIXELS`): what
/// `Predictor::read` would downscale it to (`ReadOptions::max_pixels`), read so from the file,
/// where the decoded image at full size is held only as 8-bit levels or not at all.
pub fn load_image_within(path: &Path, max_pixels: usize) -> Result<Loaded, Error> {
    let fail = |message: String, source: Option<Box<dyn std::error::Error + Send + Sync>>| Error::Image { path: path.to_path_buf(), message, source };
    let len = std::fs::metadata(path).map_err(|e| fail("cannot open the file".into(), Some(Box::new(e))))?.len();
    if len == 0 {
        return Err(fail("the file is empty".into(), None));
    }
    if len > MAX_FILE_BYTES {
        return Err(fail(format!("the file is {} MB, larger than the {} MB an image file may be", len >> 20, MAX_FILE_BYTES >> 20), None));
    }
    let bytes = std::fs::read(path).map_err(|e| fail("cannot read the file".into(), Some(Box::new(e))))?;
    let format = image::guess_format(&bytes).ok().filter(|f| matches!(f, image::ImageFormat::Png | image::ImageFormat::Jpeg));
    let Some(format) = format else { return Err(fail("not a PNG or JPEG image".into(), None)) };
    let jpeg = format == image::ImageFormat::Jpeg;
    if jpeg && jpeg_is_truncated(&bytes) {
        return Err(fail("truncated JPEG: the file ends before its last scan's end-of-image marker (cut off while copying?)".into(), None));
    }
    let reader = || image::ImageReader::with_format(std::io::Cursor::new(bytes.as_slice()), format);
    let (w, h) = reader().into_dimensions().map_err(|e| fail("unreadable image header".into(), Some(Box::new(e))))?;
    if w as u64 * h as u64 > MAX_DECODE_PIXELS {
        return Err(fail(format!("{w}×{h} is larger than the {} megapixel limit; crop it around the digit", MAX_DECODE_PIXELS / 1_000_000), None));
    }
    let undecodable = |e: Box<dyn std::error::Error + Send + Sync>| fail("cannot decode the image (truncated or corrupt?)".into(), Some(e));
    let (w, h) = (w as usize, h as usize);
    let to = fitted((w, h), max_pixels.clamp(1, nets::MAX_PIXELS));
    let luma = if jpeg { jpeg_luma(&bytes, (w, h), to).map_err(|e| undecodable(Box::new(e)))? } else { None };
    let gray = match luma {
        Some(l) if l.dimensions() == (to.0 as u32, to.1 as u32) => Ok(image::DynamicImage::ImageLuma8(l).to_luma32f().into_raw()),
        // Downscaled from the 8-bit levels: a 12 MP photo is never held as f32 at full size.
        Some(l) => {
            let from = (l.width() as usize, l.height() as usize);
            locate::area_average(l.as_raw(), from, to).map(|g| g.data.into_iter().map(|v| v / 255.0).collect())
        }
        None => {
            let img = reader().decode().map_err(|e| undecodable(Box::new(e)))?;
            let gray: Vec<f32> = if img.color().has_alpha() {
                img.to_luma_alpha32f().pixels().map(|p| p[1] * p[0] + (1.0 - p[1])).collect()
            } else {
                img.to_luma32f().into_raw()
            };
            drop(img);
            if to == (w, h) { Ok(gray) } else { locate::area_average(&gray, (w, h), to).map(|g| g.data) }
        }
    };
    let gray = gray.and_then(|g| locate::Gray::from_vec(to.0, to.1, g)).map_err(|e| fail("not an image".into(), Some(Box::new(e))))?;
    Ok(Loaded { gray, scale: to.0 as f64 / w as f64, original: (w as u32, h as u32) })
}

/// The size `size` (width, height) is read at so that it holds at most `max_pixels`: its own,
/// or both sides shrunk by one factor (rounded down, at least 1 px).
pub(crate) fn fitted(size: (usize, usize), max_pixels: usize) -> (usize, usize) {
    let (w, h) = size;
    if w * h <= max_pixels {
        return size;
    }
    let s = (max_pixels as f64 / (w as f64 * h as f64)).sqrt();
    (((w as f64 * s).floor() as usize).clamp(1, w), ((h as f64 * s).floor() as usize).clamp(1, h))
}

/// Whether a JPEG file ends before its image does: no end-of-image marker (`FF D9`) after its
/// last start-of-scan (`FF DA`). Inside a scan a 0xFF data byte is always followed by 0x00, so
/// the marker cannot occur by chance; a thumbnail's own markers come before the last scan, and
/// bytes some phones append after the end of the image are not looked at. The decoder itself
/// fills a cut-off scan with grey and says nothing.
fn jpeg_is_truncated(bytes: &[u8]) -> bool {
    let last_scan = bytes.windows(2).rposition(|w| w == [0xFF, 0xDA]);
    match last_scan {
        Some(at) => !bytes[at..].windows(2).any(|w| w == [0xFF, 0xD9]),
        None => true,
    }
}

/// A JPEG's luma as it was encoded (its Y channel, or its only one), decoded by zune-jpeg (the
/// decoder the image crate itself calls) without the chroma: the image crate would upsample
/// and convert all three channels to RGB, and the gray would then be computed back from them
/// (for a 12 MP photo, 36 MB of RGB where 12 MB of luma is what is read). Where the image of
/// `size` is to be read at `to`, smaller, it is decoded at [`jpeg_scale`]'s reduced size in
/// the DCT domain (each 8×8 block's inverse transform taken at fewer points), at least `to`
/// on both sides, and the caller averages it down the rest of the way: a 12 MP photo read at
/// 640×480 is decoded at a quarter of its sides, skipping most of the inverse transforms and
/// the full-size buffer. `None` for the other colour spaces (CMYK, YCCK), which take the image
/// crate's way, and where the decoder gives another size than its header said.
fn jpeg_luma(bytes: &[u8], size: (usize, usize), to: (usize, usize)) -> Result<Option<image::GrayImage>, zune_jpeg::errors::DecodeErrors> {
    match jpeg_scale(size, to).filter(|_| to != size) {
        // A JPEG the reduced decode refuses (a lossless one has no DCT to reduce) is read whole.
        Some(scale) => jpeg_luma_at(bytes, size, Some(scale)).or_else(|_| jpeg_luma_at(bytes, size, None)),
        None => jpeg_luma_at(bytes, size, None),
    }
}

/// [`jpeg_luma`] at `scale` (`None`: full size), checked against the size `size` gives there.
fn jpeg_luma_at(
    bytes: &[u8],
    size: (usize, usize),
    scale: Option<zune_jpeg::zune_core::options::JpegScale>,
) -> Result<Option<image::GrayImage>, zune_jpeg::errors::DecodeErrors> {
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    let opts = zune_jpeg::zune_core::options::DecoderOptions::default()
        .jpeg_set_out_colorspace(ColorSpace::Luma)
        .jpeg_set_scale(scale)
        .set_max_width(usize::from(u16::MAX))
        .set_max_height(usize::from(u16::MAX));
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(zune_jpeg::zune_core::bytestream::ZCursor::new(bytes), opts);
    decoder.decode_headers()?;
    if !matches!(decoder.input_colorspace(), Some(ColorSpace::YCbCr | ColorSpace::Luma)) {
        return Ok(None);
    }
    let expected = scale.map_or(Some(size), |s| scaled(size, s));
    let pixels = decoder.decode()?;
    let image = expected.and_then(|(w, h)| image::GrayImage::from_raw(w as u32, h as u32, pixels));
    Ok(image.filter(|l| expected == Some((l.width() as usize, l.height() as usize))))
}

/// The smallest of the decoder's reduced-IDCT scales (k/8 of each side, k < 8) at which an
/// image of `size` still covers `to` on both sides; `None` where only the full size does.
fn jpeg_scale(size: (usize, usize), to: (usize, usize)) -> Option<zune_jpeg::zune_core::options::JpegScale> {
    use zune_jpeg::zune_core::options::JpegScale::*;
    [Eighth, Quarter, ThreeEighths, Half, FiveEighths, ThreeQuarters, SevenEighths]
        .into_iter()
        .find(|&s| scaled(size, s).is_some_and(|(w, h)| w >= to.0 && h >= to.1))
}

/// The size the decoder gives for `size` at `scale` (each side rounded up, as zune-jpeg does).
fn scaled(size: (usize, usize), scale: zune_jpeg::zune_core::options::JpegScale) -> Option<(usize, usize)> {
    let side = |v: usize| v.checked_mul(scale.numerator()).map(|p| p.div_ceil(scale.denominator()));
    side(size.0).zip(side(size.1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use zune_jpeg::zune_core::options::JpegScale;

    /// The chosen scale is the smallest k/8 covering the target on both sides, by brute force
    /// over every k; none where even 7/8 falls short (or the target is the full size's).
    #[test]
    fn the_reduced_scale_is_the_smallest_eighth_that_still_covers_the_target() {
        let eighths = |k: usize| {
            (
                k,
                [
                    JpegScale::Eighth,
                    JpegScale::Quarter,
                    JpegScale::ThreeEighths,
                    JpegScale::Half,
                    JpegScale::FiveEighths,
                    JpegScale::ThreeQuarters,
                    JpegScale::SevenEighths,
                ][k - 1],
            )
        };
        for (size, to) in [
            ((4000, 3000), (640, 480)),
            ((3000, 2000), (678, 452)),
            ((1280, 960), (640, 480)),
            ((701, 500), (640, 456)),
            ((33, 17), (5, 9)),
            ((100, 100), (100, 100)),
        ] {
            let brute = (1..8).map(eighths).find(|&(k, _)| (size.0 * k).div_ceil(8) >= to.0 && (size.1 * k).div_ceil(8) >= to.1);
            assert_eq!(jpeg_scale(size, to), brute.map(|(_, s)| s), "{size:?} → {to:?}");
        }
        assert_eq!(jpeg_scale((4000, 3000), (640, 480)), Some(JpegScale::Quarter));
        assert_eq!(jpeg_scale((701, 500), (640, 456)), None, "7/8 of 701 is 614 < 640");
        assert_eq!(scaled((4000, 3000), JpegScale::ThreeEighths), Some((1500, 1125)));
    }
}
