//! The `denmpc` command as a user runs it: output formats, files, exit codes.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use denmpc_problems::scenarios;

fn denmpc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_denmpc"))
        .args(args)
        .output()
        .expect("the denmpc binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fresh directory under the system's temporary directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("denmpc-cli-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("temporary directory");
        Self(p)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn list_prints_every_scenario_with_its_section() {
    let o = denmpc(&["list"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    let all = scenarios::all();
    assert_eq!(lines.len(), all.len(), "one line per scenario:\n{out}");
    for (line, s) in lines.iter().zip(&all) {
        let mut words = line.split_whitespace();
        assert_eq!(words.next(), Some(s.id), "{line}");
        assert_eq!(
            words.next(),
            Some(format!("§{}", s.section).as_str()),
            "{line}"
        );
        assert!(line.contains(s.title), "{line}");
    }
}

#[test]
fn run_writes_csv_files_and_svg_plots() {
    let dir = TempDir::new("run");
    let out_dir = dir.path().join("out");
    let o = denmpc(&[
        "run",
        "benchmark-physical",
        "--duration",
        "2",
        "--out",
        out_dir.to_str().expect("utf-8 path"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for want in [
        "check: ",
        "update time: mean",
        "p50",
        "p99",
        "max",
        "allocations per update: 0",
        "0 recovered, 0 refused",
        "files in ",
    ] {
        assert!(out.contains(want), "summary lacks `{want}`:\n{out}");
    }

    // One CSV per run with time, states, controls, ||F||, iterations and update time.
    for (run, rows) in [("dt-0.1", 20), ("dt-0.01", 200)] {
        let csv = std::fs::read_to_string(out_dir.join(format!("{run}.csv")))
            .unwrap_or_else(|e| panic!("{run}.csv: {e}"));
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().expect("header").split(',').collect();
        assert_eq!(header[0], "t");
        for col in [
            "quadrotor.x",
            "quadrotor.yaw",
            "quadrotor.thrust",
            "f_norm",
            "gmres_iterations",
            "update_us",
        ] {
            assert!(
                header.iter().any(|h| h.starts_with(col)),
                "{run}.csv has no column {col}: {header:?}"
            );
        }
        assert_eq!(lines.count(), rows, "{run}.csv rows");
    }

    // Each run's report: states and controls (one panel per unit), residual, update times,
    // summary; every file listed.
    let svgs: Vec<PathBuf> = std::fs::read_dir(&out_dir)
        .expect("output directory")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "svg"))
        .collect();
    for run in ["dt-0.1", "dt-0.01"] {
        for plot in [
            "quadrotor-states",
            "quadrotor-controls",
            "xy-path",
            "optimality-residual",
            "computation-time",
        ] {
            let p = out_dir.join(format!("{run}-{plot}.svg"));
            assert!(svgs.contains(&p), "{} missing: {svgs:?}", p.display());
        }
        assert!(out_dir.join(format!("{run}-summary.txt")).exists());
    }
    for p in &svgs {
        let svg = std::fs::read_to_string(p).expect("readable");
        assert!(svg.contains("<svg"), "{}", p.display());
        assert!(svg.contains("<polyline"), "{} has no line", p.display());
        assert!(out.contains(p.file_name().unwrap().to_str().unwrap()));
    }
    let states =
        std::fs::read_to_string(out_dir.join("dt-0.01-quadrotor-states.svg")).expect("readable");
    for unit in ["[m]", "[m/s]", "[rad]", "[rad/s]"] {
        assert!(states.contains(unit), "states plot has an axis {unit}");
    }
    let time_plot =
        std::fs::read_to_string(out_dir.join("dt-0.01-computation-time.svg")).expect("readable");
    assert!(
        time_plot.contains("update time [ms] (log)"),
        "time plot in ms, log axis"
    );
    assert!(
        time_plot.contains("t_c = dt = 10 ms"),
        "sampling time reference"
    );
}

#[test]
fn unknown_scenario_is_one_line_and_a_failure() {
    for args in [
        &["run", "no-such-scenario"][..],
        &["check", "no-such-scenario"],
        &["bench", "no-such-scenario"],
    ] {
        let o = denmpc(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        let err = stderr(&o);
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains("no-such-scenario"), "{err}");
        assert!(stdout(&o).is_empty(), "{args:?}");
    }
}

#[test]
fn bad_flags_and_directories_fail() {
    let o = denmpc(&["run", "benchmark-physical", "--bogus"]);
    assert!(!o.status.success());
    let o = denmpc(&["run", "benchmark-physical", "--duration", "-1"]);
    assert!(!o.status.success());
    let o = denmpc(&["run", "benchmark-physical", "--solver", "newton"]);
    assert!(!o.status.success());

    // A directory below a regular file cannot be created.
    let dir = TempDir::new("unwritable");
    let file = dir.path().join("file");
    std::fs::write(&file, "x").expect("file");
    let out = file.join("sub");
    let o = denmpc(&["run", "benchmark-physical", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("cannot write to output directory"), "{err}");
}

/// The value of `"key":` in a flat JSON object line (up to the next `,` or `}`).
fn json_value<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let pat = format!("\"{key}\":");
    let start = line.find(&pat)? + pat.len();
    let rest = &line[start..];
    let end = if let Some(quoted) = rest.strip_prefix('"') {
        quoted.find('"')? + 2
    } else {
        rest.find([',', '}'])?
    };
    Some(&rest[..end])
}

const KEYS: [&str; 12] = [
    "scenario",
    "solver",
    "composition",
    "agents",
    "N",
    "kmax",
    "updates",
    "mean_us",
    "p50_us",
    "p99_us",
    "max_us",
    "allocs_per_update",
];

fn check_json_lines(out: &str, expect_lines: usize) -> Vec<String> {
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), expect_lines, "{out}");
    for line in &lines {
        assert!(line.starts_with('{') && line.ends_with('}'), "{line}");
        for k in KEYS {
            let v = json_value(line, k).unwrap_or_else(|| panic!("no key {k}: {line}"));
            if !["scenario", "solver", "composition"].contains(&k) {
                let x: f64 = v
                    .parse()
                    .unwrap_or_else(|_| panic!("{k} = {v} is no number"));
                assert!(x >= 0.0, "{k} = {x}");
            }
        }
    }
    lines
        .iter()
        .map(|l| json_value(l, "composition").unwrap().to_owned())
        .collect()
}

#[test]
fn bench_json_lines_have_the_keys() {
    let o = denmpc(&["bench", "benchmark-physical", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let comps = check_json_lines(&stdout(&o), 2);
    assert_eq!(comps, ["\"modular\"", "\"modular\""]);

    let o = denmpc(&[
        "bench",
        "formation-fixed-vs-modular",
        "--json",
        "--repeat",
        "1",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let comps = check_json_lines(&out, 2);
    assert_eq!(comps, ["\"fixed\"", "\"modular\""]);
    assert!(out.contains("\"ratio_mean\":"), "{out}");
}

#[test]
fn check_ends_with_the_counts() {
    let o = denmpc(&["check", "benchmark-physical"]);
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert_eq!(lines[0], "PASS benchmark-physical");
    assert_eq!(lines[1], "1 passed, 0 failed");
    assert!(o.status.success());
}

/// The first line of stderr, for one-line usage errors.
fn first_err_line(o: &Output) -> String {
    stderr(o).lines().next().unwrap_or("").to_owned()
}

#[test]
fn usage_errors_say_what_is_wrong() {
    // A negative duration is a value, not an option: no "use '-- -1'" tip.
    let o = denmpc(&["run", "benchmark-physical", "--duration", "-1"]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("the duration must be positive and finite, got -1"),
        "{err}"
    );
    assert!(!err.contains("-- -1"), "{err}");

    let o = denmpc(&["bench", "benchmark-physical", "--repeat", "0"]);
    assert!(!o.status.success());
    let err = first_err_line(&o);
    assert!(
        err.contains("the number of repetitions must be at least 1, got 0"),
        "{err}"
    );
    assert!(!err.contains("18446744073709551615"), "{err}");

    // `--out` naming a file.
    let dir = TempDir::new("out-file");
    let file = dir.path().join("results.txt");
    std::fs::write(&file, "x").expect("file");
    let o = denmpc(&["run", "benchmark-physical", "--out", file.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = stderr(&o);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("names a file; give a directory"), "{err}");
    assert!(!err.contains("os error"), "{err}");
    assert!(stdout(&o).is_empty(), "nothing ran");
}

#[test]
fn unknown_names_get_a_suggestion() {
    for (args, want) in [
        (&["run", "colision-avoidance"][..], "collision-avoidance"),
        (&["run", "collision"], "collision-avoidance"),
        (&["check", "pose-tracking-ardron"], "pose-tracking-ardrone"),
        (&["bench", "scalng"], "scaling"),
    ] {
        let o = denmpc(args);
        assert!(!o.status.success(), "{args:?}");
        let err = stderr(&o);
        assert!(
            err.contains(&format!("did you mean `{want}`?")),
            "{args:?}: {err}"
        );
    }
    let o = denmpc(&["run", "zzzz"]);
    assert!(!stderr(&o).contains("did you mean"), "{}", stderr(&o));
}

#[test]
fn a_check_under_other_options_says_it_assumes_the_defaults() {
    let dir = TempDir::new("cgmres");
    let o = denmpc(&[
        "run",
        "benchmark-physical",
        "--duration",
        "1",
        "--solver",
        "cgmres",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    // 1 s is shorter than the check needs: it fails, and says it is made for the defaults.
    assert!(out.contains("check: FAILED"), "{out}");
    assert!(
        out.contains("note: the checks hold for the default options")
            && out.contains("this run used --solver cgmres --duration 1"),
        "{out}"
    );
    // The defaults pass without the note.
    let dir = TempDir::new("defaults");
    let o = denmpc(&[
        "run",
        "benchmark-physical",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    let out = stdout(&o);
    assert!(out.contains("check: PASSED"), "{out}");
    assert!(!out.contains("note: the checks hold"), "{out}");
}
