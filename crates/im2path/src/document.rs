//! `NAME.path.json`: what a user keeps of a prediction, typed and versioned.
//!
//! Version 4 (this one) holds every digit found, in reading order, each with its label, its
//! box, which way round its ink was read (`ink`) and its strokes in writing order (each stroke
//! its path and its AL-DMP segments). Version 3 was the same with `inverted: true` where
//! version 4 says `"ink": "dark-ink"`. Version 2 held one digit's fields at the top level;
//! version 1 (before strokes; written without a version field) one path and the raw
//! parameters. [`PathDocument::from_json`] reads all four: an older document becomes one digit
//! (a version 1 path one stroke). An unknown version is refused with its number named.

use serde::{Deserialize, Serialize};

use crate::{Error, Prediction, Reading};

/// The version [`PathDocument`] writes.
pub const PATH_DOCUMENT_VERSION: u32 = 4;

/// One stroke of a [`PathDocument`]: the pen is down along it and lifted after it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StrokeDoc {
    /// Its path, input-image pixels, `[x, y]` per point.
    pub path_px: Vec<[f64; 2]>,
    /// Its AL-DMP segments in order, each in `dmp::Layout`'s flat order (y0, y0', g, w
    /// column-major), input-image pixels; empty for a time-DMP model.
    pub segments: Vec<Vec<f64>>,
}

/// Where the digit was found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Localization {
    /// Its ink box `[x0, y0, x1, y1]`, input-image pixels.
    pub bbox_px: [f64; 4],
    /// The box's centre, input-image pixels.
    pub centre_px: [f64; 2],
    /// The digit's size (the box's longer side), input-image pixels.
    pub digit_size_px: f64,
    /// The square the network read: top-left corner and side, input-image pixels.
    pub crop_origin_px: [f64; 2],
    /// Its side, input-image pixels.
    pub crop_side_px: f64,
    /// How well the path agrees with the crop's ink, 0–1.
    pub agreement: Option<f64>,
    /// The verifier's logit (above 0: a digit).
    pub digit_logit: Option<f64>,
    /// True when the digit was probably not found.
    pub doubtful: bool,
}

/// `NAME.path.json`: every digit of one image.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathDocument {
    /// Always "im2path-path".
    pub format: String,
    /// [`PATH_DOCUMENT_VERSION`], or the version it was read from.
    pub version: u32,
    /// The input file, as given.
    pub image: String,
    /// Its size, pixels (width, height).
    pub image_size: [u32; 2],
    /// Network pixels per input pixel (below 1 where the image was downscaled).
    pub downscale: f64,
    /// The model folder.
    pub model: String,
    /// The frame of every path: input-image pixels (models that find the digit) or the 40×40
    /// patch (the paper's models).
    pub frame: nets::Frame,
    /// The number read, one character per digit (`?` where the label is unsure).
    pub text: String,
    /// The digits in reading order: left to right, lines top to bottom.
    pub digits: Vec<DigitDoc>,
    /// Candidates the verifier read while looking for digits.
    pub candidates: usize,
    /// Whether the image held more candidates than were read (a page of text, say).
    pub truncated: bool,
    /// What the reader of this document should know (no digit found, candidates skipped).
    pub note: Option<String>,
    /// The DMP constants of every segment.
    pub dmp_config: dmp::Config,
}

/// One digit of a [`PathDocument`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DigitDoc {
    /// The digit read, where the reader is sure enough (`crate::ReadOptions::min_label_probability`).
    pub label: Option<u8>,
    /// The reader's probability for its most likely digit, 0–1 (also where `label` is none).
    pub label_probability: Option<f64>,
    /// How sure the model is that this is a digit, 0–1 (the verifier's logistic).
    pub confidence: Option<f64>,
    /// True when the digit was probably not found.
    pub doubtful: bool,
    /// Which way round its ink was read.
    pub ink: nets::Ink,
    /// Its ink box `[x0, y0, x1, y1]`, input-image pixels (models that find the digit).
    pub bbox_px: Option<[f64; 4]>,
    /// The strokes in writing order.
    pub strokes: Vec<StrokeDoc>,
    /// All strokes' points one after another.
    pub path_px: Vec<[f64; 2]>,
    /// Where the digit was found (models that find it).
    pub localization: Option<Localization>,
    /// The output vector as the network's head lays it out (`nets::Head`: each slot's
    /// `dmp::Layout`, then a segmented head's count logits), in the network's own frame (the
    /// crop's 40-px grid: input pixels = crop origin + grid × side / 40), snapped where
    /// `snapped`.
    pub parameters: Vec<f64>,
    /// Whether the segments were snapped onto the ink.
    pub snapped: bool,
}

