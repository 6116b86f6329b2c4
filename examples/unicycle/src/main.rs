//! The closed loop in simulation: 20 s of the two unicycles swapping places, the record as CSV
//! in `out/` (or the directory given as the first argument), and a check of the outcome (exit
//! status 1 if a robot is not within 5 cm of its target or they came closer than 0.4 m).

use std::error::Error;
use std::path::PathBuf;

use denmpc::{ClosedLoop, Integrator, Plant};
use unicycle::{ROBOTS, Unicycle, problem, settings};

fn main() -> Result<(), Box<dyn Error>> {
    let out = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "out".into()));
    let (ocp, handles) = problem()?;
    let mut sim = ClosedLoop::new(ocp, settings())?;
    for ((name, start, _), h) in ROBOTS.iter().zip(&handles) {
        let plant = Plant::new(Box::new(Unicycle), start)?.with_integrator(Integrator::Rk4);
        sim.add_plant(*h, plant)?;
        sim.track_param(*name, "x_des")?;
    }
    let summary = sim.run(20.0)?;

    // The record as CSV, SVG plots (states and controls by unit with their targets, the
    // paths, ||F||, update times) and a summary with a diagnosis, all in `out/`.
    std::fs::create_dir_all(&out)?;
    let report = denmpc_report::Report::new(&sim).label("unicycles");
    let files = report.write(&out)?;
    print!("{}", report.diagnosis());

    let rec = sim.record();
    let series = |robot: &str, state: &str| rec.state(robot, state).unwrap_or_default();
    let (x1, y1) = (series("r1", "x"), series("r1", "y"));
    let (x2, y2) = (series("r2", "x"), series("r2", "y"));
    let closest = (0..x1.len())
        .map(|k| (x1[k] - x2[k]).hypot(y1[k] - y2[k]))
        .fold(f64::INFINITY, f64::min);
    let mut ok = closest > 0.4;
    for (name, _, target) in ROBOTS {
        let (x, y) = (series(name, "x"), series(name, "y"));
        let off = (x[x.len() - 1] - target[0]).hypot(y[y.len() - 1] - target[1]);
        println!("{name}: {off:.4} m from its target after 20 s");
        ok &= off < 0.05;
    }
    println!("closest approach {closest:.3} m (the wall is at 0.6 m)");
    println!(
        "{} updates: mean {:?}, max {:?}; max ||F|| {:.2e}, final ||F|| {:.2e}; {} recoveries",
        summary.updates,
        summary.update_mean,
        summary.update_max,
        summary.max_f_norm,
        summary.final_f_norm,
        summary.recoveries
    );
    println!("wrote {} files into {}", files.len(), out.display());
    if !ok {
        return Err("the robots did not reach their targets apart".into());
    }
    Ok(())
}
