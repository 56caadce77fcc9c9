//! Commands the simulated vehicle honours from the ground station (MAV_CMD_SET_MESSAGE_INTERVAL) and their acknowledgements.
use super::schedule::StreamId;
use super::SimVehicle;
use mavlink::dialects::common::{MavCmd, MavMessage, MavResult, COMMAND_ACK_DATA, COMMAND_LONG_DATA};
use std::time::Duration;

impl SimVehicle {
    pub(super) fn on_command(
        &mut self,
        now: Duration,
        src_sys: u8,
        src_comp: u8,
        c: &COMMAND_LONG_DATA,
    ) -> Option<MavMessage> {
        self.stats.commands += 1;
        let for_sys = c.target_system == 0 || c.target_system == self.sysid;
        let for_comp = c.target_component == 0 || c.target_component == self.params.compid;
        if !(for_sys && for_comp) {
            self.stats.commands_not_for_us += 1;
            return None;
        }
        let result = match c.command {
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                self.set_message_interval(now, c.param1, c.param2)
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        tracing::debug!(sysid = self.sysid, command = ?c.command, ?result, "command");
        Some(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: c.command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: src_sys,
            target_component: src_comp,
        }))
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: param1 = message id, param2 = interval
    /// µs (−1 disables, 0 restores the default).
    pub(super) fn set_message_interval(&mut self, now: Duration, param1: f32, param2: f32) -> MavResult {
        let id = f64::from(param1);
        if !(id.is_finite() && id >= 0.0 && id.fract() == 0.0 && id < f64::from(1u32 << 24)) {
            return MavResult::MAV_RESULT_DENIED;
        }
        let Some(sid) = StreamId::from_msg_id(id as u32) else {
            return MavResult::MAV_RESULT_DENIED;
        };
        let us = f64::from(param2);
        let s = &mut self.streams[sid as usize];
        let interval = if us == -1.0 {
            None
        } else if us == 0.0 {
            Some(s.default)
        } else if us.is_finite() && us > 0.0 {
            Some(Duration::from_micros(us.min(3.6e9) as u64).max(self.params.min_interval))
        } else {
            return MavResult::MAV_RESULT_DENIED;
        };
        s.interval = interval;
        if let Some(iv) = interval {
            s.next_due = s.last_sent.map_or(now, |ls| (ls + iv).max(now));
        }
        MavResult::MAV_RESULT_ACCEPTED
    }
}
