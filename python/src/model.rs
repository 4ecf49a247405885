//! `im2path.Model` and `im2path.Prediction`: a trained network (`nets`) on a gray image,
//! the digit found and cut out by `locate` as `cargo xtask predict` does.

use std::path::PathBuf;

use candle_core::Device;
use numpy::{AllowTypeChange, PyArray2, PyArrayLike2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::convert::{self, OrRaise, invalid};
use crate::primitives;

/// The shipped default model (`models/vimednet-pen/best.safetensors`, `im2path::DEFAULT_MODEL`),
/// carried inside the module so that an installed package needs no checkout.
const SHIPPED: &[u8] = include_bytes!("../../models/vimednet-pen/best.safetensors");
/// The ensemble's other networks (`models/vimednet-pen/member-1.safetensors` and `member-2`,
/// `nets::member_file`), whose raw outputs are averaged with the first's.
const SHIPPED_MEMBERS: [&[u8]; 2] =
    [include_bytes!("../../models/vimednet-pen/member-1.safetensors"), include_bytes!("../../models/vimednet-pen/member-2.safetensors")];
/// Its digit verifier (`models/vimednet-pen/verifier.safetensors`, `nets::Verifier`).
const SHIPPED_VERIFIER: &[u8] = include_bytes!("../../models/vimednet-pen/verifier.safetensors");
/// Its digit reader (`models/vimednet-pen/reader.safetensors`, `nets::Reader`).
const SHIPPED_READER: &[u8] = include_bytes!("../../models/vimednet-pen/reader.safetensors");
/// The reader ensemble's other networks (`reader-member-1.safetensors` and `-2`,
/// `nets::reader_member_file`), whose probabilities are averaged with the reader's.
const SHIPPED_READER_MEMBERS: [&[u8]; 2] =
    [include_bytes!("../../models/vimednet-pen/reader-member-1.safetensors"), include_bytes!("../../models/vimednet-pen/reader-member-2.safetensors")];
/// What documents name the carried model.
const SHIPPED_NAME: &str = "shipped: models/vimednet-pen";

/// The shipped model (every network of its ensemble) with its verifier and readers, from the
/// bytes carried in the module.
fn shipped(device: &Device) -> Result<nets::Model, nets::Error> {
    let mut model = nets::Model::from_checkpoint_bytes(SHIPPED, "the shipped model", device)?;
    for (k, bytes) in SHIPPED_MEMBERS.into_iter().enumerate() {
        let name = format!("the shipped model's {}", nets::member_file(k + 1));
        model.add_member(nets::Model::from_checkpoint_bytes(bytes, &name, device)?, &name)?;
    }
    model.verifier = Some(nets::Verifier::from_bytes(SHIPPED_VERIFIER, "the shipped verifier", device)?);
    let mut reader = nets::Reader::from_bytes(SHIPPED_READER, "the shipped reader", device)?;
    for (k, bytes) in SHIPPED_READER_MEMBERS.into_iter().enumerate() {
        let name = format!("the shipped model's {}", nets::reader_member_file(k + 1));
        reader.add_member(nets::Reader::from_bytes(bytes, &name, device)?, &name)?;
    }
    model.reader = Some(reader);
    Ok(model)
}

/// A trained image-to-path network with its DMP constants and output standardization
/// (`im2path::Predictor`: the same code as `cargo xtask predict`).
#[pyclass(name = "Model", module = "im2path", frozen)]
#[derive(Debug)]
pub struct Model {
    inner: im2path::Predictor,
}

#[pymethods]
impl Model {
    /// Loads a model folder (`models/...`) or a run folder of `cargo xtask train` (its best
    /// checkpoint); without a path, the shipped default model, which finds the digit at any
    /// place and size in a photo and writes it the way people write it.
    #[staticmethod]
    #[pyo3(signature = (path = None))]
    fn load(py: Python<'_>, path: Option<PathBuf>) -> PyResult<Model> {
        let device = Device::Cpu;
        let inner = py.detach(|| match &path {
            Some(dir) => im2path::Predictor::load(Some(dir)),
            None => shipped(&device).map(|m| im2path::Predictor::from_model(m, SHIPPED_NAME)).map_err(im2path::Error::from),
        });
        Ok(Model { inner: inner.or_raise()? })
    }

    /// Reads every digit in `image`, a 2-D gray array (uint8 0–255, or floats in [0, 1]), in
    /// reading order (left to right, lines top to bottom), as `cargo xtask predict` does: a
    /// `Reading`, a sequence of one `Prediction` per digit (one for an image of one digit,
    /// none where nothing is taken for a digit). Light strokes on dark or dark ink on paper:
    /// both are tried, unless `invert` says (True: dark ink, False: light strokes). Each path
    /// has `points` samples. With `snap` (the default) each network path is moved onto the
    /// ink and fitted again; `snap=False` keeps its own. A pen-trained model reads a poorly
    /// traced digit again with its crop seen smaller, then closer; `read_once=True` reads each
    /// crop once (`predict --read-once`). `max_digits` is a hint: at most that
    /// many, the most digit-like. An image over `max_pixels` (640 × 480 by default, as on the
    /// command line) is searched downscaled to it; the paths are in the array's own pixels.
    #[pyo3(signature = (image, *, invert = None, points = 400, snap = true, read_once = false, max_digits = 32, max_pixels = im2path::SEARCH_PIXELS))]
    #[allow(clippy::too_many_arguments)]
    fn predict(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        invert: Option<bool>,
        points: usize,
        snap: bool,
        read_once: bool,
        max_digits: usize,
        max_pixels: usize,
    ) -> PyResult<Reading> {
        let gray = gray(image)?;
        let polarity = match invert {
            Some(true) => nets::Polarity::DarkInk,
            Some(false) => nets::Polarity::LightStrokes,
            None => nets::Polarity::Auto,
        };
        let reframe = if read_once { nets::Reframe::Never } else { nets::Reframe::ByModel };
        let predict = im2path::PredictOptions { points, polarity, snap: snap.then(nets::SnapOptions::default), reframe, ..im2path::PredictOptions::default() };
        let every = nets::EveryOptions { max_digits, ..Default::default() };
        let opts = im2path::ReadOptions { predict, every, max_pixels, ..im2path::ReadOptions::default() };
        let predictor = &self.inner;
        let reading = py.detach(|| predictor.read(&gray, &opts)).or_raise()?;
        let model = predictor.model();
        let head = model.train.net.output();
        let size = [gray.width as u32, gray.height as u32];
        let mut digits = Vec::with_capacity(reading.digits.len());
        for inner in &reading.digits {
            let time = match head.layout.kind {
                dmp::Kind::Time => Some(dmp::TimeDmp::from_vec(&inner.traced.path_params(head).or_raise()?, head.layout.dim, head.layout.n_basis).or_raise()?),
                dmp::Kind::ArcLength => None,
            };
            let prediction = Prediction { inner: inner.clone(), time, min_label_probability: opts.min_label_probability };
            digits.push(Py::new(py, prediction)?);
        }
        Ok(Reading { inner: reading, digits, size, source: predictor.source().to_string(), min_label_probability: opts.min_label_probability })
    }

    /// "vimednet", "cimednet" or "imednet".
    #[getter]
    fn net(&self) -> &'static str {
        self.inner.model().train.net.arch.name()
    }
    /// "aldmp" (a path over normalized arc length) or "dmp" (a time DMP).
    #[getter]
    fn head(&self) -> &'static str {
        match self.inner.model().train.net.head {
            dmp::Kind::ArcLength => "aldmp",
            dmp::Kind::Time => "dmp",
        }
    }
    /// The dataset kind it was trained on; "handwriting" and "pen" models find the digit anywhere.
    #[getter]
    fn trained_on(&self) -> &'static str {
        self.inner.model().dataset_kind.name()
    }
    /// The DMP constants of its outputs.
    #[getter]
    fn config(&self) -> primitives::Config {
        primitives::Config { inner: self.inner.model().dmp.clone() }
    }
    fn __repr__(&self) -> String {
        format!("Model(net={:?}, head={:?}, trained_on={:?}, source={:?})", self.net(), self.head(), self.trained_on(), self.inner.source())
    }
}

