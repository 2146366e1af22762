//! The `sim` process's logic without IPC: commands in, sensor messages out, one physics
//! step at a time. `main.rs` wires it to the topics and paces it in real time; tools and
//! tests step it as fast as they like.

use ipc_runtime::Rejected;
use ipc_types::{operator, LidarScan, LowCmd, LowState, OperatorCommand, SimTruth};
use occupancy_map::OccupancyMap;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot_model::RobotModel;

use crate::config::SimConfig;
use crate::leash::{Person, Side, Tug};
use crate::lidar::Lidar;
use crate::scenario::Scenario;
use crate::sensors::Sensors;
use crate::watchdog::{CommandState, CommandWatchdog};
use crate::{MotorCommand, SimRobot};

/// What one step produced.
pub struct StepOutput {
    pub low_state: Option<LowState>,
    pub lidar: Option<LidarScan>,
    pub truth: Option<SimTruth>,
}

pub struct SimNode {
    pub robot: SimRobot,
    /// The person on the leash, if the scenario has one (callers may script tugs).
    pub person: Option<Person>,
    pub scenario: Scenario,
    sensors: Sensors,
    lidar: Lidar,
    watchdog: CommandWatchdog,
    config: SimConfig,
    truth_every_steps: u64,
    lidar_every_steps: u64,
    /// Commands refused (non-finite values, negative gains).
    pub rejected_commands: u64,
    pub accepted_commands: u64,
    /// The state-to-command delay of the commands that said which state they answer.
    pub latency: LatencyCount,
}

/// How late commands came, counted by whole physics steps between the state they answer
/// (its `sim_time_ns`, which the locomotion process copies into the command) and the step
/// that first applies them: 0 when the answer arrives before the next step, as in the
/// in-process evaluations.
#[derive(Debug, Clone, Default)]
pub struct LatencyCount {
    /// `steps_late[k]`: commands applied k steps after their state (the last slot: or later).
    pub steps_late: [u64; 32],
}

impl LatencyCount {
    pub fn total(&self) -> u64 {
        self.steps_late.iter().sum()
    }

    /// The `p`-th percentile in steps (None before any count).
    pub fn percentile_steps(&self, p: f64) -> Option<usize> {
        let n = self.total();
        if n == 0 {
            return None;
        }
        let rank = ((p / 100.0) * n as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        self.steps_late.iter().position(|c| {
            seen += c;
            seen >= rank
        })
    }

    /// Mean in steps.
    pub fn mean_steps(&self) -> f64 {
        let n = self.total().max(1) as f64;
        self.steps_late
            .iter()
            .enumerate()
            .map(|(k, c)| k as f64 * *c as f64)
            .sum::<f64>()
            / n
    }
}

impl SimNode {
    /// The robot standing at the scenario's start, in its world. The seed of the run is the
    /// config's seed mixed with the scenario's.
    pub fn new(
        model: &RobotModel,
        config: SimConfig,
        scenario: Scenario,
        map: Option<&OccupancyMap>,
    ) -> Self {
        let seed = config.seed ^ scenario.seed.rotate_left(32);
        let mut physics = config.physics();
        if let Some([lo, hi]) = config.physics.ground_friction_range {
            let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(2));
            physics.ground_friction = rand::Rng::random_range(&mut rng, lo..=hi);
        }
        let mut robot = SimRobot::new(model, physics);
        let z = robot.base().position_m.z;
        robot.set_base_pose(
            nalgebra::Vector3::new(scenario.start.x, scenario.start.y, z),
            scenario.start.yaw_rad,
        );
        crate::world::build(&mut robot, map, &scenario.obstacles);
        let q = robot.model().default_pose;
        let startup = core::array::from_fn(|i| {
            MotorCommand::hold(q[i], config.motors.startup_kp, config.motors.startup_kd)
        });
        let mut watchdog = CommandWatchdog::new(
            startup,
            config.motors.hold_after_ms / 1e3,
            config.motors.damping_after_ms / 1e3,
        );
        watchdog.hold_kp = config.motors.hold_kp;
        watchdog.hold_kd = config.motors.hold_kd;
        let dt = config.physics.dt_s;
        let truth_every_steps = ((1.0 / config.rates.truth_hz) / dt).round().max(1.0) as u64;
        let lidar_every_steps = ((1.0 / config.lidar.rate_hz) / dt).round().max(1.0) as u64;
        let person = scenario.person.enabled.then(|| {
            let mut p = Person::behind(&robot, scenario.person);
            p.surroundings = map.map(|m| crate::leash::Surroundings::new(m, &scenario.obstacles));
            for t in &scenario.tugs {
                p.tug(*t);
            }
            for c in &scenario.pulls {
                p.pull(*c);
            }
            p
        });
        Self {
            sensors: Sensors::with_errors(
                config.noise,
                config.sensor_errors,
                ChaCha8Rng::seed_from_u64(seed),
            ),
            lidar: Lidar::new(
                config.lidar,
                ChaCha8Rng::seed_from_u64(seed.wrapping_add(1)),
            ),
            robot,
            person,
            scenario,
            watchdog,
            config,
            truth_every_steps,
            lidar_every_steps,
            rejected_commands: 0,
            accepted_commands: 0,
            latency: LatencyCount::default(),
        }
    }

