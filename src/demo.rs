//! `engram demo`: the paper's experiment end to end on the built-in simulator.
//!
//! 1. Online exploration: 12 episodes through the real multi-process pipeline (lockstep),
//!    exploration policy, both goals with the lamp on and off.
//! 2. ARAVQ on those frames: model vectors, events per episode, a Fig. 5-style PNG.
//! 3. Offline policy learning: the events of all 12 episodes are re-extracted with the final
//!    model vectors, frozen (the categories the policy will see online); RL-LSTM (Advantage(λ),
//!    truncated RTRL) replays the episodes as if they happened now; the learning curve is the
//!    paper's Fig. 6 estimate.
//! 4. The learned policy drives the simulated robot (ARAVQ's model vectors frozen) for 20
//!    episodes: the true success rate.
//!
//! `ENGRAM_DEMO_TRACE=1` prints the replayed steps and every evaluation event with its values.
//!
//! Steps 2–3 read the session file step 1 recorded (sensors, executed behaviors, feasibility,
//! rewards) and use the pure libraries in-process; step 4 runs the simulator in-process.

use std::path::Path;

use anyhow::{Context, Result};
use engram_plugin::{Learner, LearnerSpec, Observation, Transition};
use engram_rl_lstm::RlLstm;

use crate::config::PipelineConfig;
use crate::session::{self, FrameTrace};

/// One replayable event step.
#[derive(Debug, Clone)]
pub struct Step {
    category: u32,
    vector: Vec<f32>,
    feasible: u32,
    action: u32,
    reward: f32,
    terminal: bool,
}

/// An episode of steps, with its lamp state.
#[derive(Debug, Clone)]
pub struct Episode {
    light: bool,
    steps: Vec<Step>,
}

/// Re-extracts a session's events with a frozen model-vector set: every episode is cut by the
/// same categories the policy will see online (the set is only complete after exploration;
/// early episodes saw it still growing).
pub fn reextract(
    s: &mut session::Session,
    config: &engram_aravq::AravqConfig,
    models: &engram_aravq::ModelSet,
) -> Result<()> {
    let frozen = engram_aravq::AravqConfig {
        adapt: false,
        ..config.clone()
    };
    let mut aravq = engram_aravq::Aravq::with_models(frozen, models.clone())?;
    let mut episode = u32::MAX;
    for f in &mut s.frames {
        if f.episode != episode {
            aravq.reset_episode();
            episode = f.episode;
        }
        let step = aravq.step(&f.sensors).ok();
        f.winner = step.and_then(|st| st.winner);
        f.is_event = step.is_some_and(|st| st.is_event);
    }
    Ok(())
}

/// Cuts a session into event steps. The action of a step is the behavior the executor ran on
/// the last frame before the next event (after any feasibility fallback): what was done.
pub fn episodes(s: &session::Session, models: &engram_aravq::ModelSet) -> Vec<Episode> {
    let mut out = Vec::new();
    for e in &s.episodes {
        let frames: Vec<&FrameTrace> = s.frames.iter().filter(|f| f.episode == e.episode).collect();
        let starts: Vec<usize> = (0..frames.len()).filter(|i| frames[*i].is_event).collect();
        let mut steps = Vec::new();
        for (k, &i) in starts.iter().enumerate() {
            let end = starts.get(k + 1).copied().unwrap_or(frames.len());
            let w = frames[i].winner.unwrap_or(0);
            let last = k + 1 == starts.len();
            steps.push(Step {
                category: w as u32,
                vector: models.get(w).unwrap_or(&[]).to_vec(),
                feasible: frames[i].feasible,
                action: frames[end - 1].behavior as u32,
                reward: if last { e.reward } else { 0.0 },
                terminal: last,
            });
        }
        if !steps.is_empty() {
            out.push(Episode {
                light: e.light,
                steps,
            });
        }
    }
    out
}

