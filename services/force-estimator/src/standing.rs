//! The push on a robot that stands still, from the legs' statics. The network reads how a
//! push bends a gait; a robot standing on four planted feet has no gait to bend (standing,
//! the shipped estimator sat at +0.34 whether or not anyone pushed), but it holds the push in
//! its legs: with the trunk at rest, the ground's forces on the feet balance gravity and the
//! push, and each leg's joint torques are its foot force through the leg's Jacobian
//! (`tau = -J^T f` for the ground's force `f` on the foot). So the horizontal sum of
//! `J^-T tau` over the legs, levelled by the IMU's roll and pitch, moves by the push. Its
//! level when the robot came to rest (the stance's internal forces, the torque sensors'
//! offsets) is the zero.

use std::collections::VecDeque;

use ipc_types::LowState;
use nalgebra::{UnitQuaternion, Vector3};
use robot_model::RobotModel;

/// The robot counts as standing after this long with every foot loaded and the joints still.
pub const SETTLE_S: f64 = 0.3;
/// The zero is the mean over this long once settled.
pub const ZERO_S: f64 = 0.2;
/// A foot is planted with more than this on its sensor (N).
pub const FOOT_LOADED_N: f32 = 10.0;
/// The joints are still below this (rad/s).
pub const STILL_RAD_S: f32 = 0.5;
/// The force is the mean over this many of the newest states (10 ms at 500 Hz).
const SMOOTH: usize = 5;
/// The zero follows the stance's slow drift with this time constant (s): a standing trot's
/// integrators and the joints' friction move the legs' internal forces by several newtons
/// over seconds, where a person's push comes and goes within one.
pub const ZERO_FOLLOW_S: f64 = 3.0;
/// ... but not while the reading is this far from it (N): a push, not drift.
pub const ZERO_HOLD_N: f64 = 4.0;

/// Reads the standing push from each LowState.
#[derive(Debug, Clone)]
pub struct StandingForce {
    model: RobotModel,
    still_for_s: f64,
    zero: Option<Vector3<f64>>,
    zero_sum: Vector3<f64>,
    zero_n: usize,
    recent: VecDeque<Vector3<f64>>,
}

impl StandingForce {
    pub fn new(model: &RobotModel) -> Self {
        Self {
            model: model.clone(),
            still_for_s: 0.0,
            zero: None,
            zero_sum: Vector3::zeros(),
            zero_n: 0,
            recent: VecDeque::with_capacity(SMOOTH),
        }
    }

    /// The legs' horizontal push on the ground summed, level frame (N).
    fn legs_sum(&self, s: &LowState) -> Option<Vector3<f64>> {
        let mut sum = Vector3::zeros();
        for leg in 0..4 {
            let q = [0, 1, 2].map(|j| s.q_rad[3 * leg + j] as f64);
            let tau = Vector3::from([0, 1, 2].map(|j| s.tau_est_nm[3 * leg + j] as f64));
            let jt = self.model.foot_jacobian(leg, q).transpose();
            sum += jt.lu().solve(&tau)?;
        }
        let [roll, pitch, _] = s.imu_rpy_rad.map(|v| v as f64);
        let level = UnitQuaternion::from_euler_angles(roll, pitch, 0.0);
        let f = level * sum;
        f.iter().all(|v| v.is_finite()).then_some(f)
    }

    /// One LowState (`dt_s` after the last): the horizontal push since the robot stood
    /// still (x forward, y left, N), or None while it walks, settles or takes its zero.
    pub fn on_low_state(&mut self, s: &LowState, dt_s: f64) -> Option<[f32; 2]> {
        let planted = s.foot_force_n.iter().all(|&f| f > FOOT_LOADED_N);
        let still = s.dq_rad_s.iter().all(|&v| v.abs() < STILL_RAD_S);
        let sum = if planted && still {
            self.legs_sum(s)
        } else {
            None
        };
        let Some(sum) = sum else {
            self.still_for_s = 0.0;
            self.zero = None;
            self.zero_sum = Vector3::zeros();
            self.zero_n = 0;
            self.recent.clear();
            return None;
        };
        self.still_for_s += dt_s;
        if self.still_for_s < SETTLE_S {
            return None;
        }
        let Some(zero) = self.zero.as_mut() else {
            self.zero_sum += sum;
            self.zero_n += 1;
            if self.still_for_s >= SETTLE_S + ZERO_S {
                self.zero = Some(self.zero_sum / self.zero_n as f64);
            }
            return None;
        };
        let off = sum - *zero;
        if off.xy().norm() < ZERO_HOLD_N {
            *zero += off * (dt_s / ZERO_FOLLOW_S).min(1.0);
        }
        if self.recent.len() == SMOOTH {
            self.recent.pop_front();
        }
        self.recent.push_back(off);
        let mean = self.recent.iter().sum::<Vector3<f64>>() / self.recent.len() as f64;
        Some([mean.x as f32, mean.y as f32])
    }
}
