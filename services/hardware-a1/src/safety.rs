//! What stands between the stack's commands and the motors: every value that goes out
//! passes here, and the robot is brought to a safe state when anything is off.
//!
//! - Stand-up ramp: from the measured pose, targets move at most `ramp_rad_per_s` (the
//!   customary 0.05 rad per 50 ms) toward the goal, at start and whenever commands resume.
//! - Watchdog: no valid command for `hold_after_ms` (20): hold the pose measured at that
//!   moment with safe gains; for `damping_after_ms`: damping.
//! - Clamps: joint targets to the joint limits, gains to maxima; a torque guard (predicted
//!   PD + feed-forward torque within each joint's limit) and a power guard (sum of |tau dq|).
//! - Non-finite or negative-gain commands are rejected and counted, never sent.
//! - |roll| or |pitch| beyond `tilt_limit_rad`: damping, latched until restart.
//! - Dry run: everything goes out as damping.

use ipc_types::motor_mode;
use serde::Deserialize;

use crate::wire::{MotorCmd, POS_STOP, VEL_STOP};

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    pub hold_after_ms: f64,
    pub damping_after_ms: f64,
    pub hold_kp: f64,
    pub hold_kd: f64,
    pub stand_kp: f64,
    pub stand_kd: f64,
    pub ramp_rad_per_s: f64,
    pub max_kp: f64,
    pub max_kd: f64,
    pub power_limit_w: f64,
    pub tilt_limit_rad: f64,
    pub damping_kd: f64,
    /// While running, a joint target moves at most this fast (above the motors' 21 rad/s, so
    /// real motion passes; a jump from a second command source does not).
    pub max_target_rate_rad_s: f64,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            hold_after_ms: 20.0,
            damping_after_ms: 1000.0,
            hold_kp: 30.0,
            hold_kd: 1.0,
            stand_kp: 60.0,
            stand_kd: 2.0,
            ramp_rad_per_s: 1.0,
            max_kp: 120.0,
            max_kd: 8.0,
            power_limit_w: 800.0,
            tilt_limit_rad: 0.8,
            damping_kd: 2.0,
            max_target_rate_rad_s: 30.0,
        }
    }
}

impl ipc_runtime::config::Validate for SafetyConfig {
    fn validate(&self, p: &mut Vec<ipc_runtime::config::Invalid>) {
        use ipc_runtime::config::Invalid;
        for (k, v) in [
            ("hold_after_ms", self.hold_after_ms),
            ("damping_after_ms", self.damping_after_ms),
            ("hold_kp", self.hold_kp),
            ("stand_kp", self.stand_kp),
            ("ramp_rad_per_s", self.ramp_rad_per_s),
            ("max_kp", self.max_kp),
            ("max_kd", self.max_kd),
            ("power_limit_w", self.power_limit_w),
            ("tilt_limit_rad", self.tilt_limit_rad),
            ("max_target_rate_rad_s", self.max_target_rate_rad_s),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                p.push(Invalid::new(k, format!("{v} must be a positive number")));
            }
        }
        if self.damping_after_ms < self.hold_after_ms {
            p.push(Invalid::new(
                "damping_after_ms",
                "must not be below hold_after_ms",
            ));
        }
    }
}

/// Per-joint limits, hardware order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub lower_rad: [f64; 12],
    pub upper_rad: [f64; 12],
    pub torque_nm: [f64; 12],
    pub stand_pose: [f64; 12],
}

impl JointLimits {
    pub fn from_model(m: &robot_model::RobotModel) -> Self {
        Self {
            lower_rad: core::array::from_fn(|i| m.joints[i].lower_rad),
            upper_rad: core::array::from_fn(|i| m.joints[i].upper_rad),
            torque_nm: core::array::from_fn(|i| m.joints[i].effort_nm),
            stand_pose: m.default_pose,
        }
    }
}

/// What the robot reports, as the gate needs it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measured {
    pub q: [f64; 12],
    pub dq: [f64; 12],
    pub roll: f64,
    pub pitch: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GateState {
    /// Moving from the measured pose toward the goal in small steps.
    Ramping,
    /// Passing the stack's commands through the clamps.
    Running,
    /// Commands stopped: holding the pose of that moment with safe gains.
    Holding,
    /// Commands stopped long ago, or a fault: damping.
    Damping,
    /// Tilted beyond the limit: damping until restart.
    TiltLatched,
    /// `--dry-run`: damping only.
    DryRun,
}

impl GateState {
    pub fn name(self) -> &'static str {
        match self {
            GateState::Ramping => "ramping",
            GateState::Running => "running",
            GateState::Holding => "holding (no commands)",
            GateState::Damping => "damping",
            GateState::TiltLatched => "damping: tilt limit exceeded",
            GateState::DryRun => "dry run: damping only",
        }
    }
}

