//! CSV and JSON export of trajectories, units in the header.

use std::io::Write;

use crate::Trajectory;

/// Column names of a trajectory of dimension `dim` (2 or 3): `t, x, y[, z], vx, …`.
pub fn columns(dim: usize) -> Vec<String> {
    let axes = ["x", "y", "z"];
    let mut cols = vec!["t".to_string()];
    for prefix in ["", "v", "a"] {
        cols.extend(axes[..dim.min(3)].iter().map(|a| format!("{prefix}{a}")));
    }
    cols.push("pen_down".into());
    cols
}

/// Writes the trajectory as CSV: one `#` line with the units, then the header, then one
/// row per sample (`pen_down` as 0/1). Values use Rust's shortest round-trip formatting.
pub fn write_csv(trajectory: &Trajectory, out: &mut impl Write) -> std::io::Result<()> {
    let u = &trajectory.unit;
    writeln!(out, "# units: t [s], position [{u}], velocity [{u}/s], acceleration [{u}/s^2]")?;
    writeln!(out, "{}", columns(trajectory.dim()).join(","))?;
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

/// The trajectory as a JSON document: `units`, `t`, `s`, and per-sample rows of
/// `position`, `velocity`, `acceleration`, plus `pen_down`.
pub fn to_json(trajectory: &Trajectory) -> serde_json::Value {
    let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> { (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect() };
    let u = &trajectory.unit;
    serde_json::json!({
        "units": { "t": "s", "position": u, "velocity": format!("{u}/s"), "acceleration": format!("{u}/s^2") },
        "t": trajectory.t,
        "s": trajectory.s,
        "position": rows(&trajectory.position),
        "velocity": rows(&trajectory.velocity),
        "acceleration": rows(&trajectory.acceleration),
        "pen_down": trajectory.pen_down,
    })
}
