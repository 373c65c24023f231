//! Files an asset names (a glTF buffer or image, an OBJ's `mtllib` and maps), read only from
//! inside the asset's own folder.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

/// Where file `rel` lies inside `dir`, or None when there is no such file. A path that is
/// absolute, names a scheme or drive, climbs out with `..` or resolves through a link outside
/// `dir` is an error, before anything is opened; `what` names the kind in messages, `name`
/// the asset.
pub fn resolve_inside(name: &str, dir: &Path, rel: &str, what: &str) -> Result<Option<PathBuf>> {
    let path = PathBuf::from(rel);
    let escapes = rel.contains("://")
        || rel.contains(':')
        || rel.starts_with('/')
        || rel.starts_with('\\')
        || path.is_absolute()
        || path.components().any(|c| {
            !matches!(
                c,
                std::path::Component::Normal(_) | std::path::Component::CurDir
            )
        })
        || rel.split(['/', '\\']).any(|p| p == "..");
    if escapes {
        return Err(Error::Input(format!(
            "{name}: {what} \"{rel}\" leaves the asset's folder (only relative paths inside it \
             are read)"
        )));
    }
    // A link inside the folder may still point out of it.
    let (Ok(d), Ok(real)) = (dir.canonicalize(), dir.join(&path).canonicalize()) else {
        return Ok(None);
    };
    if !real.starts_with(&d) {
        return Err(Error::Input(format!(
            "{name}: {what} \"{rel}\" leaves the asset's folder"
        )));
    }
    Ok(Some(real))
}

/// The bytes of file `rel` inside `dir` (`resolve_inside`); a missing file is an error too.
pub fn read_inside(name: &str, dir: &Path, rel: &str, what: &str) -> Result<Vec<u8>> {
    let real = resolve_inside(name, dir, rel, what)?
        .ok_or_else(|| Error::Input(format!("{name}: {what} \"{rel}\": no such file")))?;
    std::fs::read(&real).map_err(|e| Error::Input(format!("{name}: {what} \"{rel}\": {e}")))
}