/// Version 2 of `NAME.path.json` (one digit at the top level), as read.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct DocumentV2 {
    /// Always "im2path-path".
    pub format: String,
    /// [`PATH_DOCUMENT_VERSION`].
    pub version: u32,
    /// The input file, as given.
    pub image: String,
    /// Its size, pixels (width, height).
    pub image_size: [u32; 2],
    /// Network pixels per input pixel (below 1 where the image was downscaled).
    pub downscale: f64,
    /// Whether it was read as dark ink on light paper.
    pub inverted: bool,
    /// The model folder.
    pub model: String,
    /// The frame of every path: input-image pixels (models that find the digit) or the 40×40
    /// patch (the paper's models).
    pub frame: nets::Frame,
    /// The digit read, where the model reads one (none yet: the verifier says only whether
    /// it is a digit).
    pub label: Option<u8>,
    /// How sure the model is that a digit was found, 0–1 (the verifier's logistic).
    pub confidence: Option<f64>,
    /// True when the digit was probably not found.
    pub doubtful: bool,
    /// The strokes in writing order.
    pub strokes: Vec<StrokeDoc>,
    /// All strokes' points one after another (what version 1 called the path).
    pub path_px: Vec<[f64; 2]>,
    /// Where the digit was found (models that find it).
    pub localization: Option<Localization>,
    /// The output vector as the network's head lays it out (`nets::Head`: each slot's
    /// `dmp::Layout`, then a segmented head's count logits), in the network's own frame (the
    /// crop's 40-px grid: input pixels = crop origin + grid × side / 40), snapped where
    /// `snapped`.
    pub parameters: Vec<f64>,
    /// Whether the segments were snapped onto the ink.
    pub snapped: bool,
    /// The DMP constants of every segment.
    pub dmp_config: dmp::Config,
}

fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<[f64; 2]> {
    (0..m.nrows()).map(|i| [m[(i, 0)], m[(i, 1)]]).collect()
}

impl DigitDoc {
    /// The entry of `prediction`, labelled where the reader is `min_label_probability` sure.
    pub fn new(prediction: &Prediction, min_label_probability: f64) -> DigitDoc {
        let t = &prediction.traced;
        let k = 1.0 / prediction.input_scale;
        let localization = t.found.as_ref().zip(t.crop).map(|(f, c)| Localization {
            bbox_px: f.bbox.map(|v| v * k),
            centre_px: f.centre().map(|v| v * k),
            digit_size_px: f.size() * k,
            crop_origin_px: c.origin.map(|v| v * k),
            crop_side_px: c.side * k,
            agreement: t.agreement,
            digit_logit: t.digit_logit,
            doubtful: t.doubtful(),
        });
        DigitDoc {
            label: prediction.digit(min_label_probability),
            label_probability: prediction.label.map(|l| l.probability),
            confidence: prediction.confidence(),
            doubtful: t.doubtful(),
            ink: t.ink,
            bbox_px: localization.as_ref().map(|l| l.bbox_px),
            strokes: prediction
                .strokes
                .iter()
                .map(|s| StrokeDoc { path_px: rows(&s.path_px), segments: s.segments.iter().map(|a| a.to_vec()).collect() })
                .collect(),
            path_px: rows(&prediction.path_px),
            localization,
            parameters: t.params.clone(),
            snapped: t.snapped,
        }
    }
}

impl PathDocument {
    /// The document of `reading` for `image` (its name and its size in pixels), labels where
    /// the reader is `min_label_probability` sure.
    pub fn new(reading: &Reading, image: &str, image_size: [u32; 2], model: &str, min_label_probability: f64) -> PathDocument {
        let note = match (reading.digits.len(), reading.truncated) {
            (0, _) if reading.candidates == 0 => Some("no digit found: no ink stands out from the background".to_string()),
            (0, _) => Some(format!("no digit found: the verifier took none of {} candidates for a digit", reading.candidates)),
            (_, true) => Some(format!("the image holds more ink pieces than the {} read; the weakest were skipped", reading.candidates)),
            _ => None,
        };
        PathDocument {
            format: "im2path-path".into(),
            version: PATH_DOCUMENT_VERSION,
            image: image.into(),
            image_size,
            downscale: reading.input_scale,
            model: model.into(),
            frame: reading.frame,
            text: reading.text(min_label_probability),
            digits: reading.digits.iter().map(|d| DigitDoc::new(d, min_label_probability)).collect(),
            candidates: reading.candidates,
            truncated: reading.truncated,
            note,
            dmp_config: reading.dmp.clone(),
        }
    }

