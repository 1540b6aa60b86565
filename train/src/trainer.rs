//! [`Trainer`]: offline experience replay (paper §IV) of any learner plugin.
//!
//! The stored episodes are replayed again and again, in order, as if they happened now: at each
//! event step the learner gets the [`Transition`] (observation, feasibility, the action the
//! robot executed, the reward that followed, whether the episode ended) through
//! `LoadedLearner::learn`. Exploration is implicit in the recorded actions. One **iteration** is
//! one event step (paper: 20,000 episodes ≈ 200,000 iterations). Every `eval_interval`
//! iterations the network is copied (its checkpoint loaded into a second instance of the same
//! plugin) and [`estimate`](crate::estimate())d; the curve of those estimates is the paper's
//! Fig. 6.
//!
//! With [`Augmentation`] each pass replays the recorded episodes and then one set of perturbed
//! copies of them (sets made as needed, up to `pool`, then cycled), and the estimate also judges
//! fixed perturbed copies; everything is seeded from [`TrainOptions::seed`], so one seed gives
//! one network, bit for bit.

use std::time::{Duration, Instant};

use engram_plugin::{LearnerPlugin, Observation, Transition};
use serde::Serialize;

use crate::augment::rng;
use crate::estimate::{estimate_on, optimum, Estimate, Estimator};
use crate::{Augmentation, Episode};
use crate::{Dataset, TrainError};
use engram_policy::Support;

/// How long and how to train.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainOptions {
    /// Iterations (event steps) to replay. Default 200,000 (the paper's run).
    pub iterations: u64,
    /// Estimate the network every this many iterations. Default 2,000.
    pub eval_interval: u64,
    /// Keep the network with the best estimate (the first to reach it); `false` keeps the last
    /// one. Default true.
    pub keep_best: bool,
    /// Seed of the learner (its initialisation and any random choice it makes) and of the
    /// perturbed copies. Default 1.
    pub seed: u64,
    /// Perturbed copies of the recorded episodes for training and the estimate. Default: off.
    pub augmentation: Augmentation,
    /// The estimator of the curve. Default `None`: the one the dataset's task asks for
    /// ([`Estimator::of`]).
    pub estimator: Option<Estimator>,
    /// Choose only among the actions the data took in each situation ([`Support`]), in the
    /// estimate and, through the bundle, live. Default false: measured to hurt on the T-maze
    /// once the executor carries a repeated turn on (docs/paper-result-notes.md §2.7).
    pub constrain: bool,
    /// Start a new turn only after as many earlier turns as the data did (the bundle carries
    /// it to the live policy). Default true.
    pub new_switches: bool,
    /// The learner's own seed (its initialisation), when it is not `seed`: [`Restarts`] sets it
    /// so that a restart changes the network's start and nothing else (the perturbed copies
    /// and the episodes the estimate judges stay those of `seed`, so estimates compare).
    pub learner_seed: Option<u64>,
}

impl Default for TrainOptions {
    fn default() -> Self {
        Self {
            iterations: 200_000,
            eval_interval: 2_000,
            keep_best: true,
            seed: 1,
            augmentation: Augmentation::default(),
            estimator: None,
            constrain: false,
            new_switches: true,
            learner_seed: None,
        }
    }
}

/// Training again when a run's kept network falls short of the optimum estimate: other
/// initialisations of the learner, and the recorded episodes without perturbed copies. The
/// runs are tried in order, (start 0, augmented), (start 0, unaugmented), (start 1,
/// augmented), …, until one keeps a network at the optimum; the network with the best
/// estimate is kept, a tie going to the earlier run. Only the estimate chooses, which reads
/// nothing a robot cannot know (docs/selection.md).
///
/// Why: on long memories whether a run finds the memory depends on its start, and the copies
/// help some sessions and hide the cue in others; the estimate tells the networks that found it
/// from those that did not (docs/tasks-results.md, "The recipe of 2026-12-25").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Restarts {
    /// Initialisations of the learner to try (at least 1: the seed's own).
    pub starts: u32,
    /// Also try each start on the recorded episodes alone, when the options have copies.
    pub unaugmented: bool,
}

