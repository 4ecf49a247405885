//! Re-encoding a sampled AL-DMP as a standard time DMP (last paragraph of section V),
//! for users who need the temporal and spatial scaling of DMPs.

use dmp::{AlDmp, Config, Solver, TimeDmp};

use crate::schedule::Schedule;
use crate::{Error, sample};

/// The AL-DMP sampled under `schedule` and fitted (least squares on the trajectory
/// loss, [`TimeDmp::fit_trajectory_optimal`]) as a time DMP whose τ is the schedule's
/// duration and whose sample period is the closest to `dt` that divides it evenly.
///
/// Returns the time DMP's constants (the AL-DMP's with `tau` and `dt` replaced) and the
/// fitted primitive.
pub fn reencode(solver: &Solver, aldmp: &AlDmp, schedule: &dyn Schedule, dt: f64) -> Result<(Config, TimeDmp), Error> {
    let duration = schedule.duration();
    let steps = ((duration / dt).round() as usize).max(2);
    let config = Config { tau: duration, dt: duration / steps as f64, ..solver.config().clone() };
    let time_solver = Solver::new(config.clone())?;
    let trajectory = sample(solver, aldmp, schedule, config.dt)?;
    let dmp = TimeDmp::fit_trajectory_optimal(&time_solver, &trajectory.position)?;
    Ok((config, dmp))
}
