//! [`Predictor`]: a model loaded once, and an image traced into strokes with pen lifts.

use std::path::{Path, PathBuf};

use dmp::Kind;
use nalgebra::DMatrix;

use crate::{Error, Loaded};

/// The folder name, under `models/`, of the model [`Predictor::load`] loads without a folder.
pub const DEFAULT_MODEL: &str = "vimednet-pen";

/// `models/DEFAULT_MODEL` of this checkout.
pub fn default_model_dir() -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    // crates/im2path → the workspace root.
    crate_dir.parent().and_then(Path::parent).unwrap_or(crate_dir).join("models").join(DEFAULT_MODEL)
}

/// How [`Predictor::predict`] reads an image.
#[derive(Clone, Debug)]
pub struct PredictOptions {
    /// Light strokes on dark, dark ink on paper, or both tried (the default).
    pub polarity: nets::Polarity,
    /// Snap every segment onto the ink and fit it again (the default), or keep the network's
    /// own output (`None`).
    pub snap: Option<nets::SnapOptions>,
    /// Samples of the whole path (`Prediction::traced`), shared among the strokes.
    pub points: usize,
    /// The gap (the network's 40-px grid) above which consecutive segments are separate strokes.
    pub pen_lift_gap: f64,
    /// Whether a poorly traced digit is read again with its crop seen smaller, then closer
    /// (`nets::Reframe::ByModel`, the default: a pen-trained model does; docs/nets.md "Reading
    /// a poor trace again, smaller").
    pub reframe: nets::Reframe,
}

impl Default for PredictOptions {
    fn default() -> PredictOptions {
        PredictOptions {
            polarity: nets::Polarity::Auto,
            snap: Some(nets::SnapOptions::default()),
            points: 400,
            pen_lift_gap: nets::PEN_LIFT_GAP,
            reframe: nets::Reframe::ByModel,
        }
    }
}

/// One stroke: the pen down from its first point to its last, lifted before the next.
#[derive(Clone, Debug)]
pub struct Stroke {
    /// Its path, input-image pixels (x right, y down, origin at the top-left corner).
    pub path_px: DMatrix<f64>,
    /// Its AL-DMP segments in order (split at its sharp corners), in input-image pixels.
    pub segments: Vec<dmp::AlDmp>,
}

/// What [`Predictor::predict`] found.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// The search's and the network's result, in the pixels of the image the network read.
    pub traced: nets::Traced,
    /// The strokes in writing order (one, without segments, for a time-DMP model).
    pub strokes: Vec<Stroke>,
    /// The whole path, the strokes one after another, input-image pixels.
    pub path_px: DMatrix<f64>,
    /// Network pixels per input pixel (below 1 where the image was downscaled).
    pub input_scale: f64,
    /// The DMP constants of every primitive.
    pub dmp: dmp::Config,
    /// The pen-lift gap in input pixels ([`PredictOptions::pen_lift_gap`] × the crop's scale).
    pub pen_lift_gap_px: f64,
    /// The digit the model's reader takes it for (`nets::Reader`), where the model has one.
    pub label: Option<nets::Label>,
}

impl Prediction {
    /// The digit read, where the reader is at least `min_probability` sure of it.
    pub fn digit(&self, min_probability: f64) -> Option<u8> {
        self.label.filter(|l| l.probability >= min_probability).map(|l| l.digit)
    }

    /// The digit verifier's confidence that the square read holds a digit, 0–1
    /// (the logistic of its logit), where the model has a verifier.
    pub fn confidence(&self) -> Option<f64> {
        self.traced.digit_logit.map(|z| 1.0 / (1.0 + (-z).exp()))
    }
}

/// A trained model ready to trace images.
#[derive(Debug)]
pub struct Predictor {
    model: nets::Model,
    source: String,
}

impl Predictor {
    /// Loads a model folder (`models/...`, or a run folder of training: its best checkpoint),
    /// or without one the shipped default ([`default_model_dir`]).
    pub fn load(dir: Option<&Path>) -> Result<Predictor, Error> {
        let path = dir.map_or_else(default_model_dir, Path::to_path_buf);
        let model =
            nets::Model::load(&path, nets::Checkpoint::Best, &candle_core::Device::Cpu).map_err(|source| Error::Model { path: path.clone(), source })?;
        Ok(Predictor::from_model(model, path.display().to_string()))
    }

