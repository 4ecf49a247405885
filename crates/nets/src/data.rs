//! Datasets (`synth` folders) as tensors for training and evaluation.

use candle_core::{Device, Tensor};
use dmp::Kind;
use synth::Dataset;

use crate::{Error, Head};

/// A dataset's inputs and targets for one head.
#[derive(Debug)]
pub struct Data {
    /// Images `(n, 1, S, S)`, values in [0, 1].
    pub images: Tensor,
    /// Raw parameter targets, `n × P` flat (eqs 16–20 AL-DMPs, or time DMPs).
    pub params: Vec<f64>,
    /// Parameters per sample.
    pub p: usize,
    /// Path (AL-DMP: the path at M uniform normalized arc-length points) or trajectory
    /// (time DMP: T time samples) targets, `(n, M·2)` point-major.
    pub paths: Tensor,
    /// The grid of `paths`: normalized arc length (AL-DMP) or time in seconds (time DMP).
    pub grid: Vec<f64>,
    /// Digit of each sample.
    pub digits: Vec<u8>,
    /// The dataset's DMP constants.
    pub dmp: dmp::Config,
    /// A segmented head's targets ([`Data::load_for`]); None for a single primitive.
    pub segments: Option<SegmentTargets>,
}

/// What a segmented head ([`Head`]) trains on besides `Data::paths`, which then holds each
/// sample's K slot paths one after another, `(n, K·M·2)` (zeros in unused slots).
#[derive(Debug)]
pub struct SegmentTargets {
    /// `(n, K)`: each slot's share of the sample's path length (the shares of the slots it
    /// has sum to 1; 0 for the rest), so that the segmented loss weighs every pixel of path
    /// alike, as the path loss of one primitive does.
    pub mask: Tensor,
    /// `(n, K)`: one-hot of the segment count (column c − 1).
    pub count: Tensor,
    /// Segments of each sample.
    pub counts: Vec<usize>,
}

impl Data {
    /// Loads what the `head` trains on. Time-DMP targets follow the dataset's schedule
    /// (the TS warp for s-MNIST-TS).
    pub fn load(ds: &Dataset, head: Kind, device: &Device) -> Result<Data, Error> {
        let m = &ds.manifest;
        let n = ds.len();
        let s = m.image_size;
        let scale = 1.0 / m.pixel_max as f32;
        let [images, params, paths, digits] = Data::arrays(head, m.temporally_scaled);
        let images: Vec<f32> = ds.u8(images)?.into_iter().map(|v| v as f32 * scale).collect();
        let images = Tensor::from_vec(images, (n, 1, s, s), device)?;
        let grid = match head {
            Kind::ArcLength => dmp::path::uniform_grid(m.resample_points),
            Kind::Time => m.dmp_config.time_grid(),
        };
        let (path_name, params) = (paths.name(), ds.f64(params)?);
        let p = params.len() / n.max(1);
        let path_values: Vec<f32> = ds.f32(paths)?;
        let per = path_values.len() / n.max(1);
        if per != grid.len() * 2 {
            return Err(Error::Data(format!("{path_name} has {per} values per sample, expected {}", grid.len() * 2)));
        }
        let paths = Tensor::from_vec(path_values, (n, per), device)?;
        Ok(Data { images, params, p, paths, grid, digits: ds.u8(digits)?, dmp: m.dmp_config.clone(), segments: None })
    }

    /// The arrays [`Data::load`] reads for `head` from a dataset (temporally scaled or not):
    /// the images, the parameter targets, the path or trajectory targets and the digits.
    pub fn arrays(head: Kind, temporally_scaled: bool) -> [synth::Array; 4] {
        use synth::Array;
        let (params, paths) = match (head, temporally_scaled) {
            (Kind::ArcLength, _) => (Array::AldmpFit, Array::PathsResampled),
            (Kind::Time, false) => (Array::DmpFit, Array::Trajectories),
            (Kind::Time, true) => (Array::DmpFitTs, Array::TrajectoriesTs),
        };
        [Array::Images, params, paths, Array::Digit]
    }

