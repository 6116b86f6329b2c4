//! The report of a user's own closed loop: a point mass and an input box of this test's own
//! making (DSL), a target change by an event, an obstacle. Everything a report writes, and
//! the numbers behind the figures.

use std::path::{Path, PathBuf};

use denmpc::Settings;
use denmpc::closed_loop::ClosedLoop;
use denmpc::compose::{AddOptions, Composition};
use denmpc::event::Event;
use denmpc::sim::Plant;
use denmpc_report::figure::{Figure, Stroke};
use denmpc_report::{Report, track_constraint_params, track_targets};

denmpc_macros::agent! {
    /// A planar point mass with velocity damping.
    pub struct Puck {
        state x [m], y [m], vx [m/s], vy [m/s];
        control ax [m/s^2], ay [m/s^2];
        param damping = 0.5;
        param weight_x = [1, 1, 0, 0], weight_u = [0.1, 0.1];
        param x_des = [0; 4], u_des = [0; 2];
        dynamics { x = vx, y = vy, vx = ax - damping * vx, vy = ay - damping * vy }
        stage_cost = quad(states - x_des, weight_x) + quad(controls - u_des, weight_u);
        final_cost = quad(states - x_des, weight_x);
    }
}

denmpc_macros::constraint! {
    /// |a| <= a_max per axis.
    pub struct AccelBox {
        control ax, ay;
        param a_max = 0.8;
        inequality limits: controls * controls <= sq(a_max), barrier(weight = 1e-3);
    }
}

/// A fresh directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("denmpc-report-{name}-{}", std::process::id()));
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

fn settings() -> Settings {
    Settings {
        dt: 0.01,
        horizon: 1.0,
        stages: 10,
        zeta: 20.0,
        kmax: 10,
        ..Settings::default()
    }
}

/// The puck goes to (2, 0), then to (2, 1) from t = 3 s.
fn run(settings: Settings, duration: f64) -> ClosedLoop {
    run_weighted(settings, duration, None)
}

/// [`run`] with other weights `(weight_x, weight_u)`.
fn run_weighted(
    settings: Settings,
    duration: f64,
    weights: Option<([f64; 4], [f64; 2])>,
) -> ClosedLoop {
    let mut c = Composition::new();
    let puck = c
        .add_agent(Box::new(Puck), AddOptions::named("puck"))
        .unwrap();
    if let Some((wx, wu)) = weights {
        c.set_param(puck, "weight_x", &wx).unwrap();
        c.set_param(puck, "weight_u", &wu).unwrap();
    }
    let mut x_des = vec![2.0, 0.0, 0.0, 0.0];
    c.set_param(puck, "x_des", &x_des).unwrap();
    c.add_constraint(Box::new(AccelBox), puck, AddOptions::named("box"))
        .unwrap();
    let plant = Plant::new(Box::new(Puck), &[0.0; 4]).unwrap();
    let mut cl = ClosedLoop::new(c, settings).unwrap();
    cl.add_plant(puck, plant).unwrap();
    x_des[1] = 1.0;
    cl.schedule(
        3.0,
        Event::SetParam {
            target: "puck".into(),
            name: "x_des".into(),
            values: x_des,
        },
    )
    .unwrap();
    assert_eq!(track_targets(&mut cl).unwrap(), 2, "x_des and u_des");
    assert!(track_constraint_params(&mut cl).unwrap() >= 1);
    cl.run(duration).unwrap();
    cl
}

fn figure<'a>(figs: &'a [Figure], title: &str) -> &'a Figure {
    figs.iter()
        .find(|f| f.title == title)
        .unwrap_or_else(|| panic!("no figure `{title}` among {:?}", titles(figs)))
}

fn titles(figs: &[Figure]) -> Vec<&str> {
    figs.iter().map(|f| f.title.as_str()).collect()
}

