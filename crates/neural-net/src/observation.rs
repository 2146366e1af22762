//! The layout the networks see, as the paper (DeFazio et al., CoRL 2023) and its public
//! training code have it: the 48-value observation (in the policy's joint order), the
//! estimators' 42-value state and its 50 Hz sampling, actions to the PD targets of Kp 20 and
//! Kd 0.5, and the left-right mirror the symmetry term trains with. One place for all of
//! it: the process, the training environment and the evaluations lay out the same values.

use ipc_types::joints::{hardware_to_policy, policy_to_hardware};
use ipc_types::{motor_mode, LowCmd, LowState, VelocityCommand};

/// How many values the estimators' state has: the observation's first 42.
pub const STATE_LEN: usize = 42;

/// The state the velocity and force estimators see: the observation's first 42 values
/// (command, acceleration, joint positions, joint velocities, previous action), scaled and
/// in the policy's joint order, exactly as [`observation`] lays them out.
pub fn state(
    s: &LowState,
    command: &VelocityCommand,
    default_pose: &[f64; 12],
    previous_action: &[f32; 12],
) -> [f32; STATE_LEN] {
    let o = observation(
        s,
        command,
        default_pose,
        previous_action,
        [0.0; 3],
        [0.0; 3],
    );
    core::array::from_fn(|i| o[i])
}

/// The action (policy order) a LowCmd stands for: the offset from the default pose, in
/// quarter radians, of the target that the paper's PD law (Kp 20) would need to give the
/// command's torque at rest: `(q_target + tau_ff / 20 - q_default) / 0.25`. For the learned
/// policy's own commands (no feed-forward) this is exactly its action; for the model-based
/// controller (target = measured q, torques feed-forward) it carries the torques, so the
/// force estimator sees what either controller asked of the motors.
pub fn action_of_low_cmd(cmd: &LowCmd, default_pose: &[f64; 12]) -> [f32; 12] {
    let hw: [f32; 12] = core::array::from_fn(|i| {
        let a = (cmd.q_rad[i] + cmd.tau_ff_nm[i] / 20.0 - default_pose[i] as f32) / 0.25;
        if a.is_finite() {
            a.clamp(-100.0, 100.0)
        } else {
            0.0
        }
    });
    hardware_to_policy(&hw)
}

/// The action (policy order) whose PD law (Kp 20, Kd 0.5, target velocity 0) gives, in state
/// `s`, the torque `cmd` gives through the motors' own law: what another controller's
/// command means in the policy's action space (DAgger's labels from the model-based
/// controller). Unlike [`action_of_low_cmd`] it counts the command's gains and the joint
/// velocities, so it is exact for the state it is given.
pub fn equivalent_action(cmd: &LowCmd, s: &LowState, default_pose: &[f64; 12]) -> [f32; 12] {
    let hw: [f32; 12] = core::array::from_fn(|i| {
        let (q, dq) = (s.q_rad[i], s.dq_rad_s[i]);
        let tau = cmd.kp_nm_per_rad[i] * (cmd.q_rad[i] - q)
            + cmd.kd_nm_s_per_rad[i] * (cmd.dq_rad_s[i] - dq)
            + cmd.tau_ff_nm[i];
        let target = q + (tau + 0.5 * dq) / 20.0;
        let a = (target - default_pose[i] as f32) / 0.25;
        if a.is_finite() {
            a.clamp(-100.0, 100.0)
        } else {
            0.0
        }
    });
    hardware_to_policy(&hw)
}

/// The policy's and the estimators' rate: 50 Hz.
pub const SAMPLE_DT_S: f64 = 0.02;

/// The accelerometer's mean over the states since the last 50 Hz sample: the acceleration
/// that the observation and the estimators' state carry (the trunk's velocity change over the
/// policy step, as the paper's simulation measures it; a single 2 ms reading at 50 Hz would
/// alias the trot's footfall spikes). The one place for it: [`StateSampler`], the learned
/// policy's runtime and the training environment all average through it.
#[derive(Debug, Clone, Copy, Default)]
pub struct MeanAcceleration {
    sum: [f32; 3],
    n: u32,
}

impl MeanAcceleration {
    /// Adds a state's reading (a non-finite one is left out).
    pub fn push(&mut self, s: &LowState) {
        if s.imu_accel_m_s2.iter().all(|v| v.is_finite()) {
            for (a, v) in self.sum.iter_mut().zip(s.imu_accel_m_s2) {
                *a += v;
            }
            self.n += 1;
        }
    }

    /// `s` with its acceleration replaced by the mean since the last call (unchanged when no
    /// reading came), and the mean restarted.
    pub fn take_into(&mut self, s: &LowState) -> LowState {
        let mut out = *s;
        if self.n > 0 {
            out.imu_accel_m_s2 = self.sum.map(|v| v / self.n as f32);
        }
        *self = Self::default();
        out
    }
}

/// Turns the 500 Hz LowState stream into the 42-value [`state`] at 50 Hz. The acceleration
/// in the state is the mean over the samples since the previous state (the trunk's velocity
/// change over the policy step, as the paper's simulation measures it): a single 2 ms
/// accelerometer sample at 50 Hz would alias the footfall spikes of the trot.
pub struct StateSampler {
    default_pose: [f64; 12],
    last_action: [f32; 12],
    since_s: f64,
    accel: MeanAcceleration,
}

