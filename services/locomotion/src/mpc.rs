//! The model-based controller: a trot with Raibert footholds, stance forces from the QP on
//! the single-rigid-body model, Jacobian-transpose torques for stance and swing legs.

use ipc_types::{motor_mode, ForceEstimate, LowCmd, LowState, VelocityCommand};
use nalgebra::{Matrix3, UnitQuaternion, Vector2, Vector3};
use robot_model::RobotModel;

use crate::estimator::{foot_state, BaseEstimate, StateEstimator};
use crate::qp::{self, ForceQpConfig};
use crate::Controller;

#[derive(Debug, Clone, Copy)]
pub struct ModelBasedConfig {
    pub gait_period_s: f64,
    pub duty: f64,
    pub swing_height_m: f64,
    pub body_height_m: f64,
    pub kp_height: f64,
    pub kd_velocity: [f64; 3],
    pub kp_orientation: [f64; 3],
    pub kd_angular: [f64; 3],
    pub swing_kp: f64,
    pub swing_kd: f64,
    pub raibert_gain: f64,
    pub joint_kd: f64,
    /// Command limits: vx, vy, wz.
    pub max_command: [f64; 3],
    /// How fast the followed command may change: m/s^2, m/s^2, rad/s^2. A step in the
    /// command (a new planner goal, a switch in a test) would otherwise ask the trunk for
    /// the whole change in one stride, which the trot cannot give without tripping.
    pub max_command_rate: [f64; 3],
    /// Standing, the robot starts stepping when the trunk moves faster than this (a push)...
    pub step_when_pushed_m_s: f64,
    /// ...or tilts more than this.
    pub step_when_tilted_rad: f64,
    /// The time constant of the trunk speed the push check reads (s; 0: unfiltered). 0.05 passes
    /// over a footfall's spike (unfiltered, a trot in place reads spikes past the threshold
    /// and never comes to a stand after a stop: it creeps 1 to 7 m in 200 s) and lets the
    /// robot stand still, as acting on the handler's stop cue needs; but standing still on
    /// the `hard` robot falls in 3 of 6 stands of 200 s (`cargo run --release -p eval
    /// --example stand_long`), so the default stays unfiltered until the stance holds.
    pub push_speed_filter_s: f64,
    /// Integral gains on the height, roll and pitch errors (1/s): what joint friction, a
    /// payload, weak motors or a tilted orientation estimate leave after the proportional
    /// loops. On the realistic actuators the joints' friction alone had pitched the trunk
    /// 0.085 rad nose-down in every trot (tools/eval/examples/pitch_trace.rs); compensating
    /// the friction's nominal values instead made the ideal motors unstable (negative net
    /// damping). The height's is off by default: raising the sagging trunk to its height made
    /// the trot overshoot a sideways command by 12% (locomotion's walk tests). The integrals
    /// are clamped at `integral_limit` (m, rad, rad).
    pub ki_height_roll_pitch: [f64; 3],
    pub integral_limit: [f64; 3],
    pub qp: ForceQpConfig,
    pub recovery: PushRecoveryConfig,
    /// The trunk's orientation is predicted this far ahead (its angular velocity held)
    /// before the wrench is chosen: the state the answer will meet once the command has
    /// crossed the processes and the motors' delay (0: the measured state, as shipped).
    pub latency_compensation_s: f64,
    /// The share of it applied while not pushed (the push-recovery level scales the rest):
    /// 1 predicts always, 0 only while recovering.
    pub latency_compensation_walking: f64,
}

