//! [`Bundle`]: a trained policy in one file — the learner's identity and configuration, its
//! checkpoint, the ARAVQ parameters and frozen model vectors its events come from, and the
//! sessions it was trained on. `engram run --policy`, `engram eval` and online fine-tuning take
//! the bundle alone.
//!
//! Layout (little-endian):
//!
//! ```text
//! offset      size  field
//! 0           8     magic "ENGRAMPB"
//! 8           4     format version (1)
//! 12          4     manifest length M
//! 16          M     manifest: UTF-8 JSON (BundleManifest)
//! 16+M        8     checkpoint length C
//! 24+M        C     checkpoint bytes (the learner plugin's own format)
//! 24+M+C      4     CRC-32 (IEEE) of every byte before it
//! ```
//!
//! The manifest holds no time, and no path but the learner file's ([`LearnerOrigin`]), so one
//! seed, the same sessions and the same learner (built in, or the same file) give the same bytes.
//!
//! # Finding the learner
//!
//! [`Bundle::find_learner`] (used by `engram eval` and `engram run --policy`) looks for the
//! learner by name on the search path first (the built-ins, then the `--plugin-path` and
//! `ENGRAM_PLUGIN_PATH` directories): the first learner of that name is used if its version and
//! ABI are the bundle's. Otherwise the file recorded at training time
//! ([`LearnerIdentity::origin`]) is opened, and used only if it holds the same name, version and
//! ABI. Otherwise the error names the learner, the directories searched, the recorded file and
//! why it was not used, and the `--plugin-path DIR` to add.

use std::path::{Path, PathBuf};

use engram_aravq::{AravqConfig, ModelSet};
use engram_plugin::{LearnerPlugin, LearnerSpec, LoadedLearner, PluginInfo};
use serde::{Deserialize, Serialize};

use crate::dataset::SessionSource;
use crate::TrainError;

/// The file's first bytes.
pub const BUNDLE_MAGIC: &[u8; 8] = b"ENGRAMPB";
/// The bundle format version this crate writes. Version 2 (engram 0.1, the task boundary) added
/// the manifest's `task` (and `world`, when the sessions named one) and renamed `new_turns_at`
/// to `new_switches_at`.
pub const BUNDLE_VERSION: u32 = 2;
/// The oldest bundle format version this crate reads: a version-1 bundle is the T-maze's.
pub const OLDEST_BUNDLE_VERSION: u32 = 1;
/// Largest bundle read (a checkpoint of the built-in learners is a few KiB).
pub const MAX_BUNDLE_BYTES: u64 = 256 << 20;

/// Which learner a bundle's checkpoint belongs to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LearnerIdentity {
    /// The plugin's learner name (`engram plugins` lists it).
    pub name: String,
    /// The plugin's own version.
    pub version: String,
    /// The plugin ABI version.
    pub abi_version: u32,
    /// Where the learner was loaded from at training time (manifest key `origin`); `None` in
    /// bundles written before it was recorded, and for a file whose path is not UTF-8.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub origin: Option<LearnerOrigin>,
}

impl LearnerIdentity {
    /// The identity of `info`'s learner, with its origin.
    pub fn of(info: &PluginInfo) -> Self {
        Self {
            name: info.name.clone(),
            version: info.version.clone(),
            abi_version: info.abi_version,
            origin: LearnerOrigin::of(info),
        }
    }

    /// Whether `info` is this learner: same name, version and ABI (the origin is not compared).
    pub fn matches(&self, info: &PluginInfo) -> bool {
        info.name == self.name
            && info.version == self.version
            && info.abi_version == self.abi_version
    }
}

/// Where a bundle's learner was loaded from when it was trained. In the manifest:
/// `"origin": "built-in"` or `"origin": {"file": "/abs/path/libengram_x.so"}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum LearnerOrigin {
    /// Linked into the engram that trained it ([`engram_plugin::BUILTIN_ORIGIN`]).
    #[serde(rename = "built-in")]
    BuiltIn,
    /// A plugin file, by its absolute path (UTF-8: the manifest is JSON).
    #[serde(rename = "file")]
    File(PathBuf),
}

impl LearnerOrigin {
    /// The origin of a loaded plugin: built-in, or its file made absolute; `None` for a path
    /// that is not UTF-8 (JSON cannot hold it).
    pub fn of(info: &PluginInfo) -> Option<Self> {
        if info.is_builtin() {
            return Some(Self::BuiltIn);
        }
        let path = std::path::absolute(&info.path).unwrap_or_else(|_| info.path.clone());
        path.to_str().is_some().then_some(Self::File(path))
    }
}

/// Where [`Bundle::find_learner`] found a bundle's learner.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LearnerSource {
    /// A built-in learner of this engram, by name.
    BuiltIn,
    /// A plugin file found by name in a directory of the search path.
    SearchPath(PathBuf),
    /// The plugin file recorded in the bundle ([`LearnerOrigin::File`]).
    Recorded(PathBuf),
}

