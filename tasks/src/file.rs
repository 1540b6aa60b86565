//! Task files: a task described as data, outside engram's crates. A task file names the robot
//! whose behaviors it runs (today the corridor robot: forward, turn-left, turn-right over four
//! side IR sensors), the world (a built-in world's name or a world file, relative to the task
//! file) and how many decisions an episode takes:
//!
//! ```toml
//! [task]
//! name = "lamp-left"                 # how sessions, bundles and logs name it
//! summary = "the lamp says left"     # one line
//! robot = "corridor"                 # whose behaviors and feasibility
//! world = "world.toml"               # relative to this file, or a built-in world's name
//! decisions = 1                      # switches an episode takes to reach a goal
//! ```
//!
//! A pipeline config's `task` key takes the file's path, as `sim.world` takes a world file's.

use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;
use toml::Spanned;

use crate::corridor::CorridorTask;
use crate::{Task, TaskError, BUILTIN_TASKS};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskFile {
    task: Spanned<TaskSpec>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskSpec {
    name: Spanned<String>,
    #[serde(default)]
    summary: String,
    robot: Spanned<String>,
    world: Spanned<String>,
    #[serde(default = "one")]
    decisions: Spanned<u32>,
}

fn one() -> Spanned<u32> {
    Spanned::new(0..0, 1)
}

/// The robots a task file may name.
const ROBOTS: &[&str] = &["corridor"];

/// Whether `spec` (a config's `task`) names a task file rather than a built-in task.
pub fn is_task_file(spec: &str) -> bool {
    spec.ends_with(".toml")
}

/// A built-in task's name ([`crate::builtin`]) or a task file's path ([`load_file`]): what a
/// config's `task`, a session's metadata and a bundle hold.
pub fn resolve(spec: &str) -> Result<Arc<dyn Task>, TaskError> {
    if is_task_file(spec) {
        Ok(Arc::new(load_file(Path::new(spec))?))
    } else {
        crate::builtin(spec)
    }
}

/// The task the file at `path` describes (module docs), its world checked: a malformed file
/// or world is refused naming file, line and key.
pub fn load_file(path: &Path) -> Result<CorridorTask, TaskError> {
    let file = path.display().to_string();
    let fail = |line: Option<usize>, key: &str, message: String| TaskError::File {
        file: file.clone(),
        line,
        key: key.to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| {
        fail(
            None,
            "task",
            match e.kind() {
                std::io::ErrorKind::NotFound => format!(
                    "no such task file, and no built-in task of that name (the built-in tasks: {})",
                    BUILTIN_TASKS.join(", ")
                ),
                _ => format!("cannot read the task file: {e}"),
            },
        )
    })?;
    let line_of = |span: std::ops::Range<usize>| {
        (span != (0..0)).then(|| text[..span.start.min(text.len())].matches('\n').count() + 1)
    };
    let spec: TaskFile = toml::from_str(&text).map_err(|e| {
        let key = e.message().split('`').nth(1).unwrap_or("task").to_string();
        fail(
            e.span().and_then(&line_of),
            &key,
            e.message().trim().to_string(),
        )
    })?;
    let t = spec.task.get_ref();
    let name = t.name.get_ref();
    if name.is_empty() || BUILTIN_TASKS.contains(&name.as_str()) {
        return Err(fail(
            line_of(t.name.span()),
            "task.name",
            format!(
                "`{name}` {}: a task file's task needs its own name",
                if name.is_empty() {
                    "is empty".to_string()
                } else {
                    "is a built-in task's name".to_string()
                }
            ),
        ));
    }
    if !ROBOTS.contains(&t.robot.get_ref().as_str()) {
        return Err(fail(
            line_of(t.robot.span()),
            "task.robot",
            format!(
                "no robot `{}` (the robots: {})",
                t.robot.get_ref(),
                ROBOTS.join(", ")
            ),
        ));
    }
    let decisions = *t.decisions.get_ref();
    if !(1..=8).contains(&decisions) {
        return Err(fail(
            line_of(t.decisions.span()),
            "task.decisions",
            format!("must be 1 to 8, got {decisions}"),
        ));
    }
    let w = t.world.get_ref();
    let world = if engram_world::builtin_text(w).is_some() {
        w.clone()
    } else {
        let dir = path.parent().unwrap_or(Path::new("."));
        let p = dir.join(w);
        std::path::absolute(&p)
            .unwrap_or(p)
            .to_string_lossy()
            .into_owned()
    };
    // The robot's radius as the corridor robot has it; the simulator checks again with its own.
    engram_world::load(&world, &Default::default(), 0.1).map_err(|e| {
        fail(
            line_of(t.world.span()),
            "task.world",
            format!("the world does not load: {e}"),
        )
    })?;
    let spec = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    Ok(CorridorTask::new(name, &t.summary, &world, decisions).with_spec(&spec.to_string_lossy()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("engram-task-file-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_task_file_names_its_world_relative_to_itself_and_runs_the_corridor_robot() {
        let d = dir("ok");
        std::fs::write(
            d.join("world.toml"),
            engram_world::builtin_text("tmaze").unwrap(),
        )
        .unwrap();
        let f = d.join("task.toml");
        std::fs::write(
            &f,
            "[task]\nname = \"mine\"\nsummary = \"a copy\"\nrobot = \"corridor\"\nworld = \"world.toml\"\n",
        )
        .unwrap();
        let t = resolve(f.to_str().unwrap()).unwrap();
        assert_eq!(t.name(), "mine");
        assert_eq!(t.spec(), f.to_str().unwrap());
        assert_eq!(resolve(t.spec()).unwrap().name(), "mine");
        assert_eq!(t.world(), d.join("world.toml").to_str().unwrap());
        assert_eq!(
            t.behaviors().names(),
            ["forward", "turn-left", "turn-right"]
        );
        assert_eq!(t.goal_name(1, true).as_deref(), Some("right"));
        assert_eq!(t.explore_plan().episodes(), 12);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_malformed_task_file_is_refused_naming_file_line_and_key() {
        let d = dir("bad");
        let f = d.join("task.toml");
        let cases = [
            (
                "[task]\nname = \"x\"\nrobot = \"legged\"\nworld = \"tmaze\"\n",
                "3",
                "task.robot",
            ),
            (
                "[task]\nname = \"tmaze\"\nrobot = \"corridor\"\nworld = \"tmaze\"\n",
                "2",
                "task.name",
            ),
            (
                "[task]\nname = \"x\"\nrobot = \"corridor\"\nworld = \"nowhere.toml\"\n",
                "4",
                "task.world",
            ),
            (
                "[task]\nname = \"x\"\nrobot = \"corridor\"\nworld = \"tmaze\"\ndecisions = 0\n",
                "5",
                "task.decisions",
            ),
            (
                "[task]\nname = \"x\"\nrobot = \"corridor\"\nworld = \"tmaze\"\ncolour = 1\n",
                "",
                "colour",
            ),
        ];
        for (text, line, key) in cases {
            std::fs::write(&f, text).unwrap();
            let e = load_file(&f).unwrap_err().to_string();
            assert!(e.contains("task.toml"), "{e}");
            assert!(e.contains(&format!("`{key}`")), "{key}: {e}");
            if !line.is_empty() {
                assert!(e.contains(&format!("task.toml:{line}:")), "{key}: {e}");
            }
        }
        let e = resolve("/nonexistent/task.toml").unwrap_err().to_string();
        assert!(e.contains("no such task file"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