/// The paper's Fig. 6 measure, estimated from the data: the network reads each recorded
/// episode's events and acts as the executor would — the best *feasible* action at each event,
/// or the better turn where the recorded robot turned by the stall fallback; the first turn
/// decides the goal, and the reward is the one recorded for that
/// lamp state and goal (+1 correct, −0.5 wrong; 0 when it never turns). Returns the mean.
fn estimated_reward(learner: &mut RlLstm, data: &[Episode]) -> f32 {
    let mut total = 0.0;
    for ep in data {
        learner.begin_episode();
        let mut turn = None;
        let mut values = [0.0f32; 3];
        for st in &ep.steps {
            let obs = Observation {
                category: st.category,
                vector: &st.vector,
            };
            learner.action_values(&obs, st.feasible, &mut values).ok();
            let best = engram_policy::best_feasible(&values, st.feasible);
            if best != 0 {
                turn = Some(best);
                break;
            }
            if st.action != 0 {
                // The robot turned during this step although only forward was feasible at its
                // event: the executor's stall fallback, which picks the better turn by the values
                // of this event.
                turn = Some(if values[1] > values[2] { 1 } else { 2 });
                break;
            }
        }
        total += match turn {
            Some(t) if (t == 2) == ep.light => 1.0,
            Some(_) => -0.5,
            None => 0.0,
        };
    }
    total / data.len().max(1) as f32
}