impl std::fmt::Display for LearnerSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BuiltIn => write!(f, "(built-in)"),
            Self::SearchPath(p) => write!(f, "from {} (on the plugin search path)", p.display()),
            Self::Recorded(p) => write!(f, "from {} (recorded in the bundle)", p.display()),
        }
    }
}

/// A bundle's learner plugin, checked to be the bundle's, and where it was found. Displays as
/// `learner rl-lstm 0.1.0 (built-in)` or `learner x 0.2.0 from /abs/libx.so (recorded in the
/// bundle)`: the line `engram eval` and the policy node print.
#[derive(Debug, Clone)]
pub struct FoundLearner {
    /// The plugin.
    pub plugin: LearnerPlugin,
    /// Where it was found.
    pub source: LearnerSource,
}

impl std::fmt::Display for FoundLearner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let info = self.plugin.info();
        write!(f, "learner {} {} {}", info.name, info.version, self.source)
    }
}

/// What the search path gave for a learner name.
enum OnSearchPath {
    /// The first learner of that name (a built-in or a file).
    Found(LearnerPlugin),
    /// None: the names found, and the files rejected that may matter.
    NotFound {
        available: Vec<String>,
        rejected: Vec<String>,
    },
}

/// What the recorded file holds now.
enum AtRecordedFile {
    Missing,
    Unloadable(String),
    Holds(LearnerPlugin),
}

/// Looks `name` up like [`engram_plugin::resolve`] does for a name (built-ins, then
/// [`engram_plugin::discover`]) — never as a path, whatever the bundle's name holds.
fn on_search_path(name: &str, search_path: &[PathBuf]) -> OnSearchPath {
    if let Some(b) = engram_plugin::builtins()
        .into_iter()
        .find(|b| b.info().name == name)
    {
        return OnSearchPath::Found(b);
    }
    let found = engram_plugin::discover(search_path);
    if let Some(p) = found.find(name) {
        return OnSearchPath::Found(p.clone());
    }
    OnSearchPath::NotFound {
        available: found
            .plugins
            .iter()
            .map(|p| p.info().name.clone())
            .collect(),
        rejected: found
            .rejected
            .iter()
            // A file shadowed by another learner's built-in is noise here.
            .filter(|r| match &r.error {
                engram_plugin::PluginError::Shadowed { name: n, .. } => n == name,
                _ => true,
            })
            .map(|r| format!("{}: {}", r.path.display(), r.error))
            .collect(),
    }
}

fn open_recorded(path: &Path) -> AtRecordedFile {
    if !path.is_file() {
        return AtRecordedFile::Missing;
    }
    match LearnerPlugin::load(path) {
        Ok(p) => AtRecordedFile::Holds(p),
        Err(e) => AtRecordedFile::Unloadable(e.to_string()),
    }
}

fn describe(info: &PluginInfo) -> String {
    let at = if info.is_builtin() {
        "(built-in)".to_string()
    } else {
        format!("at {}", info.path.display())
    };
    format!(
        "`{}` {} (ABI {}) {at}",
        info.name, info.version, info.abi_version
    )
}

impl std::fmt::Display for LearnerIdentity {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "`{}` {} (ABI {})",
            self.name, self.version, self.abi_version
        )
    }
}

/// The learner's problem shape, as it was created.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct BundleSpec {
    /// Actions.
    pub n_actions: usize,
    /// Event categories.
    pub n_categories: usize,
    /// Observation vector length.
    pub vector_len: usize,
    /// The learner's seed.
    pub seed: u64,
}

impl From<&LearnerSpec> for BundleSpec {
    fn from(s: &LearnerSpec) -> Self {
        Self {
            n_actions: s.n_actions,
            n_categories: s.n_categories,
            vector_len: s.vector_len,
            seed: s.seed,
        }
    }
}

impl From<&BundleSpec> for LearnerSpec {
    fn from(s: &BundleSpec) -> Self {
        Self {
            n_actions: s.n_actions,
            n_categories: s.n_categories,
            vector_len: s.vector_len,
            seed: s.seed,
        }
    }
}

/// How the bundle's network was trained.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingSummary {
    /// Iterations replayed.
    pub iterations: u64,
    /// Iteration from which the estimate stayed at the optimum (`None`: never).
    pub solved_at: Option<u64>,
    /// The kept network's estimate.
    pub estimated_reward: f32,
    /// Iteration the kept network was taken at.
    pub kept_at: u64,
    /// The best estimate the data allowed.
    pub optimum: f32,
    /// The training run's seed (`engram train --seed`), when a restart gave the kept network
    /// another learner seed than it (`spec.seed`); `None` in bundles before restarts, where the
    /// two were one. The evaluation's default world seed is this seed + 1000.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
}

impl BundleManifest {
    /// The training run's seed: [`TrainingSummary::seed`], else the learner's.
    pub fn training_seed(&self) -> u64 {
        self.training.seed.unwrap_or(self.spec.seed)
    }
}

