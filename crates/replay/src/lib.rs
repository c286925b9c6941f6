//! A 3-D replay of logged manipulator runs, as HTML: the arm as its
//! skeleton (the links between joint origins from the forward kinematics)
//! at decimated frames of every run, the desired path, and the tip's trace
//! coloured by the exact contour error, drawn on a canvas by a script
//! embedded in the page. Nothing is fetched: the section (or the page)
//! works offline and stays one file.
//!
//! What is drawn comes from a [`Scene`] (the arm, its limits and its path;
//! a built scenario's [`cesmpc_scenario::Setup`] is one) and the logged
//! [`Run`]s. [`section`] is the part of a larger page (the report of
//! `cargo xtask run`); [`page`] is a whole HTML document.
//!
//! ```
//! use cesmpc_replay::{AtLimit, Run, Scene};
//!
//! /// A one-joint arm of 1 m turning about z, limited to |q'| < 1 rad/s.
//! struct Pendulum;
//! impl Scene for Pendulum {
//!     fn joints(&self) -> usize { 1 }
//!     fn plane_normal(&self) -> Option<[f64; 3]> { Some([0.0, 0.0, 1.0]) }
//!     fn skeleton(&self, q: &[f64]) -> Vec<[f64; 3]> {
//!         vec![[0.0; 3], [0.0; 3], [q[0].cos(), q[0].sin(), 0.0]]
//!     }
//!     fn path(&self) -> Vec<[f64; 3]> {
//!         (0..=100).map(|i| self.skeleton(&[f64::from(i) * 0.01])[2]).collect()
//!     }
//!     fn tolerance(&self) -> f64 { 1e-3 }
//!     fn at_limit(&self, _joint: usize, _q: f64, qd: f64) -> AtLimit {
//!         AtLimit { position: false, speed: qd.abs() >= 1.0 }
//!     }
//!     fn contour_errors(&self, q: &[f64]) -> Vec<f64> { vec![0.0; q.len()] }
//! }
//!
//! let t: Vec<f64> = (0..50).map(|k| f64::from(k) * 0.002).collect();
//! let run = Run {
//!     name: "ctc".into(),
//!     color: cesmpc_replay::controller_color("ctc"),
//!     q: t.iter().map(|t| 0.5 * t).collect(),
//!     qd: vec![0.5; t.len()],
//!     contour_error: None,
//!     t,
//! };
//! let html = cesmpc_replay::page("A pendulum", &Pendulum, &[run])?;
//! assert!(html.contains("<canvas id=\"replay-canvas\""));
//! # Ok::<(), cesmpc_replay::ReplayError>(())
//! ```

mod data;
mod palette;
mod setup;

pub use data::{FIRST_STEPS, MAX_FRAMES, frames};
pub use palette::{PALETTE, controller_color};
pub use setup::solid;

/// What a replay draws besides the runs: the arm, its limits, its path.
pub trait Scene {
    /// The number of joints `N`.
    fn joints(&self) -> usize;
    /// The normal of the plane a planar arm works in (base frame), which
    /// the view then starts looking along (from the side it points to);
    /// `None` for an arm in 3-D, seen from the side and above.
    fn plane_normal(&self) -> Option<[f64; 3]>;
    /// The points that the drawing joins by straight links at the joint
    /// positions `q` (rad or m, `N` values), in the base frame, m: the base
    /// origin, each joint's frame origin, the tip
    /// ([`cesmpc_model::Skeleton`]); `N + 2` points.
    fn skeleton(&self, q: &[f64]) -> Vec<[f64; 3]>;
    /// Points along the desired path, m, in the base frame.
    fn path(&self) -> Vec<[f64; 3]>;
    /// The contour tolerance, m: errors below it are drawn green, ten times
    /// it and beyond red.
    fn tolerance(&self) -> f64;
    /// Which limits joint `joint` at position `q` and speed `qd` is at or
    /// beyond.
    fn at_limit(&self, joint: usize, q: f64, qd: f64) -> AtLimit;
    /// The exact contour error, m, of the tip at each of the joint
    /// positions `q` (row-major, `N` values per row); for the runs whose
    /// log has none.
    fn contour_errors(&self, q: &[f64]) -> Vec<f64>;
    /// The primitive solids drawn on the arm's bodies; none by default.
    fn shapes(&self) -> Vec<Shape> {
        Vec::new()
    }
    /// The rotation of each moving body's frame at `q` (joint `j`'s frame
    /// after its motion; its origin is the skeleton's point `j + 1`) in the
    /// base frame, as a unit quaternion `[w, x, y, z]`: what the shapes on
    /// the bodies turn with (a body left out is drawn unturned). Only asked
    /// for when there are shapes (none by default).
    fn body_rotations(&self, q: &[f64]) -> Vec<[f64; 4]> {
        let _ = q;
        Vec::new()
    }
}

/// Which of a joint's limits it is at or beyond: a ring on the joint, and
/// the kind named in the line under the controls.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AtLimit {
    /// At or beyond its lower or upper position limit.
    pub position: bool,
    /// At or beyond its speed limit.
    pub speed: bool,
}

impl AtLimit {
    /// The code in the replay's data: 1 position, 2 speed, 3 both, 0 none.
    #[must_use]
    pub fn code(self) -> i64 {
        i64::from(self.position) | i64::from(self.speed) << 1
    }
}