/// Runs the demo; writes the plot, the curve, the checkpoint and a report into `out`.
pub fn run(
    config: &PipelineConfig,
    out: &Path,
    episodes_n: u32,
    iterations: u64,
    learner_config: &str,
) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let n = episodes_n;
    println!("1. online exploration: {n} episodes, each node its own process");
    let mut cfg = config.clone();
    cfg.pipeline.episodes = n;
    let session_file = out.join("exploration.mcap");
    let summary = crate::launcher::run(
        &cfg,
        &crate::launcher::RunOptions {
            quiet: false,
            record: Some(session_file.clone()),
        },
    )?;
    println!(
        "   {} frames in {:.2} s, recorded to {} (open it with Foxglove, rosbags, or `engram inspect`)",
        summary.frames,
        summary.seconds,
        session_file.display()
    );

    println!("2. ARAVQ event extraction (δ=.3, ε=.8, n=10, β=.001)");
    // Offline from here on: everything comes out of the recorded session file.
    let mut s = session::from_recording(&session_file, &cfg)?;
    let models = s.models.clone();
    let per: Vec<u32> = s.episodes.iter().map(|e| e.events).collect();
    let mean = per.iter().sum::<u32>() as f64 / per.len() as f64;
    println!(
        "   {} model vectors, {mean:.1} events per episode (paper: 8 and 10.3)",
        models.len()
    );
    models.save(&out.join("model-vectors.json"))?;
    // Offline, every episode is seen through the final, frozen model vectors (also the plot).
    reextract(&mut s, &cfg.aravq, &models)?;
    let first_lit = s
        .episodes
        .iter()
        .find(|e| e.light)
        .map(|e| e.episode)
        .unwrap_or(0);
    let lit: Vec<&FrameTrace> = s.frames.iter().filter(|f| f.episode == first_lit).collect();
    let raw: Vec<Vec<f32>> = lit.iter().map(|f| f.sensors.clone()).collect();
    let winners: Vec<Option<usize>> = lit.iter().map(|f| f.winner).collect();
    let png = out.join("fig5-events.png");
    engram_aravq::plot::plot_fig5(
        &png,
        &raw,
        &winners,
        &models,
        &["IR1", "IR2", "IR3", "IR4", "light"],
    )?;
    println!("   wrote {}", png.display());

    println!("3. offline RL-LSTM training by experience replay ({iterations} iterations)");
    let data = episodes(&s, &models);
    if std::env::var_os("ENGRAM_DEMO_TRACE").is_some() {
        for (i, ep) in data.iter().enumerate() {
            let steps: Vec<String> = ep
                .steps
                .iter()
                .map(|st| format!("c{}/{:03b}/a{}", st.category, st.feasible, st.action))
                .collect();
            eprintln!(
                "episode {i} light {} reward {}: {}",
                ep.light,
                ep.steps.last().map(|s| s.reward).unwrap_or(0.0),
                steps.join(" ")
            );
        }
    }
    let spec = LearnerSpec {
        n_actions: 3,
        n_categories: models.len().max(1),
        vector_len: models.dim(),
        seed: cfg.pipeline.seed,
    };
    let mut learner = RlLstm::new(&spec, learner_config).map_err(anyhow::Error::msg)?;
    let mut curve = Vec::new();
    let mut done = 0u64;
    let mut values = [0.0f32; 3];
    let mut solved_at = None;
    let mut best: Option<(f32, RlLstm)> = None;
    'train: loop {
        for ep in &data {
            learner.begin_episode();
            for st in &ep.steps {
                let tr = Transition {
                    observation: Observation {
                        category: st.category,
                        vector: &st.vector,
                    },
                    feasible: st.feasible,
                    action: st.action,
                    reward: st.reward,
                    terminal: st.terminal,
                };
                learner
                    .learn(&tr, &mut values)
                    .map_err(anyhow::Error::msg)?;
                done += 1;
                if done % 2000 == 0 {
                    let r = estimated_reward(&mut learner.clone(), &data);
                    curve.push((done, r));
                    if r >= 0.999 && solved_at.is_none() {
                        solved_at = Some(done);
                    }
                    // Keep the network with the best estimate (the first to reach it).
                    if best.as_ref().is_none_or(|(b, _)| r > *b) {
                        best = Some((r, learner.clone()));
                    }
                }
                if done >= iterations {
                    break 'train;
                }
            }
        }
    }
    let final_r = curve.last().map(|c| c.1).unwrap_or(0.0);
    let (best_r, learner) = best.unwrap_or((final_r, learner));
    println!("   kept the network with the best estimate, {best_r:.2}");
    match solved_at {
        Some(at) => {
            println!("   estimated average reward reached 1.0 at {at} iterations (paper: ~200,000)")
        }
        None => println!("   estimated average reward {final_r:.2} after {done} iterations"),
    }
    let csv: String = curve.iter().map(|(i, r)| format!("{i},{r}\n")).collect();
    std::fs::write(
        out.join("learning-curve.csv"),
        format!("iterations,estimated_reward\n{csv}"),
    )?;
    std::fs::write(
        out.join("policy.ckpt"),
        learner.save().map_err(anyhow::Error::msg)?,
    )?;

    println!("4. the learned policy drives the robot (model vectors frozen), 20 episodes");
    let mut eval_cfg = cfg.clone();
    eval_cfg.aravq.adapt = false;
    // New episodes: another seed for the world's noise and start offsets.
    eval_cfg.pipeline.seed = cfg.pipeline.seed + 1000;
    let mut policy = learner.clone();
    let trace = std::env::var_os("ENGRAM_DEMO_TRACE").is_some();
    let result = session::run(&eval_cfg, 20, Some(models), &mut |ev| {
        if ev.first {
            policy.begin_episode();
        }
        let mut v = [0.0f32; 3];
        policy
            .action_values(
                &Observation {
                    category: ev.winner as u32,
                    vector: ev.vector,
                },
                ev.feasible,
                &mut v,
            )
            .map_err(anyhow::Error::msg)?;
        if trace {
            eprintln!(
                "eval ep {:>2} c{} mask {:03b} values [{:+.2}, {:+.2}, {:+.2}]",
                ev.episode, ev.winner, ev.feasible, v[0], v[1], v[2]
            );
        }
        Ok(v.to_vec())
    })?;
    if trace {
        for e in &result.episodes {
            eprintln!("eval ep {:>2} light {} end {:?}", e.episode, e.light, e.end);
        }
    }
    let correct = result
        .episodes
        .iter()
        .filter(|e| e.end == Some(engram_sim::EpisodeEnd::Correct))
        .count();
    let count = |end| {
        result
            .episodes
            .iter()
            .filter(|e| e.end == Some(end))
            .count()
    };
    let (wrong, timeout) = (
        count(engram_sim::EpisodeEnd::Wrong),
        count(engram_sim::EpisodeEnd::Timeout),
    );
    println!(
        "   {correct}/20 at the correct goal, {wrong} wrong, {timeout} timeout ({} correct with the lamp on, {} off)",
        result.episodes.iter().filter(|e| e.light && e.end == Some(engram_sim::EpisodeEnd::Correct)).count(),
        result.episodes.iter().filter(|e| !e.light && e.end == Some(engram_sim::EpisodeEnd::Correct)).count()
    );
    let report = serde_json::json!({
        "exploration": {"episodes": n, "frames": summary.frames, "seconds": summary.seconds},
        "aravq": {"model_vectors": s.models.len(), "events_per_episode": mean},
        "training": {"iterations": done, "solved_at": solved_at, "final_estimated_reward": final_r, "kept_estimated_reward": best_r},
        "evaluation": {"episodes": 20, "correct": correct, "wrong": wrong, "timeout": timeout},
    });
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&report)?,
    )?;
    println!("   report, curve, checkpoint and plot in {}", out.display());
    Ok(())
}