/// What the controller does while it is being pushed: gains blended in by how hard the
/// trunk is being pushed (the low-passed horizontal velocity error and the tilt, each ramped
/// from a start to a full value; the level rises at once and decays over `release_s`), and
/// step timing (a faster gait clock) and footholds that follow the level.
///
/// Shipped as `PITCHED`: called by the pitch alone. The gains that hold a strong push (a
/// stiff trunk, the QP's roll and pitch rows weighted up) hold a leash tug at the handle too
/// when the roll or the velocity error calls them, with the feet's sideways forces, and when
/// the tug lets go those forces throw the trunk to the other side: every such preset fell in
/// guided walks. A tug barely pitches the trunk. The presets and their figures:
/// docs/robustness.md, "Push recovery".
#[derive(Debug, Clone, Copy)]
pub struct PushRecoveryConfig {
    pub velocity_error_start_m_s: f64,
    pub velocity_error_full_m_s: f64,
    pub tilt_start_rad: f64,
    pub tilt_full_rad: f64,
    /// The velocity error's low-pass time constant: the trot's own velocity estimate swings
    /// by 0.3 m/s within a stride, which unfiltered held the level up through every walk.
    pub filter_s: f64,
    /// The roll error's weight beside the pitch's in the tilt (0.5: the authors' health
    /// check allows twice the roll).
    pub roll_tilt_scale: f64,
    pub release_s: f64,
    /// Orientation gains at full recovery (roll, pitch, yaw), as `kp_orientation`.
    pub kp_orientation: [f64; 3],
    pub kd_angular: [f64; 3],
    /// The velocity loop's horizontal demand is capped at this over the level: a push's
    /// metre-a-second error would otherwise ask for hundreds of newtons no friction cone
    /// gives, and the QP trades the trunk's pitch for them.
    pub max_horizontal_accel_m_s2: f64,
    /// The QP's roll and pitch row weights at full recovery.
    pub qp_roll_pitch_weight: [f64; 2],
    /// Step timing: the gait's clock runs this much faster at full recovery (0.5: a 0.2 s
    /// trot steps every 0.133 s), putting the feet under the pushed trunk sooner.
    pub gait_speedup: f64,
    /// Footholds at full recovery: the gain on the velocity error, in place of
    /// `raibert_gain` (the capture point's is sqrt(height / g) = 0.17 s at 0.28 m).
    pub raibert_gain: f64,
}

impl PushRecoveryConfig {
    /// No recovery: the controller as shipped.
    pub const OFF: Self = Self {
        velocity_error_start_m_s: f64::INFINITY,
        velocity_error_full_m_s: f64::INFINITY,
        tilt_start_rad: f64::INFINITY,
        tilt_full_rad: f64::INFINITY,
        filter_s: 0.1,
        roll_tilt_scale: 1.0,
        release_s: 0.3,
        kp_orientation: [1500.0, 300.0, 80.0],
        kd_angular: [60.0, 25.0, 20.0],
        max_horizontal_accel_m_s2: f64::INFINITY,
        qp_roll_pitch_weight: [20.0, 20.0],
        gait_speedup: 0.0,
        raibert_gain: 0.3,
    };

    /// The stiff trunk while tilted: on the tuning pushes (hard, 300 seeds from 1001) 35
    /// trials failed the tilt check against the shipped controller's 143, and 8 fell by
    /// contact against 54; 3 falls in 12 tuning walks cut at 40 s (none without it).
    pub const STIFFEN: Self = Self {
        tilt_start_rad: 0.1,
        tilt_full_rad: 0.2,
        kp_orientation: [2000.0, 1000.0, 80.0],
        kd_angular: [70.0, 45.0, 20.0],
        qp_roll_pitch_weight: [50.0, 50.0],
        ..Self::OFF
    };

    /// Faster steps while pushed, the gains as shipped: 126 tilt and 27 contact failures of
    /// the 300 tuning pushes, no fall in 12 tuning walks cut at 40 s but 3 wrong turns (none
    /// without it).
    pub const QUICK_STEPS: Self = Self {
        velocity_error_start_m_s: 0.3,
        velocity_error_full_m_s: 0.6,
        tilt_start_rad: 0.08,
        tilt_full_rad: 0.15,
        gait_speedup: 0.5,
        ..Self::OFF
    };

    /// Both: the stiff trunk and faster steps, called by the velocity error as well as the
    /// tilt. 45 tilt and 13 contact failures of the 300 tuning pushes, and no fall in the first
    /// 12 tuning walks; but 4 falls and 23 collisions in 24 more (seed 6000; none without it).
    pub const STIFFEN_AND_STEP: Self = Self {
        velocity_error_start_m_s: 0.3,
        velocity_error_full_m_s: 0.6,
        tilt_start_rad: 0.08,
        tilt_full_rad: 0.15,
        kp_orientation: [2000.0, 1000.0, 80.0],
        kd_angular: [70.0, 45.0, 20.0],
        qp_roll_pitch_weight: [50.0, 50.0],
        gait_speedup: 0.5,
        ..Self::OFF
    };

