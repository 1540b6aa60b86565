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
//! The manifest holds no time or path, so one seed and the same sessions give the same bytes.

use std::path::{Path, PathBuf};

use engram_aravq::{AravqConfig, ModelSet};
use engram_plugin::{LearnerPlugin, LearnerSpec, LoadedLearner};
use serde::{Deserialize, Serialize};

use crate::dataset::SessionSource;
use crate::TrainError;

/// The file's first bytes.
pub const BUNDLE_MAGIC: &[u8; 8] = b"ENGRAMPB";
/// The bundle format version this crate writes and reads.
pub const BUNDLE_VERSION: u32 = 1;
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
    /// After how many earlier turns a new turn may start (the data's; `None`: anywhere).
    pub new_turns_at: Option<Vec<u32>>,
    /// How training went.
    pub training: TrainingSummary,
    /// The engram version that wrote it.
    pub engram_version: String,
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
        if version != BUNDLE_VERSION {
            return Err(bad(format!(
                "format version {version}, this engram reads version {BUNDLE_VERSION}"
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
        if let Some(at) = &self.manifest.new_turns_at {
            policy = policy.with_new_turns_at(at.clone());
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

    /// Finds the bundle's learner on `search_path` (by name) and loads it, see
    /// [`Bundle::learner`]. The error for a learner that is not found lists what was found and
    /// what was rejected.
    pub fn resolve_learner(
        &self,
        search_path: &[PathBuf],
        origin: &Path,
    ) -> Result<LoadedLearner, TrainError> {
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
        let plugin = engram_plugin::resolve(&want.name, search_path)?;
        self.learner(&plugin, origin)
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
                new_turns_at: Some(vec![0]),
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
}
