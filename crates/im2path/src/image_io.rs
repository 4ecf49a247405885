//! The one image decoder: PNG or JPEG by content, checked from the header before decoding,
//! colour to gray, alpha onto white paper, downscaled over `nets::MAX_PIXELS`.

use std::path::Path;

use crate::Error;

/// Largest image decoded at all (64 megapixels, 256 MB as gray f32); larger ones are refused.
pub const MAX_DECODE_PIXELS: u64 = 64_000_000;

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
/// downscaled to `nets::MAX_PIXELS` above it, which [`Loaded::scale`] records); an alpha
/// channel is composited onto white (paper).
pub fn load_image(path: &Path) -> Result<Loaded, Error> {
    let fail = |message: String, source: Option<Box<dyn std::error::Error + Send + Sync>>| Error::Image { path: path.to_path_buf(), message, source };
    let open = || -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>, Error> {
        let file = std::fs::File::open(path).map_err(|e| fail("cannot open the file".into(), Some(Box::new(e))))?;
        if file.metadata().map(|m| m.len()).unwrap_or(0) == 0 {
            return Err(fail("the file is empty".into(), None));
        }
        // No path given to the reader, so the format comes from the content alone.
        let reader =
            image::ImageReader::new(std::io::BufReader::new(file)).with_guessed_format().map_err(|e| fail("cannot read the file".into(), Some(Box::new(e))))?;
        if !matches!(reader.format(), Some(image::ImageFormat::Png | image::ImageFormat::Jpeg)) {
            return Err(fail("not a PNG or JPEG image".into(), None));
        }
        Ok(reader)
    };
    let reader = open()?;
    let jpeg = reader.format() == Some(image::ImageFormat::Jpeg);
    let bytes = if jpeg { Some(std::fs::read(path).map_err(|e| fail("cannot read the file".into(), Some(Box::new(e))))?) } else { None };
    if bytes.as_deref().is_some_and(jpeg_is_truncated) {
        return Err(fail("truncated JPEG: the file ends before its last scan's end-of-image marker (cut off while copying?)".into(), None));
    }
    let (w, h) = reader.into_dimensions().map_err(|e| fail("unreadable image header".into(), Some(Box::new(e))))?;
    if w as u64 * h as u64 > MAX_DECODE_PIXELS {
        return Err(fail(format!("{w}×{h} is larger than the {} megapixel limit; crop it around the digit", MAX_DECODE_PIXELS / 1_000_000), None));
    }
    let undecodable = |e: Box<dyn std::error::Error + Send + Sync>| fail("cannot decode the image (truncated or corrupt?)".into(), Some(e));
    let luma = match bytes.as_deref() {
        Some(b) => jpeg_luma(b).map_err(|e| undecodable(Box::new(e)))?.filter(|l| l.dimensions() == (w, h)),
        None => None,
    };
    let (target, scale) = if w as u64 * h as u64 > nets::MAX_PIXELS as u64 {
        let s = (nets::MAX_PIXELS as f64 / (w as f64 * h as f64)).sqrt();
        let (nw, nh) = (((w as f64 * s).floor() as u32).max(1), ((h as f64 * s).floor() as u32).max(1));
        ((nw, nh), nw as f64 / w as f64)
    } else {
        ((w, h), 1.0)
    };
    let resize = |(nw, nh): (u32, u32)| (nw, nh) != (w, h);
    let gray: image::ImageBuffer<image::Luma<f32>, Vec<f32>> = match luma {
        // Downscaled while 8-bit: a quarter of the memory of f32 (a 12 MP photo's 48 MB).
        Some(l) if resize(target) => {
            image::DynamicImage::ImageLuma8(image::imageops::resize(&l, target.0, target.1, image::imageops::FilterType::Triangle)).to_luma32f()
        }
        Some(l) => image::DynamicImage::ImageLuma8(l).to_luma32f(),
        None => {
            let img = open()?.decode().map_err(|e| undecodable(Box::new(e)))?;
            let gray = if img.color().has_alpha() {
                let la = img.to_luma_alpha32f();
                image::ImageBuffer::from_fn(w, h, |x, y| {
                    let [v, a] = la.get_pixel(x, y).0;
                    image::Luma([a * v + (1.0 - a)])
                })
            } else {
                img.to_luma32f()
            };
            drop(img);
            if resize(target) { image::imageops::resize(&gray, target.0, target.1, image::imageops::FilterType::Triangle) } else { gray }
        }
    };
    let (gw, gh) = gray.dimensions();
    let gray = locate::Gray::from_vec(gw as usize, gh as usize, gray.into_raw()).map_err(|e| fail("not an image".into(), Some(Box::new(e))))?;
    Ok(Loaded { gray, scale, original: (w, h) })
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
/// (for a 12 MP photo, 36 MB of RGB where 12 MB of luma is what is read). `None` for the other
/// colour spaces (CMYK, YCCK), which take the image crate's way.
fn jpeg_luma(bytes: &[u8]) -> Result<Option<image::GrayImage>, zune_jpeg::errors::DecodeErrors> {
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    let opts = zune_jpeg::zune_core::options::DecoderOptions::default()
        .jpeg_set_out_colorspace(ColorSpace::Luma)
        .set_max_width(usize::from(u16::MAX))
        .set_max_height(usize::from(u16::MAX));
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(zune_jpeg::zune_core::bytestream::ZCursor::new(bytes), opts);
    decoder.decode_headers()?;
    if !matches!(decoder.input_colorspace(), Some(ColorSpace::YCbCr | ColorSpace::Luma)) {
        return Ok(None);
    }
    let (w, h) = decoder.dimensions().map_or((0, 0), |(w, h)| (w as u32, h as u32));
    Ok(image::GrayImage::from_raw(w, h, decoder.decode()?))
}
