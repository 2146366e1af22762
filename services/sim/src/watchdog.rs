//! What the motors do when commands stop, as the A1's motor controllers do: keep the last
//! targets for a while, then switch to damping. Times are simulation seconds.

use crate::MotorCommand;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandState {
    /// No command yet: holding the start pose.
    Startup,
    /// Commands are arriving.
    Commanded,
    /// Commands stopped: holding the last targets (without their feed-forward).
    Holding,
    /// Commands stopped long ago: damping.
    Damping,
}

impl CommandState {
    pub fn name(self) -> &'static str {
        match self {
            CommandState::Startup => "startup hold",
            CommandState::Commanded => "commanded",
            CommandState::Holding => "holding last targets",
            CommandState::Damping => "damping",
        }
    }
}

#[derive(Debug, Clone)]
pub struct CommandWatchdog {
    /// No command for this long: hold the last targets.
    pub hold_after_s: f64,
    /// No command for this long: damping.
    pub damping_after_s: f64,
    startup: [MotorCommand; 12],
    last: Option<([MotorCommand; 12], f64)>,
}

impl CommandWatchdog {
    pub fn new(startup: [MotorCommand; 12], hold_after_s: f64, damping_after_s: f64) -> Self {
        Self {
            hold_after_s,
            damping_after_s,
            startup,
            last: None,
        }
    }

    pub fn command(&mut self, cmd: [MotorCommand; 12], now_s: f64) {
        self.last = Some((cmd, now_s));
    }

    /// The commands to apply now, and why.
    pub fn current(&self, now_s: f64) -> ([MotorCommand; 12], CommandState) {
        match self.last {
            None => (self.startup, CommandState::Startup),
            Some((cmd, t)) => {
                let age = now_s - t;
                if age <= self.hold_after_s {
                    (cmd, CommandState::Commanded)
                } else if age <= self.damping_after_s {
                    (
                        cmd.map(|c| MotorCommand {
                            tau_ff_nm: 0.0,
                            dq_rad_s: 0.0,
                            ..c
                        }),
                        CommandState::Holding,
                    )
                } else {
                    ([MotorCommand::DAMPING; 12], CommandState::Damping)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_then_damp() {
        let start = [MotorCommand::hold(0.5, 20.0, 0.5); 12];
        let mut w = CommandWatchdog::new(start, 0.02, 1.0);
        assert_eq!(w.current(0.0).1, CommandState::Startup);
        let cmd = [MotorCommand {
            tau_ff_nm: 2.0,
            ..MotorCommand::hold(0.9, 30.0, 1.0)
        }; 12];
        w.command(cmd, 1.0);
        assert_eq!(w.current(1.01), (cmd, CommandState::Commanded));
        let (held, s) = w.current(1.5);
        assert_eq!(s, CommandState::Holding);
        assert_eq!(
            (held[0].q_rad, held[0].kp, held[0].tau_ff_nm),
            (0.9, 30.0, 0.0)
        );
        let (damped, s) = w.current(2.01);
        assert_eq!(s, CommandState::Damping);
        assert_eq!(damped[3].mode, ipc_types::motor_mode::DAMPING);
        w.command(cmd, 2.5);
        assert_eq!(w.current(2.5).1, CommandState::Commanded);
    }
}