    /// Shipped: `STIFFEN_AND_STEP` called by the pitch error alone (0.08 to 0.15 rad), which a
    /// tug at the handle does not raise: 96 tilt and 27 contact failures of the 300 tuning
    /// pushes (143 and 54 without), and the 36 tuning walks as without it (12 of 12 and 22
    /// of 24 reached, no falls, no collisions).
    pub const PITCHED: Self = Self {
        velocity_error_start_m_s: f64::INFINITY,
        velocity_error_full_m_s: f64::INFINITY,
        roll_tilt_scale: 0.0,
        ..Self::STIFFEN_AND_STEP
    };

    /// The level (0 to 1) this velocity error and tilt call for.
    fn level(&self, velocity_error_m_s: f64, tilt_rad: f64) -> f64 {
        let ramp = |x: f64, start: f64, full: f64| {
            // NaN calls for nothing.
            if x.is_nan() || x <= start {
                0.0
            } else if full > start {
                ((x - start) / (full - start)).min(1.0)
            } else {
                1.0
            }
        };
        let by_velocity = ramp(
            velocity_error_m_s,
            self.velocity_error_start_m_s,
            self.velocity_error_full_m_s,
        );
        let by_tilt = ramp(tilt_rad, self.tilt_start_rad, self.tilt_full_rad);
        by_velocity.max(by_tilt)
    }
}

impl Default for ModelBasedConfig {
    fn default() -> Self {
        Self {
            // A faster trot and a stiff roll loop are what lateral pushes need: a 50 N sideways
            // push for 0.25-0.5 s while walking felled 11 of 12 trials at 0.3 s and roll
            // 300/25, none at 0.2 s and roll 1500/60 (tools/eval/examples/lateral.rs).
            gait_period_s: 0.2,
            duty: 0.5,
            swing_height_m: 0.07,
            body_height_m: 0.28,
            kp_height: 300.0,
            kd_velocity: [40.0, 40.0, 40.0],
            // Stiffer pitch (1000/45) held the trunk through the paper's pushes on the
            // realistic simulation far better, but fell in the guided walks' turns (tuning
            // seeds; docs/robustness.md, "Tuning the model-based controller"): kept as tuned
            // on the ideal motors.
            kp_orientation: [1500.0, 300.0, 80.0],
            kd_angular: [60.0, 25.0, 20.0],
            swing_kp: 600.0,
            swing_kd: 12.0,
            raibert_gain: 0.3,
            joint_kd: 0.3,
            max_command: [1.0, 0.3, 1.0],
            max_command_rate: [1.5, 1.0, 3.0],
            step_when_pushed_m_s: 0.15,
            push_speed_filter_s: 0.0,
            step_when_tilted_rad: 0.12,
            ki_height_roll_pitch: [0.0, 2.0, 2.0],
            integral_limit: [0.03, 0.1, 0.1],
            qp: ForceQpConfig::default(),
            // Called by the pitch alone: the presets the roll or the velocity error call
            // also answer a leash tug, and fell in guided walks (the type's doc).
            recovery: PushRecoveryConfig::PITCHED,
            // Tuned on tuning seeds only (`MB_LATENCY=S cargo run --release -p eval --example
            // hard_failures -- 300 1001 paper`, `hard`, the paper's push: tilt failures of 300,
            // none 96, 0.01 s 83, 0.02 s 77, 0.03 s 75, 0.08 s 95) and guided walks (`eval demo
            // --tuning --seed 6000 --runs 24 --condition hard`: none and 0.01 s 22 of 24, no
            // collision; 0.03 s 23 of 24 but two walks touched a wall). Applied only while
            // recovering from a push (0.03 s) it did nothing: 94.
            latency_compensation_s: 0.01,
            latency_compensation_walking: 1.0,
        }
    }
}

/// `est` as it will be `ahead_s` later if the trunk keeps turning as it turns now.
fn predicted(est: BaseEstimate, ahead_s: f64) -> BaseEstimate {
    if !(ahead_s > 0.0) {
        return est;
    }
    let turn = UnitQuaternion::from_scaled_axis(est.angular_velocity_world * ahead_s);
    let orientation = turn * est.orientation;
    if !orientation.coords.iter().all(|v| v.is_finite()) {
        return est;
    }
    let (roll, pitch, yaw) = orientation.euler_angles();
    BaseEstimate {
        orientation,
        roll,
        pitch,
        yaw,
        ..est
    }
}