    /// A model already in memory (e.g. from bytes), named `source` in documents.
    pub fn from_model(model: nets::Model, source: impl Into<String>) -> Predictor {
        // The rollouts' lattice (`dmp::Solver`, once per process: a third of a cold start's
        // time on 2 cores), built in the background while the first image is read and
        // searched; the first rollout waits for it if it is not done.
        let dmp = model.dmp.clone();
        rayon::spawn(move || drop(dmp::Solver::new(dmp)));
        Predictor { model, source: source.into() }
    }

    /// The network, its head and training settings.
    pub fn model(&self) -> &nets::Model {
        &self.model
    }

    /// Where the model came from.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// Traces the digit of `image` (values in [0, 1], any size up to `nets::MAX_PIXELS`).
    pub fn predict(&self, image: &locate::Gray, opts: &PredictOptions) -> Result<Prediction, Error> {
        self.predict_scaled(image, 1.0, opts)
    }

    /// [`Predictor::predict`] on a decoded file, the results in the file's own pixels.
    pub fn predict_loaded(&self, loaded: &Loaded, opts: &PredictOptions) -> Result<Prediction, Error> {
        self.predict_scaled(&loaded.gray, loaded.scale, opts)
    }

    fn predict_scaled(&self, image: &locate::Gray, input_scale: f64, opts: &PredictOptions) -> Result<Prediction, Error> {
        check(opts)?;
        let traced = nets::trace(&self.model, image, &trace_options(opts))?;
        let label = nets::read_label(&self.model, image, &traced)?;
        self.prediction(traced, label, input_scale, opts)
    }

    /// A trace as a prediction: its strokes split at the pen lifts, in input pixels.
    fn prediction(&self, traced: nets::Traced, label: Option<nets::Label>, input_scale: f64, opts: &PredictOptions) -> Result<Prediction, Error> {
        let model = &self.model;
        let head = model.train.net.output();
        let to_input = 1.0 / input_scale;
        let gap = opts.pen_lift_gap * traced.scale();
        let path_px = &traced.path * to_input;
        let strokes = if head.layout.kind == Kind::ArcLength {
            let solver = dmp::Solver::new(model.dmp.clone())?;
            let params = traced.path_params(head)?;
            let segments: Vec<dmp::AlDmp> = head
                .segment_params(&params)
                .into_iter()
                .map(|p| head.layout.similar(p, to_input, &[0.0, 0.0]).and_then(|q| dmp::AlDmp::from_vec(&q, head.layout.dim, head.layout.n_basis)))
                .collect::<Result<_, _>>()?;
            let parts = head.strokes(&solver, &params, opts.points, gap)?;
            let firsts: Vec<usize> = parts.iter().map(|(k, _)| *k).chain([segments.len()]).collect();
            parts.into_iter().enumerate().map(|(j, (k, path))| Stroke { path_px: path * to_input, segments: segments[k..firsts[j + 1]].to_vec() }).collect()
        } else {
            vec![Stroke { path_px: path_px.clone(), segments: Vec::new() }]
        };
        Ok(Prediction { traced, strokes, path_px, input_scale, dmp: model.dmp.clone(), pen_lift_gap_px: gap * to_input, label })
    }

    /// Every digit of `image` in reading order ([`Reading`]; values in [0, 1]).
    pub fn read(&self, image: &locate::Gray, opts: &ReadOptions) -> Result<Reading, Error> {
        self.read_scaled(image, 1.0, opts)
    }

    /// [`Predictor::read`] on a decoded file, the results in the file's own pixels.
    pub fn read_loaded(&self, loaded: &Loaded, opts: &ReadOptions) -> Result<Reading, Error> {
        self.read_scaled(&loaded.gray, loaded.scale, opts)
    }

