//! The `key=value` command-line arguments of the examples (included by path).

use std::collections::HashMap;

/// The process's `key=value` arguments (others are ignored).
pub fn args() -> HashMap<String, String> {
    std::env::args()
        .skip(1)
        .filter_map(|a| {
            a.split_once('=')
                .map(|(k, v)| (k.to_string(), v.to_string()))
        })
        .collect()
}
