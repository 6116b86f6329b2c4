//! What the `denmpc` command reports: run statistics and summaries ([`summary`]), CSV files
//! ([`csv`]), SVG plots ([`plot`]), benchmark measurements and their table or JSON lines
//! ([`mod@bench`]), and the small statistics they share ([`stats`]).
//!
//! The binary (`src/bin/denmpc.rs`) only parses arguments and calls into this module, so that
//! everything it prints or writes can be reused and tested as a library.

pub mod bench;
pub mod csv;
pub mod plot;
pub mod stats;
pub mod summary;

/// A file name stem from a plot title or run label: lower case ASCII letters, digits, `.` and
/// `_` kept, every other run of characters one `-`, no leading or trailing `-` or `.`
/// (`"dt-0.1 quadrotor states"` → `"dt-0.1-quadrotor-states"`); `"plot"` if nothing is left.
pub fn file_stem(title: &str) -> String {
    let mut s = String::with_capacity(title.len());
    for c in title.chars() {
        let c = c.to_ascii_lowercase();
        if c.is_ascii_alphanumeric() || c == '.' || c == '_' {
            s.push(c);
        } else if !s.ends_with('-') {
            s.push('-');
        }
    }
    let s = s.trim_matches(|c| c == '-' || c == '.');
    if s.is_empty() {
        "plot".to_owned()
    } else {
        s.to_owned()
    }
}

/// `stem` made unique among `taken` by a numeric suffix (`name`, `name-2`, `name-3`, ...);
/// the result is added to `taken`.
pub fn unique_stem(stem: String, taken: &mut Vec<String>) -> String {
    let mut candidate = stem.clone();
    let mut k = 2;
    while taken.contains(&candidate) {
        candidate = format!("{stem}-{k}");
        k += 1;
    }
    taken.push(candidate.clone());
    candidate
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_stems_are_sanitized() {
        assert_eq!(
            file_stem("dt-0.1 quadrotor states"),
            "dt-0.1-quadrotor-states"
        );
        assert_eq!(file_stem("  ||F|| / time [ms] "), "f-time-ms");
        assert_eq!(file_stem("../etc/passwd"), "etc-passwd");
        assert_eq!(file_stem("***"), "plot");
        assert_eq!(file_stem("UAV1 xy-Path"), "uav1-xy-path");
    }

    #[test]
    fn stems_are_made_unique() {
        let mut taken = Vec::new();
        assert_eq!(unique_stem("a".into(), &mut taken), "a");
        assert_eq!(unique_stem("a".into(), &mut taken), "a-2");
        assert_eq!(unique_stem("a".into(), &mut taken), "a-3");
        assert_eq!(unique_stem("b".into(), &mut taken), "b");
    }
}