/// Everything in a bundle but the checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BundleManifest {
    /// The learner.
    pub learner: LearnerIdentity,
    /// Its configuration text.
    pub learner_config: String,
    /// The shape it was created with.
    pub spec: BundleSpec,
    /// ARAVQ parameters (frozen: `adapt = false`).
    pub aravq: AravqConfig,
    /// Model-vector dimension (the sensor frame length).
    pub model_dim: usize,
    /// The frozen model vectors, one per event category.
    pub models: Vec<Vec<f32>>,
    /// The sessions trained on.
    pub sessions: Vec<SessionSource>,
    /// The actions the data took per situation, when the policy is to choose among these only
    /// (`engram train --constrain`); `None`: unconstrained.
    pub support: Option<engram_policy::Support>,
    /// After how many earlier switches a new switch may start (the data's; `None`: anywhere).
    /// Version 1 called it `new_turns_at`.
    #[serde(alias = "new_turns_at")]
    pub new_switches_at: Option<Vec<u32>>,
    /// The task the policy was trained for (`tmaze` in a version-1 bundle).
    #[serde(default = "default_task")]
    pub task: String,
    /// The world its sessions ran when their config named one (`sim.world`); `None`: the
    /// task's own. `eval` without a config runs it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world: Option<String>,
    /// How training went.
    pub training: TrainingSummary,
    /// The engram version that wrote it.
    pub engram_version: String,
}

fn default_task() -> String {
    engram_task::DEFAULT_TASK.to_string()
}

/// A trained policy: manifest and checkpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct Bundle {
    /// What it is.
    pub manifest: BundleManifest,
    /// The learner's checkpoint bytes.
    pub checkpoint: Vec<u8>,
}

impl<'de> Deserialize<'de> for SessionSource {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Raw {
            name: String,
            sha256: String,
            episodes: usize,
            skipped: usize,
        }
        let r = Raw::deserialize(d)?;
        Ok(SessionSource {
            name: r.name,
            sha256: r.sha256,
            episodes: r.episodes,
            skipped: r.skipped,
        })
    }
}