pub struct ModelBased {
    pub config: ModelBasedConfig,
    model: RobotModel,
    estimator: StateEstimator,
    t: f64,
    stance_prev: [bool; 4],
    /// Foot position at lift-off in the yaw-aligned frame, the time since, and the swing's
    /// progress on the gait's clock (which runs faster while pushed).
    liftoff: [(Vector3<f64>, f64, f64); 4],
    yaw_des: Option<f64>,
    idle_s: f64,
    standing: bool,
    /// The trunk's planar speed, filtered (`push_speed_filter_s`), for the push check.
    push_speed_m_s: f64,
    last: Option<BaseEstimate>,
    /// The command followed, rate-limited toward the one asked for.
    followed: [f64; 3],
    mass: f64,
    inertia_body: Matrix3<f64>,
    /// Integrated height, roll and pitch errors (m s, rad s, rad s), scaled by the gains.
    integral: [f64; 3],
    /// How hard the trunk is being pushed, 0 to 1: the blend toward `config.recovery`.
    recovery: f64,
    /// The horizontal velocity error (world frame, m/s), low-passed over `recovery.filter_s`.
    velocity_error: Vector2<f64>,
}

fn yaw_rot(yaw: f64) -> UnitQuaternion<f64> {
    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw)
}

impl ModelBased {
    pub fn new(model: &RobotModel, config: ModelBasedConfig) -> Self {
        Self {
            config,
            model: model.clone(),
            estimator: StateEstimator::new(model),
            t: 0.0,
            stance_prev: [true; 4],
            liftoff: [(Vector3::zeros(), 0.0, 0.0); 4],
            yaw_des: None,
            idle_s: 10.0,
            standing: true,
            push_speed_m_s: 0.0,
            last: None,
            followed: [0.0; 3],
            mass: model.total_mass_kg(),
            // The trunk dominates; the legs add to roll and yaw (rough single-rigid-body values).
            inertia_body: Matrix3::from_diagonal(&Vector3::new(0.07, 0.26, 0.27)),
            integral: [0.0; 3],
            recovery: 0.0,
            velocity_error: Vector2::zeros(),
        }
    }

    /// The push-recovery level now (0: walking as tuned, 1: full recovery).
    pub fn recovery_level(&self) -> f64 {
        self.recovery
    }

    fn phase_stance(&self) -> [bool; 4] {
        if self.standing {
            return [true; 4];
        }
        let c = self.config;
        // Trot: FR with RL, FL with RR, half a period apart.
        let offsets = [0.0, 0.5, 0.5, 0.0];
        core::array::from_fn(|leg| ((self.t / c.gait_period_s + offsets[leg]) % 1.0) < c.duty)
    }

    /// Nominal foothold under the shoulder, body frame.
    fn shoulder(&self, leg: usize) -> Vector3<f64> {
        let p = self.model.foot_position(leg, [0.0, 0.0, 0.0]);
        Vector3::new(p.x, p.y, 0.0)
    }

    pub fn estimate(&self) -> Option<BaseEstimate> {
        self.last
    }

    /// Which legs the gait has standing now (hardware order FR, FL, RR, RL).
    pub fn scheduled_stance(&self) -> [bool; 4] {
        self.phase_stance()
    }

    /// Brings the trot's clock in step with the feet another controller puts down (DAgger's
    /// expert labelling a student's steps): when exactly one diagonal pair is on the ground,
    /// mid-way through a half cycle, and the schedule has the other pair standing, the
    /// schedule moves on half a period. Without it the expert's labels depended on a phase
    /// that nothing in the student's observation carries.
    pub fn follow_contacts(&mut self, contacts: [bool; 4]) {
        if self.standing {
            return;
        }
        let c = self.config;
        let frac = (self.t / c.gait_period_s).rem_euclid(1.0);
        let into_half = (frac % 0.5) / 0.5;
        if !(0.2..=0.8).contains(&into_half) {
            return;
        }
        // Legs 0 and 3 (FR, RL) trot together, as do 1 and 2 (FL, RR): see phase_stance.
        let first_down = contacts[0] && contacts[3] && !contacts[1] && !contacts[2];
        let second_down = contacts[1] && contacts[2] && !contacts[0] && !contacts[3];
        let first_scheduled = frac < c.duty;
        if (first_down && !first_scheduled) || (second_down && first_scheduled) {
            self.t += c.gait_period_s / 2.0;
        }
    }
}