/// `image` as values in [0, 1]: uint8 divided by 255, floats as given (checked).
fn gray(image: &Bound<'_, PyAny>) -> PyResult<locate::Gray> {
    let shape = image.cast::<numpy::PyUntypedArray>().map(|a| a.shape().to_vec());
    if let Ok(shape) = &shape {
        if shape.len() != 2 {
            return Err(invalid(format!(
                "image must be a 2-D gray array (height, width), got shape {shape:?}; convert colour first, e.g. PIL's .convert(\"L\")"
            )));
        }
        too_large(shape[1], shape[0])?;
    }
    let (h, w, values): (usize, usize, Vec<f32>) = if let Ok(bytes) = image.extract::<PyReadonlyArray2<'_, u8>>() {
        let (h, w) = bytes.as_array().dim();
        (h, w, bytes.as_array().iter().map(|&v| f32::from(v) / 255.0).collect())
    } else {
        let floats: PyArrayLike2<'_, f32, AllowTypeChange> = image.extract()?;
        let (h, w) = floats.as_array().dim();
        let values: Vec<f32> = floats.as_array().iter().copied().collect();
        if let Some(v) = values.iter().find(|v| !(0.0..=1.0).contains(*v)) {
            return Err(invalid(format!("image values must be in [0, 1] (or uint8 0–255), found {v}")));
        }
        (h, w, values)
    };
    too_large(w, h)?;
    locate::Gray::from_vec(w, h, values).or_raise()
}