/// A primitive solid rigid with a body of the arm, in the body's frame, m.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    /// The body: `None` for the base (what does not move), `Some(j)` for
    /// moving joint `j`'s body (from 0).
    pub body: Option<usize>,
    /// The solid.
    pub solid: Solid,
}

/// A solid as the replay draws it, by its points in the body's frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solid {
    /// A box by its eight corners: corner `i` is at the `+` end of x, y, z
    /// where bit 0, 1, 2 of `i` is set.
    Box {
        /// The corners.
        corners: [[f64; 3]; 8],
    },
    /// A cylinder by the centres of its two ends and its radius.
    Cylinder {
        /// The ends' centres.
        ends: [[f64; 3]; 2],
        /// Radius.
        radius: f64,
    },
    /// A sphere by its centre and radius.
    Sphere {
        /// Centre.
        centre: [f64; 3],
        /// Radius.
        radius: f64,
    },
}

/// One controller's logged run.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// The controller's name (any text).
    pub name: String,
    /// Its colour, RGB.
    pub color: [u8; 3],
    /// The time of each logged step, s.
    pub t: Vec<f64>,
    /// The joint positions, rad (m for a prismatic joint), row-major: `N`
    /// values per step.
    pub q: Vec<f64>,
    /// The joint speeds, rad/s (m/s), row-major as `q`.
    pub qd: Vec<f64>,
    /// The exact contour error at each step, m; when `None`, the scene's
    /// [`Scene::contour_errors`] at the shown steps.
    pub contour_error: Option<Vec<f64>>,
}

/// Why no replay can be made of the runs.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplayError {
    /// A run's columns do not have one value (one row of `N`) per step.
    #[error("run `{run}`: {column} has {found} values, for {steps} steps of {joints} joints ({expected} expected)")]
    Length {
        /// The run's name.
        run: String,
        /// The column: `q`, `qd` or `contour_error`.
        column: &'static str,
        /// Its number of values.
        found: usize,
        /// The run's steps (the length of `t`).
        steps: usize,
        /// The scene's joints.
        joints: usize,
        /// The number of values it should have.
        expected: usize,
    },
    /// A time is not finite.
    #[error("run `{run}`: the time at step {step} is not finite")]
    Time {
        /// The run's name.
        run: String,
        /// The step, from 0.
        step: usize,
    },
    /// A time is before the previous step's: a log's times never decrease.
    #[error("run `{run}`: the time at step {step} is before step {}'s (a log's times never decrease)", step.saturating_sub(1))]
    TimeBack {
        /// The run's name.
        run: String,
        /// The step, from 1.
        step: usize,
    },
    /// There are no runs to replay.
    #[error("no runs to replay")]
    NoRuns,
}

/// The replay's section of a page: its canvas, its controls (play, pause,
/// a frame slider, speed, one checkbox per run; drag to orbit, wheel to
/// zoom), its data (inline JSON) and its script (inline).
///
/// # Errors
/// No runs, a run whose columns do not match its steps and the scene's
/// joints, or a time that is not finite or before its previous step's.
pub fn section(scene: &dyn Scene, runs: &[Run]) -> Result<String, ReplayError> {
    let json = data::json(scene, runs)?;
    Ok(format!(
        "<section id=\"replay\">\n<p>The arm's joints and links (forward kinematics of the logged joint positions), \
         the desired path (grey) and the tip's trace coloured by its contour error (green below the tolerance, red at \
         ten times it and beyond); the URDF's boxes, cylinders and spheres, where it gives them, in the run's colour \
         (the base's in grey); a joint at or beyond a position or speed limit is ringed in red; the base frame's \
         axes x, y, z in red, green and blue. Drag to turn, wheel to zoom.</p>\n<canvas id=\"replay-canvas\" width=\"720\" height=\"540\" \
         style=\"border:1px solid #ccc;touch-action:none\"></canvas>\n<div>\
         <button id=\"replay-play\" type=\"button\">Play</button> \
         <input id=\"replay-frame\" type=\"range\" min=\"0\" value=\"0\" style=\"width:420px\"> \
         <label>speed <select id=\"replay-speed\"><option>0.1</option><option>0.25</option>\
         <option selected>1</option><option>2</option></select></label> \
         <span id=\"replay-time\"></span></div>\n\
         <div id=\"replay-marks\" style=\"min-height:2.6em;color:#b00000\"></div>\n<div id=\"replay-runs\"></div>\n\
         <script type=\"application/json\" id=\"replay-data\">{json}</script>\n<script>{SCRIPT}</script>\n</section>\n"
    ))
}

/// A whole HTML document with `title` as its heading and the replay
/// ([`section`]) below it.
///
/// # Errors
/// As [`section`].
pub fn page(title: &str, scene: &dyn Scene, runs: &[Run]) -> Result<String, ReplayError> {
    let title = escape(title);
    Ok(format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{title}</title>\n\
         <style>body{{font-family:sans-serif;margin:1.5em}}</style>\n</head>\n<body>\n<h1>{title}</h1>\n{}</body>\n</html>\n",
        section(scene, runs)?
    ))
}

/// Text with `&`, `<`, `>` and `"` written as HTML entities.
fn escape(text: &str) -> String {
    text.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The drawing script: reads the data, draws a frame, and drives the
/// controls.
const SCRIPT: &str = include_str!("replay.js");

#[cfg(test)]
mod tests {
    use super::*;

    /// A title cannot open an element.
    #[test]
    fn a_title_is_escaped() {
        assert_eq!(escape("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
    }
}
