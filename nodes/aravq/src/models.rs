//! [`ModelSet`]: ARAVQ's model vectors, stored contiguously, saved and loaded as JSON.
//!
//! File format (JSON, one vector per line so small sets diff well):
//! ```text
//! {"format":"engram-aravq-models","version":1,"dim":2,"vectors":[
//! [0.1,0.9],
//! [0.8,0.2]
//! ]}
//! ```

use std::path::Path;

use serde::Deserialize;

use crate::AravqError;

/// The `format` tag of a model-vector file.
pub const MODELS_FORMAT: &str = "engram-aravq-models";
/// The `version` of the model-vector file format this crate writes and reads.
pub const MODELS_VERSION: u32 = 1;

/// A set of model vectors of one dimension, in scaled input units, stored contiguously
/// (`len() * dim()` floats) so the winner search walks one slice. Every value is finite.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSet {
    dim: usize,
    vectors: Vec<f32>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    format: String,
    version: u32,
    dim: usize,
    vectors: Vec<Vec<f32>>,
}

fn bad(source_name: &str, reason: String) -> AravqError {
    AravqError::InvalidModels {
        source_name: source_name.to_string(),
        reason,
    }
}

impl ModelSet {
    /// An empty set for `dim`-component vectors.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            vectors: Vec::new(),
        }
    }

    /// A set from one `Vec` per model vector; checks `dim ≥ 1`, every length and finiteness.
    pub fn from_vectors(dim: usize, vectors: &[Vec<f32>]) -> Result<Self, AravqError> {
        Self::build(dim, vectors, "vectors")
    }

    /// A set from `len * dim` contiguous floats; checks `dim ≥ 1`, the length and finiteness.
    pub fn from_flat(dim: usize, flat: Vec<f32>) -> Result<Self, AravqError> {
        if dim == 0 {
            return Err(bad("vectors", "dim is 0, expected ≥ 1".into()));
        }
        if flat.len() % dim != 0 {
            return Err(bad(
                "vectors",
                format!("{} floats is not a multiple of dim {dim}", flat.len()),
            ));
        }
        let set = Self { dim, vectors: flat };
        set.check_finite("vectors")?;
        Ok(set)
    }

    fn build(dim: usize, vectors: &[Vec<f32>], source_name: &str) -> Result<Self, AravqError> {
        if dim == 0 {
            return Err(bad(source_name, "dim is 0, expected ≥ 1".into()));
        }
        let mut flat = Vec::with_capacity(vectors.len() * dim);
        for (i, v) in vectors.iter().enumerate() {
            if v.len() != dim {
                return Err(bad(
                    source_name,
                    format!(
                        "model vector {i} has {} components, expected dim {dim}",
                        v.len()
                    ),
                ));
            }
            flat.extend_from_slice(v);
        }
        let set = Self { dim, vectors: flat };
        set.check_finite(source_name)?;
        Ok(set)
    }

    fn check_finite(&self, source_name: &str) -> Result<(), AravqError> {
        if let Some(pos) = self.vectors.iter().position(|x| !x.is_finite()) {
            return Err(bad(
                source_name,
                format!(
                    "model vector {} component {} is {} (must be finite)",
                    pos / self.dim,
                    pos % self.dim,
                    self.vectors[pos]
                ),
            ));
        }
        Ok(())
    }

    /// Components per vector.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Number of model vectors.
    pub fn len(&self) -> usize {
        self.vectors.len() / self.dim.max(1)
    }

    /// True when the set holds no model vector.
    pub fn is_empty(&self) -> bool {
        self.vectors.is_empty()
    }

    /// Model vector `i`, or `None` past the end.
    pub fn get(&self, i: usize) -> Option<&[f32]> {
        self.vectors.get(i * self.dim..(i + 1) * self.dim)
    }

    /// The model vectors in allocation order.
    pub fn iter(&self) -> std::slice::ChunksExact<'_, f32> {
        self.vectors.chunks_exact(self.dim.max(1))
    }

    /// All components, vector after vector (`len() * dim()` floats).
    pub fn as_flat(&self) -> &[f32] {
        &self.vectors
    }

    pub(crate) fn push(&mut self, v: &[f32]) {
        debug_assert_eq!(v.len(), self.dim);
        self.vectors.extend_from_slice(v);
    }

    pub(crate) fn get_mut(&mut self, i: usize) -> &mut [f32] {
        &mut self.vectors[i * self.dim..(i + 1) * self.dim]
    }

    /// The set as the JSON bytes [`ModelSet::save`] writes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = format!(
            "{{\"format\":\"{MODELS_FORMAT}\",\"version\":{MODELS_VERSION},\"dim\":{},\"vectors\":[",
            self.dim
        );
        for (i, v) in self.iter().enumerate() {
            out.push_str(if i == 0 { "\n" } else { ",\n" });
            // Values are finite (an invariant), so serde_json never writes `null` here.
            out.push_str(&serde_json::to_string(v).expect("finite f32 slice serializes"));
        }
        out.push_str("\n]}\n");
        out.into_bytes()
    }

    /// Parses the JSON [`ModelSet::to_bytes`] writes; checks the format tag, version, dim,
    /// every vector's length and finiteness.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, AravqError> {
        Self::parse(bytes, "bytes")
    }

    fn parse(bytes: &[u8], source_name: &str) -> Result<Self, AravqError> {
        let file: ModelFile = serde_json::from_slice(bytes).map_err(|source| AravqError::Json {
            source_name: source_name.to_string(),
            source,
        })?;
        if file.format != MODELS_FORMAT {
            return Err(bad(
                source_name,
                format!("format is {:?}, expected {MODELS_FORMAT:?}", file.format),
            ));
        }
        if file.version != MODELS_VERSION {
            return Err(bad(
                source_name,
                format!("version is {}, expected {MODELS_VERSION}", file.version),
            ));
        }
        Self::build(file.dim, &file.vectors, source_name)
    }

    /// Writes the set as JSON to `path` (through a temporary file beside it, renamed into
    /// place, so a crash never leaves half a file).
    pub fn save(&self, path: &Path) -> Result<(), AravqError> {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = std::path::PathBuf::from(tmp);
        let io = |source| AravqError::Io {
            action: "writing",
            path: path.to_path_buf(),
            source,
        };
        std::fs::write(&tmp, self.to_bytes()).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Reads a set [`ModelSet::save`] wrote; errors name the file.
    pub fn load(path: &Path) -> Result<Self, AravqError> {
        let bytes = std::fs::read(path).map_err(|source| AravqError::Io {
            action: "reading",
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&bytes, &path.display().to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_round_trip_is_exact() {
        let set =
            ModelSet::from_vectors(3, &[vec![0.1, 0.2, 0.3], vec![1e-7, -4.5, 1e20]]).unwrap();
        let back = ModelSet::from_bytes(&set.to_bytes()).unwrap();
        assert_eq!(back, set);
        assert_eq!(back.get(1), Some(&[1e-7, -4.5, 1e20][..]));
        assert_eq!(back.get(2), None);
        let empty = ModelSet::new(4);
        assert_eq!(ModelSet::from_bytes(&empty.to_bytes()).unwrap(), empty);
    }

    #[test]
    fn file_round_trip_and_errors_name_the_file() {
        let dir = tempfile::TempDir::new().unwrap();
        let p = dir.path().join("models.json");
        let set = ModelSet::from_flat(2, vec![0.5, 0.25, 1.0, 0.0]).unwrap();
        set.save(&p).unwrap();
        assert_eq!(ModelSet::load(&p).unwrap(), set);

        // The error of loading `json` from the file.
        let load_err = |json: &[u8]| {
            std::fs::write(&p, json).unwrap();
            ModelSet::load(&p).unwrap_err().to_string()
        };
        let e = load_err(
            br#"{"format":"engram-aravq-models","version":1,"dim":2,"vectors":[[1,2],[3]]}"#,
        );
        assert!(e.contains(&p.display().to_string()), "{e}");
        assert!(
            e.contains("model vector 1 has 1 components, expected dim 2"),
            "{e}"
        );

        let e = load_err(
            br#"{"format":"engram-aravq-models","version":1,"dim":2,"vectors":[[1,null]]}"#,
        );
        assert!(
            e.contains(&p.display().to_string()) && e.contains("null"),
            "{e}"
        );

        let e =
            load_err(br#"{"format":"engram-aravq-models","version":1,"dim":1,"vectors":[[1e39]]}"#);
        assert!(e.contains("component 0 is inf"), "{e}");

        let e = load_err(br#"{"format":"other","version":1,"dim":1,"vectors":[]}"#);
        assert!(e.contains("format is \"other\""), "{e}");

        let e = load_err(br#"{"format":"engram-aravq-models","version":1,"dim":0,"vectors":[]}"#);
        assert!(e.contains("dim is 0"), "{e}");

        let missing = dir.path().join("missing.json");
        let e = ModelSet::load(&missing).unwrap_err().to_string();
        assert!(
            e.starts_with("reading ") && e.contains("missing.json"),
            "{e}"
        );
    }

    #[test]
    fn constructors_reject_bad_input() {
        assert!(ModelSet::from_flat(2, vec![1.0, 2.0, 3.0]).is_err());
        assert!(ModelSet::from_flat(0, vec![]).is_err());
        let e = ModelSet::from_flat(2, vec![1.0, f32::NAN])
            .unwrap_err()
            .to_string();
        assert!(e.contains("model vector 0 component 1 is NaN"), "{e}");
        assert!(ModelSet::from_vectors(2, &[vec![1.0]]).is_err());
    }
}
