//! A hand's conventions, read from its geometry where the config does not give them: which limit
//! of each finger joint is open, the closing axis, the approach axis, and the rotation to the
//! canonical palm frame (closing along +x, approaching along −z).

use std::path::Path;

use rapier3d::math::{Rotation, Vector};

use super::{config_err, linkage, FingerMotion, FingerSpec, GripperConfig, GripperError};

/// The axes a hand's URDF implies, and the rotation to the canonical palm frame.
pub(super) struct Axes {
    pub(super) approach: Vector,
    pub(super) closing: Vector,
    pub(super) to_canonical: Rotation,
}

/// The centre of a finger's collision geometry (palm link frame) at joint value `q`.
fn finger_centre(f: &FingerSpec, q: f32) -> Vector {
    let mut sum = Vector::ZERO;
    let mut n = 0;
    for (body, shapes) in linkage::body_poses(f, q)
        .into_iter()
        .zip(linkage::body_shapes(f))
    {
        for (p, s) in shapes {
            let aabb = s.compute_aabb(&(body * *p));
            sum += (aabb.mins + aabb.maxs) / 2.0;
            n += 1;
        }
    }
    sum / n.max(1) as f32
}

fn unit(v: [f32; 3], what: &str, path: &Path) -> Result<Vector, GripperError> {
    let v = Vector::from(v);
    if v.is_finite() && v.length() > 1e-6 {
        Ok(v.normalize())
    } else {
        Err(config_err(
            path,
            format!("`{what}` must be a non-zero vector"),
        ))
    }
}

/// Reads a hand's conventions from its geometry (or the config, where given): which limit of
/// each finger joint is open, the closing axis, the approach axis; sets each finger's open and
/// closed values.
pub(super) fn conventions(
    config: &GripperConfig,
    path: &Path,
    mut fingers: [&mut FingerSpec; 2],
    tcp: Vector,
) -> Result<Axes, GripperError> {
    let closing = closing_axis(config, path, &fingers)?;
    // Open is the limit at which the finger is farther from the TCP along the closing line.
    let along = |f: &FingerSpec, q: f32| (finger_centre(f, q) - tcp).dot(closing);
    for (i, f) in fingers.iter_mut().enumerate() {
        (f.open_q, f.closed_q) = open_and_closed(config, path, i, f, along)?;
    }
    // A revolute partner opens and closes where its mimic puts it, whatever its own limits.
    if let (FingerMotion::Revolute, Some((k, c))) = (fingers[1].motion, fingers[1].mimic) {
        let [lo, hi] = fingers[1].limits;
        let (open0, closed0) = (fingers[0].open_q, fingers[0].closed_q);
        fingers[1].open_q = (k * open0 + c).clamp(lo, hi);
        fingers[1].closed_q = (k * closed0 + c).clamp(lo, hi);
    }
    // Open fingers on both sides of the TCP: they face each other.
    let s0 = along(fingers[0], fingers[0].open_q);
    let s1 = along(fingers[1], fingers[1].open_q);
    if s0 * s1 >= 0.0 {
        return Err(config_err(
            path,
            format!(
                "the open fingers {:?} and {:?} lie on the same side of the TCP along the closing \
                 axis: they do not face each other (check tcp_m and the joint origins)",
                fingers[0].joint, fingers[1].joint
            ),
        ));
    }
    let approach = approach_axis(config, path, &fingers, closing)?;
    Ok(Axes {
        approach,
        closing,
        to_canonical: to_canonical(closing, approach),
    })
}

