//! [`ExecutorStage`]: one frame of the executor node, from bus messages to the `motor` message,
//! with no transport in it. The live node and the in-process runner both drive this type, so
//! they cannot compute different commands.

use engram_bus::{topics, ActionValues, MotorCommand, NodeReport, Odometry, SensorHeader};

use engram_task::{Controller, OdometryPose};

/// The executor's per-frame work: [`ExecutorStage::observe`] a frame's sensors and odometry,
/// then [`ExecutorStage::command`] with the policy's answer when the frame is an event. Counts
/// every `motor` message it makes into its report.
#[derive(Debug, Clone)]
pub struct ExecutorStage {
    executor: Box<dyn Controller>,
    /// Episode of the frames seen; `u32::MAX` before the first.
    episode: u32,
    /// The frame being answered.
    frame: SensorHeader,
    decisions: u64,
    report: NodeReport,
}

impl ExecutorStage {
    /// A stage running the task's behaviors through `controller`.
    pub fn new(controller: Box<dyn Controller>) -> Self {
        Self {
            executor: controller,
            episode: u32::MAX,
            frame: SensorHeader::default(),
            decisions: 0,
            report: NodeReport::new("executor"),
        }
    }

    /// Takes frame `sensors` (its `values`) and the odometry that goes with it. A frame of a new
    /// episode first resets the behaviors (the robot was carried back to the start).
    pub fn observe(&mut self, sensors: &SensorHeader, values: &[f32], odometry: &Odometry) {
        if sensors.episode != self.episode {
            self.executor.begin_episode();
            self.episode = sensors.episode;
        }
        self.frame = *sensors;
        let pose = OdometryPose {
            x: odometry.x,
            y: odometry.y,
            theta: odometry.theta,
        };
        self.executor.observe(values, pose);
    }

    /// The `motor` answer to the frame observed last. `actions` is the policy's answer when the
    /// frame is an event (of another episode it is ignored): the best feasible behavior by its
    /// values starts, and the command says `decision = 1`.
    pub fn command(&mut self, actions: Option<&ActionValues>) -> MotorCommand {
        let mut decision = false;
        if let Some(a) = actions.filter(|a| a.episode == self.episode) {
            let n = (a.n_actions as usize).min(a.values.len());
            self.executor.decide(&a.values[..n]);
            decision = true;
            self.decisions += 1;
        }
        let c = self.executor.command();
        let msg = MotorCommand {
            seq: self.frame.seq,
            stamp_ns: self.frame.stamp_ns,
            episode: self.episode,
            behavior: c.behavior,
            feasible_mask: c.feasible,
            decision: decision as u32,
            left: c.left as f32,
            right: c.right as f32,
        };
        self.report.count(topics::MOTOR, &msg, &[]);
        msg
    }

    /// The controller, for its feasibility and the behavior running.
    pub fn controller(&self) -> &dyn Controller {
        self.executor.as_ref()
    }

    /// The report: the `motor` messages made and the decisions taken.
    pub fn finish(self) -> NodeReport {
        let mut report = self.report;
        report.note("decisions", self.decisions);
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use engram_task::corridor::{Behavior, Executor, ExecutorConfig};

    fn stage() -> ExecutorStage {
        ExecutorStage::new(Box::new(Executor::new(ExecutorConfig::default())))
    }

    fn sensors(seq: u64, episode: u32) -> SensorHeader {
        SensorHeader {
            seq,
            stamp_ns: seq * 200_000_000,
            episode,
            len: 5,
        }
    }

    fn actions(seq: u64, episode: u32, values: [f32; 3]) -> ActionValues {
        let mut a = ActionValues {
            seq,
            episode,
            n_actions: 3,
            ..Default::default()
        };
        a.values[..3].copy_from_slice(&values);
        a
    }

    const JUNCTION: [f32; 5] = [0.0, 0.0, 0.0, 0.0, 0.1];

    #[test]
    fn a_frame_is_answered_with_its_seq_episode_and_feasibility() {
        let mut stage = stage();
        stage.observe(&sensors(7, 2), &[0.5; 5], &Odometry::default());
        let m = stage.command(None);
        assert_eq!((m.seq, m.stamp_ns, m.episode), (7, 1_400_000_000, 2));
        assert_eq!(m.feasible_mask, 0b001);
        assert_eq!(m.decision, 0);
        assert!(
            m.left > 0.0 && m.right > 0.0,
            "forward in a corridor: {m:?}"
        );
    }

    #[test]
    fn actions_at_an_event_start_the_best_feasible_behavior_as_a_decision() {
        let mut stage = stage();
        for seq in 0..3 {
            stage.observe(&sensors(seq, 0), &JUNCTION, &Odometry::default());
        }
        let m = stage.command(Some(&actions(2, 0, [1.0, 0.2, 0.6])));
        assert_eq!(m.decision, 1);
        assert_eq!(m.feasible_mask, 0b110);
        assert_eq!(m.behavior, Behavior::TurnRight as u32);
        assert_eq!(stage.finish().notes, vec![("decisions".into(), "1".into())]);
    }

    #[test]
    fn actions_of_another_episode_are_ignored() {
        let mut stage = stage();
        stage.observe(&sensors(0, 1), &JUNCTION, &Odometry::default());
        let m = stage.command(Some(&actions(0, 0, [0.0, 1.0, 0.0])));
        assert_eq!(m.decision, 0);
        assert_eq!(m.behavior, Behavior::Forward as u32);
    }

    #[test]
    fn a_new_episode_resets_the_behaviors_and_the_filter() {
        let mut stage = stage();
        for seq in 0..3 {
            stage.observe(&sensors(seq, 0), &JUNCTION, &Odometry::default());
        }
        stage.command(Some(&actions(2, 0, [0.0, 1.0, 0.0])));
        assert_eq!(stage.controller().behavior(), Behavior::TurnLeft as u32);
        stage.observe(&sensors(3, 1), &JUNCTION, &Odometry::default());
        assert_eq!(stage.controller().behavior(), Behavior::Forward as u32);
        // One open frame after the reset: the median of one frame, so the junction shows at once.
        assert_eq!(stage.controller().feasible(), 0b110);
    }

    #[test]
    fn the_report_counts_every_motor_message() {
        let mut stage = stage();
        let mut expected = NodeReport::new("executor");
        for seq in 0..4 {
            stage.observe(&sensors(seq, 0), &[0.5; 5], &Odometry::default());
            let m = stage.command(None);
            expected.count(topics::MOTOR, &m, &[]);
        }
        assert_eq!(stage.finish().published, expected.published);
    }
}