impl Controller for ModelBased {
    fn base_velocity(&self) -> [f64; 3] {
        self.last
            .map(|e| (e.orientation.inverse() * e.odometry_world).into())
            .unwrap_or([0.0; 3])
    }

    fn step(
        &mut self,
        s: &LowState,
        command: &VelocityCommand,
        _force: Option<&ForceEstimate>,
        dt: f64,
    ) -> LowCmd {
        let c = self.config;
        let finite = |v: f32| if v.is_finite() { v as f64 } else { 0.0 };
        let asked = [
            finite(command.vx_m_s).clamp(-c.max_command[0], c.max_command[0]),
            finite(command.vy_m_s).clamp(-c.max_command[1], c.max_command[1]),
            finite(command.wz_rad_s).clamp(-c.max_command[2], c.max_command[2]),
        ];
        for ((f, a), rate) in self.followed.iter_mut().zip(asked).zip(c.max_command_rate) {
            *f += (a - *f).clamp(-rate * dt, rate * dt);
        }
        let cmd = self.followed;
        // A push while standing: step (trot in place, the velocity loop pulling back) instead
        // of taking it on four planted feet, which tips over at the first strong tug.
        // The trunk's speed filtered: a trot in place reads spikes past the threshold at
        // its footfalls, which kept it trotting (and creeping) for good after a stop.
        if let Some(e) = self.last {
            let k = (dt / c.push_speed_filter_s.max(dt)).min(1.0);
            self.push_speed_m_s += (e.velocity_world.xy().norm() - self.push_speed_m_s) * k;
        }
        let pushed = self.last.is_some_and(|e| {
            let (roll, pitch, _) = e.orientation.euler_angles();
            self.push_speed_m_s > c.step_when_pushed_m_s
                || roll.abs().max(pitch.abs()) > c.step_when_tilted_rad
        });
        let moving = cmd.iter().any(|v| v.abs() > 0.02) || pushed;
        self.idle_s = if moving { 0.0 } else { self.idle_s + dt };
        if moving && self.standing {
            self.standing = false;
            self.t = 0.0;
        }
        if !moving && !self.standing && self.idle_s > 0.5 {
            // Stop on a phase where all feet are down: the end of a half cycle.
            let half = c.gait_period_s * c.duty;
            if (self.t % half) < dt * 1.5 {
                self.standing = true;
            }
        }
        // Step timing: a pushed trunk steps faster (the level from the last step's estimate).
        let clock_rate = 1.0 + c.recovery.gait_speedup * self.recovery;
        self.t += dt * clock_rate;
        let stance = self.phase_stance();
        let measured = self.estimator.update(s, stance, dt);
        self.last = Some(measured);
        let est = predicted(
            measured,
            c.latency_compensation_s * (1.0 - c.latency_compensation_walking) * self.recovery
                + c.latency_compensation_s * c.latency_compensation_walking,
        );
        let r = est.orientation;
        let yaw = est.yaw;
        let h = yaw_rot(yaw);
        let v_des = h * Vector3::new(cmd[0], cmd[1], 0.0);
        let yaw_des = self.yaw_des.get_or_insert(yaw);
        *yaw_des += cmd[2] * dt;
        let yaw_err = ipc_yaw_wrap(*yaw_des - yaw);
        if yaw_err.abs() > 0.3 {
            *yaw_des = yaw + yaw_err.signum() * 0.3;
        }
        let yaw_err = ipc_yaw_wrap(*yaw_des - yaw);

        // The wrench the stance feet should produce.
        let v = est.velocity_world;
        let r_des = yaw_rot(yaw + yaw_err);
        let e = h.inverse() * (r_des * r.inverse()).scaled_axis();
        // Low-passed before it may call a push (`PushRecoveryConfig::filter_s`).
        let smoothing = (dt / c.recovery.filter_s.max(dt)).min(1.0);
        let error_now = (v - v_des).xy();
        let error_now = if error_now.iter().all(|x| x.is_finite()) {
            error_now
        } else {
            Vector2::zeros()
        };
        self.velocity_error += (error_now - self.velocity_error) * smoothing;
        // Roll and pitch on one scale: the authors' health check allows twice the roll.
        let tilt = (c.recovery.roll_tilt_scale * e.x.abs()).max(e.y.abs());
        let pushed_by = c.recovery.level(self.velocity_error.norm(), tilt);
        let held = self.recovery * (-dt / c.recovery.release_s.max(1e-3)).exp();
        self.recovery = if pushed_by.is_finite() {
            pushed_by.max(held)
        } else {
            held
        };
        if self.recovery < 1e-3 {
            self.recovery = 0.0;
        }
        let level = self.recovery;
        let blend = |a: f64, b: f64| a + (b - a) * level;
        let kp_orientation: [f64; 3] =
            core::array::from_fn(|i| blend(c.kp_orientation[i], c.recovery.kp_orientation[i]));
        let kd_angular: [f64; 3] =
            core::array::from_fn(|i| blend(c.kd_angular[i], c.recovery.kd_angular[i]));
        let raibert_gain = blend(c.raibert_gain, c.recovery.raibert_gain);
        let mut qp_config = c.qp;
        for (w, full) in qp_config.weights[3..5]
            .iter_mut()
            .zip(c.recovery.qp_roll_pitch_weight)
        {
            *w = blend(*w, full);
        }
        let errors = [c.body_height_m - est.height_m, e.x, e.y];
        for (((integral, error), ki), limit) in self
            .integral
            .iter_mut()
            .zip(errors)
            .zip(c.ki_height_roll_pitch)
            .zip(c.integral_limit)
        {
            *integral = (*integral + ki * error * dt).clamp(-limit, limit);
        }
        let mut a_des = Vector3::new(
            c.kd_velocity[0] * (v_des.x - v.x),
            c.kd_velocity[1] * (v_des.y - v.y),
            c.kp_height * (errors[0] + self.integral[0]) + c.kd_velocity[2] * (0.0 - v.z),
        );
        if level > 0.0 {
            // The cap tightens with the level, from none at 0 (1/cap blends linearly).
            let cap = c.recovery.max_horizontal_accel_m_s2;
            let horizontal = a_des.xy().norm();
            let limit = if cap > 0.0 {
                cap / level
            } else {
                f64::INFINITY
            };
            if horizontal > limit {
                a_des.x *= limit / horizontal;
                a_des.y *= limit / horizontal;
            }
        }
        let force = (a_des + Vector3::new(0.0, 0.0, 9.81)) * self.mass;
        let w = est.angular_velocity_world;
        // Orientation error as a rotation vector in the world frame (level, heading yaw_des):
        // per-axis roll and pitch errors would act about the wrong axes once the robot turns.
        // The roll and pitch gains differ, so they act in the heading frame (x along the
        // trunk's heading): applied about the world's x and y they swapped once the robot
        // faced north, and the weak pitch gain on the roll axis let it rock (0.44 rad of roll
        // turning at 0.3 rad/s, a fall in the navigation evaluation).
        let w_h = h.inverse() * w;
        let alpha = h * Vector3::new(
            kp_orientation[0] * (e.x + self.integral[1]) + kd_angular[0] * (0.0 - w_h.x),
            kp_orientation[1] * (e.y + self.integral[2]) + kd_angular[1] * (0.0 - w_h.y),
            kp_orientation[2] * e.z + kd_angular[2] * (cmd[2] - w_h.z),
        );
        let rm = r.to_rotation_matrix();
        let inertia_world = rm.matrix() * self.inertia_body * rm.matrix().transpose();
        let torque = inertia_world * alpha;
        let wrench = [force.x, force.y, force.z, torque.x, torque.y, torque.z];

        let feet_body: Vec<(Vector3<f64>, Vector3<f64>)> =
            (0..4).map(|leg| foot_state(&self.model, s, leg)).collect();
        let stance_legs: Vec<usize> = (0..4).filter(|l| stance[*l]).collect();
        let rel: Vec<Vector3<f64>> = stance_legs.iter().map(|l| r * feet_body[*l].0).collect();
        let forces = qp::solve(&qp_config, &rel, &wrench).unwrap_or_else(|| {
            rel.iter()
                .map(|_| Vector3::new(0.0, 0.0, self.mass * 9.81 / rel.len().max(1) as f64))
                .collect()
        });

        let mut out = LowCmd {
            motor_mode: [motor_mode::SERVO; 12],
            kd_nm_s_per_rad: [c.joint_kd as f32; 12],
            ..Default::default()
        };
        let stance_time = c.gait_period_s * c.duty / clock_rate;
        let swing_time = c.gait_period_s * (1.0 - c.duty);
        for leg in 0..4 {
            let q = [
                s.q_rad[3 * leg] as f64,
                s.q_rad[3 * leg + 1] as f64,
                s.q_rad[3 * leg + 2] as f64,
            ];
            let jac = self.model.foot_jacobian(leg, q);
            let (p_b, v_b) = feet_body[leg];
            let tau = if stance[leg] {
                let i = stance_legs
                    .iter()
                    .position(|l| *l == leg)
                    .expect("stance leg");
                // The foot pushes the ground with -f: in the body frame.
                jac.transpose() * (r.inverse() * (-forces[i]))
            } else {
                // Swing: from where the foot left the ground (carried back by the trunk's
                // motion) to a Raibert foothold under the shoulder.
                let roll_pitch = h.inverse() * r;
                let p_h = roll_pitch * p_b;
                if self.stance_prev[leg] {
                    self.liftoff[leg] = (p_h, 0.0, 0.0);
                }
                let (p0, t0, clock0) = self.liftoff[leg];
                let t_sw = t0 + dt;
                // On the gait's clock, so a faster step still ends on the ground.
                let clock_sw = clock0 + dt * clock_rate;
                self.liftoff[leg].1 = t_sw;
                self.liftoff[leg].2 = clock_sw;
                let sph = (clock_sw / swing_time).clamp(0.0, 1.0);
                let v_h = h.inverse() * v;
                let v_cmd_h = Vector3::new(cmd[0], cmd[1], 0.0);
                let shoulder = self.shoulder(leg);
                // Turning: the shoulder moves along a circle.
                let turn = Vector3::new(-shoulder.y, shoulder.x, 0.0) * cmd[2] * stance_time / 2.0;
                let target =
                    shoulder + v_h * (stance_time / 2.0) + (v_h - v_cmd_h) * raibert_gain + turn;
                // The lift-off point is fixed in the world: in the trunk's yaw frame it slides
                // back with the trunk's velocity and turns against its yaw rate.
                let turned = yaw_rot(-w.z * t_sw) * p0;
                let start = turned - Vector3::new(v_h.x, v_h.y, 0.0) * t_sw;
                let b = sph * sph * (3.0 - 2.0 * sph);
                let ground = -c.body_height_m + self.model.feet[leg].radius_m;
                let mut p_des_h = start * (1.0 - b) + target * b;
                p_des_h.z = ground + c.swing_height_m * (std::f64::consts::PI * sph).sin();
                let p_des_b = roll_pitch.inverse() * p_des_h;
                let e = p_des_b - p_b;
                jac.transpose() * (e * c.swing_kp - v_b * c.swing_kd)
            };
            for k in 0..3 {
                let i = 3 * leg + k;
                let limit = self.model.joints[i].effort_nm;
                let t = if tau[k].is_finite() {
                    tau[k].clamp(-limit, limit)
                } else {
                    0.0
                };
                out.tau_ff_nm[i] = t as f32;
                out.q_rad[i] = s.q_rad[i];
            }
        }
        self.stance_prev = stance;
        out
    }
}