    /// Every digit `nets::trace_every` finds. Where it finds none, or one that is not
    /// [`settled`] (the frame cuts it, or its path agrees low with its ink), the single-digit
    /// search ([`Predictor::predict`], with its window search and its choice among framings)
    /// is the answer instead, kept when it frames the same digit, or a whole one where the
    /// frame cuts the one found (one found), or when the verifier accepts it or doubts it no
    /// more than [`nets::LONE_LOGIT`] (none found; then it is flagged, `Traced::doubtful`): an
    /// image whose most digit-like piece the verifier rejects outright reads as none.
    fn read_scaled(&self, image: &locate::Gray, input_scale: f64, opts: &ReadOptions) -> Result<Reading, Error> {
        check(&opts.predict)?;
        opts.every.check()?;
        opts.check_max_pixels()?;
        let to = crate::image_io::fitted((image.width, image.height), opts.max_pixels);
        let reduced;
        let (image, input_scale) = if to == (image.width, image.height) {
            (image, input_scale)
        } else {
            reduced = image.downscaled(to.0, to.1).map_err(nets::Error::from)?;
            (&reduced, input_scale * to.0 as f64 / image.width as f64)
        };
        let trace = trace_options(&opts.predict);
        // A model without a verifier (or a paper model, which reads the whole image) cannot
        // tell digits from clutter: it reads the one digit `predict` finds.
        let searches = self.model.verifier.is_some() && self.model.dataset_kind.crop_frame();
        let every = if searches { Some(nets::trace_every(&self.model, image, &trace, &opts.every)?) } else { None };
        let (candidates, truncated) = every.as_ref().map_or((0, false), |e| (e.candidates, e.truncated));
        let mut found: Vec<(nets::Traced, Option<nets::Label>)> = every.map_or_else(Vec::new, |e| e.digits.into_iter().map(|d| (d.traced, d.label)).collect());
        let settled = found.len() == 1 && settled(&found[0].0, (image.width, image.height));
        if found.len() <= 1 && !settled {
            let single = match nets::trace(&self.model, image, &trace) {
                Ok(t) => Some(t),
                Err(nets::Error::Locate(locate::Error::NoInk { .. })) => None,
                Err(e) => return Err(e.into()),
            };
            if let Some(t) = single {
                if !searches || single_stands(found.first().map(|(f, _)| f), &t, (image.width, image.height), opts.every.same_digit) {
                    let label = nets::read_label(&self.model, image, &t)?;
                    found = vec![(t, label)];
                }
            }
        }
        let digits = found.into_iter().map(|(t, label)| self.prediction(t, label, input_scale, &opts.predict)).collect::<Result<_, _>>()?;
        Ok(Reading { digits, candidates, truncated, input_scale, frame: nets::Frame::of(self.model.dataset_kind), dmp: self.model.dmp.clone() })
    }
}

/// Whether the one digit the search for every digit found, `found`, is the answer without the
/// single-digit search: the frame does not cut it, and its path agrees with its ink at least
/// [`nets::LOW_AGREEMENT`] (where the single search would not look for a better framing) or
/// the verifier is sure of it ([`SURE_LOGIT`]). On the tuning parts of `eval --real` and
/// `--numbers` every lost image and found digit stayed the same without the second search for
/// a digit agreeing so (precision moved by 0.02 px on two subsets), the tuning writers' sheet
/// DTW 0.37 against 0.38 px; the mean read of 60 one-digit 200 px sheet photos took 25–27 ms
/// against 38–40 (a timing example, three runs each, alternated).
fn settled(found: &nets::Traced, size: (usize, usize)) -> bool {
    let whole = found.found.as_ref().is_none_or(|f| !nets::cut_by_frame(&f.bbox, size.0, size.1));
    let agrees = found.agreement.is_some_and(|a| a >= nets::LOW_AGREEMENT);
    let sure = found.digit_logit.is_some_and(|z| z >= SURE_LOGIT);
    whole && (agrees || sure)
}

/// See [`settled`]: the least verifier logit of a whole digit that is not searched for again
/// although its path agrees low with its ink. For a whole digit the single search can only
/// frame the same digit again ([`single_stands`]), and it took 100–240 ms of a 200 px sheet
/// photo whose thin strokes agree low (11 of tuning writer 008's 50 digits). Chosen on the
/// tuning parts: with a bar of 8 the tuning writers' DTW was the same (16 of 400 traces moved,
/// by 0.003 px in all) and real MNIST lost the same images (13 of 1,500 traced worse by more
/// than 0.05 px, 8 better), while a bar of 4 lost one more on `photo-200` and 0 (any digit the
/// verifier accepts) two more; the slowest digit's mean read over the tuning writers' sheet
/// photos fell from about 31 to 20 ms (a timing example, one run each, beside a training).
const SURE_LOGIT: f64 = 8.0;