/// Refuses images over `nets::MAX_PIXELS` (`cargo xtask predict` downscales them; here the
/// caller does), before their values are copied.
fn too_large(w: usize, h: usize) -> PyResult<()> {
    if w.saturating_mul(h) > nets::MAX_PIXELS {
        return Err(invalid(format!(
            "image is {w}×{h}, over the {}-pixel limit (2048×2048); downscale it (the path comes back in its pixels)",
            nets::MAX_PIXELS
        )));
    }
    Ok(())
}

/// What `Model.predict` found in one image: every digit, in reading order (`im2path::Reading`).
#[pyclass(name = "Reading", module = "im2path", frozen, sequence)]
#[derive(Debug)]
pub struct Reading {
    inner: im2path::Reading,
    digits: Vec<Py<Prediction>>,
    size: [u32; 2],
    source: String,
    min_label_probability: f64,
}

#[pymethods]
impl Reading {
    /// The digits in reading order, one `Prediction` each.
    #[getter]
    fn digits(&self, py: Python<'_>) -> Vec<Py<Prediction>> {
        self.digits.iter().map(|d| d.clone_ref(py)).collect()
    }
    /// The number read, one character per digit: its label, or "?" where the reader is unsure.
    #[getter]
    fn text(&self) -> String {
        self.inner.text(self.min_label_probability)
    }
    /// Whether the image held more candidates than were read (the weakest were skipped).
    #[getter]
    fn truncated(&self) -> bool {
        self.inner.truncated
    }
    /// The `NAME.path.json` document `cargo xtask predict` writes for this image, as JSON
    /// text: `image` and `model` are the names it records (the command line records the file
    /// and the model folder as given).
    #[pyo3(signature = (image, model = None))]
    fn document(&self, image: &str, model: Option<&str>) -> String {
        im2path::PathDocument::new(&self.inner, image, self.size, model.unwrap_or(&self.source), self.min_label_probability).to_json()
    }
    fn __len__(&self) -> usize {
        self.digits.len()
    }
    fn __getitem__(&self, py: Python<'_>, index: isize) -> PyResult<Py<Prediction>> {
        let n = self.digits.len() as isize;
        let i = if index < 0 { index + n } else { index };
        if !(0..n).contains(&i) {
            return Err(pyo3::exceptions::PyIndexError::new_err(format!("digit {index} of a reading of {n}")));
        }
        Ok(self.digits[i as usize].clone_ref(py))
    }
    fn __repr__(&self) -> String {
        format!("Reading(text={:?}, digits={})", self.text(), self.digits.len())
    }
}

/// One digit `Model.predict` found: its strokes, their primitives, where it was and which
/// digit it is (`im2path::Prediction`).
#[pyclass(name = "Prediction", module = "im2path", frozen)]
#[derive(Debug)]
pub struct Prediction {
    inner: im2path::Prediction,
    time: Option<dmp::TimeDmp>,
    min_label_probability: f64,
}

impl Prediction {
    fn aldmps(&self) -> Vec<primitives::AlDmp> {
        let config = &self.inner.dmp;
        self.inner.strokes.iter().flat_map(|s| &s.segments).map(|a| primitives::AlDmp { inner: a.clone(), config: config.clone() }).collect()
    }
}

