//! A robot double for the A1's low-level protocol: it receives `LowCmd` packets (checking
//! size and CRC), runs simple joint dynamics under the motor law they carry, and answers
//! with `LowState` packets at its own rate, like the robot. Tests run it in a thread and
//! look at what it received; `a1-double` runs it as a process.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hardware_a1::wire::{self, LowCmd, LowState};
use ipc_types::motor_mode;

/// The pose the double starts in: lying down, legs folded.
pub const LYING_POSE: [f64; 12] = [
    -0.3, 1.2, -2.7, 0.3, 1.2, -2.7, -0.3, 1.2, -2.7, 0.3, 1.2, -2.7,
];

#[derive(Debug, Clone, Copy)]
pub struct DoubleConfig {
    pub rate_hz: f64,
    /// Rotor plus link inertia seen by each joint, and viscous friction.
    pub inertia: f64,
    pub friction: f64,
    /// Corrupt every n-th state packet's CRC (0: never), to test the bridge's rejection.
    pub corrupt_every: u64,
    /// Roll reported by the IMU (to test the tilt cut-off).
    pub roll_rad: f32,
}

impl Default for DoubleConfig {
    fn default() -> Self {
        Self {
            rate_hz: 500.0,
            inertia: 0.05,
            friction: 0.5,
            corrupt_every: 0,
            roll_rad: 0.0,
        }
    }
}

/// What the double has seen, for tests and logs.
#[derive(Debug, Clone, Default)]
pub struct Observed {
    pub commands: u64,
    pub bad_commands: u64,
    pub non_finite_commands: u64,
    pub states_sent: u64,
    pub last: Option<LowCmd>,
    pub last_at: Option<Instant>,
    /// (time, mode of each leg motor) whenever the modes or the gains changed.
    pub transitions: Vec<(Instant, [u8; 12], f32)>,
    pub q: [f64; 12],
}

/// Joint dynamics of the 12 leg motors under the last command.
pub struct Joints {
    pub q: [f64; 12],
    pub dq: [f64; 12],
    pub tau: [f64; 12],
}

impl Joints {
    pub fn step(&mut self, cmd: Option<&LowCmd>, cfg: &DoubleConfig, dt: f64) {
        for i in 0..12 {
            let tau = match cmd.map(|c| c.motors[i]) {
                Some(m) if m.mode == motor_mode::SERVO => {
                    let pos = if (m.q as f64).abs() >= wire::POS_STOP as f64 * 0.9 {
                        0.0
                    } else {
                        m.kp as f64 * (m.q as f64 - self.q[i])
                    };
                    let vel = if (m.dq as f64).abs() >= wire::VEL_STOP as f64 * 0.9 {
                        -(m.kd as f64) * self.dq[i]
                    } else {
                        m.kd as f64 * (m.dq as f64 - self.dq[i])
                    };
                    pos + vel + m.tau as f64
                }
                Some(m) => -(m.kd as f64) * self.dq[i],
                None => 0.0,
            };
            let tau = tau.clamp(-33.5, 33.5);
            self.tau[i] = tau;
            let ddq = (tau - cfg.friction * self.dq[i]) / cfg.inertia;
            self.dq[i] += ddq * dt;
            self.q[i] += self.dq[i] * dt;
        }
    }
}

pub struct RobotDouble {
    socket: UdpSocket,
    /// Where states go: the configured bridge, else whoever sent the last valid command.
    bridge: Option<SocketAddr>,
    config: DoubleConfig,
    joints: Joints,
    pub observed: Arc<Mutex<Observed>>,
}