fn ipc_yaw_wrap(a: f64) -> f64 {
    let mut a = a % (2.0 * std::f64::consts::PI);
    if a > std::f64::consts::PI {
        a -= 2.0 * std::f64::consts::PI;
    } else if a < -std::f64::consts::PI {
        a += 2.0 * std::f64::consts::PI;
    }
    a
}

#[cfg(test)]
mod tests {
    use super::PushRecoveryConfig;

    #[test]
    fn the_recovery_level_ramps_between_start_and_full() {
        let r = PushRecoveryConfig {
            velocity_error_start_m_s: 0.3,
            velocity_error_full_m_s: 0.5,
            tilt_start_rad: 0.1,
            tilt_full_rad: 0.2,
            ..PushRecoveryConfig::OFF
        };
        assert_eq!(r.level(0.2, 0.05), 0.0);
        assert!((r.level(0.4, 0.0) - 0.5).abs() < 1e-12);
        assert!((r.level(0.0, 0.125) - 0.25).abs() < 1e-12);
        // The larger of the two calls.
        assert!((r.level(0.4, 0.175) - 0.75).abs() < 1e-12);
        assert_eq!(r.level(2.0, 0.0), 1.0);
        assert_eq!(r.level(f64::NAN, f64::NAN), 0.0);
        assert_eq!(PushRecoveryConfig::OFF.level(10.0, 3.0), 0.0);
    }
}