impl Bundle {
    /// The bundle's bytes (module docs).
    pub fn to_bytes(&self) -> Vec<u8> {
        let manifest = serde_json::to_vec_pretty(&self.manifest).expect("a manifest serializes");
        let mut out = Vec::with_capacity(28 + manifest.len() + self.checkpoint.len());
        out.extend_from_slice(BUNDLE_MAGIC);
        out.extend_from_slice(&BUNDLE_VERSION.to_le_bytes());
        out.extend_from_slice(&(manifest.len() as u32).to_le_bytes());
        out.extend_from_slice(&manifest);
        out.extend_from_slice(&(self.checkpoint.len() as u64).to_le_bytes());
        out.extend_from_slice(&self.checkpoint);
        let crc = crc32fast::hash(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    /// Parses a bundle's bytes; `origin` names it in errors. Never panics on any input.
    pub fn from_bytes(bytes: &[u8], origin: &Path) -> Result<Self, TrainError> {
        let bad = |reason: String| TrainError::Bundle {
            path: origin.to_owned(),
            reason,
        };
        if bytes.len() < 8 || &bytes[..8] != BUNDLE_MAGIC {
            let got = &bytes[..bytes.len().min(8)];
            return Err(bad(format!(
                "not a policy bundle: it starts with {got:02x?}, expected the magic \"ENGRAMPB\" \
                 (train one with `engram train`)"
            )));
        }
        if bytes.len() < 28 {
            return Err(bad(format!("truncated: {} bytes", bytes.len())));
        }
        let (body, crc) = bytes.split_at(bytes.len() - 4);
        let want = u32::from_le_bytes(crc.try_into().expect("4 bytes"));
        let got = crc32fast::hash(body);
        if want != got {
            return Err(bad(format!(
                "damaged: CRC is {got:08X}, the file says {want:08X}"
            )));
        }
        let u32_at = |at: usize| u32::from_le_bytes(body[at..at + 4].try_into().expect("4 bytes"));
        let version = u32_at(8);
        if !(OLDEST_BUNDLE_VERSION..=BUNDLE_VERSION).contains(&version) {
            return Err(bad(format!(
                "format version {version}, this engram reads versions {OLDEST_BUNDLE_VERSION}–{BUNDLE_VERSION}"
            )));
        }
        let m = u32_at(12) as usize;
        let manifest_end = 16usize
            .checked_add(m)
            .filter(|end| end + 8 <= body.len())
            .ok_or_else(|| bad(format!("manifest length {m} runs past the end")))?;
        let manifest: BundleManifest = serde_json::from_slice(&body[16..manifest_end])
            .map_err(|e| bad(format!("manifest: {e}")))?;
        let c = u64::from_le_bytes(
            body[manifest_end..manifest_end + 8]
                .try_into()
                .expect("8 bytes"),
        );
        let start = manifest_end + 8;
        if c != (body.len() - start) as u64 {
            return Err(bad(format!(
                "checkpoint length {c} does not match the {} bytes present",
                body.len() - start
            )));
        }
        let bundle = Bundle {
            manifest,
            checkpoint: body[start..].to_vec(),
        };
        bundle.models().map_err(|e| bad(e.to_string()))?;
        Ok(bundle)
    }

    /// Writes the bundle to `path` atomically (a temporary file beside it, then a rename), so
    /// a failed write leaves nothing half-written.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let io = |what, source| TrainError::Io {
            what,
            path: path.to_owned(),
            source,
        };
        let tmp = temporary_beside(path);
        std::fs::write(&tmp, self.to_bytes()).map_err(|e| io("write", e))?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io("write", e)
        })
    }

    /// Reads a bundle file.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let io = |source| TrainError::Io {
            what: "read the policy bundle",
            path: path.to_owned(),
            source,
        };
        let meta = std::fs::metadata(path).map_err(io)?;
        if !meta.is_file() || meta.len() > MAX_BUNDLE_BYTES {
            return Err(TrainError::Bundle {
                path: path.to_owned(),
                reason: format!(
                    "not a regular file of at most {MAX_BUNDLE_BYTES} bytes (a bundle is a few KiB)"
                ),
            });
        }
        let bytes = std::fs::read(path).map_err(io)?;
        Self::from_bytes(&bytes, path)
    }

    /// The frozen model vectors.
    pub fn models(&self) -> Result<ModelSet, engram_aravq::AravqError> {
        ModelSet::from_vectors(self.manifest.model_dim, &self.manifest.models)
    }

    /// Checks that the bundle's learner can drive `task`: its action count is the task's number
    /// of behaviors (a bundle of another task with as many behaviors is the user's choice).
    pub fn check_task(&self, task: &dyn engram_task::Task, path: &Path) -> Result<(), TrainError> {
        let behaviors = task.behaviors();
        if self.manifest.spec.n_actions != behaviors.len() {
            return Err(TrainError::BundleTask {
                path: path.to_path_buf(),
                bundle_task: self.manifest.task.clone(),
                bundle_actions: self.manifest.spec.n_actions,
                task: task.name().to_string(),
                task_behaviors: behaviors.len(),
                names: behaviors.names().join(", "),
            });
        }
        Ok(())
    }

    /// The learner spec it was trained with.
    pub fn spec(&self) -> LearnerSpec {
        LearnerSpec::from(&self.manifest.spec)
    }

    /// The live policy of this bundle: `learner` (see [`Bundle::resolve_learner`]) with the
    /// bundle's constraints.
    pub fn policy(
        &self,
        learner: LoadedLearner,
        config: &engram_policy::LearnerConfig,
    ) -> engram_policy::LearnerPolicy {
        let mut policy = engram_policy::LearnerPolicy::new(learner, config);
        if let Some(s) = &self.manifest.support {
            policy = policy.with_support(s.clone());
        }
        if let Some(at) = &self.manifest.new_switches_at {
            let default =
                engram_task::resolve(&self.manifest.task).map_or(0, |t| t.behaviors().default);
            policy = policy.with_new_switches_at(at.clone(), default);
        }
        policy
    }

    /// Checks that `plugin` is the bundle's learner (name, version and ABI), creates a learner
    /// of it with the bundle's spec and configuration, and loads the checkpoint.
    pub fn learner(
        &self,
        plugin: &LearnerPlugin,
        origin: &Path,
    ) -> Result<LoadedLearner, TrainError> {
        let info = plugin.info();
        let want = &self.manifest.learner;
        if info.name != want.name
            || info.version != want.version
            || info.abi_version != want.abi_version
        {
            return Err(TrainError::BundleLearner {
                path: origin.to_owned(),
                want: want.to_string(),
                found: format!(
                    "the plugin found is `{}` {} (ABI {}) at {}",
                    info.name,
                    info.version,
                    info.abi_version,
                    info.path.display()
                ),
            });
        }
        let mut learner = plugin.create(&self.spec(), &self.manifest.learner_config)?;
        learner.load(&self.checkpoint)?;
        Ok(learner)
    }

    /// Finds the bundle's learner ([`Bundle::find_learner`]) and loads it
    /// ([`Bundle::learner`]).
    pub fn resolve_learner(
        &self,
        search_path: &[PathBuf],
        origin: &Path,
    ) -> Result<LoadedLearner, TrainError> {
        let found = self.find_learner(search_path, origin)?;
        self.learner(&found.plugin, origin)
    }

    /// Finds the bundle's learner plugin; `origin` (the bundle's path) names it in errors.
    ///
    /// The rule: the first learner of the bundle's name on `search_path` (built-ins first, then
    /// its directories; a name is never taken as a path), if its version and ABI are the
    /// bundle's; else the file recorded in the bundle ([`LearnerOrigin::File`]), loaded only if
    /// it holds the same name, version and ABI. Otherwise the error names the learner, the
    /// directories searched, what was found there, the recorded file and why it was not used
    /// (missing, unloadable, or the learner it holds now), and the `--plugin-path DIR` to add.
    ///
    /// Opening the recorded file runs its initialisers, like any plugin: use bundles you trust.
    pub fn find_learner(
        &self,
        search_path: &[PathBuf],
        origin: &Path,
    ) -> Result<FoundLearner, TrainError> {
        let want = &self.manifest.learner;
        if want.abi_version != engram_plugin::abi::ABI_VERSION {
            return Err(TrainError::BundleLearner {
                path: origin.to_owned(),
                want: want.to_string(),
                found: format!(
                    "this engram hosts learner ABI {} only",
                    engram_plugin::abi::ABI_VERSION
                ),
            });
        }
        self.choose_learner(
            search_path,
            origin,
            on_search_path(&want.name, search_path),
            open_recorded,
        )
    }

    /// [`Bundle::find_learner`]'s rule, given what the search path holds and how to open the
    /// recorded file (opened only when the search path has no match).
    fn choose_learner(
        &self,
        search_path: &[PathBuf],
        origin: &Path,
        on_path: OnSearchPath,
        open: impl FnOnce(&Path) -> AtRecordedFile,
    ) -> Result<FoundLearner, TrainError> {
        let want = &self.manifest.learner;
        let dirs = if search_path.is_empty() {
            "the built-ins only".to_string()
        } else {
            let d: Vec<String> = search_path
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            format!("the built-ins, then {}", d.join(", "))
        };
        let on_path_note = match on_path {
            OnSearchPath::Found(plugin) if want.matches(plugin.info()) => {
                let info = plugin.info();
                let source = if info.is_builtin() {
                    LearnerSource::BuiltIn
                } else {
                    LearnerSource::SearchPath(info.path.clone())
                };
                return Ok(FoundLearner { plugin, source });
            }
            OnSearchPath::Found(plugin) => format!(
                "the plugin search path ({dirs}) has {}, not this bundle's",
                describe(plugin.info())
            ),
            OnSearchPath::NotFound {
                available,
                rejected,
            } => {
                let mut note = format!(
                    "the plugin search path ({dirs}) has no learner `{}` (found: {})",
                    want.name,
                    if available.is_empty() {
                        "none".to_string()
                    } else {
                        available.join(", ")
                    }
                );
                for r in rejected {
                    note.push_str(&format!("; rejected {r}"));
                }
                note
            }
        };
        let recorded_note = match &want.origin {
            Some(LearnerOrigin::File(path)) => match open(path) {
                AtRecordedFile::Holds(plugin) if want.matches(plugin.info()) => {
                    return Ok(FoundLearner {
                        plugin,
                        source: LearnerSource::Recorded(path.clone()),
                    });
                }
                AtRecordedFile::Holds(plugin) => {
                    let info = plugin.info();
                    format!(
                        "the file recorded in the bundle, {}, now holds learner `{}` {} (ABI {}), \
                         not this bundle's: refused",
                        path.display(),
                        info.name,
                        info.version,
                        info.abi_version
                    )
                }
                AtRecordedFile::Missing => format!(
                    "the file recorded in the bundle, {}, is missing",
                    path.display()
                ),
                AtRecordedFile::Unloadable(e) => format!(
                    "the file recorded in the bundle, {}, cannot be used: {e}",
                    path.display()
                ),
            },
            Some(LearnerOrigin::BuiltIn) => format!(
                "the bundle records no file: the learner was built into the engram {} that \
                 trained it",
                self.manifest.engram_version
            ),
            None => format!(
                "the bundle records no file (written by engram {}, before bundles recorded it)",
                self.manifest.engram_version
            ),
        };
        Err(TrainError::BundleLearner {
            path: origin.to_owned(),
            want: want.to_string(),
            found: format!(
                "no such learner was found:\n  - {on_path_note}\n  - {recorded_note}\n\
                 add the directory of a plugin file of `{}` {} with --plugin-path DIR (or \
                 ENGRAM_PLUGIN_PATH=DIR, or learner.plugin_path in the config)",
                want.name, want.version
            ),
        })
    }
}

