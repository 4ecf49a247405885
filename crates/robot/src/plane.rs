//! Mapping 2-D pixel paths onto a 3-D writing plane, with pen-up moves between segments.

use nalgebra::{DMatrix, Vector3};
use serde::{Deserialize, Serialize};

use crate::schedule::Quintic;
use crate::trajectory::{ticks, whole_steps};
use crate::{Error, Limits, Trajectory};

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
            unit: crate::trajectory::Unit::M,
            t: trajectory.t.clone(),
            s: trajectory.s.clone(),
            position: points(&trajectory.position),
            velocity: vectors(&trajectory.velocity),
            acceleration: vectors(&trajectory.acceleration),
            pen_down: trajectory.pen_down.clone(),
        })
    }

    /// Maps each segment onto the plane and joins them into one trajectory. Where a segment
    /// ends within `touch` of the next one's start (one stroke turning a corner), the pen
    /// stays down: a straight move closes the gap, if there is one. Elsewhere (separate
    /// strokes) the pen lifts by `approach_height`, travels above the next start, and lowers.
    /// Each move is a straight line on a quintic schedule sampled at `dt`, the shortest within
    /// `options.travel` (pen up) or `options.draw` (pen down; [`move_duration`]), so the robot
    /// is at rest where every segment starts and ends and no move is faster than its limits,
    /// however far apart the strokes lie.
    pub fn compose(&self, segments: &[Trajectory], options: &Compose) -> Result<Trajectory, Error> {
        let (_, _, _, lift) = self.frame()?;
        let mapped: Vec<Trajectory> = segments.iter().map(|s| self.map(s)).collect::<Result<_, _>>()?;
        let Some(first) = mapped.first() else {
            return Err(Error::Plane("no segments to compose".into()));
        };
        let Compose { travel, draw, dt, touch } = *options;
        let named = [
            ("travel speed limit", travel.max_speed),
            ("travel acceleration limit", travel.max_acceleration),
            ("speed limit", draw.max_speed),
            ("acceleration limit", draw.max_acceleration),
        ];
        for (name, v) in named {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::Plane(format!("the {name} must be finite and positive, got {v}")));
            }
        }
        if !(touch.is_finite() && touch >= 0.0) {
            return Err(Error::Plane(format!("touch distance must be finite and at least 0, got {touch}")));
        }
        let mut out = first.clone();
        for next in &mapped[1..] {
            let row = |m: &DMatrix<f64>, i: usize| Vector3::new(m[(i, 0)], m[(i, 1)], m[(i, 2)]);
            let (from, to) = (row(&out.position, out.len() - 1), row(&next.position, 0));
            let (s_from, s_to) = (*out.s.last().unwrap_or(&1.0), next.s[0]);
            let gap = (to - from).norm();
            if gap <= touch {
                if gap > 0.0 {
                    append(&mut out, &line(from, to, draw, dt, s_to, Pen::Down)?);
                }
            } else {
                let (up, above) = (from + lift * self.approach_height, to + lift * self.approach_height);
                for (a, b, s) in [(from, up, s_from), (up, above, s_to), (above, to, s_to)] {
                    append(&mut out, &line(a, b, travel, dt, s, Pen::Up)?);
                }
            }
            append(&mut out, next);
        }
        Ok(out)
    }
}

/// How [`WritingPlane::compose`] joins segments.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Compose {
    /// Speed and acceleration limits of the pen-up moves between two segments (lift, travel
    /// and lower), in metres per second and per second²: each takes the shortest quintic
    /// within them ([`move_duration`]).
    pub travel: Limits,
    /// The same for a pen-down move closing the gap between two segments of one stroke (the
    /// writing's own limits).
    pub draw: Limits,
    /// Controller step, seconds.
    pub dt: f64,
    /// Segments whose end and next start are at most this far apart (metres) are one stroke:
    /// the pen stays down between them.
    pub touch: f64,
}

/// Whether the pen touches the plane during a move.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pen {
    Up,
    Down,
}

/// The quintic's peak speed over the mean speed of a rest-to-rest move, `max σ' = 15/8`
/// (at mid-move), and its peak acceleration over distance / duration², `max |σ''| = 10/√3`
/// (at `r = (3 ± √3)/6`), for `σ(r) = 10r³ − 15r⁴ + 6r⁵`.
const QUINTIC_PEAK_SPEED: f64 = 15.0 / 8.0;
const QUINTIC_PEAK_ACCEL: f64 = 5.773_502_691_896_258;

/// The shortest duration of a straight rest-to-rest quintic move over `distance` within
/// `limits` (`T = max(15/8 · d / v_max, √(10/√3 · d / a_max))`), rounded up to whole steps of
/// `dt` ([`whole_steps`]; one step for a move of no length).
pub fn move_duration(distance: f64, limits: Limits, dt: f64) -> f64 {
    let t = (QUINTIC_PEAK_SPEED * distance / limits.max_speed).max((QUINTIC_PEAK_ACCEL * distance / limits.max_acceleration).sqrt());
    whole_steps(t, dt)
}

/// A straight move from `a` to `b` on a quintic schedule, the shortest within `limits`.
fn line(a: Vector3<f64>, b: Vector3<f64>, limits: Limits, dt: f64, s: f64, pen: Pen) -> Result<Trajectory, Error> {
    let duration = move_duration((b - a).norm(), limits, dt);
    let t = ticks(duration, dt)?;
    let n = t.len();
    let mut tr = Trajectory {
        unit: crate::trajectory::Unit::M,
        t: t.clone(),
        s: vec![s; n],
        position: DMatrix::zeros(n, 3),
        velocity: DMatrix::zeros(n, 3),
        acceleration: DMatrix::zeros(n, 3),
        pen_down: vec![pen == Pen::Down; n],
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