#[test]
fn units_are_carried_from_the_dsl() {
    let side = &denmpc::Component::info(&Puck).sides[0];
    assert_eq!(side.state_units, ["m", "m", "m/s", "m/s"]);
    assert_eq!(side.control_units, ["m/s^2", "m/s^2"]);
    assert_eq!(side.state_unit(2), "m/s");
}

#[test]
fn figures_group_by_unit_with_targets_limits_and_events() {
    let cl = run(settings(), 6.0);
    let figs = Report::new(&cl).label("puck run").figures();

    // States: one panel per unit, labelled with it; the x target dashed, following the event.
    let states = figure(&figs, "puck run puck states");
    let labels: Vec<&str> = states.panels.iter().map(|p| p.y_label.as_str()).collect();
    assert_eq!(labels, ["[m]", "[m/s]"]);
    let pos = &states.panels[0];
    let y_target = pos
        .lines
        .iter()
        .find(|l| l.name.as_deref() == Some("y target"))
        .expect("y target");
    assert_eq!(y_target.stroke, Stroke::Dashed);
    let y_line = pos
        .lines
        .iter()
        .find(|l| l.name.as_deref() == Some("y"))
        .unwrap();
    assert_eq!(
        y_target.colour, y_line.colour,
        "a target in its signal's colour"
    );
    let at = |t: f64| y_target.y[y_target.x.iter().position(|&s| s >= t).unwrap()];
    assert_eq!(
        (at(1.0), at(5.0)),
        (0.0, 1.0),
        "the target follows the event"
    );
    // Velocities have zero weight: their targets are not drawn.
    assert!(
        states.panels[1]
            .lines
            .iter()
            .all(|l| !l.name.as_deref().unwrap_or("").contains("target"))
    );
    assert_eq!(states.events.len(), 1);
    assert_eq!(states.events[0].label, "SetParam puck");
    assert!((states.events[0].t - 3.0).abs() < 1e-9);

    // Controls: the limits +-0.8 derived from the inequality block, dotted.
    let controls = figure(&figs, "puck run puck controls");
    assert_eq!(controls.panels.len(), 1);
    assert_eq!(controls.panels[0].y_label, "[m/s^2]");
    let lim: Vec<(Option<String>, f64)> = controls.panels[0]
        .hlines
        .iter()
        .map(|h| (h.name.clone(), h.y))
        .collect();
    // One pair for both inputs (the same box), one legend entry.
    assert_eq!(lim.len(), 2, "{lim:?}");
    assert_eq!(lim[0].0.as_deref(), Some("ax, ay limits"));
    assert_eq!(lim[1].0, None);
    for (name, v) in &lim {
        assert!((v.abs() - 0.8).abs() < 1e-9, "{name:?} = {v}");
    }
    assert!(
        controls.panels[0]
            .hlines
            .iter()
            .all(|h| h.stroke == Stroke::Dotted)
    );

    // The path with start, target positions (both) and the obstacle.
    let path = figure(&figs, "puck run xy path");
    assert!(path.path);
    let names: Vec<&str> = path.panels[0]
        .markers
        .iter()
        .map(|m| m.name.as_str())
        .collect();
    assert_eq!(names, ["start", "puck target", "puck target"]);

    // Constraint values: two rows of `limits`, below zero once the puck is settled.
    let cons = figure(&figs, "puck run constraints");
    assert_eq!(cons.panels[0].lines.len(), 2);
    let last = cons.panels[0].lines[0].y.last().copied().unwrap();
    assert!(last < 0.0, "a_x^2 - a_max^2 at the end: {last}");

    // Residual on a log axis with kmax; update times on a log axis with band and t_c.
    let res = figure(&figs, "puck run optimality residual");
    assert!(res.panels[0].log_y);
    assert_eq!(res.panels[1].hlines[0].y, 10.0);
    let time = figure(&figs, "puck run computation time");
    assert!(time.panels[0].log_y);
    assert_eq!(time.panels[0].bands.len(), 1);
    assert_eq!(time.panels[0].hlines[0].y, 10.0, "t_c = dt = 10 ms");
}