impl RobotDouble {
    pub fn bind(
        addr: SocketAddr,
        bridge: Option<SocketAddr>,
        config: DoubleConfig,
    ) -> std::io::Result<Self> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_nonblocking(true)?;
        Ok(Self {
            socket,
            bridge,
            config,
            joints: Joints {
                q: LYING_POSE,
                dq: [0.0; 12],
                tau: [0.0; 12],
            },
            observed: Arc::new(Mutex::new(Observed::default())),
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.socket.local_addr().expect("bound socket")
    }

    /// One cycle: take every pending command, move the joints, send a state.
    pub fn cycle(&mut self, tick: u32) {
        let mut buf = [0u8; 2048];
        let dt = 1.0 / self.config.rate_hz;
        let mut obs = self.observed.lock().expect("observer lock");
        while let Ok((n, from)) = self.socket.recv_from(&mut buf) {
            match LowCmd::decode(&buf[..n]) {
                Ok(c) => {
                    obs.commands += 1;
                    let finite = c.motors[..12]
                        .iter()
                        .all(|m| [m.q, m.dq, m.kp, m.kd, m.tau].iter().all(|v| v.is_finite()));
                    if !finite {
                        obs.non_finite_commands += 1;
                    }
                    let modes: [u8; 12] = core::array::from_fn(|i| c.motors[i].mode);
                    let changed = obs.last.as_ref().is_none_or(|l| {
                        (0..12).any(|i| l.motors[i].mode != modes[i])
                            || (l.motors[0].kp - c.motors[0].kp).abs() > 1e-3
                    });
                    if changed {
                        obs.transitions
                            .push((Instant::now(), modes, c.motors[0].kp));
                    }
                    obs.last = Some(c);
                    obs.last_at = Some(Instant::now());
                    if self.bridge.is_none() {
                        self.bridge = Some(from);
                    }
                }
                Err(_) => obs.bad_commands += 1,
            }
        }
        // The motors keep executing the last command, as the A1's do.
        self.joints.step(obs.last.as_ref(), &self.config, dt);
        obs.q = self.joints.q;
        let Some(to) = self.bridge else { return };
        let mut s = LowState {
            tick,
            ..Default::default()
        };
        s.imu.quaternion_wxyz = [1.0, 0.0, 0.0, 0.0];
        s.imu.accelerometer = [0.0, 0.0, 9.81];
        s.imu.rpy = [self.config.roll_rad, 0.0, 0.0];
        for i in 0..12 {
            s.motors[i].mode = obs
                .last
                .as_ref()
                .map_or(motor_mode::DAMPING, |c| c.motors[i].mode);
            s.motors[i].q = self.joints.q[i] as f32;
            s.motors[i].dq = self.joints.dq[i] as f32;
            s.motors[i].tau_est = self.joints.tau[i] as f32;
            s.motors[i].temperature = 30;
        }
        let mut bytes = s.encode();
        obs.states_sent += 1;
        if self.config.corrupt_every > 0
            && obs.states_sent.is_multiple_of(self.config.corrupt_every)
        {
            bytes[100] ^= 0x5a;
        }
        let _ = self.socket.send_to(&bytes, to);
    }

    /// Runs in a thread until the handle is dropped or stopped.
    pub fn spawn(mut self) -> DoubleHandle {
        let observed = self.observed.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let addr = self.local_addr();
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let period = Duration::from_secs_f64(1.0 / self.config.rate_hz);
            let mut next = Instant::now();
            let mut tick = 0u32;
            while !flag.load(Ordering::Relaxed) {
                self.cycle(tick);
                tick = tick.wrapping_add((period.as_micros()) as u32);
                next += period;
                let now = Instant::now();
                if next > now {
                    std::thread::sleep(next - now);
                } else {
                    next = now;
                }
            }
        });
        DoubleHandle {
            observed,
            stop,
            thread: Some(thread),
            addr,
        }
    }
}

pub struct DoubleHandle {
    pub observed: Arc<Mutex<Observed>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    pub addr: SocketAddr,
}

impl DoubleHandle {
    pub fn snapshot(&self) -> Observed {
        self.observed.lock().expect("observer lock").clone()
    }
}

impl Drop for DoubleHandle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