#[pymethods]
impl Prediction {
    /// The path, `(points, 2)`: input-image pixels for models that find the digit (x right, y
    /// down, origin at the top-left corner of the top-left pixel, pixel centres at +0.5), the
    /// 40×40 patch's pixels for the paper's models (`frame`); the strokes one after another.
    #[getter]
    fn path<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        convert::matrix(py, self.inner.path_px.clone())
    }
    /// The strokes in writing order, each `(points, 2)` in the frame of `path`: the pen is
    /// down along each and lifted between them.
    #[getter]
    fn strokes<'py>(&self, py: Python<'py>) -> Vec<Bound<'py, PyArray2<f64>>> {
        self.inner.strokes.iter().map(|s| convert::matrix(py, s.path_px.clone())).collect()
    }
    /// "image" or "patch": the frame of `path` and of the primitive.
    #[getter]
    fn frame(&self) -> &'static str {
        match self.inner.traced.frame {
            nets::Frame::Crop => "image",
            nets::Frame::Patch => "patch",
        }
    }
    /// The predicted AL-DMP in the frame of `path` (integrating it gives `path`), or None for
    /// a time-DMP model or a path of several segments (`segments`).
    #[getter]
    fn aldmp(&self) -> Option<primitives::AlDmp> {
        let all = self.aldmps();
        if all.len() == 1 { all.into_iter().next() } else { None }
    }
    /// The AL-DMP segments of every stroke in order, in the frame of `path`; empty for a time
    /// DMP.
    #[getter]
    fn segments(&self) -> Vec<primitives::AlDmp> {
        self.aldmps()
    }
    /// The predicted time DMP in the frame of `path`, or None for an AL-DMP model.
    #[getter]
    fn time_dmp(&self) -> Option<primitives::TimeDmp> {
        self.time.as_ref().map(|p| primitives::TimeDmp { inner: p.clone(), config: self.inner.dmp.clone() })
    }
    /// How sure the verifier is that a digit was found, 0–1, or None.
    #[getter]
    fn confidence(&self) -> Option<f64> {
        self.inner.confidence()
    }
    /// The digit read (0–9), or None where the reader is unsure (or the model has none).
    #[getter]
    fn label(&self) -> Option<u8> {
        self.inner.digit(self.min_label_probability)
    }
    /// The reader's probability for its most likely digit, 0–1, or None (no reader).
    #[getter]
    fn label_probability(&self) -> Option<f64> {
        self.inner.label.map(|l| l.probability)
    }
    /// The output parameters, in the network's own frame (the crop's 40×40 grid): snapped onto
    /// the ink when `snapped`, else the network's raw output.
    #[getter]
    fn parameters<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        convert::vector(py, self.inner.traced.params.clone())
    }
    /// Which way round the ink was read: "dark-ink" (dark on paper, inverted before reading)
    /// or "light-strokes", as the path document's `ink` spells it.
    #[getter]
    fn ink(&self) -> &'static str {
        match self.inner.traced.ink {
            nets::Ink::DarkInk => "dark-ink",
            nets::Ink::LightStrokes => "light-strokes",
        }
    }
    /// Whether the path was snapped onto the ink (`predict(snap=True)` with a crop-frame
    /// AL-DMP model).
    #[getter]
    fn snapped(&self) -> bool {
        self.inner.traced.snapped
    }
    /// The digit's ink box `(x0, y0, x1, y1)` in image pixels, or None (patch models).
    #[getter]
    fn bbox(&self) -> Option<(f64, f64, f64, f64)> {
        self.inner.traced.found.as_ref().map(|f| (f.bbox[0], f.bbox[1], f.bbox[2], f.bbox[3]))
    }
    /// The square the network read, `(x0, y0, side)` in image pixels, or None.
    #[getter]
    fn crop(&self) -> Option<(f64, f64, f64)> {
        self.inner.traced.crop.map(|c| (c.origin[0], c.origin[1], c.side))
    }
    /// How well the path agrees with its crop's ink, 0–1, or None (patch models).
    #[getter]
    fn agreement(&self) -> Option<f64> {
        self.inner.traced.agreement
    }
    /// The digit verifier's logit for the crop the path was traced in (above 0: taken for a
    /// digit), or None (a model without a verifier).
    #[getter]
    fn digit_logit(&self) -> Option<f64> {
        self.inner.traced.digit_logit
    }
    /// True when the digit was probably not found: the verifier took nothing in the image for
    /// a digit (without a verifier: the agreement is under 0.2).
    #[getter]
    fn doubtful(&self) -> bool {
        self.inner.traced.doubtful()
    }
    fn __repr__(&self) -> String {
        let agreement = self.inner.traced.agreement.map_or_else(|| "None".to_string(), |a| format!("{a:.3}"));
        format!(
            "Prediction(frame={:?}, strokes={}, points={}, agreement={agreement}, ink={:?})",
            self.frame(),
            self.inner.strokes.len(),
            self.inner.path_px.nrows(),
            self.ink()
        )
    }
}