#[test]
fn limits_given_by_the_user_replace_derived_ones() {
    let cl = run(settings(), 0.5);
    let r = Report::new(&cl).limit("puck", "ax", None, Some(0.5));
    let lims = r.limits();
    let ax: Vec<_> = lims.iter().filter(|l| l.1 == "ax").collect();
    assert_eq!(ax.len(), 1);
    assert_eq!((ax[0].3.lo, ax[0].3.hi), (None, Some(0.5)));
    let ay = lims.iter().find(|l| l.1 == "ay").unwrap();
    assert!(ay.2, "a control");
    assert!((ay.3.hi.unwrap() - 0.8).abs() < 1e-9);
    assert!((ay.3.lo.unwrap() + 0.8).abs() < 1e-9);
    let off = Report::new(&cl).derive_limits(false).limits();
    assert!(off.is_empty());
}

#[test]
fn csv_svg_and_summary_files_are_written() {
    let cl = run(settings(), 4.0);
    let dir = TempDir::new("files");
    // To look at the plots: DENMPC_REPORT_OUT=<dir> keeps a copy there.
    if let Some(out) = std::env::var_os("DENMPC_REPORT_OUT") {
        let out = Path::new(&out);
        std::fs::create_dir_all(out).unwrap();
        let long = run(settings(), 6.0);
        Report::new(&long)
            .label("puck")
            .obstacle([1.0, 0.5], 0.3, "obstacle")
            .write(out)
            .unwrap();
    }
    let files = Report::new(&cl)
        .label("puck")
        .obstacle([1.0, 0.5], 0.3, "obstacle")
        .write(dir.path())
        .unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "puck.csv",
            "puck-constraint-values.csv",
            "puck-puck-states.svg",
            "puck-puck-controls.svg",
            "puck-xy-path.svg",
            "puck-constraints.svg",
            "puck-optimality-residual.svg",
            "puck-computation-time.svg",
            "puck-summary.txt",
        ]
    );
    let csv = std::fs::read_to_string(dir.path().join("puck.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for col in [
        "t",
        "puck.x",
        "puck.ax",
        "puck.x_des[1]",
        "f_norm",
        "status",
    ] {
        assert!(header.split(',').any(|h| h == col), "{col} in {header}");
    }
    assert_eq!(csv.lines().count(), 401);
    let cons = std::fs::read_to_string(dir.path().join("puck-constraint-values.csv")).unwrap();
    assert!(
        cons.starts_with("t,box.limits[0],box.limits[1]\n"),
        "{cons:.80}"
    );
    let states = std::fs::read_to_string(dir.path().join("puck-puck-states.svg")).unwrap();
    for want in ["<svg", "[m]", "[m/s]", "x target", "event", "t [s]"] {
        assert!(states.contains(want), "states plot lacks {want}");
    }
    let path = std::fs::read_to_string(dir.path().join("puck-xy-path.svg")).unwrap();
    for want in ["obstacle", "puck target", "start", "x [m]"] {
        assert!(path.contains(want), "path plot lacks {want}");
    }
    let time = std::fs::read_to_string(dir.path().join("puck-computation-time.svg")).unwrap();
    assert!(time.contains("t_c = dt = 10 ms"));
    assert!(time.contains("update time [ms] (log)"));
    let summary = std::fs::read_to_string(dir.path().join("puck-summary.txt")).unwrap();
    assert!(summary.starts_with("run puck: 400 updates"), "{summary}");
}

