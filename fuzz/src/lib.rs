//! Fuzz targets of the C ABI, shared by the libFuzzer binaries (`fuzz_targets/`, nightly,
//! `cargo fuzz`) and the stable driver (`src/bin/fuzz_stable.rs`, what CI runs).
//!
//! A target panics (a finding) when the library breaks its contract: a caught panic
//! (`NMPC_ERR_INTERNAL`), a status a call may not return, an output written on failure, a
//! non-finite or out-of-bounds command, or a command stream that breaks a limit at the cycle.
#![allow(clippy::unwrap_used, clippy::missing_panics_doc)]

#[path = "../../crates/ffi/tests/common/mod.rs"]
mod common;

use common::{Ctl, check_limits, start_q, tool_down};
use nalgebra::{Matrix3, Rotation3, Vector3};
use nmpc_decomp::NmpcStatus::{self, *};
use nmpc_decomp::*;
use nmpc_kinematics::Robot;
use std::ffi::{CString, c_char};

/// Reads values off the fuzzer's bytes; zeros once they run out.
struct Bytes<'a> {
    data: &'a [u8],
    pos: usize,
}

impl<'a> Bytes<'a> {
    fn new(data: &'a [u8]) -> Self {
        Self { data, pos: 0 }
    }

    fn done(&self) -> bool {
        self.pos >= self.data.len()
    }

    fn u8(&mut self) -> u8 {
        let v = self.data.get(self.pos).copied().unwrap_or(0);
        self.pos += 1;
        v
    }

    fn u16(&mut self) -> u16 {
        u16::from(self.u8()) | (u16::from(self.u8()) << 8)
    }

    /// Any bit pattern: NaN, inf, subnormals, huge values.
    fn raw(&mut self) -> f64 {
        f64::from_le_bytes(std::array::from_fn(|_| self.u8()))
    }

    fn within(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * f64::from(self.u16()) / 65535.0
    }

    /// Mostly a value in `[lo, hi]`, sometimes NaN, ±inf or any bit pattern.
    fn value(&mut self, lo: f64, hi: f64) -> f64 {
        match self.u8() % 16 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => f64::NEG_INFINITY,
            3 => self.raw(),
            _ => self.within(lo, hi),
        }
    }
}

/// Configuration text: `nmpc_config_check` answers OK or CONFIG with a NUL-terminated message;
/// a configuration it accepts builds a controller.
pub fn config(data: &[u8]) {
    let end = data.iter().position(|b| *b == 0).unwrap_or(data.len());
    let text = CString::new(&data[..end]).unwrap();
    let mut message = [1 as c_char; 128];
    // SAFETY: a NUL-terminated string and a buffer of its length.
    let s = unsafe { nmpc_config_check(text.as_ptr(), message.as_mut_ptr(), message.len()) };
    assert!(matches!(s, NMPC_OK | NMPC_ERR_CONFIG), "config check: {s:?}");
    assert!(message.contains(&0), "message not NUL-terminated");
    assert_eq!(s == NMPC_OK, message[0] == 0, "a message exactly on failure");
    // A robot file path could name anything (a FIFO, /dev/zero): the build is fuzzed with
    // inline configurations only.
    if s == NMPC_OK && !text.to_bytes().windows(4).any(|w| w == b"file") {
        let mut out = std::ptr::null_mut();
        // SAFETY: as above; `out` is a valid out-pointer.
        let s = unsafe { nmpc_controller_new(text.as_ptr(), &mut out) };
        assert!(matches!(s, NMPC_OK | NMPC_ERR_CONFIG | NMPC_ERR_SOLVER), "new: {s:?}");
        assert_eq!(s == NMPC_OK, !out.is_null());
        // SAFETY: NULL or the handle just created.
        unsafe { nmpc_controller_free(out) };
    }
}

fn expect(what: &str, s: NmpcStatus, allowed: &[NmpcStatus], ctl: &Ctl) {
    assert!(allowed.contains(&s), "{what}: {s:?} ({})", ctl.error());
}

fn pose(b: &mut Bytes<'_>) -> [f64; 16] {
    if b.u8().is_multiple_of(4) {
        return std::array::from_fn(|_| b.value(-2.0, 2.0));
    }
    let p = [b.value(0.1, 0.9), b.value(-0.7, 0.7), b.value(-0.8, 0.3)];
    let tilt = Vector3::new(b.within(-1.0, 1.0), b.within(-1.0, 1.0), b.within(-1.0, 1.0));
    let r = Rotation3::new(tilt).matrix() * Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, -1.0));
    let mut h = tool_down(p);
    for i in 0..3 {
        for j in 0..3 {
            h[4 * i + j] = r[(i, j)];
        }
    }
    h
}

