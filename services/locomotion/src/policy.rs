//! The learned policy's runtime, as the paper (DeFazio et al., CoRL 2023) and its
//! public training code have it: the 48-value
//! observation, the actor MLP 48-512-256-128-12 and the velocity estimator MLP 42-128-128-3
//! (ELU between layers), actions to joint targets (0.25 * action + default pose, Kp 20,
//! Kd 0.5), at 50 Hz. Weights load from safetensors with the layer names PyTorch gives a
//! `nn.Sequential` (`actor.0.weight`, `actor.0.bias`, `actor.2.weight`, ...).
//! ONNX files load through [`crate::onnx`] into the same [`Mlp`].
//!
//! Not yet: trained weights (the training issue produces them).

use ipc_types::joints::{hardware_to_policy, policy_to_hardware};
use ipc_types::{motor_mode, ForceEstimate, LowCmd, LowState, VelocityCommand};
use nalgebra::{DMatrix, DVector};

/// Why weights could not be used (the policy's, and the estimators' through the same
/// [`read_f32`]).
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("not a safetensors file: {0}")]
    Format(String),
    #[error("tensor `{0}` is missing")]
    Missing(String),
    #[error("tensor `{name}` has shape {found:?}, expected {expected:?}")]
    Shape {
        name: String,
        found: Vec<usize>,
        expected: Vec<usize>,
    },
    #[error("tensor `{0}` is not float32")]
    Dtype(String),
    #[error("tensor `{0}` holds a non-finite value")]
    NonFinite(String),
}

/// A float32 tensor of exactly `shape` from a safetensors file, row-major.
pub fn read_f32(
    st: &safetensors::SafeTensors<'_>,
    name: &str,
    shape: &[usize],
) -> Result<Vec<f32>, PolicyError> {
    let t = st
        .tensor(name)
        .map_err(|_| PolicyError::Missing(name.to_string()))?;
    if t.dtype() != safetensors::Dtype::F32 {
        return Err(PolicyError::Dtype(name.to_string()));
    }
    if t.shape() != shape {
        return Err(PolicyError::Shape {
            name: name.to_string(),
            found: t.shape().to_vec(),
            expected: shape.to_vec(),
        });
    }
    Ok(t.data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// A multilayer perceptron with ELU between layers (none after the last).
#[derive(Debug, Clone)]
pub struct Mlp {
    pub layers: Vec<(DMatrix<f32>, DVector<f32>)>,
}

/// The ELU (alpha 1) every network here uses between layers.
pub fn elu(x: f32) -> f32 {
    if x > 0.0 {
        x
    } else {
        x.exp_m1()
    }
}

impl Mlp {
    /// A network of the given sizes with deterministic pseudo-random weights (for timing only).
    pub fn pseudo_random(dims: &[usize], seed: u64) -> Self {
        let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut next = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.2
        };
        let layers = dims
            .windows(2)
            .map(|w| {
                (
                    DMatrix::from_fn(w[1], w[0], |_, _| next()),
                    DVector::from_fn(w[1], |_, _| next()),
                )
            })
            .collect();
        Self { layers }
    }

    /// Loads `prefix.{2k}.weight` / `.bias` for consecutive sizes `dims` (PyTorch's
    /// Sequential numbering: Linear, ELU, Linear, ...).
    pub fn from_safetensors(
        bytes: &[u8],
        prefix: &str,
        dims: &[usize],
    ) -> Result<Self, PolicyError> {
        let st = safetensors::SafeTensors::deserialize(bytes)
            .map_err(|e| PolicyError::Format(e.to_string()))?;
        let mut layers = Vec::new();
        for (k, w) in dims.windows(2).enumerate() {
            let (n_in, n_out) = (w[0], w[1]);
            let load = |name: String, shape: Vec<usize>| read_f32(&st, &name, &shape);
            let weight = load(format!("{prefix}.{}.weight", 2 * k), vec![n_out, n_in])?;
            let bias = load(format!("{prefix}.{}.bias", 2 * k), vec![n_out])?;
            layers.push((
                DMatrix::from_row_slice(n_out, n_in, &weight),
                DVector::from_vec(bias),
            ));
        }
        Ok(Self { layers })
    }

    pub fn forward(&self, input: &[f32]) -> Vec<f32> {
        let mut x = DVector::from_column_slice(input);
        for (i, (w, b)) in self.layers.iter().enumerate() {
            x = w * x + b;
            if i + 1 < self.layers.len() {
                x.apply(|v| *v = elu(*v));
            }
        }
        x.iter().copied().collect()
    }
}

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

/// The learned controller: the velocity estimator and the actor, at 50 Hz.
pub struct LearnedPolicy {
    pub actor: Mlp,
    pub velocity_estimator: Mlp,
    default_pose: [f64; 12],
    previous_action: [f32; 12],
    velocity: [f32; 3],
    since_policy_s: f64,
    last: Option<LowCmd>,
    accel: MeanAcceleration,
}

impl LearnedPolicy {
    pub const POLICY_DT_S: f64 = 0.02;

    /// A policy from weights already in memory (benchmarks, tests).
    pub fn from_networks(actor: Mlp, velocity_estimator: Mlp, default_pose: [f64; 12]) -> Self {
        Self {
            actor,
            velocity_estimator,
            default_pose,
            previous_action: [0.0; 12],
            velocity: [0.0; 3],
            since_policy_s: f64::INFINITY,
            last: None,
            accel: MeanAcceleration::default(),
        }
    }

    /// The actor's layer sizes (the paper's).
    pub const ACTOR_DIMS: [usize; 5] = [48, 512, 256, 128, 12];
    /// The velocity estimator's layer sizes.
    pub const VELOCITY_ESTIMATOR_DIMS: [usize; 4] = [42, 128, 128, 3];

    /// Both networks from one safetensors file (`actor.*`, `velocity_estimator.*`).
    pub fn from_safetensors(bytes: &[u8], default_pose: [f64; 12]) -> Result<Self, PolicyError> {
        Ok(Self::from_networks(
            Mlp::from_safetensors(bytes, "actor", &Self::ACTOR_DIMS)?,
            Mlp::from_safetensors(bytes, "velocity_estimator", &Self::VELOCITY_ESTIMATOR_DIMS)?,
            default_pose,
        ))
    }
}

impl crate::Controller for LearnedPolicy {
    fn step(
        &mut self,
        s: &LowState,
        command: &VelocityCommand,
        force: Option<&ForceEstimate>,
        dt_s: f64,
    ) -> LowCmd {
        self.since_policy_s += dt_s;
        self.accel.push(s);
        if let (Some(last), true) = (self.last, self.since_policy_s < Self::POLICY_DT_S - 1e-9) {
            return last;
        }
        self.since_policy_s = 0.0;
        let s = &self.accel.take_into(s);
        let f = force.map(|f| f.value).unwrap_or([0.0; 3]);
        let obs = observation(
            s,
            command,
            &self.default_pose,
            &self.previous_action,
            self.velocity,
            f,
        );
        let v = self.velocity_estimator.forward(&obs[..42]);
        self.velocity = [v[0], v[1], v[2]];
        let obs = observation(
            s,
            command,
            &self.default_pose,
            &self.previous_action,
            self.velocity,
            f,
        );
        let a = self.actor.forward(&obs);
        let action: [f32; 12] = core::array::from_fn(|i| if a[i].is_finite() { a[i] } else { 0.0 });
        self.previous_action = action;
        let cmd = action_to_low_cmd(&action, &self.default_pose);
        self.last = Some(cmd);
        cmd
    }

    fn base_velocity(&self) -> [f64; 3] {
        self.velocity.map(f64::from)
    }
}
