//! [`Prediction::trajectory`]: every segment on its own quintic schedule (the robot rests at
//! each corner), composed on a writing plane with pen-up moves between strokes.

use crate::{Error, Prediction};

/// How the robot writes a prediction.
#[derive(Clone, Debug, PartialEq)]
pub struct TrajectoryOptions {
    /// The whole writing time, seconds, shared among the segments in proportion to their
    /// shortest durations; `None`: the shortest within the limits.
    pub duration: Option<f64>,
    /// Speed limit on the writing plane, m/s.
    pub max_speed: f64,
    /// Acceleration limit on the writing plane, m/s².
    pub max_accel: f64,
    /// Controller step, seconds.
    pub dt: f64,
    /// Metres per input-image pixel on the writing plane.
    pub metres_per_px: f64,
    /// Speed limit of the moves between strokes and digits (pen up, across, down), m/s: each
    /// is the shortest quintic within this and [`TrajectoryOptions::travel_accel`].
    pub travel_speed: f64,
    /// Acceleration limit of the moves between strokes and digits, m/s².
    pub travel_accel: f64,
    /// How high the pen lifts off the plane between strokes, metres.
    pub lift_height: f64,
}

impl Default for TrajectoryOptions {
    /// Writing at 5 cm/s and 0.5 m/s², moving between strokes at 15 cm/s and 0.5 m/s² (pen
    /// plotters travel with the pen up about three times as fast as they draw), 10 ms, 2 mm
    /// per pixel, the pen lifted 2 cm.
    fn default() -> TrajectoryOptions {
        TrajectoryOptions {
            duration: None,
            max_speed: 0.05,
            max_accel: 0.5,
            dt: 0.01,
            metres_per_px: 0.002,
            travel_speed: 0.15,
            travel_accel: 0.5,
            lift_height: robot::WritingPlane::default().approach_height,
        }
    }
}

impl TrajectoryOptions {
    /// Checks every option, naming it and its unit.
    pub fn check(&self) -> Result<(), Error> {
        let positive = |name: &str, v: f64, unit: &str| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(Error::Options(format!("{name} must be finite and positive, got {v} {unit}"))) }
        };
        positive("the pixel size", self.metres_per_px, "m/px")?;
        positive("the controller step", self.dt, "s")?;
        positive("the speed limit", self.max_speed, "m/s")?;
        positive("the acceleration limit", self.max_accel, "m/s²")?;
        positive("the travel speed limit", self.travel_speed, "m/s")?;
        positive("the travel acceleration limit", self.travel_accel, "m/s²")?;
        positive("the lift height", self.lift_height, "m")?;
        if let Some(t) = self.duration {
            positive("the duration", t, "s")?;
        }
        Ok(())
    }
}

impl Prediction {
    /// The robot trajectory of every stroke's segments, in writing order, on the default
    /// writing plane: the pen down across one stroke's corners, lifted between strokes.
    /// Returns the trajectory and the shortest writing time within the limits (an explicit
    /// duration shorter than it is kept, and the limits are then exceeded).
    pub fn trajectory(&self, opts: &TrajectoryOptions) -> Result<(robot::Trajectory, f64), Error> {
        compose(std::slice::from_ref(self), opts)
    }
}

impl crate::Reading {
    /// One robot trajectory for the whole number: every digit's strokes in reading order, each
    /// digit where it is on the page (so the digits keep their places and sizes), the pen
    /// lifted between strokes and between digits. See [`Prediction::trajectory`].
    pub fn trajectory(&self, opts: &TrajectoryOptions) -> Result<(robot::Trajectory, f64), Error> {
        if self.digits.is_empty() {
            return Err(Error::Options("no digit was found, so there is nothing to write".into()));
        }
        compose(&self.digits, opts)
    }
}

/// The segments of `digits`' strokes one after another, each on its quintic schedule, composed
/// on the writing plane with a pen-up move wherever a segment starts away from the last one's
/// end.
fn compose(digits: &[Prediction], opts: &TrajectoryOptions) -> Result<(robot::Trajectory, f64), Error> {
    opts.check()?;
    let segments: Vec<dmp::AlDmp> = digits.iter().flat_map(|d| d.strokes.iter()).flat_map(|s| s.segments.iter().cloned()).collect();
    if segments.is_empty() {
        return Err(Error::Options("a trajectory needs an AL-DMP model; this one predicts a time DMP".into()));
    }
    let solver = dmp::Solver::new(digits[0].dmp.clone())?;
    let limits = robot::Limits::from_metres(opts.max_speed, opts.max_accel, opts.metres_per_px);
    let (pieces, shortest) = robot::sample_segments(&solver, &segments, limits, opts.duration, opts.dt)?;
    let plane = robot::WritingPlane { scale: opts.metres_per_px, approach_height: opts.lift_height, ..robot::WritingPlane::default() };
    // Segments of one stroke meet within the fit (a fraction of a pixel); strokes start at
    // more than the pen-lift gap from where the previous one ended (`Prediction::strokes`),
    // and digits further still.
    let gap = digits.iter().map(|d| d.pen_lift_gap_px).fold(f64::INFINITY, f64::min);
    let travel = robot::Limits { max_speed: opts.travel_speed, max_acceleration: opts.travel_accel };
    let draw = robot::Limits { max_speed: opts.max_speed, max_acceleration: opts.max_accel };
    let trajectory = plane.compose(&pieces, &robot::Compose { travel, draw, dt: opts.dt, touch: gap * opts.metres_per_px })?;
    Ok((trajectory, shortest))
}