impl Restarts {
    /// One run: the options as given.
    pub const NONE: Restarts = Restarts {
        starts: 1,
        unaugmented: false,
    };

    /// The recipe's (`engram train` and `engram demo` defaults).
    pub fn recommended() -> Self {
        Self {
            starts: 3,
            unaugmented: true,
        }
    }

    /// The learner seed of start `k` of `seed`: the seed itself for start 0, then values far
    /// from every small seed (a golden-ratio stride), so no restart repeats another seed's start.
    pub fn learner_seed(seed: u64, k: u32) -> u64 {
        seed ^ u64::from(k).wrapping_mul(0x9E37_79B9_7F4A_7C15)
    }

    /// The runs to try, in order, from `options`.
    pub fn runs(&self, options: &TrainOptions) -> Vec<TrainOptions> {
        let mut runs = Vec::new();
        for k in 0..self.starts.max(1) {
            let mut run = options.clone();
            run.learner_seed = Some(Self::learner_seed(options.seed, k));
            runs.push(run.clone());
            if self.unaugmented && options.augmentation.copies > 0 {
                run.augmentation.copies = 0;
                runs.push(run);
            }
        }
        runs
    }
}

/// One run of a [`Restarts`] search.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Attempt {
    /// The learner's seed.
    pub learner_seed: u64,
    /// Whether the run replayed perturbed copies.
    pub augmented: bool,
    /// Its kept network's estimate.
    pub estimated_reward: f32,
    /// Iteration of its kept network.
    pub kept_at: u64,
    /// Wall time, s.
    pub seconds: f64,
}

/// What a [`Restarts`] search produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Search {
    /// The kept run's report.
    pub kept: TrainReport,
    /// Index in `attempts` of the kept run.
    pub kept_attempt: usize,
    /// Every run tried, in order.
    pub attempts: Vec<Attempt>,
}

/// A point of the learning curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Iterations done.
    pub iteration: u64,
    /// Estimated average reward per episode.
    pub reward: f32,
    /// How well the data covers the network's choices ([`Estimate::coverage`]).
    pub coverage: f32,
}

/// Where training is, for progress displays.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Iterations done.
    pub iteration: u64,
    /// Iterations to do.
    pub total: u64,
    /// The newest estimate.
    pub estimate: Estimate,
    /// The best estimate so far.
    pub best: f32,
}

/// What a training run produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TrainReport {
    /// Iterations done.
    pub iterations: u64,
    /// The learning curve (one point per evaluation interval).
    pub curve: Vec<CurvePoint>,
    /// The best estimate the data allows (the highest episode reward).
    pub optimum: f32,
    /// The first iteration from which the estimate stayed at the optimum to the end; `None`
    /// when the last estimate is below it.
    pub solved_at: Option<u64>,
    /// The first iteration at which the estimate reached the optimum (`None`: never).
    pub reached_at: Option<u64>,
    /// Wall time from the start to `reached_at`, s.
    pub reached_seconds: Option<f64>,
    /// The kept network's estimate.
    pub estimated_reward: f32,
    /// Iteration at which the kept network was taken.
    pub kept_at: u64,
    /// The kept network's checkpoint bytes (the plugin's format).
    #[serde(skip)]
    pub checkpoint: Vec<u8>,
    /// Wall time of the whole run (learning and estimates), s.
    pub seconds: f64,
    /// Learning iterations per second of learning time (estimates excluded, making the
    /// perturbed copies included).
    pub iterations_per_second: f64,
    /// Whether the network was judged with the support constraint (the bundle then carries it).
    pub constrained: bool,
    /// Whether the policy starts new turns only where the data did.
    pub new_switches: bool,
    /// The learner's seed (its spec's; the bundle carries it).
    pub learner_seed: u64,
    /// The run's seed ([`TrainOptions::seed`]).
    pub seed: u64,
}

