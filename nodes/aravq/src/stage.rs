//! [`ExtractorStage`]: the extractor node's per-frame work, `sensors` message in, `events`
//! message out, with no transport in it. The live node and the in-process runner both drive
//! this type, so their events cannot differ.

use engram_bus::{topics, EventHeader, NodeReport, SensorHeader};

use crate::{Aravq, AravqConfig, AravqError, ModelSet};

/// ARAVQ with the extractor's bookkeeping: the buffer is emptied when the episode changes (the
/// robot was carried back to the start, so the first stable winner of each episode is an
/// event), and every frame gets an answer — also a rejected one (NaN, infinity, wrong length),
/// answered with "no winner". Counts every `events` message it makes into its report.
#[derive(Debug, Clone)]
pub struct ExtractorStage {
    aravq: Aravq,
    /// Episode of the frames seen; `u32::MAX` before the first.
    episode: u32,
    events: u64,
    report: NodeReport,
}

impl ExtractorStage {
    /// An extractor for `dim`-value frames, starting from `models` (frozen or adapting per
    /// `config.adapt`; their dimension wins) or from none.
    pub fn new(
        config: &AravqConfig,
        models: Option<ModelSet>,
        dim: usize,
    ) -> Result<Self, AravqError> {
        let aravq = match models {
            Some(m) => Aravq::with_models(config.clone(), m)?,
            None => Aravq::new(config.clone(), dim)?,
        };
        Ok(Self {
            aravq,
            episode: u32::MAX,
            events: 0,
            report: NodeReport::new("aravq"),
        })
    }

    /// The `events` answer to one `sensors` frame: the header and the winning model vector
    /// (empty when there is no winner).
    pub fn step(&mut self, sensors: &SensorHeader, values: &[f32]) -> (EventHeader, &[f32]) {
        if sensors.episode != self.episode {
            if self.episode != u32::MAX {
                self.aravq.reset_episode();
            }
            self.episode = sensors.episode;
        }
        let step = self.aravq.step(values);
        let mut header = EventHeader {
            seq: sensors.seq,
            stamp_ns: sensors.stamp_ns,
            episode: sensors.episode,
            winner: EventHeader::NO_WINNER,
            model_count: self.aravq.model_count() as u32,
            ..Default::default()
        };
        let mut vector: &[f32] = &[];
        // A rejected frame (Err) is answered with "no winner" so nobody waits for it.
        if let Ok(step) = step {
            header.is_event = step.is_event as u8;
            header.stable = step.stable as u8;
            header.allocated = step.allocated as u8;
            if let Some(w) = step.winner {
                header.winner = w as i32;
                vector = self.aravq.models().get(w).unwrap_or(&[]);
            }
            self.events += step.is_event as u64;
        }
        header.len = vector.len() as u32;
        self.report.count(topics::EVENTS, &header, vector);
        (header, vector)
    }

    /// The next frame begins a new episode, whatever its number (an offline pass over recorded
    /// episodes: each one's buffer starts empty, as live).
    pub fn begin_episode(&mut self) {
        if self.episode != u32::MAX {
            self.aravq.reset_episode();
        }
        self.episode = u32::MAX;
    }

    /// An offline frame (a recorded or perturbed episode's, after [`begin_episode`]): its
    /// winner and whether it is an event, exactly as [`ExtractorStage::step`] answers it live.
    ///
    /// [`begin_episode`]: ExtractorStage::begin_episode
    pub fn classify(&mut self, values: &[f32]) -> (Option<usize>, bool) {
        let episode = if self.episode == u32::MAX {
            0
        } else {
            self.episode
        };
        let header = SensorHeader {
            seq: 0,
            stamp_ns: 0,
            episode,
            len: values.len() as u32,
        };
        let (h, _) = self.step(&header, values);
        let winner = (h.winner != EventHeader::NO_WINNER).then_some(h.winner as usize);
        (winner, h.is_event != 0)
    }