/// A sequence of API calls with arbitrary values, in either mode. Checks every status against
/// the call's contract, and the emitted command stream against the limits.
pub fn api_calls(data: &[u8]) {
    let mut b = Bytes::new(data);
    let background = b.u8().is_multiple_of(4);
    let mut ctl = Ctl::new(if background { "mode = \"background\"\n" } else { "" }).unwrap();
    let limits = Robot::staubli_tx2_90().limits().clone();
    let h = 0.004;
    let q_start = start_q();
    let (mut q0, mut stream, mut t) = (q_start, Vec::new(), 0.0);
    let mut was_reset = false;
    let mut ops = 0;
    while !b.done() && ops < 400 {
        ops += 1;
        match b.u8() % 12 {
            0 => {
                let q: [f64; 6] = if b.u8().is_multiple_of(4) {
                    std::array::from_fn(|_| b.value(-4.0, 4.0))
                } else {
                    std::array::from_fn(|j| q_start[j] + b.within(-0.2, 0.2))
                };
                let t_reset = if b.u8().is_multiple_of(8) {
                    b.value(-10.0, 10.0)
                } else {
                    t
                };
                let s = ctl.reset(t_reset, &q);
                expect("reset", s, &[NMPC_OK, NMPC_NO_PLAN, NMPC_ERR_INVALID_INPUT], &ctl);
                if matches!(s, NMPC_OK | NMPC_NO_PLAN) {
                    check_limits(&limits, h, &q0, &stream).unwrap();
                    (q0, t, was_reset) = (q, t_reset, true);
                    stream.clear();
                }
            }
            1 => {
                let goal = pose(&mut b);
                let (t_start, duration) = (t + b.value(-0.5, 1.0), b.value(-1.0, 3.0));
                let s = ctl.goal(&goal, t_start, duration);
                let allowed = [
                    NMPC_OK,
                    NMPC_ERR_INVALID_INPUT,
                    NMPC_ERR_UNREACHABLE,
                    NMPC_ERR_PLANNER,
                    NMPC_ERR_NOT_RESET,
                ];
                expect("set_goal", s, &allowed, &ctl);
            }
            2 => {
                let n = usize::from(b.u8() % 11);
                let spheres: Vec<NmpcSphere> = (0..n)
                    .map(|_| NmpcSphere {
                        center: std::array::from_fn(|_| b.value(-1.0, 1.0)),
                        velocity: std::array::from_fn(|_| b.value(-2.0, 2.0)),
                        radius: b.value(-0.05, 0.3),
                    })
                    .collect();
                let s = ctl.obstacles(t + b.value(-0.1, 0.1), &spheres);
                expect("set_obstacles", s, &[NMPC_OK, NMPC_ERR_INVALID_INPUT], &ctl);
            }
            3 => {
                let s = ctl.band(b.value(-1.0, 0.5), b.value(-0.5, 1.0));
                expect("set_height_band", s, &[NMPC_OK, NMPC_ERR_INVALID_INPUT], &ctl);
            }
            4 => {
                let q: [f64; 6] = std::array::from_fn(|_| b.value(-4.0, 4.0));
                let mut out = [f64::NAN; 16];
                // SAFETY: live handle, 6 + 16 doubles.
                let s = unsafe { nmpc_fk(ctl.0, q.as_ptr(), out.as_mut_ptr()) };
                expect("fk", s, &[NMPC_OK, NMPC_ERR_INVALID_INPUT], &ctl);
                assert_eq!(s == NMPC_OK, out.iter().all(|v| v.is_finite()), "fk output");
            }
            5 => {
                let p = pose(&mut b);
                let (mut out, mut n) = ([f64::NAN; 48], 99usize);
                // SAFETY: live handle, 16 + 48 doubles, one count.
                let s = unsafe { nmpc_ik(ctl.0, p.as_ptr(), out.as_mut_ptr(), &mut n) };
                expect("ik", s, &[NMPC_OK, NMPC_ERR_INVALID_INPUT, NMPC_ERR_UNREACHABLE], &ctl);
                if s == NMPC_OK {
                    assert!((1..=8).contains(&n) && out[..6 * n].iter().all(|v| v.is_finite()));
                } else {
                    assert_eq!(n, 99, "count written on failure");
                }
            }
            _ => {
                let dt = match b.u8() % 16 {
                    0 => b.value(-0.1, 0.1),
                    1 => 2.0 * h,
                    _ => h,
                };
                let t_step = if stream.is_empty() && was_reset { t } else { t + dt };
                let measured: [f64; 6] = match b.u8() % 8 {
                    0 => std::array::from_fn(|_| b.value(-4.0, 4.0)),
                    _ => stream.last().copied().unwrap_or(q0),
                };
                if background && !b.u8().is_multiple_of(4) {
                    ctl.wait_lead_at_most(1.0, 0.02);
                }
                let before = ctl.command();
                let (s, cmd, _) = ctl.step(t_step, &measured);
                let allowed = [NMPC_OK, NMPC_DEGRADED, NMPC_ERR_INVALID_INPUT, NMPC_ERR_NOT_RESET];
                expect("step", s, &allowed, &ctl);
                if s.wrote_command() {
                    stream.push(cmd);
                    t = t_step;
                } else {
                    assert!(cmd.iter().all(|v| v.is_nan()), "output written on {s:?}");
                    let after = ctl.command();
                    if after != before {
                        // A non-finite measurement: the stream advanced without outputs.
                        stream.push(after);
                        t = t_step;
                    }
                }
            }
        }
    }
    check_limits(&limits, h, &q0, &stream).unwrap();
}