impl StateSampler {
    pub fn new(default_pose: [f64; 12]) -> Self {
        Self {
            default_pose,
            last_action: [0.0; 12],
            // The first state is sampled at once.
            since_s: f64::INFINITY,
            accel: MeanAcceleration::default(),
        }
    }

    /// The newest command sent to the motors (its action goes into the next state).
    pub fn on_low_cmd(&mut self, cmd: &LowCmd) {
        self.last_action = action_of_low_cmd(cmd, &self.default_pose);
    }

    /// Feeds one LowState `dt_s` after the previous one; a state every 20 ms.
    pub fn on_low_state(
        &mut self,
        s: &LowState,
        command: &VelocityCommand,
        dt_s: f64,
    ) -> Option<[f32; STATE_LEN]> {
        self.accel.push(s);
        self.since_s += dt_s;
        if self.since_s < SAMPLE_DT_S - 1e-6 {
            return None;
        }
        self.since_s = if self.since_s.is_finite() {
            (self.since_s - SAMPLE_DT_S).min(SAMPLE_DT_S)
        } else {
            0.0
        };
        let averaged = self.accel.take_into(s);
        Some(state(
            &averaged,
            command,
            &self.default_pose,
            &self.last_action,
        ))
    }
}

/// The paper's observation: 48 values in the policy's joint order (FL, FR, RL, RR).
pub fn observation(
    s: &LowState,
    command: &VelocityCommand,
    default_pose: &[f64; 12],
    previous_action: &[f32; 12],
    velocity_estimate: [f32; 3],
    force_estimate: [f32; 3],
) -> [f32; 48] {
    let mut o = [0.0f32; 48];
    o[0] = command.vx_m_s * 2.0;
    o[1] = command.vy_m_s * 2.0;
    o[2] = command.wz_rad_s * 0.25;
    for k in 0..3 {
        o[3 + k] = s.imu_accel_m_s2[k] * 0.25;
    }
    let q = hardware_to_policy(&s.q_rad);
    let dq = hardware_to_policy(&s.dq_rad_s);
    let q0 = hardware_to_policy(default_pose);
    for i in 0..12 {
        o[6 + i] = q[i] - q0[i] as f32;
        o[18 + i] = dq[i] * 0.05;
        o[30 + i] = previous_action[i];
    }
    for k in 0..3 {
        o[42 + k] = velocity_estimate[k] * 2.0;
        o[45 + k] = force_estimate[k];
    }
    o.map(|v| v.clamp(-100.0, 100.0))
}

/// The left-right mirror of twelve joint values in the policy's order (FL, FR, RL, RR; hip,
/// thigh, calf): the legs of a side swap with the other side's, and hip abduction, a rotation
/// about the trunk's x axis, changes sign (thigh and calf turn about y and keep theirs). The
/// A1's default pose is mirror-symmetric (hips +-0.1), so offsets from it mirror the same way.
pub fn mirror_joints(j: &[f32; 12]) -> [f32; 12] {
    core::array::from_fn(|i| {
        let (leg, joint) = (i / 3, i % 3);
        let v = j[3 * (leg ^ 1) + joint];
        if joint == 0 {
            -v
        } else {
            v
        }
    })
}

/// The left-right mirror (y -> -y) of an [`observation`]: what the robot would read walking
/// the mirrored world. Commands, acceleration, the estimates: y and yaw change sign; the
/// joints as [`mirror_joints`]. For a symmetric policy, the action on a mirrored observation
/// is [`mirror_action`] of the action on the original (the symmetry term of `train policy`).
pub fn mirror_observation(o: &[f32; 48]) -> [f32; 48] {
    let mut m = *o;
    m[1] = -o[1]; // vy command
    m[2] = -o[2]; // yaw-rate command
    m[4] = -o[4]; // lateral acceleration
                  // Joint offsets, joint velocities, previous actions.
    for start in [6, 18, 30] {
        let block: [f32; 12] = core::array::from_fn(|i| o[start + i]);
        m[start..start + 12].copy_from_slice(&mirror_joints(&block));
    }
    m[43] = -o[43]; // estimated vy
    m[46] = -o[46]; // estimated lateral force
    m
}

/// The left-right mirror of an action (joint targets about the default pose, policy order).
pub fn mirror_action(a: &[f32; 12]) -> [f32; 12] {
    mirror_joints(a)
}

/// Actions (policy order) to the LowCmd of the paper's PD law (hardware order).
pub fn action_to_low_cmd(action: &[f32; 12], default_pose: &[f64; 12]) -> LowCmd {
    let q0 = hardware_to_policy(default_pose);
    let targets: [f32; 12] =
        core::array::from_fn(|i| 0.25 * action[i].clamp(-100.0, 100.0) + q0[i] as f32);
    LowCmd {
        q_rad: policy_to_hardware(&targets),
        kp_nm_per_rad: [20.0; 12],
        kd_nm_s_per_rad: [0.5; 12],
        motor_mode: [motor_mode::SERVO; 12],
        ..Default::default()
    }
}
