//! Paths from the files robotics users have: a CSV of points and a ROS `nav_msgs/Path` as the
//! YAML that `ros2 topic echo --once` prints. A problem file names them (`path.csv`,
//! `path.ros_path`), relative to its own directory.
//!
//! - **CSV**: a header row names the columns; the two coordinate columns are found by name
//!   (`x` and `y`, or the names the problem gives), every other column is ignored, lines
//!   starting with `#` are comments, fields are trimmed.
//! - **ROS**: the message's `poses[i].pose.position` give the points (`z` ignored); the first
//!   pose's orientation quaternion gives the start heading, its yaw
//!   $\operatorname{atan2}(2 (w z + x y),\ 1 - 2 (y^2 + z^2))$, used where the problem has no
//!   `start.heading`. A trailing `---` (the end of the echoed message) is allowed.
//!
//! Every error names the field and the place in the file: `path.csv: line 7, column y: "abc"
//! is not a number`.
//!
//! # Examples
//! ```
//! use diffdrive_refine::front::path_files::{read_csv, read_ros_path};
//! let pts = read_csv("x,y,width\n0,0,3\n# a comment\n1,0.5,3\n", ["x", "y"], "path.csv")?;
//! assert_eq!(pts, vec![[0.0, 0.0], [1.0, 0.5]]);
//! let yaml = "poses:\n- pose:\n    position: {x: 0.0, y: 0.0, z: 0.0}\n    orientation: {x: 0.0, y: 0.0, z: 0.7071067811865476, w: 0.7071067811865476}\n- pose:\n    position: {x: 0.0, y: 1.0, z: 0.0}\n---\n";
//! let ros = read_ros_path(yaml, "path.ros_path")?;
//! assert_eq!(ros.points, vec![[0.0, 0.0], [0.0, 1.0]]);
//! assert!((ros.heading.expect("an orientation") - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
//! # Ok::<(), diffdrive_refine::front::ProblemError>(())
//! ```

use std::path::Path as FsPath;

use serde::Deserialize;

use super::problem::{ProblemError, MAX_POINTS};

/// Most bytes read from one input file: a file is read whole, and a device or a pipe
/// (`/dev/zero`) has no size to check first.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// The text of `file`, refusing one larger than [`MAX_FILE_BYTES`] (also while reading) or
/// not UTF-8; errors are put at `field`.
///
/// # Errors
/// A [`ProblemError`] at `field` saying why the file cannot be read.
pub fn read_text(file: &FsPath, field: &str) -> Result<String, ProblemError> {
    use std::io::Read;
    // The file's name in the message, unless the field is the name.
    let name = file.display().to_string();
    let what = if name == field {
        String::new()
    } else {
        format!("{name} ")
    };
    let cannot = |e: std::io::Error| {
        ProblemError::new(
            field,
            format!("{}: {e}", format!("cannot read {what}").trim_end()),
        )
    };
    let size = std::fs::metadata(file).map_err(cannot)?.len();
    if size > MAX_FILE_BYTES {
        return Err(ProblemError::new(
            field,
            format!("{what}is {size} bytes; at most {MAX_FILE_BYTES} are read"),
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(file)
        .and_then(|f| f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes))
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        return Err(ProblemError::new(
            field,
            format!(
                "{what}has more than {MAX_FILE_BYTES} bytes; at most {MAX_FILE_BYTES} are read"
            ),
        ));
    }
    // The text std::fs::read_to_string gives.
    String::from_utf8(bytes).map_err(|_| {
        cannot(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        ))
    })
}

fn too_many(field: &str) -> ProblemError {
    ProblemError::new(
        field,
        format!("has more than {MAX_POINTS} points; at most {MAX_POINTS} are accepted"),
    )
}

/// The points of a CSV text: the columns named `columns` (x then y) of every row.
///
/// # Errors
/// At `field`: no header, a column missing from it (the header's columns listed), a value
/// that is not a number or not finite (with its line and column), a malformed row, more
/// than [`MAX_POINTS`] rows.
pub fn read_csv(
    text: &str,
    columns: [&str; 2],
    field: &str,
) -> Result<Vec<[f64; 2]>, ProblemError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let bad = |e: csv::Error| ProblemError::new(field, format!("not a CSV file: {e}"));
    let header = reader.headers().map_err(bad)?.clone();
    if header.is_empty() || header.iter().all(str::is_empty) {
        return Err(ProblemError::new(
            field,
            format!(
                "has no header row naming the columns (`{}` and `{}` are needed)",
                columns[0], columns[1]
            ),
        ));
    }
    let mut index = [0usize; 2];
    for (slot, name) in index.iter_mut().zip(columns) {
        *slot = header.iter().position(|h| h == name).ok_or_else(|| {
            let have: Vec<&str> = header.iter().collect();
            ProblemError::new(
                field,
                format!(
                    "has no column `{name}` (its header has: {})",
                    have.join(", ")
                ),
            )
        })?;
    }
    let mut points = Vec::new();
    for record in reader.records() {
        let record = record.map_err(bad)?;
        let line = record.position().map_or(0, |p| p.line());
        if points.len() == MAX_POINTS {
            return Err(too_many(field));
        }
        let mut p = [0.0; 2];
        for (k, (&i, name)) in index.iter().zip(columns).enumerate() {
            let raw = record.get(i).unwrap_or("");
            let at = || format!("line {line}, column {name}");
            let v: f64 = raw.parse().map_err(|_| {
                ProblemError::new(field, format!("{}: {raw:?} is not a number", at()))
            })?;
            if !v.is_finite() {
                return Err(ProblemError::new(
                    field,
                    format!("{}: must be a finite number, got {raw}", at()),
                ));
            }
            p[k] = v;
        }
        points.push(p);
    }
    Ok(points)
}

