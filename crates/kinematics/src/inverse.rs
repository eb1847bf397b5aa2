//! Closed-form inverse kinematics with all eight branches (paper Section 2.1, eqs. (1)–(3)).
//!
//! 1. eq. (1): project the desired tool pose onto the flange, `H_w^f = H_w,des^e (H_f^e)^{-1}`;
//! 2. eq. (2): the wrist point `p_w^ζ = p_w^f - d_f r_{w,z}^f`;
//! 3. the arm: joint 1 turns the arm plane so that the wrist point lies at the shoulder offset
//!    `b = d_2 + d_3` from it (two solutions: shoulder front / back; the offset makes them differ
//!    by more than π), then joints 2 and 3 solve a planar two-link problem (elbow up / down);
//! 4. eq. (3): the rotation correction `R_m^f = (R_w^m)^T R_w^f`, solved for the spherical wrist
//!    `R_z(θ4) R_x(α4) R_z(θ5) R_x(α5) R_z(θ6)`, a ZYZ sequence up to the twists (wrist no-flip /
//!    flip, `θ5 ↦ -θ5`).
//!
//! Branch labels are not the order in which the solutions are found: they are read off the
//! configuration itself by [`Robot::posture`], so a planner can label any sampled configuration
//! the same way and see a branch change as a change of label.

use crate::error::{Error, Result};
use crate::robot::Robot;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Vector2, Vector3, Vector6};
use std::f64::consts::{PI, TAU};

/// Below this `|sin θ5|` the wrist is treated as singular: only `θ4 + θ6` (or `θ4 - θ6`) is
/// determined, and the solutions are flagged.
pub const WRIST_SINGULAR_SINE: f64 = 1e-9;
/// Slack, relative to the arm lengths, by which a wrist point may lie outside the reachable
/// annulus or inside the shoulder cylinder and still be projected onto its boundary.
const REACH_SLACK: f64 = 1e-10;

/// Side of the first axis on which the wrist point lies, relative to the heading of joint 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Shoulder {
    /// Wrist point in front of the first axis.
    Front,
    /// Wrist point behind the first axis (the arm reaches over its back).
    Back,
}

/// Side of the shoulder–wrist line on which the elbow lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Elbow {
    /// Elbow above the shoulder–wrist line (for a front shoulder).
    Up,
    /// Elbow below it.
    Down,
}

/// Sign of `sin θ5`, the wrist bend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Wrist {
    /// `sin θ5 > 0`.
    NoFlip,
    /// `sin θ5 < 0`.
    Flip,
}

/// One of the up to eight inverse-kinematics branches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Branch {
    /// Shoulder front / back.
    pub shoulder: Shoulder,
    /// Elbow up / down.
    pub elbow: Elbow,
    /// Wrist no-flip / flip.
    pub wrist: Wrist,
}

impl std::fmt::Display for Branch {
    /// `shoulder/elbow/wrist`, e.g. `front/up/no-flip`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let shoulder = match self.shoulder {
            Shoulder::Front => "front",
            Shoulder::Back => "back",
        };
        let elbow = match self.elbow {
            Elbow::Up => "up",
            Elbow::Down => "down",
        };
        let wrist = match self.wrist {
            Wrist::NoFlip => "no-flip",
            Wrist::Flip => "flip",
        };
        write!(f, "{shoulder}/{elbow}/{wrist}")
    }
}

/// The three signed quantities whose signs are the branch and whose zeros are the singularities
/// of the arm. Each changes sign only by passing through zero, so a path whose samples keep all
/// three signs (and stay away from zero) stays in one branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Posture {
    /// Distance, in metres, of the wrist point from the plane through the first axis that
    /// contains the shoulder offset; positive in front. Zero: wrist point on the first axis
    /// (shoulder singularity; for a shoulder offset `b`, on the cylinder of radius `|b|`).
    pub shoulder: f64,
    /// `sin` of the elbow angle between upper arm and forearm, positive for elbow up. Zero:
    /// stretched or folded elbow.
    pub elbow: f64,
    /// `sin θ5`. Zero: wrist singularity (axes 4 and 6 aligned).
    pub wrist: f64,
}

