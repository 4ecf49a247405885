//! Mapping 2-D pixel paths onto a 3-D writing plane, with pen-up moves between segments.

use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};

use crate::schedule::Quintic;
use crate::{Error, Trajectory, trajectory::ticks};

/// A plane in the robot's frame: pixel `(u, v)` goes to `origin + scale·(u·x̂ + v·ŷ)`.
///
/// `x_axis` and `y_axis` are normalized on use and must not be parallel; the pen lifts
/// along `ŷ × x̂` — for image axes (x right, y down) laid on a table as `x̂ = (1, 0, 0)`,
/// `ŷ = (0, −1, 0)` (the digit upright seen from above) that is `+z`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WritingPlane {
    /// Where pixel (0, 0) lands, in metres.
    pub origin: [f64; 3],
    /// Direction of the image's x axis.
    pub x_axis: [f64; 3],
    /// Direction of the image's y axis (down in the image).
    pub y_axis: [f64; 3],
    /// Metres per pixel.
    pub scale: f64,
    /// Pen-up height above the plane for moves between segments, in metres.
    pub approach_height: f64,
}

impl Default for WritingPlane {
    /// A table plane at the origin, digit upright seen from above, 40 px = 8 cm, 2 cm lift.
    fn default() -> Self {
        WritingPlane { origin: [0.0; 3], x_axis: [1.0, 0.0, 0.0], y_axis: [0.0, -1.0, 0.0], scale: 0.002, approach_height: 0.02 }
    }
}

impl WritingPlane {
    fn frame(&self) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>, Vector3<f64>), Error> {
        let o = Vector3::from(self.origin);
        let (x, y) = (Vector3::from(self.x_axis), Vector3::from(self.y_axis));
        let lift = y.cross(&x);
        if !(self.scale.is_finite() && self.scale > 0.0) || !self.approach_height.is_finite() {
            return Err(Error::Plane(format!("scale must be positive and finite, got {}", self.scale)));
        }
        if x.norm() == 0.0 || y.norm() == 0.0 || lift.norm() < 1e-9 * x.norm() * y.norm() {
            return Err(Error::Plane("x_axis and y_axis must be non-zero and not parallel".into()));
        }
        Ok((o, x.normalize(), y.normalize(), lift.normalize()))
    }

    /// Maps a 2-D trajectory in pixels onto the plane: positions, velocities and
    /// accelerations in metres.
    pub fn map(&self, trajectory: &Trajectory) -> Result<Trajectory, Error> {
        if trajectory.dim() != 2 {
            return Err(Error::Plane(format!("only 2-D paths map onto a plane, got {}-D", trajectory.dim())));
        }
        let (o, x, y, _) = self.frame()?;
        // Vectors (velocities, accelerations) are scaled and rotated; points also moved to
        // the plane's origin.
        let vectors = |m: &DMatrix<f64>| DMatrix::from_fn(m.nrows(), 3, |i, c| ((x * m[(i, 0)] + y * m[(i, 1)]) * self.scale)[c]);
        let points = |m: &DMatrix<f64>| {
            let mut v = vectors(m);
            v.row_iter_mut().for_each(|mut row| (0..3).for_each(|c| row[c] += o[c]));
            v
        };
        Ok(Trajectory {
            unit: "m".into(),
            t: trajectory.t.clone(),
            s: trajectory.s.clone(),
            position: points(&trajectory.position),
            velocity: vectors(&trajectory.velocity),
            acceleration: vectors(&trajectory.acceleration),
            pen_down: trajectory.pen_down.clone(),
        })
    }

    /// Maps each segment onto the plane and joins them into one trajectory: after each
    /// segment the pen lifts by `approach_height`, travels above the next start, and
    /// lowers; each of the three moves is a straight line on a quintic schedule lasting
    /// `transit / 3`, sampled at `dt`.
    pub fn compose(&self, segments: &[Trajectory], transit: f64, dt: f64) -> Result<Trajectory, Error> {
        let (_, _, _, lift) = self.frame()?;
        let mapped: Vec<Trajectory> = segments.iter().map(|s| self.map(s)).collect::<Result<_, _>>()?;
        let Some(first) = mapped.first() else {
            return Err(Error::Plane("no segments to compose".into()));
        };
        if !(transit.is_finite() && transit > 0.0) {
            return Err(Error::Plane(format!("transit time must be positive, got {transit}")));
        }
        let mut out = first.clone();
        for next in &mapped[1..] {
            let from = out.position.row(out.len() - 1).transpose();
            let to = next.position.row(0).transpose();
            let up = Vector3::new(from[0], from[1], from[2]) + lift * self.approach_height;
            let above = Vector3::new(to[0], to[1], to[2]) + lift * self.approach_height;
            let legs = [
                (Vector3::new(from[0], from[1], from[2]), up, *out.s.last().unwrap_or(&1.0)),
                (up, above, next.s[0]),
                (above, Vector3::new(to[0], to[1], to[2]), next.s[0]),
            ];
            for (a, b, s) in legs {
                append(&mut out, &line(a, b, transit / 3.0, dt, s)?);
            }
            append(&mut out, next);
        }
        Ok(out)
    }
}

/// A pen-up straight move from `a` to `b` on a quintic schedule.
fn line(a: Vector3<f64>, b: Vector3<f64>, duration: f64, dt: f64, s: f64) -> Result<Trajectory, Error> {
    let t = ticks(duration, dt)?;
    let n = t.len();
    let mut tr = Trajectory {
        unit: "m".into(),
        t: t.clone(),
        s: vec![s; n],
        position: DMatrix::zeros(n, 3),
        velocity: DMatrix::zeros(n, 3),
        acceleration: DMatrix::zeros(n, 3),
        pen_down: vec![false; n],
    };
    for (i, &ti) in t.iter().enumerate() {
        let (s, ds, dds) = Quintic::unit(ti / duration);
        for c in 0..3 {
            tr.position[(i, c)] = a[c] + (b[c] - a[c]) * s;
            tr.velocity[(i, c)] = (b[c] - a[c]) * ds / duration;
            tr.acceleration[(i, c)] = (b[c] - a[c]) * dds / (duration * duration);
        }
    }
    Ok(tr)
}

/// Appends `next` after `out`, dropping `next`'s first sample (it repeats `out`'s last
/// position at the same instant) and shifting its times.
fn append(out: &mut Trajectory, next: &Trajectory) {
    let t0 = out.duration();
    let (n0, n1) = (out.len(), next.len() - 1);
    let grow = |a: &DMatrix<f64>, b: &DMatrix<f64>| DMatrix::from_fn(n0 + n1, a.ncols(), |i, c| if i < n0 { a[(i, c)] } else { b[(i - n0 + 1, c)] });
    out.position = grow(&out.position, &next.position);
    out.velocity = grow(&out.velocity, &next.velocity);
    out.acceleration = grow(&out.acceleration, &next.acceleration);
    out.t.extend(next.t[1..].iter().map(|t| t + t0));
    out.s.extend_from_slice(&next.s[1..]);
    out.pen_down.extend_from_slice(&next.pen_down[1..]);
}
