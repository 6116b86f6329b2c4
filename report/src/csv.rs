//! CSV text: named columns over a time (or step) axis, fields quoted where they need it.

/// A CSV field, quoted if it holds a comma, quote or line break.
pub fn field(name: &str) -> String {
    if name.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", name.replace('"', "\"\""))
    } else {
        name.to_owned()
    }
}

/// CSV text of named columns on one axis: `t` (or `step` without a time axis), then one
/// column per series; shorter series leave empty cells, the time axis NaN where it is shorter.
pub fn columns(time: Option<&[f64]>, series: &[(&str, &[f64])]) -> String {
    use std::fmt::Write as _;
    let rows = series.iter().map(|s| s.1.len()).max().unwrap_or(0);
    let mut s = String::from(if time.is_some() { "t" } else { "step" });
    for (name, _) in series {
        let _ = write!(s, ",{}", field(name));
    }
    s.push('\n');
    for k in 0..rows {
        match time {
            Some(t) => {
                let _ = write!(s, "{}", t.get(k).copied().unwrap_or(f64::NAN));
            }
            None => {
                let _ = write!(s, "{k}");
            }
        }
        for (_, values) in series {
            s.push(',');
            if let Some(v) = values.get(k) {
                let _ = write!(s, "{v}");
            }
        }
        s.push('\n');
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_pad_shorter_series() {
        let csv = columns(
            Some(&[0.0, 0.1]),
            &[("d12", &[1.0, 2.0]), ("angle, rad", &[0.5])],
        );
        assert_eq!(csv, "t,d12,\"angle, rad\"\n0,1,0.5\n0.1,2,\n");
        let csv = columns(None, &[("angle, rad", &[0.5])]);
        assert_eq!(csv, "step,\"angle, rad\"\n0,0.5\n");
    }
}