impl Posture {
    /// The branch: the signs of the three quantities (zero counts as positive).
    pub fn branch(&self) -> Branch {
        Branch {
            shoulder: if self.shoulder >= 0.0 {
                Shoulder::Front
            } else {
                Shoulder::Back
            },
            elbow: if self.elbow >= 0.0 { Elbow::Up } else { Elbow::Down },
            wrist: if self.wrist >= 0.0 { Wrist::NoFlip } else { Wrist::Flip },
        }
    }
}

/// One inverse-kinematics solution.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint angles, each wrapped to `(-π, π]`.
    pub q: Vector6<f64>,
    /// Its branch, as [`Robot::posture`] reads it.
    pub branch: Branch,
    /// `|sin θ5| <` [`WRIST_SINGULAR_SINE`]: the wrist is singular, `θ4` was set to its offset
    /// (or π from it) and `θ6` absorbs the rest.
    pub wrist_singular: bool,
}

/// Up to eight solutions, stored inline (no heap allocation).
#[derive(Debug, Clone, Copy)]
pub struct IkSolutions {
    items: [IkSolution; 8],
    len: usize,
}

impl IkSolutions {
    fn push(&mut self, s: IkSolution) {
        if self.len < self.items.len() {
            self.items[self.len] = s;
            self.len += 1;
        }
    }

    /// The solutions, ordered shoulder-major as they were found.
    pub fn as_slice(&self) -> &[IkSolution] {
        &self.items[..self.len]
    }

    /// Iterator over the solutions.
    pub fn iter(&self) -> std::slice::Iter<'_, IkSolution> {
        self.as_slice().iter()
    }

    /// Number of solutions (1..=8).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false for a successful inverse.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The solution of a given branch, if it exists.
    pub fn get(&self, branch: Branch) -> Option<&IkSolution> {
        self.iter().find(|s| s.branch == branch)
    }
}

impl<'a> IntoIterator for &'a IkSolutions {
    type Item = &'a IkSolution;
    type IntoIter = std::slice::Iter<'a, IkSolution>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

/// Wraps an angle to `(-π, π]`.
pub fn wrap_angle(x: f64) -> f64 {
    let y = x.rem_euclid(TAU);
    if y > PI { y - TAU } else { y }
}

/// Distance between two angles on the circle, in `[0, π]`.
pub fn angle_distance(a: f64, b: f64) -> f64 {
    wrap_angle(a - b).abs()
}

/// Constants of the arm's planar two-link problem, read off the DH rows.
struct ArmGeometry {
    /// `b / sin α1`: the signed shoulder offset seen from frame 0.
    offset: f64,
    /// Upper arm length `a_2`.
    upper: f64,
    /// Forearm vector `(a_3, -sin α3 d_4)` in frame 2 at `θ3 = 0`, its length and angle `ψ`.
    forearm: Vector2<f64>,
    forearm_length: f64,
    psi: f64,
}

impl Robot {
    fn arm_geometry(&self) -> ArmGeometry {
        let dh = self.dh();
        let forearm = Vector2::new(dh[2].a, -dh[2].alpha.sin() * dh[3].d);
        ArmGeometry {
            offset: (dh[1].d + dh[2].d) / dh[0].alpha.sin(),
            upper: dh[1].a,
            forearm,
            forearm_length: forearm.norm(),
            psi: forearm.y.atan2(forearm.x),
        }
    }

    /// The signed shoulder, elbow and wrist quantities of a configuration; their signs are its
    /// [`Branch`], their zeros its singularities.
    pub fn posture(&self, q: &Vector6<f64>) -> Posture {
        let dh = self.dh();
        let f1 = dh[0].transform(q[0]);
        let f2 = f1 * dh[1].transform(q[1]);
        let f3 = f2 * dh[2].transform(q[2]);
        let elbow_sine = (dh[2].theta(q[2]) + self.arm_geometry().psi).sin();
        let (shoulder, elbow) = self.arm_posture(&f1, &f2, &f3, dh[0].theta(q[0]), elbow_sine);
        Posture {
            shoulder,
            elbow,
            wrist: dh[4].theta(q[4]).sin(),
        }
    }

    /// The range of joint 3 around `q3` in which the elbow keeps its branch: the open interval
    /// between the two neighbouring elbow singularities (stretched or folded arm, where
    /// [`Posture::elbow`] is zero), in increasing order. Its length is π.
    pub fn elbow_interval(&self, q3: f64) -> (f64, f64) {
        let row = &self.dh()[2];
        let psi = self.arm_geometry().psi;
        let n = ((row.theta(q3) + psi) / std::f64::consts::PI).floor();
        let a = row.joint(n * std::f64::consts::PI - psi);
        let b = row.joint((n + 1.0) * std::f64::consts::PI - psi);
        (a.min(b), a.max(b))
    }