    pub fn sim_time_ns(&self) -> i64 {
        (self.robot.time_s() * 1e9).round() as i64
    }

    /// Takes a command; returns false (and counts it) when it is refused.
    pub fn handle_command(&mut self, cmd: &LowCmd) -> bool {
        match MotorCommand::from_low_cmd(cmd) {
            Some(c) => {
                self.watchdog.command(c, self.robot.time_s());
                self.accepted_commands += 1;
                if cmd.header.sim_time_ns >= 0 {
                    let late_ns = self.sim_time_ns() - cmd.header.sim_time_ns;
                    let step_ns = self.config.physics.dt_s * 1e9;
                    let k = (late_ns as f64 / step_ns).round().max(0.0) as usize;
                    self.latency.steps_late[k.min(31)] += 1;
                }
                true
            }
            None => {
                self.rejected_commands += 1;
                false
            }
        }
    }

    /// The operator's hand on the leash (`operator/command` from the live view): a tug LEFT
    /// or RIGHT begins now. From the first one the operator has the leash: the scenario's
    /// scripted turns stop, so the two do not tug at the same points. Ok(false) when there
    /// is no person to tug or the command is not a tug (a velocity is the planner's).
    pub fn operator_tug(&mut self, c: &OperatorCommand) -> Result<bool, Rejected> {
        let side = match c.kind {
            operator::TUG_LEFT => Side::Left,
            operator::TUG_RIGHT => Side::Right,
            _ => return Ok(false),
        };
        if !(c.tug_force_n > 0.0 && c.tug_force_n <= 500.0) {
            return Err(Rejected(
                "operator/command: a tug's force outside (0, 500] N",
            ));
        }
        if !(c.tug_duration_s > 0.0 && c.tug_duration_s <= 10.0) {
            return Err(Rejected(
                "operator/command: a tug's duration outside (0, 10] s",
            ));
        }
        let at_s = self.robot.time_s();
        let Some(person) = self.person.as_mut() else {
            return Ok(false);
        };
        person.route = None;
        person.tug(Tug {
            at_s,
            side,
            force_n: c.tug_force_n as f64,
            duration_s: c.tug_duration_s as f64,
        });
        Ok(true)
    }

    pub fn command_state(&self) -> CommandState {
        self.watchdog.state(self.robot.time_s())
    }

    pub fn step(&mut self) -> StepOutput {
        let t = self.robot.time_s();
        let (cmds, state) = self.watchdog.current(t, self.robot.joint_positions());
        self.robot.set_external_force(self.scenario.push_force(t));
        if let Some(p) = self.person.as_mut() {
            p.update(&mut self.robot, t, self.config.physics.dt_s);
        }
        self.robot.step_delayed(&cmds);
        let n = self.robot.steps();
        let sim_time_ns = self.sim_time_ns();
        let low_state = n
            .is_multiple_of(self.config.rates.low_state_every_steps as u64)
            .then(|| {
                let mut m = self.sensors.low_state(&self.robot);
                m.header.sim_time_ns = sim_time_ns;
                m.fault_flags = match state {
                    CommandState::Holding => ipc_types::low_state_fault::COMMAND_TIMEOUT_HOLD,
                    CommandState::Damping => ipc_types::low_state_fault::DAMPING,
                    _ => 0,
                };
                m
            });
        let lidar = n.is_multiple_of(self.lidar_every_steps).then(|| {
            let mut s = self.lidar.scan(&self.robot);
            s.header.sim_time_ns = sim_time_ns;
            s
        });
        let truth = n
            .is_multiple_of(self.truth_every_steps)
            .then(|| self.truth(sim_time_ns));
        StepOutput {
            low_state,
            lidar,
            truth,
        }
    }

    fn truth(&self, sim_time_ns: i64) -> SimTruth {
        let b = self.robot.base();
        let w = b.orientation.inverse() * b.angular_velocity_world_rad_s;
        let f = self.robot.external_force();
        let feet = self.robot.foot_forces_n();
        let mut t = SimTruth {
            position_m: b.position_m.into(),
            orientation_wxyz: [
                b.orientation.w,
                b.orientation.i,
                b.orientation.j,
                b.orientation.k,
            ],
            linear_velocity_world_m_s: b.linear_velocity_world_m_s.into(),
            angular_velocity_body_rad_s: w.into(),
            external_force_world_n: f.into(),
            foot_contact: feet.map(|f| u8::from(f > 1.0)),
            fallen: u8::from(self.robot.non_foot_contact()),
            touching_world: u8::from(self.robot.touches_world()),
            ..Default::default()
        };
        if let Some(p) = &self.person {
            t.person_present = 1;
            t.person_position_m = p.position.into();
            t.tugs_given = p.tugs_given;
        }
        t.header.sim_time_ns = sim_time_ns;
        t
    }
}