/// Trains learners of one plugin with one configuration.
#[derive(Debug, Clone)]
pub struct Trainer {
    plugin: LearnerPlugin,
    config: String,
    n_actions: usize,
}

/// Tolerance of "at the optimum" (estimates are means of f32 rewards).
const AT_OPTIMUM: f32 = 1e-4;

/// Least [`Estimate::coverage`] for an estimate to count for keeping or solving: below it the
/// network's choices were rarely taken in the data and the estimate rests on a few episodes.
pub const MIN_COVERAGE: f32 = 0.5;

impl Trainer {
    /// A trainer of `plugin`'s learner with its configuration text `config` (the learner's own
    /// format; empty for its defaults) and `n_actions` actions.
    pub fn new(plugin: LearnerPlugin, config: impl Into<String>, n_actions: usize) -> Self {
        Self {
            plugin,
            config: config.into(),
            n_actions,
        }
    }

    /// The plugin.
    pub fn plugin(&self) -> &LearnerPlugin {
        &self.plugin
    }

    /// Actions of the learners it creates.
    pub fn n_actions(&self) -> usize {
        self.n_actions
    }

    /// The learner configuration text.
    pub fn config(&self) -> &str {
        &self.config
    }

    /// Replays `data` for `options.iterations` iterations; calls `progress` after each
    /// estimate.
    pub fn train(
        &self,
        data: &Dataset,
        options: &TrainOptions,
        progress: &mut dyn FnMut(&Progress),
    ) -> Result<TrainReport, TrainError> {
        if options.eval_interval == 0 {
            return Err(TrainError::InvalidOption {
                option: "eval_interval",
                value: "0".into(),
                expected: "at least 1 iteration",
            });
        }
        let started = Instant::now();
        let learner_seed = options.learner_seed.unwrap_or(options.seed);
        let spec = data.spec(self.n_actions, learner_seed);
        let mut learner = self.plugin.create(&spec, &self.config)?;
        let mut judge = self.plugin.create(&spec, &self.config)?;
        let best_possible = optimum(data);
        let mut values = vec![0.0f32; self.n_actions];
        let mut curve = Vec::new();
        let mut learning = Duration::ZERO;
        let mut done = 0u64;
        let mut kept: Option<(f32, u64, Vec<u8>, bool)> = None;
        let mut reached: Option<(u64, f64)> = None;
        let mut judged: Vec<Episode> = data.episodes.clone();
        let a = &options.augmentation;
        judged.extend(data.augmented(a, a.estimate_copies, &mut rng(options.seed, 1)));
        let support: Option<&Support> = options.constrain.then_some(&data.support);
        let estimator = options
            .estimator
            .unwrap_or_else(|| Estimator::of(data.task.as_ref()));
        let default = data.task.behaviors().default;
        let mut assess = |learner: &mut engram_plugin::LoadedLearner,
                          done: u64,
                          curve: &mut Vec<CurvePoint>|
         -> Result<(), TrainError> {
            let checkpoint = learner.save()?;
            judge.load(&checkpoint)?;
            let e = estimate_on(&mut judge, &judged, support, estimator, default)?;
            curve.push(CurvePoint {
                iteration: done,
                reward: e.reward,
                coverage: e.coverage,
            });
            if reached.is_none()
                && e.reward >= best_possible - AT_OPTIMUM
                && e.coverage >= MIN_COVERAGE
            {
                reached = Some((done, started.elapsed().as_secs_f64()));
            }
            // A network the data hardly covers is judged on too few episodes to be kept.
            let covered = e.coverage >= MIN_COVERAGE;
            let better = kept
                .as_ref()
                .is_none_or(|(b, _, _, kept_covered)| covered && (!kept_covered || e.reward > *b));
            if better || !options.keep_best {
                kept = Some((e.reward, done, checkpoint, covered));
            }
            progress(&Progress {
                iteration: done,
                total: options.iterations,
                estimate: e,
                best: kept.as_ref().map_or(e.reward, |k| k.0),
            });
            Ok(())
        };
        assess(&mut learner, 0, &mut curve)?;
        let mut copies = rng(options.seed, 2);
        let mut pool: Vec<Vec<Episode>> = Vec::new();
        let mut chunk_start = Instant::now();
        let mut pass = 0usize;
        'replay: while done < options.iterations {
            // One pass: the recorded episodes, then the next set of perturbed copies.
            if pool.len() < a.pool.max(1) {
                pool.push(data.augmented(a, a.copies, &mut copies));
            }
            let extra = &pool[pass % pool.len()];
            pass += 1;
            for episode in data.episodes.iter().chain(extra) {
                learner.begin_episode()?;
                for step in &episode.steps {
                    let transition = Transition {
                        observation: Observation {
                            category: step.category,
                            vector: &step.vector,
                        },
                        feasible: step.feasible,
                        action: step.action,
                        reward: step.reward,
                        terminal: step.terminal,
                    };
                    learner.learn(&transition, &mut values)?;
                    done += 1;
                    if done % options.eval_interval == 0 || done == options.iterations {
                        learning += chunk_start.elapsed();
                        assess(&mut learner, done, &mut curve)?;
                        chunk_start = Instant::now();
                    }
                    if done >= options.iterations {
                        break 'replay;
                    }
                }
            }
        }
        let (estimated_reward, kept_at, checkpoint, _) = kept.expect("estimated at iteration 0");
        let mut solved_at = None;
        for point in curve.iter().rev() {
            if point.reward >= best_possible - AT_OPTIMUM && point.coverage >= MIN_COVERAGE {
                solved_at = Some(point.iteration);
            } else {
                break;
            }
        }
        Ok(TrainReport {
            iterations: done,
            curve,
            optimum: best_possible,
            solved_at,
            reached_at: reached.map(|r| r.0),
            reached_seconds: reached.map(|r| r.1),
            estimated_reward,
            kept_at,
            checkpoint,
            seconds: started.elapsed().as_secs_f64(),
            iterations_per_second: done as f64 / learning.as_secs_f64().max(1e-9),
            constrained: options.constrain,
            new_switches: options.new_switches,
            learner_seed,
            seed: options.seed,
        })
    }

    /// Trains the runs of `restarts` in order until one keeps a network at the optimum
    /// estimate; keeps the best (ties to the earlier). `progress` gets every run's estimates
    /// with the run's index.
    pub fn search(
        &self,
        data: &Dataset,
        options: &TrainOptions,
        restarts: &Restarts,
        progress: &mut dyn FnMut(usize, &Progress),
    ) -> Result<Search, TrainError> {
        let mut attempts = Vec::new();
        let mut kept: Option<(usize, TrainReport)> = None;
        for (i, run) in restarts.runs(options).iter().enumerate() {
            let report = self.train(data, run, &mut |p| progress(i, p))?;
            attempts.push(Attempt {
                learner_seed: report.learner_seed,
                augmented: run.augmentation.copies > 0,
                estimated_reward: report.estimated_reward,
                kept_at: report.kept_at,
                seconds: report.seconds,
            });
            let at_optimum = report.estimated_reward >= report.optimum - AT_OPTIMUM;
            let better = kept
                .as_ref()
                .is_none_or(|(_, k)| report.estimated_reward > k.estimated_reward + AT_OPTIMUM);
            if better {
                kept = Some((i, report));
            }
            if at_optimum {
                break;
            }
        }
        let (kept_attempt, kept) = kept.expect("at least one run");
        Ok(Search {
            kept,
            kept_attempt,
            attempts,
        })
    }
}