    /// Shoulder and elbow quantities of [`Posture`] from the arm frames `{1}, {2}, {3}` in frame 0
    /// (the base transform does not change any sign), the DH angle `θ1` and the sine of the elbow
    /// angle `θ3 + ψ` between upper arm and forearm.
    fn arm_posture(
        &self,
        f1: &Isometry3<f64>,
        f2: &Isometry3<f64>,
        f3: &Isometry3<f64>,
        theta1: f64,
        elbow_sine: f64,
    ) -> (f64, f64) {
        let c = (f3 * Point3::new(0.0, 0.0, self.dh()[3].d)).coords;
        let heading = Vector3::new(theta1.cos(), theta1.sin(), 0.0);
        let shoulder = c.dot(&heading);
        // Elbow: which side of the shoulder→wrist line the elbow axis lies on, in the arm plane
        // spanned by the heading and the base z axis, times the shoulder side so that "up" means
        // above the line for the front shoulder and for the back one alike.
        let plane = |p: &Vector3<f64>| Vector2::new(p.dot(&heading), p.z);
        let s = plane(&f1.translation.vector);
        let e = plane(&f2.translation.vector);
        let side = (plane(&c) - s).perp(&(e - s)).signum();
        let elbow = elbow_sine.abs() * side * if shoulder >= 0.0 { 1.0 } else { -1.0 };
        (shoulder, elbow)
    }

    /// The branch of a configuration (see [`Posture::branch`]).
    pub fn branch(&self, q: &Vector6<f64>) -> Branch {
        self.posture(q).branch()
    }

