//! [`Evaluation`]: what a policy did over many episodes — correct / wrong / timeout, by cue
//! state (named by the task), mean reward, events per episode, and the success rate with its 95 % Wilson interval.
//!
//! The episodes come from the live multi-process pipeline (`engram eval`, the default) or from
//! [`crate::in_process`], which runs the same per-frame stage code in one process.

use engram_bus::Outcome;
use serde::Serialize;

/// One evaluated episode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EpisodeOutcome {
    /// Episode number.
    pub episode: u32,
    /// The episode's cue code (the task's); `None` when the host cannot know (a robot: only the
    /// person saw the cue).
    pub cue: Option<u32>,
    /// How it ended.
    #[serde(serialize_with = "ser_outcome")]
    pub outcome: Outcome,
    /// Reward at its end.
    pub reward: f32,
    /// Frames in it.
    pub frames: u32,
    /// ARAVQ events in it (when known).
    pub events: Option<u32>,
}

fn ser_outcome<S: serde::Serializer>(o: &Outcome, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(o.name())
}

/// Counts of one group of episodes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Counts {
    /// Episodes.
    pub episodes: u32,
    /// At the correct goal.
    pub correct: u32,
    /// At the wrong goal.
    pub wrong: u32,
    /// Timed out (or aborted).
    pub timeout: u32,
}

impl Counts {
    fn add(&mut self, o: Outcome) {
        self.episodes += 1;
        match o {
            Outcome::Correct => self.correct += 1,
            Outcome::Wrong => self.wrong += 1,
            _ => self.timeout += 1,
        }
    }
}

/// The summary of an evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evaluation {
    /// Episodes evaluated.
    pub episodes: u32,
    /// At the correct goal.
    pub correct: u32,
    /// At the wrong goal.
    pub wrong: u32,
    /// Timed out (or aborted).
    pub timeout: u32,
    /// correct / episodes.
    pub success_rate: f64,
    /// 95 % Wilson score interval of the success rate, `[low, high]`.
    pub success_interval: [f64; 2],
    /// Mean reward per episode.
    pub mean_reward: f64,
    /// Mean ARAVQ events per episode (when known).
    pub events_per_episode: Option<f64>,
    /// The episodes by cue state, in cue-code order (of those whose cue is known).
    pub by_cue: Vec<CueCounts>,
}

/// The episodes of one cue state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct CueCounts {
    /// The cue code.
    pub cue: u32,
    /// The cue in the task's words (`lamp on`); `cue N` until [`Evaluation::named_by`].
    pub name: String,
    /// Their counts.
    #[serde(flatten)]
    pub counts: Counts,
}

/// The 95 % Wilson score interval of `k` successes in `n` trials.
pub fn wilson_interval(k: u32, n: u32) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.959_963_984_540_054);
    let denominator = 1.0 + z * z / n;
    let centre = p + z * z / (2.0 * n);
    let spread = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    [
        ((centre - spread) / denominator).max(0.0),
        ((centre + spread) / denominator).min(1.0),
    ]
}

impl Evaluation {
    /// Summarises `episodes`.
    pub fn of(episodes: &[EpisodeOutcome]) -> Self {
        let mut all = Counts::default();
        let mut by_cue: std::collections::BTreeMap<u32, Counts> = Default::default();
        let mut reward = 0.0f64;
        let mut events = (0u64, 0u32);
        for e in episodes {
            all.add(e.outcome);
            if let Some(c) = e.cue {
                by_cue.entry(c).or_default().add(e.outcome);
            }
            reward += e.reward as f64;
            if let Some(n) = e.events {
                events.0 += n as u64;
                events.1 += 1;
            }
        }
        let n = all.episodes;
        Evaluation {
            episodes: n,
            correct: all.correct,
            wrong: all.wrong,
            timeout: all.timeout,
            success_rate: all.correct as f64 / n.max(1) as f64,
            success_interval: wilson_interval(all.correct, n),
            mean_reward: reward / n.max(1) as f64,
            events_per_episode: (events.1 > 0).then(|| events.0 as f64 / events.1 as f64),
            by_cue: by_cue
                .into_iter()
                .map(|(cue, counts)| CueCounts {
                    cue,
                    name: format!("cue {cue}"),
                    counts,
                })
                .collect(),
        }
    }

    /// The same, each cue state named in `task`'s words.
    pub fn named_by(mut self, task: &dyn engram_task::Task) -> Self {
        for c in &mut self.by_cue {
            c.name = task.cue_name(c.cue);
        }
        self
    }

    /// One line for people: `986/1000 correct (98.6 %, 95 % CI 97.7–99.2 %), 9 wrong, 5 timeout`,
    /// then the split by cue state where the cue is known, and the mean reward.
    pub fn line(&self) -> String {
        let cues: String = self
            .by_cue
            .iter()
            .enumerate()
            .map(|(i, c)| {
                format!(
                    "{}{} {}/{}",
                    if i == 0 { "; " } else { ", " },
                    c.name,
                    c.counts.correct,
                    c.counts.episodes
                )
            })
            .collect();
        format!(
            "{}/{} correct ({:.1} %, 95 % CI {:.1}–{:.1} %), {} wrong, {} timeout{cues}; mean reward {:+.3}",
            self.correct,
            self.episodes,
            100.0 * self.success_rate,
            100.0 * self.success_interval[0],
            100.0 * self.success_interval[1],
            self.wrong,
            self.timeout,
            self.mean_reward
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_wilson_interval_matches_known_values() {
        let [lo, hi] = wilson_interval(980, 1000);
        assert!(
            (lo - 0.9692).abs() < 1e-3 && (hi - 0.9871).abs() < 1e-3,
            "{lo} {hi}"
        );
        assert_eq!(wilson_interval(0, 0), [0.0, 1.0]);
        let [lo, hi] = wilson_interval(10, 10);
        assert!(hi > 0.9999 && lo > 0.72 && lo < 0.73, "{lo} {hi}");
    }

    #[test]
    fn an_evaluation_counts_by_outcome_and_cue() {
        let e = |cue, outcome, reward| EpisodeOutcome {
            episode: 0,
            cue,
            outcome,
            reward,
            frames: 100,
            events: Some(10),
        };
        let s = Evaluation::of(&[
            e(Some(1), Outcome::Correct, 1.0),
            e(Some(0), Outcome::Wrong, -0.5),
            e(Some(0), Outcome::Timeout, 0.0),
            e(Some(0), Outcome::Correct, 1.0),
        ])
        .named_by(&engram_task::corridor::CorridorTask::tmaze());
        assert_eq!((s.episodes, s.correct, s.wrong, s.timeout), (4, 2, 1, 1));
        assert_eq!(
            (s.by_cue[1].name.as_str(), s.by_cue[1].counts.correct),
            ("cue on", 1)
        );
        assert_eq!(s.by_cue[0].counts.episodes, 3);
        assert!((s.mean_reward - 0.375).abs() < 1e-9);
        assert_eq!(s.events_per_episode, Some(10.0));
        assert!(s.line().starts_with("2/4 correct (50.0 %"));
        assert!(s.line().contains("cue off 1/3, cue on 1/1"), "{}", s.line());
        // A robot's episodes: the lamp is not known, and the line does not pretend.
        let robot = Evaluation::of(&[e(None, Outcome::Correct, 1.0)]);
        assert!(robot.by_cue.is_empty());
        assert!(!robot.line().contains("lamp"), "{}", robot.line());
    }
}
