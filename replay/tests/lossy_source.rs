//! A session that lost messages or was cut off still replays as a source: frames without their
//! odometry are left out (a lockstep executor would wait for it), and an episode without its
//! end is ended as aborted on its last frame.

mod common;

use common::{messages, session_bytes};
use engram_bus::schema::Message;
use engram_bus::{EpisodeKind, Outcome};
use engram_replay::ReplaySource;

#[test]
fn frames_without_odometry_are_left_out_and_an_open_episode_ends_as_aborted() {
    let all = messages(2, 20);
    // Lost: the odometry of frame 5 and of the last frame of episode 1, and episode 1's End.
    let last_seq = 39;
    let kept: Vec<Message> = all
        .iter()
        .filter(|m| match m {
            Message::Odometry(o) => o.seq != 5 && o.seq != last_seq,
            Message::Episode(e) => !(e.episode == 1 && e.kind() == Some(EpisodeKind::End)),
            _ => true,
        })
        .cloned()
        .collect();
    let dir = common::temp_dir();
    let path = dir.path().join("lossy-source.mcap");
    std::fs::write(&path, session_bytes(&kept, 50)).unwrap();
    let mut source = ReplaySource::open(&path, false).unwrap();
    assert_eq!(source.skipped_frames(), 2);
    assert_eq!(source.closed_episodes(), 1);
    let mut frames = Vec::new();
    while let Some(f) = source.next_frame() {
        assert!(
            f.odometry.is_some(),
            "frame {} has its odometry",
            f.sensors.seq
        );
        frames.push(f);
    }
    assert_eq!(frames.len(), 38);
    assert!(frames.iter().all(|f| f.sensors.seq != 5));
    let ends: Vec<_> = frames
        .iter()
        .flat_map(|f| f.episode.iter())
        .filter(|e| e.kind() == Some(EpisodeKind::End))
        .collect();
    assert_eq!(ends.len(), 2, "both episodes end");
    assert_ne!(
        ends[0].outcome(),
        Some(Outcome::Aborted),
        "a recorded end stays"
    );
    assert_eq!(ends[1].episode, 1);
    assert_eq!(ends[1].outcome(), Some(Outcome::Aborted));
    assert_eq!(ends[1].seq, 38, "on the last frame kept");
}