/// Counts of everything the gate refused or corrected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GateCounters {
    pub rejected_commands: u64,
    pub clamped_targets: u64,
    pub torque_guard: u64,
    pub power_guard: u64,
}

#[derive(Debug, Clone, Copy)]
struct Command {
    q: [f64; 12],
    dq: [f64; 12],
    kp: [f64; 12],
    kd: [f64; 12],
    tau: [f64; 12],
    mode: [u8; 12],
}

pub struct SafetyGate {
    pub config: SafetyConfig,
    limits: JointLimits,
    dry_run: bool,
    state: GateState,
    last_cmd: Option<(Command, f64)>,
    ramp_target: Option<[f64; 12]>,
    hold_pose: [f64; 12],
    /// The joint targets sent last while running.
    last_q: Option<[f64; 12]>,
    pub counters: GateCounters,
}

impl SafetyGate {
    pub fn new(config: SafetyConfig, limits: JointLimits, dry_run: bool) -> Self {
        Self {
            config,
            limits,
            dry_run,
            state: if dry_run {
                GateState::DryRun
            } else {
                GateState::Ramping
            },
            last_cmd: None,
            ramp_target: None,
            hold_pose: [0.0; 12],
            last_q: None,
            counters: GateCounters::default(),
        }
    }

    pub fn state(&self) -> GateState {
        self.state
    }

    /// Takes a command from the stack; false (and counted) when it is refused.
    pub fn command(&mut self, cmd: &ipc_types::LowCmd, now_s: f64) -> bool {
        let c = Command {
            q: cmd.q_rad.map(f64::from),
            dq: cmd.dq_rad_s.map(f64::from),
            kp: cmd.kp_nm_per_rad.map(f64::from),
            kd: cmd.kd_nm_s_per_rad.map(f64::from),
            tau: cmd.tau_ff_nm.map(f64::from),
            mode: cmd.motor_mode,
        };
        let finite = [c.q, c.dq, c.kp, c.kd, c.tau]
            .iter()
            .all(|a| a.iter().all(|v| v.is_finite()));
        let gains_ok = c.kp.iter().chain(&c.kd).all(|g| *g >= 0.0);
        if !(finite && gains_ok) {
            self.counters.rejected_commands += 1;
            return false;
        }
        if matches!(self.state, GateState::Holding | GateState::Damping) {
            // Resume through the ramp: the new targets may be far from where the robot is.
            self.state = GateState::Ramping;
            self.ramp_target = None;
        }
        self.last_cmd = Some((c, now_s));
        true
    }

    /// Every motor in damping mode.
    pub fn damping(&self) -> [MotorCmd; 12] {
        [MotorCmd {
            mode: motor_mode::DAMPING,
            q: POS_STOP,
            dq: VEL_STOP,
            kp: 0.0,
            kd: self.config.damping_kd as f32,
            tau: 0.0,
        }; 12]
    }

    fn servo(q: &[f64; 12], kp: f64, kd: f64) -> [MotorCmd; 12] {
        core::array::from_fn(|i| MotorCmd {
            mode: motor_mode::SERVO,
            q: q[i] as f32,
            dq: 0.0,
            kp: kp as f32,
            kd: kd as f32,
            tau: 0.0,
        })
    }

    fn clamp_q(&mut self, q: &[f64; 12]) -> [f64; 12] {
        core::array::from_fn(|i| {
            let c = q[i].clamp(self.limits.lower_rad[i], self.limits.upper_rad[i]);
            if c != q[i] {
                self.counters.clamped_targets += 1;
            }
            c
        })
    }