/// A path read from a ROS message: its points and, when the message gives one, the start
/// heading.
#[derive(Debug, Clone, PartialEq)]
pub struct RosPath {
    /// The poses' positions.
    pub points: Vec<[f64; 2]>,
    /// The yaw of the first pose's orientation (rad), when it has one.
    pub heading: Option<f64>,
}

#[derive(Deserialize)]
struct NavPath {
    poses: Option<Vec<PoseStamped>>,
}

#[derive(Deserialize)]
struct PoseStamped {
    pose: Option<PoseFields>,
}

#[derive(Deserialize)]
struct PoseFields {
    position: Option<Xyz>,
    orientation: Option<Quaternion>,
}

#[derive(Deserialize)]
struct Xyz {
    x: f64,
    y: f64,
}

#[derive(Deserialize)]
struct Quaternion {
    #[serde(default)]
    x: f64,
    #[serde(default)]
    y: f64,
    #[serde(default)]
    z: f64,
    #[serde(default)]
    w: f64,
}

/// The yaw of a quaternion (rad): the heading of the frame's x axis in the plane.
fn yaw(q: &Quaternion) -> f64 {
    (2.0 * (q.w * q.z + q.x * q.y)).atan2(1.0 - 2.0 * (q.y * q.y + q.z * q.z))
}

/// The YAML reader's budget for ROS messages: room for [`MAX_POINTS`] poses (a stamped pose
/// is about 30 events and nodes), few documents; aliases and depth as the reader's defaults.
pub fn yaml_options() -> serde_saphyr::Options {
    let per_point = 40;
    let mut budget = serde_saphyr::Budget::default();
    budget.max_nodes = per_point * MAX_POINTS;
    budget.max_events = 2 * per_point * MAX_POINTS;
    budget.max_documents = 4;
    budget.max_total_scalar_bytes = MAX_FILE_BYTES as usize;
    let mut options = serde_saphyr::Options::default();
    options.budget = Some(budget);
    options
}

/// The path of a `nav_msgs/Path` message in YAML, as `ros2 topic echo --once` prints it.
///
/// # Errors
/// At `field`: text that is not YAML or not such a message (no `poses`), a pose without a
/// position, a coordinate that is not finite (with the pose's index), an orientation that
/// is not a rotation (all zero or not finite), more than [`MAX_POINTS`] poses.
pub fn read_ros_path(text: &str, field: &str) -> Result<RosPath, ProblemError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    // `ros2 topic echo` ends each message with `---`: one document, then an empty one.
    let docs: Vec<Option<NavPath>> = serde_saphyr::from_multiple_with_options(text, yaml_options())
        .map_err(|e| ProblemError::new(field, format!("not a nav_msgs/Path in YAML: {e}")))?;
    let mut docs = docs.into_iter().flatten();
    let (Some(msg), None) = (docs.next(), docs.next()) else {
        return Err(ProblemError::new(
            field,
            "must hold one nav_msgs/Path message (as `ros2 topic echo --once` prints it)",
        ));
    };
    let poses = msg.poses.ok_or_else(|| {
        ProblemError::new(
            field,
            "has no `poses`: a nav_msgs/Path lists its points as poses[i].pose.position",
        )
    })?;
    if poses.len() > MAX_POINTS {
        return Err(too_many(field));
    }
    let mut points = Vec::with_capacity(poses.len());
    let mut heading = None;
    for (i, stamped) in poses.iter().enumerate() {
        let pose = stamped
            .pose
            .as_ref()
            .ok_or_else(|| ProblemError::new(field, format!("poses[{i}]: has no `pose`")))?;
        let p = pose.position.as_ref().ok_or_else(|| {
            ProblemError::new(field, format!("poses[{i}].pose: has no `position`"))
        })?;
        for (name, v) in [("x", p.x), ("y", p.y)] {
            if !v.is_finite() {
                return Err(ProblemError::new(
                    field,
                    format!("poses[{i}].pose.position.{name}: must be a finite number, got {v}"),
                ));
            }
        }
        points.push([p.x, p.y]);
        if i == 0 {
            if let Some(q) = &pose.orientation {
                let norm = (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt();
                if !(norm > 1e-9 && norm.is_finite()) {
                    return Err(ProblemError::new(
                        field,
                        format!("poses[0].pose.orientation: not a rotation (norm {norm}): a unit quaternion, or none"),
                    ));
                }
                heading = Some(yaw(q));
            }
        }
    }
    Ok(RosPath { points, heading })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The yaw of a rotation about z by a is a, whatever the quaternion's sign.
    #[test]
    fn the_yaw_of_a_rotation_about_z_is_its_angle() {
        for k in -7..=7 {
            let a = 0.4 * k as f64;
            for sign in [1.0, -1.0] {
                let q = Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: sign * (0.5 * a).sin(),
                    w: sign * (0.5 * a).cos(),
                };
                let d = (yaw(&q) - a).rem_euclid(std::f64::consts::TAU);
                assert!(d.min(std::f64::consts::TAU - d) < 1e-12, "{a}");
            }
        }
    }
}