    /// Loads what a network with output `head` trains on: [`Data::load`] for one primitive;
    /// for a segmented head, each sample's smooth segments (split at the path's corners by
    /// `synth`) in its first slots: as parameter targets their path-optimal AL-DMPs, as path
    /// targets those AL-DMPs sampled on the uniform grid (they reproduce the smooth segments
    /// to about 0.01 px, docs/dmp.md), with each slot's share of the length and the count.
    pub fn load_for(ds: &Dataset, head: Head, device: &Device) -> Result<Data, Error> {
        let mut data = Data::load(ds, head.layout.kind, device)?;
        if head.segments <= 1 {
            return Ok(data);
        }
        head.validate()?;
        let (n, k, p, m, d) = (data.len(), head.segments, head.layout.len(), data.grid.len(), head.layout.dim);
        let fits = ds.f64(synth::Array::SegmentAldmpOptimal)?;
        let offsets = ds.i64(synth::Array::SegmentOffsets)?;
        if offsets.len() != n + 1 || fits.len() != offsets[n].max(0) as usize * p {
            return Err(Error::Data(format!("segment_aldmp_optimal and segment_offsets do not describe {n} samples of {p} parameters")));
        }
        let solver = dmp::Solver::new(data.dmp.clone())?;
        let phi = solver.sensitivities(Kind::ArcLength, &data.grid, head.layout.dim)?;
        let (mut params, mut paths) = (vec![0.0; n * head.outputs()], vec![0.0f32; n * k * m * d]);
        let (mut mask, mut count, mut counts) = (vec![0.0f32; n * k], vec![0.0f32; n * k], Vec::with_capacity(n));
        for i in 0..n {
            let (a, b) = (offsets[i] as usize, offsets[i + 1] as usize);
            let c = b - a;
            if c == 0 || c > k {
                return Err(Error::Data(format!("sample {i} (a {}) has {c} segments; the head has {k} slots", data.digits[i])));
            }
            // ‖y0'‖ is a segment's length (eq 15).
            let length = |row: usize| fits[row * p + d..row * p + 2 * d].iter().map(|v| v * v).sum::<f64>().sqrt();
            let total: f64 = (a..b).map(length).sum::<f64>().max(1e-12);
            for (slot, row) in (a..b).enumerate() {
                let fit = &fits[row * p..(row + 1) * p];
                params[i * head.outputs() + slot * p..][..p].copy_from_slice(fit);
                let y = phi.apply(fit)?;
                for (j, out) in paths[(i * k + slot) * m * d..][..m * d].iter_mut().enumerate() {
                    *out = y[(j / d, j % d)] as f32;
                }
                mask[i * k + slot] = (length(row) / total) as f32;
            }
            count[i * k + c - 1] = 1.0;
            counts.push(c);
        }
        data.params = params;
        data.p = head.outputs();
        data.paths = Tensor::from_vec(paths, (n, k * m * d), device)?;
        let (mask, count) = (Tensor::from_vec(mask, (n, k), device)?, Tensor::from_vec(count, (n, k), device)?);
        data.segments = Some(SegmentTargets { mask, count, counts });
        Ok(data)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.digits.len()
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.digits.is_empty()
    }

    /// Side of the images.
    pub fn image_size(&self) -> usize {
        self.images.dim(3).unwrap_or(0)
    }
}

/// The test images at an extra size `N` (`images_{N}`) with the sample index of each row.
pub fn sized_images(ds: &Dataset, size: usize, device: &Device) -> Result<(Tensor, Vec<usize>), Error> {
    let name = synth::Array::SizedImages(size);
    if ds.shape(name).is_none() {
        return Err(Error::Data(format!("the dataset has no {size}×{size} test images (it was generated without that size); it has {:?}", ds.manifest.sizes)));
    }
    let index: Vec<usize> = ds.i64(synth::Array::SizedIndex)?.into_iter().map(|i| i as usize).collect();
    let scale = 1.0 / ds.manifest.pixel_max as f32;
    let values: Vec<f32> = ds.u8(name)?.into_iter().map(|v| v as f32 * scale).collect();
    Ok((Tensor::from_vec(values, (index.len(), 1, size, size), device)?, index))
}