    /// The 12 leg motor commands to send now for the measured state.
    pub fn output(&mut self, m: &Measured, now_s: f64, dt_s: f64) -> [MotorCmd; 12] {
        if self.dry_run {
            return self.damping();
        }
        if m.roll.abs() > self.config.tilt_limit_rad
            || m.pitch.abs() > self.config.tilt_limit_rad
            || !m.roll.is_finite()
            || !m.pitch.is_finite()
        {
            self.state = GateState::TiltLatched;
        }
        if self.state == GateState::TiltLatched {
            return self.damping();
        }
        let age_s = self.last_cmd.map(|(_, t)| now_s - t);
        let stale = age_s.is_some_and(|a| a * 1e3 > self.config.hold_after_ms);
        let dead = age_s.is_some_and(|a| a * 1e3 > self.config.damping_after_ms);
        match self.state {
            GateState::Running | GateState::Ramping if stale => {
                self.last_q = None;
                self.state = GateState::Holding;
                self.hold_pose = self.clamp_q(&m.q);
            }
            GateState::Holding if dead => self.state = GateState::Damping,
            _ => {}
        }
        let out = match self.state {
            GateState::Damping => return self.damping(),
            GateState::Holding => {
                Self::servo(&self.hold_pose, self.config.hold_kp, self.config.hold_kd)
            }
            GateState::Ramping => {
                let goal = match self.last_cmd {
                    Some((c, _)) => c.q,
                    None => self.limits.stand_pose,
                };
                let goal = self.clamp_q(&goal);
                let current = self.ramp_target.unwrap_or(m.q);
                let step = self.config.ramp_rad_per_s * dt_s;
                let next: [f64; 12] = core::array::from_fn(|i| {
                    current[i] + (goal[i] - current[i]).clamp(-step, step)
                });
                let next = self.clamp_q(&next);
                self.ramp_target = Some(next);
                let reached = next.iter().zip(&goal).all(|(a, b)| (a - b).abs() < 1e-9);
                if reached && self.last_cmd.is_some() {
                    self.state = GateState::Running;
                    // Running continues from the ramp's last targets.
                    self.last_q = Some(next);
                }
                Self::servo(&next, self.config.stand_kp, self.config.stand_kd)
            }
            GateState::Running => {
                let (c, _) = self.last_cmd.expect("running means a command arrived");
                self.guarded(&c, m, dt_s)
            }
            GateState::TiltLatched | GateState::DryRun => unreachable!("handled above"),
        };
        // The last line of defence: nothing non-finite leaves.
        if out
            .iter()
            .all(|o| [o.q, o.dq, o.kp, o.kd, o.tau].iter().all(|v| v.is_finite()))
        {
            out
        } else {
            self.counters.rejected_commands += 1;
            self.damping()
        }
    }

    fn guarded(&mut self, c: &Command, m: &Measured, dt_s: f64) -> [MotorCmd; 12] {
        let mut q_target = self.clamp_q(&c.q);
        // Rate-limit the targets from the last ones sent (or the measured pose).
        let prev = self.last_q.unwrap_or(m.q);
        let step = self.config.max_target_rate_rad_s * dt_s;
        for (q, p) in q_target.iter_mut().zip(&prev) {
            let limited = q.clamp(p - step, p + step);
            if limited != *q {
                self.counters.clamped_targets += 1;
            }
            *q = limited;
        }
        self.last_q = Some(q_target);
        let mut out = [MotorCmd::default(); 12];
        let mut tau_pred = [0.0; 12];
        for i in 0..12 {
            if c.mode[i] != motor_mode::SERVO {
                out[i] = MotorCmd {
                    mode: motor_mode::DAMPING,
                    q: POS_STOP,
                    dq: VEL_STOP,
                    kp: 0.0,
                    kd: self.config.damping_kd as f32,
                    tau: 0.0,
                };
                continue;
            }
            let kp = c.kp[i].min(self.config.max_kp);
            let kd = c.kd[i].min(self.config.max_kd);
            let mut q = q_target[i];
            let mut tau_ff = c.tau[i];
            let limit = self.limits.torque_nm[i];
            let pd = |q: f64| kp * (q - m.q[i]) + kd * (c.dq[i] - m.dq[i]);
            let mut tau = pd(q) + tau_ff;
            if tau.abs() > limit {
                self.counters.torque_guard += 1;
                // Take it out of the feed-forward first, then move the target toward the joint.
                let want = limit.copysign(tau);
                tau_ff = (want - pd(q)).clamp(-tau_ff.abs(), tau_ff.abs());
                tau = pd(q) + tau_ff;
                if tau.abs() > limit && kp > 0.0 {
                    let over = tau - limit.copysign(tau);
                    q -= over / kp;
                    tau = pd(q) + tau_ff;
                }
            }
            tau_pred[i] = tau;
            out[i] = MotorCmd {
                mode: motor_mode::SERVO,
                q: q as f32,
                dq: c.dq[i] as f32,
                kp: kp as f32,
                kd: kd as f32,
                tau: tau_ff as f32,
            };
        }
        let power: f64 = (0..12).map(|i| (tau_pred[i] * m.dq[i]).abs()).sum();
        if power > self.config.power_limit_w {
            self.counters.power_guard += 1;
            let k = (self.config.power_limit_w / power) as f32;
            for o in out.iter_mut().filter(|o| o.mode == motor_mode::SERVO) {
                o.kp *= k;
                o.kd *= k;
                o.tau *= k;
            }
        }
        out
    }
}