/// Whether the single-digit search's trace `single` is the answer where the search for every
/// digit found `found` (one digit or none) in an image of `size` (width, height): with none,
/// where the verifier takes `single` for a digit or doubts it no more than
/// [`nets::LONE_LOGIT`] (a lone 1); with one, where `single` frames the same digit (boxes
/// overlapping by more than `same_digit`), or a whole digit the verifier accepts where the
/// frame cuts the one found (the search for every digit keeps a cut piece only where it has
/// nothing else).
fn single_stands(found: Option<&nets::Traced>, single: &nets::Traced, size: (usize, usize), same_digit: f64) -> bool {
    let bbox = |t: &nets::Traced| t.found.as_ref().map(|f| f.bbox);
    let cut = |t: &nets::Traced| bbox(t).is_some_and(|b| nets::cut_by_frame(&b, size.0, size.1));
    match found {
        None => single.digit_logit.is_none_or(|z| z >= nets::LONE_LOGIT),
        Some(f) => {
            let same = bbox(f).zip(bbox(single)).is_some_and(|(a, b)| nets::overlap(&a, &b) > same_digit);
            same || (cut(f) && !cut(single) && !single.doubtful())
        }
    }
}

/// Checks the options of a prediction, naming each.
fn check(opts: &PredictOptions) -> Result<(), Error> {
    if !(2..=100_000).contains(&opts.points) {
        return Err(Error::Options(format!("points must be 2 to 100000, got {}", opts.points)));
    }
    if !(opts.pen_lift_gap.is_finite() && opts.pen_lift_gap > 0.0) {
        return Err(Error::Options(format!("the pen-lift gap must be positive, got {}", opts.pen_lift_gap)));
    }
    Ok(())
}

fn trace_options(opts: &PredictOptions) -> nets::TraceOptions {
    nets::TraceOptions { points: opts.points, polarity: opts.polarity, snap: opts.snap, reframe: opts.reframe }
}

/// How [`Predictor::read`] reads an image of one or more digits.
#[derive(Clone, Debug)]
pub struct ReadOptions {
    /// How each digit is traced.
    pub predict: PredictOptions,
    /// How the digits are looked for.
    pub every: nets::EveryOptions,
    /// A digit's label is given only where the reader is at least this sure (else `None`).
    pub min_label_probability: f64,
    /// The most pixels the search reads an image at: a larger one is downscaled to it (the
    /// area average; the paths come back in its own pixels). [`SEARCH_PIXELS`] by default.
    pub max_pixels: usize,
}

/// [`ReadOptions::max_pixels`] by default: a VGA frame, 640 × 480. The networks read each
/// digit at 40 or 80 px, so a digit loses nothing down to about a tenth of such a frame's
/// height; the search's time grows with the pixels (about 0.15 ms per thousand on 2 cores), and
/// a 12 MP phone photo read whole spent over a second on it. A digit smaller than about 3 % of
/// a large photo's height is then too small to find: crop the photo, or allow more pixels.
pub const SEARCH_PIXELS: usize = 640 * 480;

/// The least [`ReadOptions::max_pixels`] allowed: 64 × 64.
pub const MIN_SEARCH_PIXELS: usize = 64 * 64;

impl Default for ReadOptions {
    fn default() -> ReadOptions {
        ReadOptions {
            predict: PredictOptions::default(),
            every: nets::EveryOptions::default(),
            min_label_probability: MIN_LABEL_PROBABILITY,
            max_pixels: SEARCH_PIXELS,
        }
    }
}

impl ReadOptions {
    /// Checks [`ReadOptions::max_pixels`]: [`MIN_SEARCH_PIXELS`] to `nets::MAX_PIXELS`.
    pub fn check_max_pixels(&self) -> Result<(), Error> {
        if !(MIN_SEARCH_PIXELS..=nets::MAX_PIXELS).contains(&self.max_pixels) {
            return Err(Error::Options(format!("the search's most pixels must be {MIN_SEARCH_PIXELS} to {}, got {}", nets::MAX_PIXELS, self.max_pixels)));
        }
        Ok(())
    }
}

/// The reader's least probability for a label in [`ReadOptions::default`].
pub const MIN_LABEL_PROBABILITY: f64 = 0.6;

