//! `train bench-env`: how many environment steps a second the training environment gives on
//! this machine, driven by a walking policy (so that episodes last as they do once training
//! walks, not the half-second falls of a fresh network), on worker threads as `train policy`
//! runs them. Two settings are measured in the same process: the environment as it was
//! before the throughput work (the ideal robot, two solver iterations: the baseline) and the
//! one a config names.

use std::time::Instant;

use locomotion::policy::LearnedPolicy;
use robot_model::RobotModel;

use crate::policy_env::{PolicyEnv, PolicyEnvConfig};
use crate::policy_train::map_parallel;

/// One measurement's figures.
#[derive(Debug, Clone)]
pub struct EnvBench {
    /// Wall time of each policy step over all environments (s).
    pub step_wall_s: Vec<f64>,
    pub envs: usize,
    pub falls: usize,
    pub wall_s: f64,
    /// Mean |command - true velocity| (planar), a check that the policy walked.
    pub tracking_error_m_s: f64,
}

impl EnvBench {
    pub fn env_steps_per_s(&self) -> f64 {
        (self.envs * self.step_wall_s.len()) as f64 / self.wall_s
    }

    /// The `q` quantile of the per-step wall time (s).
    pub fn step_quantile_s(&self, q: f64) -> f64 {
        let mut v = self.step_wall_s.clone();
        v.sort_by(|a, b| a.total_cmp(b));
        let i = ((v.len() as f64 - 1.0) * q).round() as usize;
        v.get(i).copied().unwrap_or(f64::NAN)
    }
}

struct Walker {
    env: PolicyEnv,
    policy: LearnedPolicy,
    velocity: [f32; 3],
    episodes: u64,
}

/// One policy step of `env` driven by `policy` as the run-time controller drives the robot:
/// its velocity estimate (`velocity`, carried from step to step) in the observation, no
/// force input.
pub fn policy_step(
    env: &mut PolicyEnv,
    policy: &LearnedPolicy,
    velocity: &mut [f32; 3],
) -> crate::policy_env::Step {
    let obs = env.observation(*velocity, [0.0; 3]);
    let v = policy.velocity_estimator.forward(&obs[..42]);
    *velocity = [v[0], v[1], v[2]];
    let obs = env.observation(*velocity, [0.0; 3]);
    let a = policy.actor.forward(&obs);
    let action: [f32; 12] = core::array::from_fn(|i| a[i]);
    env.step(&action)
}

/// Seeds of the benchmark's episodes: training seeds (below `sim::seeds`' evaluation range).
fn episode_seed(seed: u64, env: usize, episode: u64) -> u64 {
    seed.wrapping_mul(1_000_003)
        .wrapping_add(env as u64 * 10_007 + episode)
        % 1_000_000_000
}

/// Steps `envs` environments `steps` policy steps on `threads` threads, each driven by
/// `policy` (its velocity estimator and actor; the force input zero), a new episode begun
/// wherever one ends.
pub fn bench_env(
    model: &RobotModel,
    config: PolicyEnvConfig,
    policy: &LearnedPolicy,
    envs: usize,
    steps: usize,
    threads: usize,
    seed: u64,
) -> EnvBench {
    let mut walkers: Vec<Walker> = (0..envs)
        .map(|e| Walker {
            env: PolicyEnv::new(model, config, episode_seed(seed, e, 0)),
            policy: LearnedPolicy::from_networks(
                policy.actor.clone(),
                policy.velocity_estimator.clone(),
                model.default_pose,
            ),
            velocity: [0.0; 3],
            episodes: 1,
        })
        .collect();
    let mut step_wall_s = Vec::with_capacity(steps);
    let started = Instant::now();
    let mut falls = 0;
    let mut tracking = 0.0;
    for _ in 0..steps {
        let t0 = Instant::now();
        let results = map_parallel(&mut walkers, threads, |e, w| {
            let c = w.env.command;
            let step = policy_step(&mut w.env, &w.policy, &mut w.velocity);
            let err = (c.vx_m_s - step.velocity_label[0]).hypot(c.vy_m_s - step.velocity_label[1]);
            if step.terminated || step.truncated {
                w.env = PolicyEnv::new(model, config, episode_seed(seed, e, w.episodes));
                w.episodes += 1;
                w.velocity = [0.0; 3];
            }
            (step.terminated, err as f64)
        });
        step_wall_s.push(t0.elapsed().as_secs_f64());
        for (fell, err) in results {
            falls += usize::from(fell);
            tracking += err;
        }
    }
    EnvBench {
        step_wall_s,
        envs,
        falls,
        wall_s: started.elapsed().as_secs_f64(),
        tracking_error_m_s: tracking / (envs * steps).max(1) as f64,
    }
}