    /// All real inverse-kinematics solutions of the tool pose `pose` (in `{w}`), up to eight,
    /// each labelled with its branch and with angles wrapped to `(-π, π]`. Joint limits are not
    /// applied: selecting among the branches is the planner's job.
    ///
    /// # Errors
    /// [`Error::NotFinite`] for a pose with NaN/inf; [`Error::Unreachable`] when the wrist point of
    /// eq. (2) is out of the arm's reach.
    pub fn inverse(&self, pose: &Isometry3<f64>) -> Result<IkSolutions> {
        let finite = pose
            .translation
            .vector
            .iter()
            .chain(pose.rotation.coords.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(Error::NotFinite { what: "pose" });
        }
        let dh = self.dh();
        let g = self.arm_geometry();
        // eq. (1): flange pose in frame 0.
        let flange = self.base().inverse() * pose * self.tool().inverse();
        // eq. (2), for a general last row: the origin of frame 5 seen from the flange is
        // R_x(-α6) (-a6, 0, -d6), independent of θ6.
        let last = &dh[5];
        let to_wrist =
            Rotation3::from_axis_angle(&Vector3::x_axis(), -last.alpha) * Vector3::new(-last.a, 0.0, -last.d);
        let c = (flange * Point3::from(to_wrist)).coords;
        // R_0^5 R_z(θ6) = R_0^6 R_x(-α6).
        let r06 = flange.rotation.to_rotation_matrix() * Rotation3::from_axis_angle(&Vector3::x_axis(), -last.alpha);

        let reach = g.upper.abs() + g.forearm_length + g.offset.abs();
        let slack = REACH_SLACK * reach;
        let r2 = c.x * c.x + c.y * c.y;
        let radial2 = r2 - g.offset * g.offset;
        if radial2 < -slack * reach {
            return Err(Error::Unreachable {
                reason: format!(
                    "wrist point {:.4?} lies {:.4} m from the first axis, inside the shoulder offset {:.4} m",
                    c.as_slice(),
                    r2.sqrt(),
                    g.offset.abs()
                ),
            });
        }
        let radial = radial2.max(0.0).sqrt();
        let phi = c.y.atan2(c.x);

        let mut out = IkSolutions {
            items: [IkSolution {
                q: Vector6::zeros(),
                branch: Branch {
                    shoulder: Shoulder::Front,
                    elbow: Elbow::Up,
                    wrist: Wrist::NoFlip,
                },
                wrist_singular: false,
            }; 8],
            len: 0,
        };
        let mut worst_cos = 0.0f64;
        // A degenerate case (wrist point on the shoulder cylinder, stretched or folded elbow) has
        // one solution where there are otherwise two: do not list it twice.
        let shoulders: &[f64] = if radial > 0.0 { &[1.0, -1.0] } else { &[1.0] };
        for &shoulder_sign in shoulders {
            let theta1 = phi + g.offset.atan2(shoulder_sign * radial);
            let f1 = dh[0].transform(dh[0].joint(theta1));
            let c1 = f1.inverse() * Point3::from(c);
            let w = Vector2::new(c1.x, c1.y);
            let cos_elbow = (w.norm_squared() - g.upper * g.upper - g.forearm_length * g.forearm_length)
                / (2.0 * g.upper * g.forearm_length);
            if cos_elbow.abs() > 1.0 + REACH_SLACK {
                worst_cos = worst_cos.max(cos_elbow.abs());
                continue;
            }
            let cos_elbow = cos_elbow.clamp(-1.0, 1.0);
            let sin_elbow = (1.0 - cos_elbow * cos_elbow).sqrt();
            let elbows: &[f64] = if sin_elbow > 0.0 { &[1.0, -1.0] } else { &[1.0] };
            for &elbow_sign in elbows {
                let theta3 = (elbow_sign * sin_elbow).atan2(cos_elbow) - g.psi;
                let (s3, c3) = theta3.sin_cos();
                let u = Vector2::new(
                    g.upper + c3 * g.forearm.x - s3 * g.forearm.y,
                    s3 * g.forearm.x + c3 * g.forearm.y,
                );
                let theta2 = w.y.atan2(w.x) - u.y.atan2(u.x);
                let q_m = Vector3::new(dh[0].joint(theta1), dh[1].joint(theta2), dh[2].joint(theta3));
                let f2 = f1 * dh[1].transform(q_m[1]);
                let f3 = f2 * dh[2].transform(q_m[2]);
                let (shoulder, elbow) = self.arm_posture(&f1, &f2, &f3, theta1, sin_elbow);
                // eq. (3): the rotation correction, in frame 0 coordinates.
                let r = (f3.rotation.to_rotation_matrix().transpose() * r06).into_inner();
                let arm = ArmSolution { q_m, shoulder, elbow };
                self.push_wrist_solutions(&arm, &r, &mut out);
            }
        }
        if out.is_empty() {
            return Err(Error::Unreachable {
                reason: format!(
                    "wrist point {:.4?} is out of the arm's reach (elbow cosine {:.6} > 1)",
                    c.as_slice(),
                    worst_cos
                ),
            });
        }
        Ok(out)
    }

    /// Solves `R_z(θ4) R_x(α4) R_z(θ5) R_x(α5) R_z(θ6) = r` for both wrist branches.
    fn push_wrist_solutions(&self, arm: &ArmSolution, r: &Matrix3<f64>, out: &mut IkSolutions) {
        let dh = self.dh();
        let (s4, s5) = (dh[3].alpha.sin(), dh[4].alpha.sin());
        // Third column: (s5 sinθ5 cosθ4, s5 sinθ5 sinθ4, -s4 s5 cosθ5);
        // third row: (s4 sinθ5 cosθ6, -s4 sinθ5 sinθ6, -s4 s5 cosθ5).
        let cos5 = -s4 * s5 * r[(2, 2)];
        let sin5 = r[(0, 2)].hypot(r[(1, 2)]);
        let singular = sin5 < WRIST_SINGULAR_SINE;
        for sigma in [1.0, -1.0] {
            let theta5 = (sigma * sin5).atan2(cos5);
            let (theta4, theta6) = if singular {
                // Only θ4 ± θ6 is determined: take the joint's zero for θ4 (or a half turn from it
                // for the twin) and solve R_z(θ6) from the rest.
                let theta4 = dh[3].theta(0.0) + if sigma > 0.0 { 0.0 } else { PI };
                let partial = Rotation3::from_axis_angle(&Vector3::z_axis(), theta4)
                    * Rotation3::from_axis_angle(&Vector3::x_axis(), dh[3].alpha)
                    * Rotation3::from_axis_angle(&Vector3::z_axis(), theta5)
                    * Rotation3::from_axis_angle(&Vector3::x_axis(), dh[4].alpha);
                let m = partial.matrix().transpose() * r;
                (theta4, m[(1, 0)].atan2(m[(0, 0)]))
            } else {
                (
                    (sigma * s5 * r[(1, 2)]).atan2(sigma * s5 * r[(0, 2)]),
                    (-sigma * s4 * r[(2, 1)]).atan2(sigma * s4 * r[(2, 0)]),
                )
            };
            let q = Vector6::new(
                wrap_angle(arm.q_m[0]),
                wrap_angle(arm.q_m[1]),
                wrap_angle(arm.q_m[2]),
                wrap_angle(dh[3].joint(theta4)),
                wrap_angle(dh[4].joint(theta5)),
                wrap_angle(dh[5].joint(theta6)),
            );
            let posture = Posture {
                shoulder: arm.shoulder,
                elbow: arm.elbow,
                wrist: theta5.sin(),
            };
            out.push(IkSolution {
                q,
                branch: posture.branch(),
                wrist_singular: singular,
            });
        }
    }
}

/// The arm part of a solution, with its shoulder and elbow quantities of [`Posture`].
struct ArmSolution {
    q_m: Vector3<f64>,
    shoulder: f64,
    elbow: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng, rngs::StdRng};

    fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
        (
            (a.translation.vector - b.translation.vector).norm(),
            a.rotation.angle_to(&b.rotation),
        )
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!(angle_distance(PI - 1e-3, -PI + 1e-3) < 2.1e-3);
    }

    /// FK(IK(T)) = T for every branch, the generating set is among them, and branches are
    /// distinct, over 10,000 random joint sets (the property; seeded for repeatability).
    #[test]
    fn forward_of_inverse_is_identity_for_10000_random_joint_sets() {
        let r = Robot::staubli_tx2_90();
        let mut rng = StdRng::seed_from_u64(7);
        let mut counts = [0usize; 9];
        for _ in 0..10_000 {
            let q = Vector6::from_fn(|_, _| rng.random_range(-PI..PI));
            let t = r.forward(&q);
            let sols = r.inverse(&t).unwrap();
            counts[sols.len()] += 1;
            for s in &sols {
                let (dp, dr) = pose_error(&r.forward(&s.q), &t);
                assert!(
                    dp < 1e-9 && dr < 1e-9,
                    "q = {q}, branch {:?}: {dp:e} m, {dr:e} rad",
                    s.branch
                );
                assert!(s.q.iter().all(|x| *x > -PI && *x <= PI));
            }
            let found = sols.iter().any(|s| (0..6).all(|i| angle_distance(s.q[i], q[i]) < 1e-7));
            assert!(found, "generating q = {q} not among {:?}", sols.as_slice());
            let own = sols
                .iter()
                .find(|s| (0..6).all(|i| angle_distance(s.q[i], q[i]) < 1e-7))
                .map(|s| s.branch);
            assert_eq!(own, Some(r.branch(&q)));
            let mut branches: Vec<_> = sols.iter().map(|s| s.branch).collect();
            branches.sort();
            branches.dedup();
            assert_eq!(branches.len(), sols.len(), "branches not distinct for q = {q}");
        }
        // Away from singularities the arm solutions come in shoulder pairs of four, unless the
        // other shoulder is out of reach (the offsets a1, b make front and back reach differ).
        assert_eq!(counts[4] + counts[8], 10_000, "solution counts {counts:?}");
        assert!(counts[8] > 5_000, "solution counts {counts:?}");
    }

    #[test]
    fn shoulder_solutions_are_not_a_half_turn_apart() {
        // b = 0.050 m: the two shoulder solutions differ by π + 2 asin(b / r).
        let r = Robot::staubli_tx2_90();
        let t = r.forward(&Vector6::new(0.2, 0.3, 1.2, 0.1, 0.5, 0.0));
        let sols = r.inverse(&t).unwrap();
        let q1: Vec<f64> = sols.iter().map(|s| s.q[0]).collect();
        let gap = angle_distance(q1[0], q1[7]);
        assert!((gap - PI).abs() > 0.05, "{q1:?}");
    }

    #[test]
    fn singular_wrist_is_flagged_and_still_solved() {
        let r = Robot::staubli_tx2_90();
        let q = Vector6::new(0.3, 0.2, 1.0, 0.7, 0.0, -0.4);
        let t = r.forward(&q);
        let sols = r.inverse(&t).unwrap();
        // The wrist is singular on the generating arm branch only: another arm branch turns {m}.
        let singular: Vec<_> = sols.iter().filter(|s| s.wrist_singular).collect();
        assert_eq!(singular.len(), 2, "{:?}", sols.as_slice());
        assert!(
            singular
                .iter()
                .all(|s| (0..3).all(|i| angle_distance(s.q[i], q[i]) < 1e-9))
        );
        for s in &sols {
            let (dp, dr) = pose_error(&r.forward(&s.q), &t);
            assert!(dp < 1e-9 && dr < 1e-9, "{dp} {dr}");
        }
    }

    #[test]
    fn unreachable_and_non_finite_poses_are_errors() {
        let r = Robot::staubli_tx2_90();
        let far = Isometry3::translation(3.0, 0.0, 0.0);
        assert!(matches!(r.inverse(&far), Err(Error::Unreachable { .. })));
        // Tool pointing down onto the first axis: the wrist point is on the axis, inside b.
        let on_axis = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 0.25),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI),
        );
        let e = r.inverse(&on_axis).unwrap_err();
        assert!(e.to_string().contains("shoulder offset"), "{e}");
        let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
        assert_eq!(r.inverse(&nan).unwrap_err(), Error::NotFinite { what: "pose" });
    }

    #[test]
    fn labels_match_the_geometry_of_a_known_pose() {
        // q3 = +90°: forearm horizontal in front, elbow above the shoulder–wrist line.
        let r = Robot::staubli_tx2_90();
        let q = Vector6::new(0.0, 0.0, PI / 2.0, 0.0, 0.5, 0.0);
        let b = r.branch(&q);
        assert_eq!(
            b,
            Branch {
                shoulder: Shoulder::Front,
                elbow: Elbow::Up,
                wrist: Wrist::NoFlip
            }
        );
        assert_eq!(b.to_string(), "front/up/no-flip");
        let p = r.posture(&q);
        assert!((p.elbow - 1.0).abs() < 1e-12 && (p.wrist - 0.5f64.sin()).abs() < 1e-12);
        // Turning the base by π keeps the same physical posture and the same label.
        let turned = Vector6::new(PI, 0.0, PI / 2.0, 0.0, 0.5, 0.0);
        assert_eq!(r.branch(&turned), b);
        // Forearm pointing backwards: the wrist point is behind the first axis, elbow still above.
        let back = Vector6::new(0.0, 0.0, -PI / 2.0, 0.0, 0.5, 0.0);
        assert_eq!(r.branch(&back).shoulder, Shoulder::Back);
        assert_eq!(r.branch(&back).elbow, Elbow::Up);
        // Upper arm leaning forward, forearm folded back up: the elbow is below the line.
        let other = Vector6::new(0.0, 1.0, -1.5, 0.0, -0.5, 0.0);
        assert_eq!(r.branch(&other).elbow, Elbow::Down);
        assert_eq!(r.branch(&other).wrist, Wrist::Flip);
        assert_eq!(r.branch(&other).shoulder, Shoulder::Front);
    }

    #[test]
    fn elbow_interval_is_bounded_by_elbow_singularities() {
        let robot = Robot::staubli_tx2_90();
        for q3 in [-2.5, -1.0, -0.3, 0.01, 0.375, 1.2, 2.4] {
            let (lo, hi) = robot.elbow_interval(q3);
            assert!(lo < q3 && q3 < hi, "{q3} not in ({lo}, {hi})");
            assert!((hi - lo - std::f64::consts::PI).abs() < 1e-12);
            // The elbow label is taken relative to the shoulder side; the product is the elbow's
            // own side of the shoulder-wrist line.
            let elbow = |q: f64| {
                let p = robot.posture(&Vector6::new(0.2, 0.4, q, 0.1, 0.5, 0.0));
                p.elbow * p.shoulder.signum()
            };
            assert!(elbow(lo).abs() < 1e-9 && elbow(hi).abs() < 1e-9);
            let inside = elbow(q3).signum();
            for s in [0.01, 0.5, 0.99] {
                assert_eq!(
                    elbow(lo + s * (hi - lo)).signum(),
                    inside,
                    "branch changes inside the interval"
                );
            }
        }
    }
}