/// What [`Predictor::read`] found: every digit, in reading order.
#[derive(Clone, Debug)]
pub struct Reading {
    /// The digits, left to right, lines top to bottom.
    pub digits: Vec<Prediction>,
    /// Candidates the verifier read.
    pub candidates: usize,
    /// Whether there were more candidates than were read (`nets::EveryOptions::max_candidates`).
    pub truncated: bool,
    /// Network pixels per input pixel.
    pub input_scale: f64,
    /// The frame of every digit's paths.
    pub frame: nets::Frame,
    /// The DMP constants of every primitive.
    pub dmp: dmp::Config,
}

impl Reading {
    /// The number read: each digit's label, `?` where the reader is under `min_probability`
    /// sure (or the model has no reader).
    pub fn text(&self, min_probability: f64) -> String {
        self.digits.iter().map(|d| d.digit(min_probability).map_or('?', |k| char::from(b'0' + k))).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A crop-frame trace found at `bbox` with the verifier's logit `z` (its path does not
    /// matter to [`single_stands`]).
    fn traced(bbox: [f64; 4], z: f64) -> nets::Traced {
        nets::Traced {
            params: Vec::new(),
            path: nalgebra::DMatrix::zeros(0, 2),
            frame: nets::Frame::Crop,
            found: Some(locate::Found { bbox, ink_pixels: 1, pieces: 1 }),
            crop: None,
            agreement: None,
            ink: nets::Ink::LightStrokes,
            digit_logit: Some(z),
            snapped: false,
        }
    }

    const SIZE: (usize, usize) = (200, 200);

    #[test]
    fn one_whole_digit_that_agrees_with_its_ink_or_is_surely_a_digit_is_not_searched_for_again() {
        let with = |bbox: [f64; 4], agreement: f64, z: f64| nets::Traced { agreement: Some(agreement), ..traced(bbox, z) };
        let (digit, cut) = ([90.0, 60.0, 110.0, 90.0], [150.0, 170.0, 165.0, 200.0]);
        assert!(settled(&with(digit, nets::LOW_AGREEMENT + 0.1, -2.0), SIZE), "whole and agreeing, though doubted");
        assert!(settled(&with(digit, nets::LOW_AGREEMENT - 0.1, SURE_LOGIT + 1.0), SIZE), "whole and surely a digit, though agreeing low");
        assert!(!settled(&with(digit, nets::LOW_AGREEMENT - 0.1, SURE_LOGIT - 1.0), SIZE), "agreeing low and accepted, but not surely");
        assert!(!settled(&with(digit, nets::LOW_AGREEMENT - 0.1, -2.0), SIZE), "agreeing low and doubted: the digit may have been missed");
        assert!(!settled(&with(cut, 0.9, 3.0), SIZE), "cut by the frame");
    }

    #[test]
    fn a_lone_digit_the_verifier_doubts_a_little_is_read_and_one_it_rejects_is_not() {
        let one = [90.0, 60.0, 96.0, 90.0];
        assert!(single_stands(None, &traced(one, 2.0), SIZE, 0.4), "accepted");
        assert!(single_stands(None, &traced(one, nets::LONE_LOGIT + 0.5), SIZE, 0.4), "doubted, read (flagged)");
        assert!(!single_stands(None, &traced(one, nets::LONE_LOGIT - 0.5), SIZE, 0.4), "rejected: no digit");
    }

    #[test]
    fn a_whole_digit_beats_a_piece_the_frame_cuts_but_not_a_whole_one() {
        let (digit, cut) = ([90.0, 60.0, 110.0, 90.0], [150.0, 170.0, 165.0, 200.0]);
        assert!(single_stands(Some(&traced(cut, 1.0)), &traced(digit, 3.0), SIZE, 0.4), "the cut piece yields");
        assert!(!single_stands(Some(&traced(cut, 1.0)), &traced(digit, -1.0), SIZE, 0.4), "not to a doubted one");
        assert!(!single_stands(Some(&traced(digit, 3.0)), &traced([20.0, 20.0, 40.0, 50.0], 9.0), SIZE, 0.4), "a whole digit stays");
        assert!(!single_stands(Some(&traced(cut, 1.0)), &traced([0.0, 20.0, 20.0, 50.0], 5.0), SIZE, 0.4), "the single search's is cut too");
        assert!(single_stands(Some(&traced(digit, 3.0)), &traced([91.0, 61.0, 110.0, 91.0], -2.0), SIZE, 0.4), "the same digit framed again");
    }
}
