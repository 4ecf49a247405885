//! CSV and JSON export of trajectories, shaped for robot software: the CSV reads with a plain
//! `pandas.read_csv` (units in the column names, no comment line), the JSON maps onto a ROS
//! `nav_msgs/Path`-style message (a frame id, and per sample a `time_from_start`, a pose
//! position, the velocity, the acceleration and the pen state).

use std::io::Write;

use crate::Trajectory;

const AXES: [&str; 3] = ["x", "y", "z"];

/// Column names of a trajectory of dimension `dim` (2 or 3) in `unit`:
/// `t_s, x_U, y_U[, z_U], vx_U_s, …, ax_U_s2, …, pen_down`.
pub fn columns(dim: usize, unit: &str) -> Vec<String> {
    let axes = &AXES[..dim.min(3)];
    let mut cols = vec!["t_s".to_string()];
    for (prefix, suffix) in [("", ""), ("v", "_s"), ("a", "_s2")] {
        cols.extend(axes.iter().map(|a| format!("{prefix}{a}_{unit}{suffix}")));
    }
    cols.push("pen_down".into());
    cols
}

/// Writes the trajectory as CSV: the header of [`columns`], then one row per sample
/// (`pen_down` as 0/1). Values use Rust's shortest round-trip formatting.
pub fn write_csv(trajectory: &Trajectory, out: &mut impl Write) -> std::io::Result<()> {
    writeln!(out, "{}", columns(trajectory.dim(), trajectory.unit.name()).join(","))?;
    for i in 0..trajectory.len() {
        let mut row = vec![trajectory.t[i].to_string()];
        for m in [&trajectory.position, &trajectory.velocity, &trajectory.acceleration] {
            row.extend(m.row(i).iter().map(|v| v.to_string()));
        }
        row.push(u8::from(trajectory.pen_down[i]).to_string());
        writeln!(out, "{}", row.join(","))?;
    }
    Ok(())
}

/// The trajectory as a JSON document: `header.frame_id`, `units`, and `poses`, one per
/// sample: `time_from_start` (s), `pose.position` `{x, y, z}` (z = 0 for a 2-D path),
/// `velocity` and `acceleration` as `{x, y, z}`, `pen_down`, and the path parameter `s`.
pub fn to_json(trajectory: &Trajectory, frame_id: &str) -> serde_json::Value {
    let vector = |m: &nalgebra::DMatrix<f64>, i: usize| {
        let v = |k: usize| if k < m.ncols() { m[(i, k)] } else { 0.0 };
        serde_json::json!({ "x": v(0), "y": v(1), "z": v(2) })
    };
    let poses: Vec<serde_json::Value> = (0..trajectory.len())
        .map(|i| {
            serde_json::json!({
                "time_from_start": trajectory.t[i],
                "pose": { "position": vector(&trajectory.position, i) },
                "velocity": vector(&trajectory.velocity, i),
                "acceleration": vector(&trajectory.acceleration, i),
                "pen_down": trajectory.pen_down[i],
                "s": trajectory.s[i],
            })
        })
        .collect();
    let u = trajectory.unit.name();
    serde_json::json!({
        "header": { "frame_id": frame_id },
        "units": { "time_from_start": "s", "position": u, "velocity": format!("{u}/s"), "acceleration": format!("{u}/s^2") },
        "poses": poses,
    })
}
