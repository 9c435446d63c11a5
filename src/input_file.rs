//! Reading the files a user names (the CLI's parameter files and measured spectra) in bounded
//! memory: every file has a size limit, a file, FIFO or device that gives more is refused
//! with a message naming the file, its size (or "more than") and the limit; a UTF-8
//! byte-order mark (Excel's "CSV UTF-8") is dropped; invalid UTF-8 is refused.

use std::io::Read;

/// Largest parameter file [bytes]: a JSON object of the FMU's 11 parameters is well under
/// 1 kB; 1 MiB leaves room for any formatting and comments a tool might add.
pub const MAX_PARAMS_FILE: u64 = 1 << 20;

/// Largest measured spectrum for `fit` [bytes]: a row of 7 numbers is ~150 bytes, so 64 MiB
/// holds ~4e5 frequencies (a fit of 1e3..1e4 points is what measurements give; the fit's cost
/// grows with the rows, its memory with ~100 bytes a row).
pub const MAX_SPECTRUM_FILE: u64 = 64 << 20;

/// The UTF-8 byte-order mark.
const BOM: &str = "\u{feff}";

/// The text of `path` (`what` names it in messages), at most `limit` bytes.
pub fn read_text(path: &str, what: &str, limit: u64) -> Result<String, String> {
    let f = std::fs::File::open(path).map_err(|e| format!("cannot read {what} {path}: {e}"))?;
    let meta = f.metadata().map_err(|e| format!("cannot read {what} {path}: {e}"))?;
    if meta.is_dir() {
        return Err(format!("cannot read {what} {path}: it is a directory"));
    }
    if meta.is_file() && meta.len() > limit {
        return Err(format!("{what} {path} has {} bytes: at most {limit} bytes are read", meta.len()));
    }
    // FIFOs and devices report no size: read at most one byte past the limit
    let mut bytes = Vec::new();
    f.take(limit + 1).read_to_end(&mut bytes).map_err(|e| format!("cannot read {what} {path}: {e}"))?;
    if bytes.len() as u64 > limit {
        return Err(format!("{what} {path} has more than {limit} bytes: at most {limit} bytes are read"));
    }
    let text = String::from_utf8(bytes).map_err(|e| format!("{what} {path} is not UTF-8 text (byte {})", e.utf8_error().valid_up_to()))?;
    Ok(match text.strip_prefix(BOM) {
        Some(t) => t.to_string(),
        None => text,
    })
}

/// The members of a JSON object in the order written, refusing a name given twice (with
/// `serde_json::Value` the last one would win silently).
pub fn json_object_members(text: &str) -> Result<Vec<(String, serde_json::Value)>, String> {
    use serde::de::{Deserializer, MapAccess, Visitor};
    struct Members;
    impl<'de> Visitor<'de> for Members {
        type Value = Vec<(String, serde_json::Value)>;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a JSON object")
        }
        fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
            let mut out: Vec<(String, serde_json::Value)> = Vec::new();
            while let Some((k, v)) = map.next_entry::<String, serde_json::Value>()? {
                if out.iter().any(|(o, _)| *o == k) {
                    return Err(serde::de::Error::custom(format!("{k:?} is given twice")));
                }
                out.push((k, v));
            }
            Ok(out)
        }
    }
    let mut de = serde_json::Deserializer::from_str(text);
    let members = (&mut de).deserialize_map(Members).map_err(|e| e.to_string())?;
    de.end().map_err(|e| e.to_string())?;
    Ok(members)
}
