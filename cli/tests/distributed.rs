//! `denmpc distributed` as a user runs it: runtime-formation central and distributed (agents
//! on threads over zenoh with the `zenoh` feature, by direct copies without it); the checks
//! pass and the files are written. `.ci/run` runs it with the feature as well.

use std::path::PathBuf;
use std::process::Command;

fn denmpc(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_denmpc"))
        .args(args)
        .output()
        .expect("the denmpc binary runs");
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn distributed_runtime_formation_passes_its_checks_and_writes_the_difference() {
    let dir: PathBuf =
        std::env::temp_dir().join(format!("denmpc-cli-distributed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // The default 30 s (3000 intervals of three agents, about 40 s in a debug build on a
    // loaded machine): the formation check is about the steady state (after 2 s the two
    // formations still differ by about 2 cm, both moving).
    let (ok, out, err) = denmpc(&[
        "distributed",
        "runtime-formation",
        "--out",
        dir.to_str().unwrap(),
    ]);
    eprintln!("{out}{err}");
    assert!(ok, "exit status: {err}");
    let mut items = vec![
        "fixed-time equivalence from the central solution 0.1 s earlier",
        "final formation vs central",
        "closed-loop cost vs central",
        "minimum distance",
        "allocations per update",
    ];
    if cfg!(feature = "zenoh") {
        items.extend(["predictions late or rejected", "zenoh run vs direct copies"]);
    } else {
        assert!(out.contains("needs the `zenoh` feature"), "{out}");
    }
    for item in items {
        // The check's lines, after `check:`.
        let line = out
            .lines()
            .skip_while(|l| !l.starts_with("check:"))
            .find(|l| l.contains(item))
            .unwrap_or_else(|| panic!("no check `{item}` in\n{out}"));
        assert!(line.trim_start().starts_with("ok"), "failed: {line}");
    }
    assert!(out.contains("check: PASSED"), "{out}");
    assert!(
        out.lines().last().is_some_and(|l| l.ends_with(" 0 failed")),
        "{out}"
    );
    assert!(out.contains("central / per agent (means):"), "{out}");
    // The difference over time: 3000 rows, every agent's columns, finite.
    let csv = std::fs::read_to_string(dir.join("runtime-formation-difference.csv")).unwrap();
    let mut lines = csv.lines();
    let header = lines.next().unwrap();
    for col in [
        "t",
        "uav1.distance",
        "uav2.dx",
        "uav3.dz",
        "min_distance.central",
    ] {
        assert!(header.split(',').any(|c| c == col), "{header}");
    }
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 3000, "{header}");
    assert!(
        rows.iter()
            .flat_map(|r| r.split(','))
            .all(|v| v.parse::<f64>().is_ok_and(f64::is_finite)),
        "non-finite values"
    );
    for f in [
        "runtime-formation-position-difference.svg",
        "runtime-formation-equivalence.svg",
        "runtime-formation-central.csv",
        "runtime-formation-distributed.csv",
        "runtime-formation-update-times.csv",
        "runtime-formation-equivalence.csv",
    ] {
        let m = std::fs::metadata(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(m.len() > 100, "{f} is nearly empty");
        assert!(out.contains(f), "{f} not listed");
    }
    let svg =
        std::fs::read_to_string(dir.join("runtime-formation-position-difference.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("uav3"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn unknown_distributed_scenario_gets_a_suggestion() {
    let (ok, out, err) = denmpc(&["distributed", "runtime-formaton"]);
    assert!(!ok);
    assert!(out.is_empty(), "{out}");
    assert!(
        err.contains("unknown scenario `runtime-formaton`; did you mean `runtime-formation`?"),
        "{err}"
    );
    let (ok, _, err) = denmpc(&["distributed", "scaling", "--agents", "1"]);
    assert!(!ok);
    assert!(err.contains("at least 2"), "{err}");
}
