//! An `iceoryx2.toml` for iceoryx2's own tools (`iox2 service list|hz|subscribe`, `iox2 node
//! list`), so they see a running pipeline's services.
//!
//! engram does not use iceoryx2's defaults: every file of a pipeline lives under the per-user
//! runtime directory (iceoryx2's *root path*, `/tmp/engram-<uid>/`) and starts with the prefix
//! `engram_<pipeline>_U<uid>_` ([`crate::iceoryx2_config`]). iceoryx2's CLI reads its config
//! from `./config/iceoryx2.toml` (the directory it runs in), then
//! `~/.config/iceoryx2/iceoryx2.toml`, then `/etc/iceoryx2/iceoryx2.toml`; with iceoryx2's
//! defaults (root `/tmp/iceoryx2/`, prefix `iox2_`) it finds none of engram's services.
//! [`iceoryx2_toml`] writes engram's config of a pipeline in iceoryx2's own file format (its
//! serde representation, so every field means exactly what engram's processes use).

use crate::error::BusError;

/// The `iceoryx2.toml` text of `pipeline` for this user: the whole iceoryx2 config engram's
/// processes of that pipeline use, after a comment that says where to put it. Creates the
/// runtime directory if it is missing (as [`crate::iceoryx2_config`] does).
pub fn iceoryx2_toml(pipeline: &str) -> Result<String, BusError> {
    let config = crate::iceoryx2_config(pipeline)?;
    let body = toml::to_string(&config).map_err(|e| BusError::InvalidName {
        name: pipeline.to_string(),
        reason: format!("its iceoryx2 config does not serialize as TOML: {e}"),
        source: None,
    })?;
    Ok(format!(
        "# iceoryx2 config of engram pipeline `{pipeline}` (user {uid}), written by\n\
         # `engram iox2-config --pipeline {pipeline}`. iceoryx2's tools read ./config/iceoryx2.toml\n\
         # of the directory they run in (then ~/.config/iceoryx2/iceoryx2.toml):\n\
         #   mkdir -p config && engram iox2-config --pipeline {pipeline} > config/iceoryx2.toml\n\
         #   iox2 service list            # engram/{pipeline}/<topic>, publish-subscribe and event\n\
         #   iox2 service hz engram/{pipeline}/sensors\n\
         # What matters: global.root-path (engram's runtime directory) and global.prefix.\n\n\
         {body}",
        uid = crate::runtime::uid()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iceoryx2_reads_the_file_back_as_exactly_the_config_engram_uses() {
        let text = iceoryx2_toml("tmaze").unwrap();
        let dir = tempfile::TempDir::with_prefix("engram-iox2-toml-").unwrap();
        let file = dir.path().join("iceoryx2.toml");
        std::fs::write(&file, &text).unwrap();
        // iceoryx2's own loader, the one its CLI uses through `Config::global_config`.
        use iceoryx2::prelude::SemanticString;
        let path = iceoryx2::prelude::FilePath::new(file.to_str().unwrap().as_bytes()).unwrap();
        let read = iceoryx2::config::Config::from_file(&path).unwrap();
        let expected = crate::iceoryx2_config("tmaze").unwrap();
        assert_eq!(read, expected);
        assert_eq!(
            read.global.prefix.to_string(),
            crate::file_prefix("tmaze"),
            "{text}"
        );
        assert_ne!(read, iceoryx2::config::Config::default());
    }

    #[test]
    fn the_file_names_the_pipeline_and_its_prefix() {
        let text = iceoryx2_toml("lab-2").unwrap();
        assert!(text.starts_with("# iceoryx2 config of engram pipeline `lab-2`"));
        assert!(text.contains(&format!("prefix = \"{}\"", crate::file_prefix("lab-2"))));
        assert!(text.contains("iox2 service hz engram/lab-2/sensors"));
    }

    #[test]
    fn a_bad_pipeline_name_is_refused_with_the_rule() {
        let e = iceoryx2_toml("Bad Name").unwrap_err().to_string();
        assert!(
            e.contains("`Bad Name`") && e.contains("1-32 characters"),
            "{e}"
        );
    }
}