/// `path` with a `.tmp-<pid>` suffix, in the same directory (so the rename stays on one file
/// system).
pub(crate) fn temporary_beside(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bundle() -> Bundle {
        Bundle {
            manifest: BundleManifest {
                learner: LearnerIdentity {
                    name: "rl-lstm".into(),
                    version: "0.1.0".into(),
                    abi_version: 1,
                    origin: Some(LearnerOrigin::File(
                        "/opt/engram/libengram_rl_lstm_plugin.so".into(),
                    )),
                },
                learner_config: "alpha = 0.001".into(),
                spec: BundleSpec {
                    n_actions: 3,
                    n_categories: 2,
                    vector_len: 2,
                    seed: 7,
                },
                aravq: AravqConfig {
                    adapt: false,
                    ..AravqConfig::default()
                },
                model_dim: 2,
                models: vec![vec![0.1, 0.2], vec![0.7, 0.9]],
                support: Some(engram_policy::Support::default()),
                new_switches_at: Some(vec![0]),
                task: "tmaze".into(),
                world: Some("/home/me/worlds/narrow.toml".into()),
                sessions: vec![SessionSource {
                    name: "s.mcap".into(),
                    sha256: "00".repeat(32),
                    episodes: 12,
                    skipped: 0,
                }],
                training: TrainingSummary {
                    iterations: 10,
                    solved_at: None,
                    estimated_reward: 0.25,
                    kept_at: 10,
                    optimum: 1.0,
                    seed: None,
                },
                engram_version: "0.1.0".into(),
            },
            checkpoint: vec![1, 2, 3, 4, 5],
        }
    }

    #[test]
    fn a_bundle_round_trips_through_its_bytes() {
        let b = bundle();
        let bytes = b.to_bytes();
        assert_eq!(&bytes[..8], BUNDLE_MAGIC);
        assert_eq!(Bundle::from_bytes(&bytes, Path::new("b")).unwrap(), b);
        assert_eq!(bytes, b.to_bytes(), "the same bundle gives the same bytes");
    }

    #[test]
    fn a_flipped_bit_or_a_cut_is_an_error_naming_the_file() {
        let bytes = bundle().to_bytes();
        for cut in [0, 7, 20, bytes.len() - 1] {
            let e = Bundle::from_bytes(&bytes[..cut], Path::new("x.bundle")).unwrap_err();
            assert!(e.to_string().contains("x.bundle"), "{e}");
        }
        let mut flipped = bytes.clone();
        flipped[30] ^= 0x10;
        let e = Bundle::from_bytes(&flipped, Path::new("x.bundle")).unwrap_err();
        assert!(e.to_string().contains("CRC"), "{e}");
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..200)) {
            let _ = Bundle::from_bytes(&bytes, Path::new("p"));
            let mut framed = BUNDLE_MAGIC.to_vec();
            framed.extend_from_slice(&bytes);
            let _ = Bundle::from_bytes(&framed, Path::new("p"));
        }
    }

    #[test]
    fn a_format_1_bundle_loads_as_the_t_mazes_with_its_new_turns_as_switches() {
        let b = bundle();
        let mut manifest: serde_json::Value = serde_json::to_value(&b.manifest).unwrap();
        let m = manifest.as_object_mut().unwrap();
        m.remove("task");
        let at = m.remove("new_switches_at").unwrap();
        m.insert("new_turns_at".into(), at);
        let manifest = serde_json::to_vec_pretty(&manifest).unwrap();
        let mut old = Vec::new();
        old.extend_from_slice(BUNDLE_MAGIC);
        old.extend_from_slice(&1u32.to_le_bytes());
        old.extend_from_slice(&(manifest.len() as u32).to_le_bytes());
        old.extend_from_slice(&manifest);
        old.extend_from_slice(&(b.checkpoint.len() as u64).to_le_bytes());
        old.extend_from_slice(&b.checkpoint);
        let crc = crc32fast::hash(&old);
        old.extend_from_slice(&crc.to_le_bytes());
        let read = Bundle::from_bytes(&old, Path::new("old")).unwrap();
        assert_eq!(read.manifest.task, "tmaze");
        assert_eq!(read.manifest.new_switches_at, b.manifest.new_switches_at);
        // A version from the future is refused, naming the versions this engram reads.
        old[8..12].copy_from_slice(&9u32.to_le_bytes());
        let body = old.len() - 4;
        let crc = crc32fast::hash(&old[..body]);
        old[body..].copy_from_slice(&crc.to_le_bytes());
        let e = Bundle::from_bytes(&old, Path::new("new"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("format version 9"), "{e}");
    }

    #[test]
    fn the_origin_is_in_the_manifest_and_a_bundle_without_it_still_loads() {
        let mut b = bundle();
        let text = String::from_utf8(b.to_bytes())
            .unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned());
        assert!(
            text.contains(r#""origin": {"#) && text.contains(r#""file": "/opt/engram/"#),
            "{text}"
        );
        b.manifest.learner.origin = Some(LearnerOrigin::BuiltIn);
        let bytes = b.to_bytes();
        assert!(String::from_utf8_lossy(&bytes).contains(r#""origin": "built-in""#));
        assert_eq!(Bundle::from_bytes(&bytes, Path::new("b")).unwrap(), b);
        // A bundle of before: no `origin` key at all, the same format version.
        b.manifest.learner.origin = None;
        let old = b.to_bytes();
        assert!(!String::from_utf8_lossy(&old).contains("origin"));
        assert_eq!(
            u32::from_le_bytes(old[8..12].try_into().unwrap()),
            BUNDLE_VERSION
        );
        assert_eq!(Bundle::from_bytes(&old, Path::new("b")).unwrap(), b);
        // An engram of before reads the new key's learner (LearnerIdentity allows unknown keys).
        #[derive(Deserialize)]
        #[allow(dead_code)]
        struct OldIdentity {
            name: String,
            version: String,
            abi_version: u32,
        }
        let new = serde_json::to_string(&bundle().manifest.learner).unwrap();
        assert!(serde_json::from_str::<OldIdentity>(&new).is_ok(), "{new}");
    }

    /// A learner that does nothing, under other names and versions than the real one.
    struct Nothing;

    impl engram_plugin::Learner for Nothing {
        fn new(_: &LearnerSpec, _: &str) -> Result<Self, engram_plugin::LearnerError> {
            Ok(Nothing)
        }
        fn begin_episode(&mut self) {}
        fn action_values(
            &mut self,
            _: &engram_plugin::Observation<'_>,
            _: u32,
            _: &mut [f32],
        ) -> Result<(), engram_plugin::LearnerError> {
            Ok(())
        }
        fn learn(
            &mut self,
            _: &engram_plugin::Transition<'_>,
            _: &mut [f32],
        ) -> Result<f32, engram_plugin::LearnerError> {
            Ok(0.0)
        }
        fn save(&self) -> Result<Vec<u8>, engram_plugin::LearnerError> {
            Ok(Vec::new())
        }
        fn load(&mut self, _: &[u8]) -> Result<(), engram_plugin::LearnerError> {
            Ok(())
        }
    }

    mod other {
        engram_plugin::learner_vtable!(
            super::Nothing,
            name = "other",
            version = "2.0.0",
            description = "another learner",
            max_actions = 3,
        );
    }

    mod newer {
        engram_plugin::learner_vtable!(
            super::Nothing,
            name = "rl-lstm",
            version = "9.9.9",
            description = "another version of the bundle's learner",
            max_actions = 3,
        );
    }

    fn plugin(vtable: &'static engram_plugin::abi::EngramPluginVTable, at: &str) -> LearnerPlugin {
        // SAFETY: a static vtable of this test binary.
        unsafe { LearnerPlugin::from_vtable(vtable, Path::new(at)) }.unwrap()
    }

    const RECORDED: &str = "/opt/engram/libengram_rl_lstm_plugin.so";

    /// `bundle()` with the real rl-lstm's identity, recorded as the file [`RECORDED`].
    fn rl_bundle() -> Bundle {
        let mut b = bundle();
        let real = plugin(engram_rl_lstm::engram_learner_vtable(), RECORDED);
        b.manifest.learner = LearnerIdentity::of(real.info());
        b
    }

    fn not_found() -> OnSearchPath {
        OnSearchPath::NotFound {
            available: vec!["memoryless".into()],
            rejected: vec![],
        }
    }

    fn dirs() -> Vec<PathBuf> {
        vec![PathBuf::from("/a/plugins"), PathBuf::from("/b/plugins")]
    }

    fn choose(
        b: &Bundle,
        on_path: OnSearchPath,
        recorded: impl FnOnce() -> AtRecordedFile,
    ) -> Result<FoundLearner, String> {
        let mut opened = None;
        let r = b.choose_learner(&dirs(), Path::new("p.bundle"), on_path, |p| {
            opened = Some(p.to_owned());
            recorded()
        });
        if let Some(p) = opened {
            assert_eq!(p, Path::new(RECORDED), "only the recorded file is opened");
        }
        r.map_err(|e| e.to_string())
    }

    #[test]
    fn the_origin_of_a_plugin_is_built_in_or_its_absolute_file() {
        let builtin = plugin(
            engram_rl_lstm::engram_learner_vtable(),
            engram_plugin::BUILTIN_ORIGIN,
        );
        assert_eq!(
            LearnerOrigin::of(builtin.info()),
            Some(LearnerOrigin::BuiltIn)
        );
        let file = plugin(engram_rl_lstm::engram_learner_vtable(), RECORDED);
        assert_eq!(
            LearnerOrigin::of(file.info()),
            Some(LearnerOrigin::File(RECORDED.into()))
        );
        let relative = plugin(engram_rl_lstm::engram_learner_vtable(), "lib/libx.so");
        match LearnerOrigin::of(relative.info()) {
            Some(LearnerOrigin::File(p)) => assert!(p.is_absolute() && p.ends_with("lib/libx.so")),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn the_search_path_comes_first_and_the_recorded_file_is_then_not_opened() {
        let b = rl_bundle();
        let builtin = plugin(
            engram_rl_lstm::engram_learner_vtable(),
            engram_plugin::BUILTIN_ORIGIN,
        );
        let never = || -> AtRecordedFile { panic!("the recorded file was opened") };
        let found = choose(&b, OnSearchPath::Found(builtin), never).unwrap();
        assert_eq!(found.source, LearnerSource::BuiltIn);
        let v = &b.manifest.learner.version;
        assert_eq!(found.to_string(), format!("learner rl-lstm {v} (built-in)"));
        let file = plugin(
            engram_rl_lstm::engram_learner_vtable(),
            "/a/plugins/librl.so",
        );
        let found = choose(&b, OnSearchPath::Found(file), never).unwrap();
        assert_eq!(
            found.to_string(),
            format!("learner rl-lstm {v} from /a/plugins/librl.so (on the plugin search path)")
        );
    }

    #[test]
    fn the_recorded_file_is_used_when_it_holds_the_same_learner() {
        let b = rl_bundle();
        let v = b.manifest.learner.version.clone();
        let recorded =
            || AtRecordedFile::Holds(plugin(engram_rl_lstm::engram_learner_vtable(), RECORDED));
        let found = choose(&b, not_found(), recorded).unwrap();
        assert_eq!(found.source, LearnerSource::Recorded(RECORDED.into()));
        assert_eq!(
            found.to_string(),
            format!("learner rl-lstm {v} from {RECORDED} (recorded in the bundle)")
        );
        // Also when the search path has another version of it.
        let newer = plugin(newer::engram_learner_vtable(), "/a/plugins/librl9.so");
        let recorded =
            || AtRecordedFile::Holds(plugin(engram_rl_lstm::engram_learner_vtable(), RECORDED));
        let found = choose(&b, OnSearchPath::Found(newer), recorded).unwrap();
        assert_eq!(found.source, LearnerSource::Recorded(RECORDED.into()));
    }

    #[test]
    fn a_recorded_file_holding_another_learner_or_version_is_refused_naming_both() {
        let b = rl_bundle();
        let v = b.manifest.learner.version.clone();
        let e = choose(&b, not_found(), || {
            AtRecordedFile::Holds(plugin(other::engram_learner_vtable(), RECORDED))
        })
        .unwrap_err();
        for needle in [
            format!("trained with learner `rl-lstm` {v} (ABI 1)"),
            format!("{RECORDED}, now holds learner `other` 2.0.0 (ABI 1)"),
            "refused".into(),
            "--plugin-path DIR".into(),
        ] {
            assert!(e.contains(&needle), "`{needle}` not in: {e}");
        }
        let e = choose(&b, not_found(), || {
            AtRecordedFile::Holds(plugin(newer::engram_learner_vtable(), RECORDED))
        })
        .unwrap_err();
        assert!(
            e.contains("now holds learner `rl-lstm` 9.9.9 (ABI 1)"),
            "{e}"
        );
        assert!(e.contains(&format!("`rl-lstm` {v} (ABI 1)")), "{e}");
        let e = choose(&b, not_found(), || {
            AtRecordedFile::Unloadable("plugin X has ABI version 2, this host needs 1".into())
        })
        .unwrap_err();
        assert!(
            e.contains("cannot be used: plugin X has ABI version 2"),
            "{e}"
        );
    }

    #[test]
    fn nothing_found_names_the_dirs_the_recorded_file_why_and_the_flag_to_add() {
        let b = rl_bundle();
        let v = b.manifest.learner.version.clone();
        let e = choose(&b, not_found(), || AtRecordedFile::Missing).unwrap_err();
        for needle in [
            "policy bundle p.bundle was trained with learner `rl-lstm`",
            "the built-ins, then /a/plugins, /b/plugins) has no learner `rl-lstm` (found: memoryless)",
            &format!("the file recorded in the bundle, {RECORDED}, is missing"),
            &format!("a plugin file of `rl-lstm` {v} with --plugin-path DIR"),
        ] {
            assert!(e.contains(needle), "`{needle}` not in: {e}");
        }
        // Another version on the search path is named, not used.
        let newer = plugin(newer::engram_learner_vtable(), "/a/plugins/librl9.so");
        let e = choose(&b, OnSearchPath::Found(newer), || AtRecordedFile::Missing).unwrap_err();
        assert!(
            e.contains("has `rl-lstm` 9.9.9 (ABI 1) at /a/plugins/librl9.so, not this bundle's"),
            "{e}"
        );
        // A built-in's bundle and a bundle of before the origin was recorded open no file.
        let mut builtin = rl_bundle();
        builtin.manifest.learner.origin = Some(LearnerOrigin::BuiltIn);
        let never = || -> AtRecordedFile { panic!("opened") };
        let e = choose(&builtin, not_found(), never).unwrap_err();
        assert!(
            e.contains("built into the engram 0.1.0 that trained it"),
            "{e}"
        );
        let mut old = rl_bundle();
        old.manifest.learner.origin = None;
        let e = choose(&old, not_found(), never).unwrap_err();
        assert!(e.contains("the bundle records no file"), "{e}");
    }
}
