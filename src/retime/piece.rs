//! A piece of closed loop from a measured pose (a robot pushed off its predicted curve),
//! integrated along the path until it rejoins the stored loop: what both re-timers splice in.

use std::sync::Arc;

use crate::error::Result;
use crate::geometry::{ClosedLoopGeometry, GeometrySample};
use crate::path::{wrap_angle, Path, SubPath};
use crate::steering::Pose;

/// The closed loop of the stored loop's robot and steering from `pose` along `path` near arc
/// length `here_s` on (the pose's projection, `off` from the path): integrated over
/// $15\thinspace L\sin\phi$ plus twice `off`, doubled until it rejoins `stored` (the first piece
/// node where [`rejoin_node`] finds it) and `join(piece, s_from, node)` accepts that node, or
/// until it reaches the path's end (then `None`); with the path arc length `s_from` where
/// the piece's path starts.
///
/// The piece's path starts a twentieth of the axle offset before the projection (or at the
/// path's start): a pose that projects onto its very start would stand there, its
/// projection clamped, whatever way the robot moves.
///
/// # Errors
/// As [`ClosedLoopGeometry::new`] for the piece.
pub(super) fn piece_until<T>(
    stored: &ClosedLoopGeometry,
    path: &Arc<dyn Path>,
    pose: Pose,
    (here_s, off): (f64, f64),
    mut join: impl FnMut(&ClosedLoopGeometry, f64, f64) -> Option<T>,
) -> Result<(ClosedLoopGeometry, f64, Option<T>)> {
    let (robot, steering) = (*stored.robot(), *stored.steering());
    let len = path.length();
    let mut reach = 15.0 * robot.axle_offset() + 2.0 * off;
    let s_from = (here_s - 0.05 * robot.axle_offset()).max(0.0);
    loop {
        let to = (here_s + reach).min(len);
        let sub: Arc<dyn Path> = Arc::new(SubPath::new(path.clone(), s_from, to));
        let piece = ClosedLoopGeometry::new(robot, sub, pose, steering)?;
        let joined = rejoin_node(&piece, s_from, stored).and_then(|x| join(&piece, s_from, x));
        if joined.is_some() || to >= len {
            return Ok((piece, s_from, joined));
        }
        reach *= 2.0;
    }
}

/// The first node of `piece` (whose path arc length starts at `s_from`) where it has rejoined
/// `stored`: its heading within $10^{-6}$ rad of the stored one at the same path arc length,
/// the same lateral offset and the same switching state (the robot back on the path for the
/// sign law).
fn rejoin_node(
    piece: &ClosedLoopGeometry,
    s_from: f64,
    stored: &ClosedLoopGeometry,
) -> Option<f64> {
    let scale = 1.0 + stored.robot().axle_offset();
    // The stored loop's distance at each piece node's path arc length, by Newton steps from
    // the last (the nodes advance along the path).
    let mut guess: Option<f64> = None;
    piece.node_sigmas().find(|&x| {
        let a = piece.sample(x);
        let s = a.s + s_from;
        let b = match guess {
            Some(g) => stored_near(stored, s, g),
            None => stored.travel_at(s).map(|(x, _)| stored.sample(x)),
        };
        guess = b.map(|b| b.sigma);
        b.is_some_and(|b| {
            a.sliding == b.sliding
                && wrap_angle(a.heading - b.heading).abs() <= 1e-6
                && (a.offset - b.offset).abs() <= 1e-6 * scale
        })
    })
}

/// The sample of `geometry` whose path arc length is `s`, by Newton steps from `sigma`
/// (a nearby distance), or by bisection where those do not settle.
fn stored_near(geometry: &ClosedLoopGeometry, s: f64, sigma: f64) -> Option<GeometrySample> {
    let mut x = sigma;
    for _ in 0..4 {
        let smp = geometry.sample(x);
        if (smp.s - s).abs() <= 1e-12 * (1.0 + s.abs()) {
            return Some(smp);
        }
        if !(smp.s_rate > 0.0) {
            break;
        }
        x = (x + (s - smp.s) / smp.s_rate).clamp(0.0, geometry.travel());
    }
    let smp = geometry.sample(x);
    if (smp.s - s).abs() <= 1e-9 * (1.0 + s.abs()) {
        return Some(smp);
    }
    geometry.travel_at(s).map(|(x, _)| geometry.sample(x))
}
