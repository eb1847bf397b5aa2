//! Kinematics of a 6R industrial arm with a spherical wrist, decomposed at the wrist point as in
//! Reinhold, Baumann, Meurer (2023), *Constrained-Differential-Kinematics-Decomposition-Based NMPC
//! for Online Manipulator Control with Low Computational Costs*, Section 2.
//!
//! * [`Robot`]: DH rows ([`dh`]), base and tool transforms, [`JointLimits`]; the built-in
//!   [`Robot::staubli_tx2_90`] is the paper's Table 2. Robots also load from TOML
//!   ([`robot_file`]) and from ROS-Industrial OPW parameters ([`opw`]).
//! * [`forward`]: `H_w^e(q)`, the wrist point `p_w^ζ(q_m)` (eq. (2)), `R_w^m(q_m)`, `R_m^f(q_o)`.
//! * [`jacobian`]: `J_w^e(q)` (eqs. (4)–(5)) and the decomposed `J_trans(q_m)`, `J_rot(q_o)`.
//! * [`inverse`]: closed-form inverse kinematics, all eight labelled branches (eqs. (1)–(3)).
//! * [`quaternion`]: unit quaternions, the orientation error (11) and the skew operator (12).
//! * [`pose`]: validation of poses coming from outside.
//!
//! Forward kinematics and Jacobians are generic over the scalar (`nalgebra::RealField`), so
//! forward-mode AD (`num-dual`) gives their exact derivatives from the same code.
//!
//! ```
//! use nalgebra::{Matrix3, Vector3};
//! use nmpc_kinematics::{pose_from_parts, Robot};
//!
//! let robot = Robot::staubli_tx2_90();
//! let down = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0));
//! let pose = pose_from_parts(&down, &Vector3::new(0.110, -0.350, -0.405))?;
//! let solutions = robot.inverse(&pose)?;
//! assert_eq!(solutions.len(), 8);
//! for s in solutions.iter() {
//!     let fk = robot.forward(&s.q);
//!     assert!((fk.translation.vector - pose.translation.vector).norm() < 1e-9);
//! }
//! let q_m = Vector3::new(0.1, 0.2, 0.3);
//! let (p, j_trans) = (robot.wrist_point(&q_m), robot.arm_jacobian(&q_m)); // eq. (2), Section 2.2
//! # let _ = (p, j_trans);
//! # Ok::<(), nmpc_kinematics::Error>(())
//! ```
#![deny(missing_docs)]

pub mod derivatives;
pub mod dh;
pub mod error;
pub mod forward;
pub mod inverse;
pub mod jacobian;
pub mod opw;
pub mod pose;
pub mod quaternion;
pub mod robot;
pub mod robot_file;

pub use derivatives::WristPointDerivatives;
pub use dh::DhRow;
pub use error::{Error, Result};
pub use inverse::{Branch, Elbow, IkSolution, IkSolutions, Posture, Shoulder, Wrist, angle_distance, wrap_angle};
pub use opw::OpwParameters;
pub use pose::{pose_from_matrix, pose_from_parts};
pub use quaternion::{orientation_error, quaternion_from_rotation, same_hemisphere, skew};
pub use robot::{ARM_JOINTS, JOINTS, JointLimits, Robot, WRIST_JOINTS, join, split};
pub use robot_file::{MAX_FILE_BYTES, RobotSpec, read_text_file};