#[test]
fn a_struggling_run_says_so_with_causes() {
    // kmax 1 and a continuation far too slow (zeta dt = 0.005): GMRES always stops at kmax
    // and ||F|| stays large.
    let bad = Settings {
        kmax: 1,
        zeta: 0.5,
        ..settings()
    };
    let cl = run(bad, 2.0);
    let d = Report::new(&cl).diagnosis();
    let text = d.to_string();
    eprintln!("{text}");
    assert!(
        text.contains("of the updates (") && text.contains("stopped at kmax = 1"),
        "{text}"
    );
    assert!(
        text.contains("kmax = 1 is small against the GMRES dimension"),
        "{text}"
    );
    assert!(text.contains("||F|| stays large"), "{text}");
    assert!(text.contains("zeta dt = 0.005 is small"), "{text}");

    assert!(!text.contains("badly scaled"), "weights 0.1 to 1: {text}");

    // Weights over six decades are named as a likely cause.
    let scaled = run_weighted(bad, 2.0, Some(([1e3, 1e3, 0.0, 0.0], [1e-3, 1e-3])));
    let text = Report::new(&scaled).diagnosis().to_string();
    assert!(
        text.contains("badly scaled weights: the cost weights range from 1.0e-3 to 1.0e3"),
        "{text}"
    );

    // The runtime's summary in words.
    let s = cl.summary().to_string();
    assert!(
        s.contains("200 updates: 1 converged, 199 at kmax (MaxIterations)"),
        "{s}"
    );

    // A run that went well reports nothing unusual about convergence.
    let good = run(settings(), 2.0);
    let text = Report::new(&good).diagnosis().to_string();
    assert!(!text.contains("stays large"), "{text}");
}

#[test]
fn tracking_twice_records_once() {
    let mut c = Composition::new();
    let puck = c
        .add_agent(Box::new(Puck), AddOptions::named("puck"))
        .unwrap();
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    cl.add_plant(puck, Plant::new(Box::new(Puck), &[0.0; 4]).unwrap())
        .unwrap();
    track_targets(&mut cl).unwrap();
    track_targets(&mut cl).unwrap();
    cl.track_param("puck", "x_des").unwrap();
    cl.run(0.05).unwrap();
    let csv = cl.record().to_csv();
    let header = csv.lines().next().unwrap();
    assert_eq!(header.matches("puck.x_des[0]").count(), 1, "{header}");
    assert_eq!(cl.record().tracked().count(), 2, "x_des and u_des");
}

/// A hand-written agent whose side declares units for some states only: refused.
struct HalfUnits;

static HALF_UNITS: denmpc::component::ComponentInfo = denmpc::component::ComponentInfo {
    name: "HalfUnits",
    doc: "",
    kind: denmpc::component::Kind::Agent,
    sides: &[denmpc::component::Side {
        name: "own",
        states: &["p", "v"],
        controls: &["f"],
        state_units: &["m"],
        control_units: &[],
    }],
    params: &[],
    default_params: &[],
    equalities: &[],
    n_eq: 0,
    inequalities: &[],
    n_in: 0,
};

impl denmpc::Component for HalfUnits {
    fn info(&self) -> &'static denmpc::component::ComponentInfo {
        &HALF_UNITS
    }
    fn dynamics(&self, at: &denmpc::component::Point<'_>, dx: &mut [f64]) {
        dx[0] = at.x[0][1];
        dx[1] = at.u[0][0];
    }
    fn residuals(&self, _: &denmpc::component::Point<'_>, _: &mut [f64], _: &mut [f64]) {}
    fn stage_gradient(
        &self,
        _: &denmpc::component::Point<'_>,
        _: &denmpc::component::Multipliers<'_>,
        _: denmpc::component::Gradient<'_>,
    ) {
    }
    fn final_gradient(&self, _: &denmpc::component::Point<'_>, _: [&mut [f64]; 2]) {}
    fn stage_cost(&self, _: &denmpc::component::Point<'_>) -> f64 {
        0.0
    }
    fn final_cost(&self, _: &denmpc::component::Point<'_>) -> f64 {
        0.0
    }
}

#[test]
fn units_of_the_wrong_length_are_refused() {
    let mut c = Composition::new();
    let e = c
        .add_agent(Box::new(HalfUnits), AddOptions::named("cart"))
        .unwrap_err();
    assert_eq!(
        e.to_string(),
        "inconsistent component description of `cart` (HalfUnits): side `own` has 1 state units for 2 states (give one per name, or none)"
    );
}
