//! The learned controller, as the paper (DeFazio et al., CoRL 2023) and its public training
//! code have it: the actor MLP 48-512-256-128-12 and the velocity estimator MLP 42-128-128-3
//! (ELU between layers), at 50 Hz. Weights load from safetensors with the layer names PyTorch
//! gives a `nn.Sequential` (`actor.0.weight`, `actor.0.bias`, `actor.2.weight`, ...), or from
//! ONNX through `neural_net::onnx`; the observation and the actions are
//! `neural_net::observation`'s.

use ipc_types::{ForceEstimate, LowCmd, LowState, VelocityCommand};
use neural_net::observation::{action_to_low_cmd, observation, MeanAcceleration};
use neural_net::{Mlp, WeightsError};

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
    pub fn from_safetensors(bytes: &[u8], default_pose: [f64; 12]) -> Result<Self, WeightsError> {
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
