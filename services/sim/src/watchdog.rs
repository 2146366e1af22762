//! What the motors do when commands stop, as the hardware bridge (`hardware-a1`'s gate) makes
//! the A1's do: hold the pose measured at that moment with safe gains for a while, then
//! switch to damping. Times are simulation seconds. (Holding the last targets instead would
//! drop a torque-controlled trot, whose targets carry no stiffness, the moment its
//! controller dies.)

use crate::MotorCommand;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandState {
    /// No command yet: holding the start pose.
    Startup,
    /// Commands are arriving.
    Commanded,
    /// Commands stopped: holding the pose of that moment with safe gains.
    Holding,
    /// Commands stopped long ago: damping.
    Damping,
}

impl CommandState {
    pub fn name(self) -> &'static str {
        match self {
            CommandState::Startup => "startup hold",
            CommandState::Commanded => "commanded",
            CommandState::Holding => "holding (no commands)",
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
    /// Gains of the hold.
    pub hold_kp: f64,
    pub hold_kd: f64,
    startup: [MotorCommand; 12],
    last: Option<([MotorCommand; 12], f64)>,
    /// The pose held, taken when the commands stopped.
    hold_pose: Option<[f64; 12]>,
}

impl CommandWatchdog {
    pub fn new(startup: [MotorCommand; 12], hold_after_s: f64, damping_after_s: f64) -> Self {
        Self {
            hold_after_s,
            damping_after_s,
            hold_kp: 30.0,
            hold_kd: 1.0,
            startup,
            last: None,
            hold_pose: None,
        }
    }

    pub fn command(&mut self, cmd: [MotorCommand; 12], now_s: f64) {
        self.last = Some((cmd, now_s));
        self.hold_pose = None;
    }

    /// What the watchdog is doing at `now_s`.
    pub fn state(&self, now_s: f64) -> CommandState {
        match self.last {
            None => CommandState::Startup,
            Some((_, t)) if now_s - t <= self.hold_after_s => CommandState::Commanded,
            Some((_, t)) if now_s - t <= self.damping_after_s => CommandState::Holding,
            Some(_) => CommandState::Damping,
        }
    }

    /// The commands to apply now, and why; `measured` is the joint pose now (taken as the
    /// pose to hold when the commands have just stopped).
    pub fn current(
        &mut self,
        now_s: f64,
        measured: [f64; 12],
    ) -> ([MotorCommand; 12], CommandState) {
        let state = self.state(now_s);
        let cmds = match (state, self.last) {
            (CommandState::Commanded, Some((cmd, _))) => cmd,
            (CommandState::Holding, _) => {
                let pose = *self.hold_pose.get_or_insert(measured);
                pose.map(|q| MotorCommand::hold(q, self.hold_kp, self.hold_kd))
            }
            (CommandState::Damping, _) => [MotorCommand::DAMPING; 12],
            _ => self.startup,
        };
        (cmds, state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hold_then_damp() {
        let start = [MotorCommand::hold(0.5, 20.0, 0.5); 12];
        let mut w = CommandWatchdog::new(start, 0.02, 1.0);
        let here = [0.3; 12];
        assert_eq!(w.current(0.0, here).1, CommandState::Startup);
        // A torque-controlled command: no stiffness of its own.
        let cmd = [MotorCommand {
            tau_ff_nm: 2.0,
            ..MotorCommand::hold(0.9, 0.0, 0.3)
        }; 12];
        w.command(cmd, 1.0);
        assert_eq!(w.current(1.01, here), (cmd, CommandState::Commanded));
        // Stopped: the pose measured when they stopped, with the safe gains, held even as
        // the joints move on.
        let (held, s) = w.current(1.5, [0.7; 12]);
        assert_eq!(s, CommandState::Holding);
        assert_eq!(
            (held[0].q_rad, held[0].kp, held[0].kd, held[0].tau_ff_nm),
            (0.7, 30.0, 1.0, 0.0)
        );
        assert_eq!(w.current(1.6, [0.2; 12]).0[5].q_rad, 0.7);
        let (damped, s) = w.current(2.01, here);
        assert_eq!(s, CommandState::Damping);
        assert_eq!(damped[3].mode, ipc_types::motor_mode::DAMPING);
        w.command(cmd, 2.5);
        assert_eq!(w.current(2.5, here).1, CommandState::Commanded);
        // A new stop holds the new pose.
        assert_eq!(w.current(2.6, [0.1; 12]).0[0].q_rad, 0.1);
    }
}