/// The line the fingers close along: the config's, a slider's joint axis, or for pivoting jaws
/// the line from one jaw to the other across their hinges' axis.
fn closing_axis(
    config: &GripperConfig,
    path: &Path,
    fingers: &[&mut FingerSpec; 2],
) -> Result<Vector, GripperError> {
    let axis = |f: &FingerSpec| (f.frame.rotation * Vector::X).normalize();
    let (a0, a1) = (axis(fingers[0]), axis(fingers[1]));
    if a0.dot(a1).abs() < 0.99 {
        return Err(config_err(
            path,
            format!(
                "the finger joints {:?} and {:?} move along different lines ({a0:?} and {a1:?}): \
                 the fingers do not face each other",
                fingers[0].joint, fingers[1].joint
            ),
        ));
    }
    Ok(match (config.closing_axis, fingers[0].motion) {
        (Some(v), _) => unit(v, "closing_axis", path)?,
        (None, FingerMotion::Prismatic) => a0,
        // Pivoting jaws close across their hinges' axis, from one jaw towards the other.
        (None, FingerMotion::Revolute) => {
            // Both jaws half way, the partner where its mimic puts it.
            let q0 = (fingers[0].limits[0] + fingers[0].limits[1]) / 2.0;
            let q1 = match fingers[1].mimic {
                Some((k, c)) => k * q0 + c,
                None => (fingers[1].limits[0] + fingers[1].limits[1]) / 2.0,
            };
            let d = finger_centre(fingers[1], q1) - finger_centre(fingers[0], q0);
            unit(
                (d - a0 * d.dot(a0)).into(),
                "the line between the jaws",
                path,
            )?
        }
    })
}

/// Finger `i`'s open and closed joint values: as `open_q` gives them, else open at the limit
/// farther from the TCP along the closing line (`along`).
fn open_and_closed(
    config: &GripperConfig,
    path: &Path,
    i: usize,
    f: &FingerSpec,
    along: impl Fn(&FingerSpec, f32) -> f32,
) -> Result<(f32, f32), GripperError> {
    let [lo, hi] = f.limits;
    Ok(match config.open_q {
        Some(q) if q[i] == lo => (lo, hi),
        Some(q) if q[i] == hi => (hi, lo),
        Some(q) => {
            return Err(config_err(
                path,
                format!(
                    "open_q[{i}] = {} is neither limit of {:?} ({lo} or {hi})",
                    q[i], f.joint
                ),
            ))
        }
        None => {
            let (d_lo, d_hi) = (along(f, lo).abs(), along(f, hi).abs());
            if (d_lo - d_hi).abs() < 1e-5 {
                return Err(config_err(
                    path,
                    format!(
                        "finger joint {:?}: the finger is as far from the TCP at both limits \
                         ({lo} and {hi}), so which is open cannot be told: its joint does not \
                         move it across the closing line; give open_q",
                        f.joint
                    ),
                ));
            }
            if d_lo > d_hi {
                (lo, hi)
            } else {
                (hi, lo)
            }
        }
    })
}

/// The direction from the palm towards the fingers: the config's, else from the palm link's
/// origin towards the open fingers, across the closing line.
fn approach_axis(
    config: &GripperConfig,
    path: &Path,
    fingers: &[&mut FingerSpec; 2],
    closing: Vector,
) -> Result<Vector, GripperError> {
    let approach = match config.approach_axis {
        Some(v) => unit(v, "approach_axis", path)?,
        None => {
            let mid = (finger_centre(fingers[0], fingers[0].open_q)
                + finger_centre(fingers[1], fingers[1].open_q))
                / 2.0;
            let d = mid - closing * mid.dot(closing);
            if d.length() <= 1e-4 || !d.is_finite() {
                return Err(config_err(
                    path,
                    "the fingers lie level with the palm link's origin, so which way they point \
                     cannot be told: give approach_axis",
                ));
            }
            d.normalize()
        }
    };
    if approach.dot(closing).abs() > 0.99 {
        return Err(config_err(
            path,
            "approach_axis and closing_axis are parallel: the approach must cross the closing line",
        ));
    }
    Ok(approach)
}

/// The rotation from the palm link's frame to the canonical one: closing along +x (the sign
/// nearer the link's own x, else y), approach along −z.
fn to_canonical(closing: Vector, approach: Vector) -> Rotation {
    let mut c = closing;
    if c.x < -1e-6 || (c.x.abs() <= 1e-6 && c.y < 0.0) {
        c = -c;
    }
    let a = (approach - c * approach.dot(c)).normalize();
    if (c - Vector::X).length() < 1e-6 && (a + Vector::Z).length() < 1e-6 {
        Rotation::IDENTITY
    } else {
        let b = c.cross(a);
        let canonical_to_link = rapier3d::glamx::Mat3::from_cols(c, b, -a);
        Rotation::from_mat3(&canonical_to_link.transpose())
    }
}
