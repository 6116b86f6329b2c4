//! The report of a user's own closed loop: a point mass and an input box of this test's own
//! making (DSL), a target change by an event, an obstacle. Everything a report writes, and
//! the numbers behind the figures.

use std::path::{Path, PathBuf};

use denmpc::Settings;
use denmpc::closed_loop::{ClosedLoop, LoopEvent};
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

denmpc_macros::constraint! {
    /// x <= x_max: a wall the puck starts behind (violated from the first step).
    pub struct Wall {
        state x;
        param x_max = -1.0;
        inequality wall: x - x_max <= 0, barrier(weight = 1e-3);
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

/// The values of `series` at the first step at or after each time of `at`.
fn sample(t: &[f64], series: &[f64], at: &[f64]) -> Vec<f64> {
    at.iter()
        .map(|&a| series[t.iter().position(|&s| s >= a - 1e-9).unwrap()])
        .collect()
}

#[test]
fn targets_of_agents_added_by_events_are_drawn_from_their_first_step() {
    let mut c = Composition::new();
    let puck = c
        .add_agent(Box::new(Puck), AddOptions::named("puck"))
        .unwrap();
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    cl.add_plant(puck, Plant::new(Box::new(Puck), &[0.0; 4]).unwrap())
        .unwrap();
    cl.schedule(
        1.0,
        LoopEvent::AddAgent {
            component: Box::new(Puck),
            options: AddOptions::named("puck2"),
            plant: Plant::new(Box::new(Puck), &[0.5, 0.0, 0.0, 0.0]).unwrap(),
        },
    )
    .unwrap();
    for (t, x) in [(1.0, 1.0), (2.0, 1.5)] {
        cl.schedule(
            t,
            Event::SetParam {
                target: "puck2".into(),
                name: "x_des".into(),
                values: vec![x, -1.0, 0.0, 0.0],
            },
        )
        .unwrap();
    }
    assert_eq!(track_targets(&mut cl).unwrap(), 2, "puck's x_des and u_des");
    cl.run(3.0).unwrap();
    assert!(cl.event_log().iter().all(|e| e.result.is_ok()));

    let figs = Report::new(&cl).label("join").figures();
    let states = figure(&figs, "join puck2 states");
    let target = |name: &str| {
        states.panels[0]
            .lines
            .iter()
            .find(|l| l.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no `{name}` in puck2's states"))
    };
    let x = target("x target");
    assert_eq!(x.stroke, Stroke::Dashed);
    let v = sample(&x.x, &x.y, &[0.5, 1.0, 1.5, 2.5]);
    assert!(v[0].is_nan(), "no target before puck2 exists: {v:?}");
    assert_eq!(&v[1..], [1.0, 1.0, 1.5], "the target from the add on");
    let y = target("y target");
    assert_eq!(sample(&y.x, &y.y, &[1.5])[0], -1.0);

    // The record and its CSV have puck2's target from the step it was added.
    let r = cl.record();
    let k_add = r.segments()[1].first_step;
    let x_des = r.param("puck2.x_des", 0).expect("puck2.x_des tracked");
    assert!(x_des[..k_add].iter().all(|v| v.is_nan()));
    assert!(x_des[k_add..].iter().all(|v| v.is_finite()));
    assert!(
        r.to_csv()
            .lines()
            .next()
            .unwrap()
            .contains("puck2.x_des[0]")
    );
    // The path shows puck2's target positions.
    let path = figure(&figs, "join xy path");
    let targets: Vec<(f64, f64)> = path.panels[0]
        .markers
        .iter()
        .filter(|m| m.name == "puck2 target")
        .map(|m| m.at)
        .collect();
    assert_eq!(targets, [(1.0, -1.0), (1.5, -1.0)]);
}

#[test]
fn constraint_values_of_removed_components_are_kept_while_they_existed() {
    let mut c = Composition::new();
    let puck = c
        .add_agent(Box::new(Puck), AddOptions::named("puck"))
        .unwrap();
    c.add_constraint(Box::new(Wall), puck, AddOptions::named("wall"))
        .unwrap();
    let puck2 = c
        .add_agent(Box::new(Puck), AddOptions::named("puck2"))
        .unwrap();
    c.add_constraint(Box::new(AccelBox), puck2, AddOptions::named("box2"))
        .unwrap();
    c.set_param(puck2, "x_des", &[1.0, 0.0, 0.0, 0.0]).unwrap();
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    cl.add_plant(puck, Plant::new(Box::new(Puck), &[0.0; 4]).unwrap())
        .unwrap();
    cl.add_plant(puck2, Plant::new(Box::new(Puck), &[0.0; 4]).unwrap())
        .unwrap();
    // The wall alone at 0.5 s; puck2, with its box, at 1 s.
    for (t, target) in [(0.5, "wall"), (1.0, "puck2")] {
        cl.schedule(
            t,
            Event::Remove {
                target: target.into(),
            },
        )
        .unwrap();
    }
    track_constraint_params(&mut cl).unwrap();
    track_targets(&mut cl).unwrap();
    cl.run(2.0).unwrap();
    assert!(cl.event_log().iter().all(|e| e.result.is_ok()));

    let report = Report::new(&cl).label("leave");
    let blocks = report.constraint_values();
    let block = |component: &str| {
        blocks
            .iter()
            .find(|b| b.component == component)
            .unwrap_or_else(|| panic!("no values of `{component}`"))
    };
    let t = cl.record().time();
    let existed_until = |rows: &[Vec<f64>], until: f64| {
        for row in rows {
            for (k, v) in row.iter().enumerate() {
                if t[k] < until - 1e-9 {
                    assert!(v.is_finite(), "t = {}: {v}", t[k]);
                } else {
                    assert!(v.is_nan(), "t = {}: {v} after the removal", t[k]);
                }
            }
        }
    };
    let wall = block("wall");
    // x(0) = 0 behind x_max = -1: violated by exactly 1 at the first step.
    assert_eq!(wall.rows[0][0], 1.0);
    existed_until(&wall.rows, 0.5);
    let box2 = block("box2");
    assert_eq!(box2.rows.len(), 2);
    existed_until(&box2.rows, 1.0);

    // The CSV keeps the columns, NaN after the removal.
    let csv = &report.csv_files()[1].1;
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "wall.wall[0]").unwrap();
    let cell = |line: usize| csv.lines().nth(line + 1).unwrap().split(',').nth(col);
    assert_eq!(cell(0), Some("1"));
    assert_eq!(cell(t.len() - 1), Some("NaN"));
    // The constraints plot has the removed components' panels, their lines ending there.
    let figs = report.figures();
    let cons = figure(&figs, "leave constraints");
    let panels: Vec<&str> = cons.panels.iter().map(|p| p.y_label.as_str()).collect();
    assert_eq!(panels, ["wall: c", "box2: c"]);
    // The removed puck2's targets: drawn while it existed, its zero-weight ones not at all.
    let states = figure(&figs, "leave puck2 states");
    let names: Vec<&str> = states
        .panels
        .iter()
        .flat_map(|p| &p.lines)
        .filter_map(|l| l.name.as_deref())
        .collect();
    assert_eq!(names, ["x", "x target", "y", "y target", "vx", "vy"]);
    // The diagnosis finds the removed wall's violation.
    let text = report.diagnosis().to_string();
    assert!(
        text.contains("inequality `wall` of `wall` is violated by up to 1.000e0"),
        "{text}"
    );
}

/// puck to (2, 0) and puck2 to (1, 0), both from the origin; puck2 removed at `remove_at`
/// (if any); 2 s.
fn two_pucks(remove_at: Option<f64>) -> ClosedLoop {
    let mut c = Composition::new();
    let mut add = |name: &str, x: f64| {
        let h = c
            .add_agent(Box::new(Puck), AddOptions::named(name))
            .unwrap();
        c.set_param(h, "x_des", &[x, 0.0, 0.0, 0.0]).unwrap();
        h
    };
    let (puck, puck2) = (add("puck", 2.0), add("puck2", 1.0));
    let mut cl = ClosedLoop::new(c, settings()).unwrap();
    for h in [puck, puck2] {
        cl.add_plant(h, Plant::new(Box::new(Puck), &[0.0; 4]).unwrap())
            .unwrap();
    }
    if let Some(t) = remove_at {
        let remove = Event::Remove {
            target: "puck2".into(),
        };
        cl.schedule(t, remove).unwrap();
    }
    cl.run(2.0).unwrap();
    assert!(cl.event_log().iter().all(|e| e.result.is_ok()));
    cl
}

#[test]
fn the_closed_loop_cost_counts_removed_agents_while_they_existed() {
    let (kept, removed) = (two_pucks(None), two_pucks(Some(1.0)));
    let k_remove = removed.record().segments()[1].first_step;
    let (all, partial) = (
        denmpc_report::cost::stage_costs(&kept),
        denmpc_report::cost::stage_costs(&removed),
    );
    assert_eq!(all.len(), partial.len());
    // Up to the removal both runs are the same closed loop, so are their costs (puck2's
    // included); after it, puck2's share is gone.
    assert_eq!(all[..k_remove], partial[..k_remove]);
    assert!(partial.iter().all(|c| c.is_finite()), "{partial:?}");
    let after = |c: &[f64]| c[k_remove..].iter().sum::<f64>();
    assert!(
        after(&partial) < after(&all),
        "{} !< {}",
        after(&partial),
        after(&all)
    );
    let cost = denmpc_report::cost::closed_loop_cost;
    assert_eq!(cost(&kept, 0, k_remove), cost(&removed, 0, k_remove));
    assert!(cost(&removed, 0, k_remove) > 0.0);
}