    /// The JSON users keep (pretty, the version near the top).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a path document holds only finite numbers and strings")
    }

    /// Reads a document of this version, or of version 1, 2 or 3 (upgraded: one digit; a
    /// version 1 path one stroke without segments; `inverted` as `ink`).
    pub fn from_json(text: &str) -> Result<PathDocument, Error> {
        let bad = |m: String| Error::Options(format!("not a path document: {m}"));
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(4) => serde_json::from_value(value).map_err(|e| bad(e.to_string())),
            Some(3) => serde_json::from_value(v3_digits_inked(value)).map_err(|e| bad(e.to_string())),
            Some(2) => serde_json::from_value::<DocumentV2>(value).map(DocumentV2::upgrade).map_err(|e| bad(e.to_string())),
            Some(v) => Err(bad(format!("version {v}; this im2path reads versions 1 to {PATH_DOCUMENT_VERSION}"))),
            None => DocumentV2::from_v1(&value)
                .map(DocumentV2::upgrade)
                .ok_or_else(|| bad("no version field, and not a version 1 document (path_px, image, model, dmp_config)".into())),
        }
    }
}

/// A version 3 document with each digit's `inverted` spelled as version 4's `ink` (a digit
/// without the field is left to fail as a missing `ink`).
fn v3_digits_inked(mut value: serde_json::Value) -> serde_json::Value {
    if let Some(digits) = value.get_mut("digits").and_then(|d| d.as_array_mut()) {
        for d in digits.iter_mut().filter_map(|d| d.as_object_mut()) {
            if let Some(inverted) = d.remove("inverted").and_then(|v| v.as_bool()) {
                d.insert("ink".into(), serde_json::to_value(nets::Ink::of(inverted)).expect("an enum"));
            }
        }
    }
    value
}

impl DocumentV2 {
    /// The same digit as a version 3 document (keeping the version it was read from).
    fn upgrade(self) -> PathDocument {
        let digit = DigitDoc {
            label: self.label,
            label_probability: None,
            confidence: self.confidence,
            doubtful: self.doubtful,
            ink: nets::Ink::of(self.inverted),
            bbox_px: self.localization.as_ref().map(|l| l.bbox_px),
            strokes: self.strokes,
            path_px: self.path_px,
            localization: self.localization,
            parameters: self.parameters,
            snapped: self.snapped,
        };
        PathDocument {
            format: self.format,
            version: self.version,
            image: self.image,
            image_size: self.image_size,
            downscale: self.downscale,
            model: self.model,
            frame: self.frame,
            text: self.label.map_or("?".into(), |d| d.to_string()),
            digits: vec![digit],
            candidates: 0,
            truncated: false,
            note: None,
            dmp_config: self.dmp_config,
        }
    }

    /// A version 1 document (no version field).
    fn from_v1(v: &serde_json::Value) -> Option<DocumentV2> {
        let path_px: Vec<[f64; 2]> = serde_json::from_value(v.get("path_px")?.clone()).ok()?;
        let size: [f64; 2] = serde_json::from_value(v.get("image_size")?.clone()).ok()?;
        let frame = if v.get("frame")?.as_str()?.starts_with("input-image") { nets::Frame::Crop } else { nets::Frame::Patch };
        let logit = v.get("localization").and_then(|l| l.get("digit_logit")).and_then(|z| z.as_f64());
        Some(DocumentV2 {
            format: "im2path-path".into(),
            version: 1,
            image: v.get("image")?.as_str()?.into(),
            image_size: [size[0] as u32, size[1] as u32],
            downscale: v.get("downscale")?.as_f64()?,
            inverted: v.get("inverted")?.as_bool()?,
            model: v.get("model")?.as_str()?.into(),
            frame,
            label: None,
            confidence: logit.map(|z| 1.0 / (1.0 + (-z).exp())),
            doubtful: v.get("localization").and_then(|l| l.get("doubtful")).and_then(|d| d.as_bool()).unwrap_or(false),
            strokes: vec![StrokeDoc { path_px: path_px.clone(), segments: Vec::new() }],
            path_px,
            localization: None,
            parameters: serde_json::from_value(v.get("parameters")?.clone()).ok()?,
            snapped: v.get("snapped")?.as_bool()?,
            dmp_config: serde_json::from_value(v.get("dmp_config")?.clone()).ok()?,
        })
    }
}