    /// The extractor (its model vectors, rejected count).
    pub fn aravq(&self) -> &Aravq {
        &self.aravq
    }

    /// The report (messages made, rejected frames, model vectors, events) and the final model
    /// vectors.
    pub fn finish(self) -> (NodeReport, ModelSet) {
        let mut report = self.report;
        report.rejected = self.aravq.rejected();
        report.note("model_vectors", self.aravq.model_count());
        report.note("events", self.events);
        report.note("refused_novel", self.aravq.refused());
        (report, self.aravq.into_models())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(seq: u64, episode: u32) -> SensorHeader {
        SensorHeader {
            seq,
            stamp_ns: seq * 10,
            episode,
            len: 2,
        }
    }

    fn config() -> AravqConfig {
        AravqConfig {
            epsilon: 0.2,
            buffer_len: 3,
            ..AravqConfig::default()
        }
    }

    #[test]
    fn an_offline_pass_answers_as_the_live_stage_with_the_same_episode_resets() {
        let frames = [[0.5, 0.5], [0.5, 0.5], [0.9, 0.1], [0.9, 0.1], [0.9, 0.1]];
        let mut live = ExtractorStage::new(&config(), None, 2).unwrap();
        let mut offline = live.clone();
        for episode in 0..3u32 {
            offline.begin_episode();
            for (i, f) in frames.iter().enumerate() {
                let (h, _) = live.step(&header(i as u64, episode), f);
                let live_answer = (
                    (h.winner != EventHeader::NO_WINNER).then_some(h.winner as usize),
                    h.is_event != 0,
                );
                assert_eq!(
                    offline.classify(f),
                    live_answer,
                    "episode {episode} frame {i}"
                );
            }
        }
        assert_eq!(live.aravq().models(), offline.aravq().models());
    }

    #[test]
    fn the_first_stable_frame_allocates_a_model_vector_and_is_an_event() {
        let mut stage = ExtractorStage::new(&config(), None, 2).unwrap();
        for seq in 0..2 {
            let (h, v) = stage.step(&header(seq, 0), &[0.5, 0.5]);
            assert_eq!(
                (h.winner, h.is_event, v.len()),
                (EventHeader::NO_WINNER, 0, 0)
            );
        }
        let (h, v) = stage.step(&header(2, 0), &[0.5, 0.5]);
        assert_eq!((h.seq, h.stamp_ns, h.episode), (2, 20, 0));
        assert_eq!(
            (h.winner, h.is_event, h.allocated, h.model_count),
            (0, 1, 1, 1)
        );
        assert_eq!(v, &[0.5, 0.5]);
        assert_eq!(h.len, 2);
    }

    #[test]
    fn a_new_episode_empties_the_buffer_so_its_first_winner_is_an_event() {
        let mut stage = ExtractorStage::new(&config(), None, 2).unwrap();
        for seq in 0..5 {
            stage.step(&header(seq, 0), &[0.5, 0.5]);
        }
        let (h, _) = stage.step(&header(5, 1), &[0.5, 0.5]);
        assert_eq!(h.winner, EventHeader::NO_WINNER, "the buffer fills again");
        stage.step(&header(6, 1), &[0.5, 0.5]);
        let (h, _) = stage.step(&header(7, 1), &[0.5, 0.5]);
        assert_eq!((h.winner, h.is_event, h.allocated), (0, 1, 0));
    }

    #[test]
    fn a_rejected_frame_is_answered_with_no_winner_and_counted() {
        let mut stage = ExtractorStage::new(&config(), None, 2).unwrap();
        for seq in 0..3 {
            stage.step(&header(seq, 0), &[0.5, 0.5]);
        }
        let (h, v) = stage.step(&header(3, 0), &[f32::NAN, 0.5]);
        assert_eq!(
            (h.seq, h.winner, h.is_event, h.len),
            (3, EventHeader::NO_WINNER, 0, 0)
        );
        assert!(v.is_empty());
        assert_eq!(h.model_count, 1);
        let (report, models) = stage.finish();
        assert_eq!(report.rejected, 1);
        assert_eq!(report.published[0].count, 4, "every frame answered");
        assert_eq!(models.len(), 1);
    }

    #[test]
    fn saved_model_vectors_are_the_starting_set() {
        let models = ModelSet::from_vectors(2, &[vec![0.0, 1.0], vec![1.0, 0.0]]).unwrap();
        let frozen = AravqConfig {
            adapt: false,
            ..config()
        };
        let mut stage = ExtractorStage::new(&frozen, Some(models.clone()), 2).unwrap();
        let mut last = None;
        for seq in 0..3 {
            last = Some(stage.step(&header(seq, 0), &[0.98, 0.01]).0);
        }
        assert_eq!(last.unwrap().winner, 1);
        assert_eq!(stage.finish().1, models, "frozen: unchanged");
    }

    mod hostile_sources {
        use super::*;
        use engram_bus::guard::{SensorGuard, SensorRange};
        use proptest::prelude::*;

        fn all_finite(stage: &ExtractorStage) -> bool {
            stage
                .aravq()
                .models()
                .iter()
                .all(|m| m.iter().all(|x| x.is_finite()))
        }

        fn frames() -> impl Strategy<Value = Vec<Vec<u32>>> {
            // Half the frames near the sensors' range, half any bit pattern at all (NaN, ±inf,
            // subnormals, ±3e38), so both allocation and garbage are exercised.
            let value = prop_oneof![
                (0u32..1000).prop_map(|k| (k as f32 / 1000.0).to_bits()),
                any::<u32>(),
            ];
            prop::collection::vec(prop::collection::vec(value, 3), 1..120)
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(200))]

            /// A source's guard then ARAVQ: whatever bits the source sent, every `events`
            /// message and every model vector is finite, and every frame is answered.
            #[test]
            fn any_bit_patterns_through_the_guard_leave_events_and_model_vectors_finite(
                frames in frames(), small_buffer in any::<bool>()
            ) {
                let config = AravqConfig {
                    buffer_len: if small_buffer { 1 } else { 3 },
                    ..AravqConfig::default()
                };
                let mut stage = ExtractorStage::new(&config, None, 3).unwrap();
                let mut guard = SensorGuard::new(vec![SensorRange::new(0.0, 1.0); 3]);
                for (seq, bits) in frames.iter().enumerate() {
                    let mut v: Vec<f32> = bits.iter().map(|b| f32::from_bits(*b)).collect();
                    guard.apply(&mut v);
                    prop_assert!(v.iter().all(|x| x.is_finite()));
                    let (h, vector) = stage.step(&header(seq as u64, 0), &v);
                    prop_assert_eq!(h.seq, seq as u64);
                    prop_assert!(vector.iter().all(|x| x.is_finite()));
                    prop_assert!(all_finite(&stage));
                }
                let (report, models) = stage.finish();
                prop_assert_eq!(report.rejected, 0, "the guard let nothing bad through");
                prop_assert!(models.iter().all(|m| m.iter().all(|x| x.is_finite())));
            }

            /// Defence in depth: fed the raw bits with no guard, ARAVQ rejects the non-finite
            /// frames and its model vectors and messages stay finite all the same.
            #[test]
            fn any_bit_patterns_fed_directly_never_reach_a_model_vector(frames in frames()) {
                let config = AravqConfig { buffer_len: 2, ..AravqConfig::default() };
                let mut stage = ExtractorStage::new(&config, None, 3).unwrap();
                for (seq, bits) in frames.iter().enumerate() {
                    let v: Vec<f32> = bits.iter().map(|b| f32::from_bits(*b)).collect();
                    let (_, vector) = stage.step(&header(seq as u64, 0), &v);
                    prop_assert!(vector.iter().all(|x| x.is_finite()));
                    prop_assert!(all_finite(&stage));
                }
            }
        }
    }
}
