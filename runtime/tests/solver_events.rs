//! Solver side of events: adopting a new layout with a warm start.
//!
//! A formation of hand-written point masses (two agents with a distance coupling and input
//! limits by all three inequality methods) runs a closed loop; a third agent with two
//! couplings is added mid-run and removed later.

mod common;
mod loop_common;

use denmpc::alloc_counter::{CountingAllocator, allocations};
use denmpc::event::Applied;
use denmpc::solver::{AdoptError, EventPolish, EventRestart, EventStart};
use denmpc::{
    AddOptions, ComponentRef, Composition, Event, LayoutMap, Ocp, Settings, Shooting, Solver,
};
use loop_common::{GlobalPlant, add_third, pair, settings};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

/// The running loop: composition, solver, global plant state and time.
struct Run {
    c: Composition,
    s: Solver,
    plant: GlobalPlant,
    x: Vec<f64>,
    k: u32,
    dt: f64,
}

impl Run {
    fn new(settings: Settings) -> Self {
        let (mut c, _) = pair();
        let mut s = Solver::new(c.dims(), settings).unwrap();
        let x = vec![-1.0, -0.5, 0.0, 0.0, 2.0, 0.5, 0.0, 0.0];
        s.initialize(&mut c, 0.0, &x).unwrap();
        let plant = GlobalPlant::new(&c);
        Self {
            c,
            s,
            plant,
            x,
            k: 0,
            dt: settings.dt,
        }
    }

    fn t(&self) -> f64 {
        f64::from(self.k) * self.dt
    }

    /// `n` control intervals; returns the allocations and the `||F||` of each update.
    fn steps(&mut self, n: u32) -> (u64, Vec<f64>) {
        let mut f = Vec::with_capacity(n as usize);
        let mut allocs = 0;
        for _ in 0..n {
            let t = self.t();
            let before = allocations();
            let info = self.s.update(&mut self.c, t, &self.x).unwrap();
            let u = self.s.control();
            self.plant.step(&mut self.c, t, &mut self.x, u, self.dt);
            allocs += allocations() - before;
            f.push(info.f_norm);
            self.k += 1;
        }
        (allocs, f)
    }

    /// Applies `events` at the current time (after `prepare_events`), composing the maps; the
    /// new agents' states are taken from `init` in order.
    fn apply(&mut self, events: Vec<Event>, init: &[f64]) -> LayoutMap {
        let t = self.t();
        self.s.prepare_events(&mut self.c, t, &self.x).unwrap();
        let mut map = LayoutMap::identity(self.c.dims());
        for e in events {
            let Applied { layout_map, .. } = self.c.apply(e).unwrap();
            map = map.then(&layout_map.unwrap());
        }
        let mut x = vec![0.0; map.new.nx];
        map.carry_x(&self.x, &mut x, f64::NAN);
        let mut fresh = init.iter();
        for v in x.iter_mut().filter(|v| v.is_nan()) {
            *v = *fresh.next().unwrap();
        }
        self.x = x;
        self.plant.resize(&self.c);
        map
    }
}

fn a3_state() -> [f64; 4] {
    [0.5, 0.8, 0.0, 0.0]
}

/// `||F||` of a cold restart at time `t` in the current layout: the zero-horizon solution
/// copied into every stage of the horizon the running solver has reached.
fn cold_f_norm(run: &mut Run) -> f64 {
    let cold = Settings {
        alpha: 0.0,
        horizon: run.s.horizon_length(run.t()),
        ..*run.s.settings()
    };
    let mut s = Solver::new(run.c.dims(), cold).unwrap();
    let t = run.t();
    s.initialize(&mut run.c, t, &run.x).unwrap();
    s.f_norm()
}

fn rel_diff(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs()).max(1.0)
}

#[test]
fn add_carries_the_staying_solution_and_initialises_only_the_new_agent() {
    for shooting in [Shooting::Multiple, Shooting::Single] {
        // the thesis's start: the zero-horizon solution copied to every stage.
        let mut run = Run::new(Settings {
            shooting,
            event_start: EventStart::ZeroHorizon,
            event_polish: EventPolish {
                iterations: 0,
                kmax: 0,
            },
            ..settings()
        });
        run.steps(60);
        let old = run.s.clone();
        let (d_old, n) = (old.dims(), old.settings().stages);
        let map = run.apply(add_third(), &a3_state());
        let d = run.c.dims();
        assert!(d.nx == d_old.nx + 4 && d.nu == d_old.nu + 2 && d.naux > d_old.naux);

        // The carry alone: staying entries bitwise, new entries zero.
        let mut carried = old.clone();
        carried.carry_layout(&map).unwrap();
        let (nw, nw_old) = (d.nw(), d_old.nw());
        for l in 0..n {
            for (k, o) in map.w.iter().enumerate() {
                let (u, ud) = (
                    carried.stage_vectors()[l * nw + k],
                    carried.stage_rates()[l * nw + k],
                );
                match o {
                    Some(o) => {
                        assert_eq!(u.to_bits(), old.stage_vectors()[l * nw_old + o].to_bits());
                        assert_eq!(ud.to_bits(), old.stage_rates()[l * nw_old + o].to_bits());
                    }
                    None => assert_eq!((u, ud), (0.0, 0.0)),
                }
            }
            for (k, o) in map.x.iter().enumerate() {
                for (new, prev) in [
                    (carried.states(), old.states()),
                    (carried.costates(), old.costates()),
                ] {
                    let v = new[l * d.nx + k];
                    match o {
                        Some(o) => assert_eq!(v.to_bits(), prev[l * d_old.nx + o].to_bits()),
                        None => assert_eq!(v, 0.0),
                    }
                }
            }
        }

        // The adoption: U and Udot of staying entries still bitwise; the horizon clock kept.
        let t = run.t();
        let info = run.s.adopt_layout(&mut run.c, &map, t, &run.x).unwrap();
        assert_eq!(run.s.dims(), d);
        assert_eq!(run.s.time_origin(), old.time_origin());
        assert!(info.resized && !info.cold && info.g_carried);
        assert_eq!(info.new_unknowns, 2, "the new agent's two controls");
        // Two aux variables (slack, multiplier) per row: the speed limit and two input limits.
        assert_eq!(info.new_aux, 2 + 2 * 2);
        assert!(info.init.converged, "{info:?}");
        for l in 0..n {
            for (k, o) in map.w.iter().enumerate() {
                let u = run.s.stage_vectors()[l * nw + k];
                match o {
                    Some(o) => {
                        assert_eq!(u.to_bits(), old.stage_vectors()[l * nw_old + o].to_bits());
                        assert_eq!(
                            run.s.stage_rates()[l * nw + k].to_bits(),
                            old.stage_rates()[l * nw_old + o].to_bits()
                        );
                    }
                    // Every stage holds the zero-horizon solution of the new entries.
                    None => assert_eq!(u, run.s.stage_vectors()[k]),
                }
            }
        }
        // Re-condensed with G_kept: the staying agents' predicted states are unchanged (to
        // rounding). (Single shooting holds S(U, 0, x0, t) of the previous update's x0, which
        // the re-condensing at this x0 replaces.)
        let mut moved_costate = 0.0f64;
        for l in (0..n).filter(|_| shooting == Shooting::Multiple) {
            for (k, o) in map.x.iter().enumerate() {
                if let Some(o) = *o {
                    let (a, b) = (run.s.states()[l * d.nx + k], old.states()[l * d_old.nx + o]);
                    assert!(rel_diff(a, b) < 1e-12, "state {k} node {l}: {a} vs {b}");
                    let (a, b) = (
                        run.s.costates()[l * d.nx + k],
                        old.costates()[l * d_old.nx + o],
                    );
                    moved_costate = moved_costate.max((a - b).abs());
                }
            }
        }
        if shooting == Shooting::Multiple {
            assert!(
                moved_costate > 1e-6,
                "the new couplings act on the staying agents' costates"
            );
        }

        // ||F||: the jump is far below that of a cold restart at the same horizon.
        let cold = cold_f_norm(&mut run);
        let jump = info.f_norm - info.f_norm_before;
        eprintln!(
            "{shooting:?}: ||F|| before {:.3e}, after add {:.3e}, cold restart {cold:.3e}, adopt {:?}",
            info.f_norm_before, info.f_norm, info.elapsed
        );
        assert!(info.f_norm < 0.25 * cold, "{info:?} vs cold {cold}");
        assert!(jump < 0.25 * cold);

        // The loop goes on without allocating and converges in the new layout.
        let (allocs, f) = run.steps(300);
        assert_eq!(allocs, 0, "allocation in updates after the add");
        assert!(
            f[0] <= info.f_norm * 1.5 + 1e-9,
            "{} vs {}",
            f[0],
            info.f_norm
        );
        assert!(f[299] < 0.05 * f[0].max(1e-3), "{:?}", &f[290..]);

        // Removing the agent returns to the previous dimensions; the loop continues.
        let map = run.apply(
            vec![Event::Remove {
                target: ComponentRef::from("a3"),
            }],
            &[],
        );
        assert_eq!(run.c.dims(), d_old);
        let t = run.t();
        let info = run.s.adopt_layout(&mut run.c, &map, t, &run.x).unwrap();
        assert_eq!(run.s.dims(), d_old);
        assert!(info.resized && info.new_unknowns == 0 && info.new_aux == 0);
        // The staying agents lose two couplings: their optimum moves, but far less than a
        // cold restart would move it.
        let cold = cold_f_norm(&mut run);
        eprintln!(
            "{shooting:?}: ||F|| before remove {:.3e}, after {:.3e}, cold restart {cold:.3e}",
            info.f_norm_before, info.f_norm
        );
        assert!(info.f_norm < 0.5 * cold, "{info:?} vs cold {cold}");
        let (allocs, f) = run.steps(300);
        assert_eq!(allocs, 0, "allocation in updates after the remove");
        assert!(f[299] < 0.01 * f[0], "{:?}", &f[290..]);
    }
}

#[test]
fn parameter_events_need_no_adoption() {
    let mut run = Run::new(settings());
    run.steps(100);
    let applied = run
        .c
        .apply(Event::SetParam {
            target: "a1".into(),
            name: "x_des".into(),
            values: vec![0.0, 1.0, 0.0, 0.0],
        })
        .unwrap();
    assert_eq!(applied.layout_map, None);
    let (_, f) = run.steps(600);
    let y = run.c.state_index(run.c.handle("a1").unwrap(), "y").unwrap();
    assert!(
        (run.x[y] - 1.0).abs() < 0.2,
        "a1 moves to the new target: {}",
        run.x[y]
    );
    assert!(f[599] < 1e-2);
}

/// Everything observable of a solver.
fn snapshot(s: &Solver) -> Vec<Vec<f64>> {
    vec![
        s.stage_vectors().to_vec(),
        s.stage_rates().to_vec(),
        s.states().to_vec(),
        s.costates().to_vec(),
        s.control().to_vec(),
        vec![s.f_norm(), s.time_origin()],
    ]
}

#[test]
fn invalid_events_leave_solver_and_composition_unchanged() {
    let mut run = Run::new(settings());
    run.steps(50);
    let t = run.t();
    run.s.prepare_events(&mut run.c, t, &run.x).unwrap();
    let (solver, layout) = (snapshot(&run.s), run.c.snapshot());
    let bad = vec![
        Event::Remove {
            target: "nobody".into(),
        },
        Event::AddCoupling {
            component: Box::new(common::Distance),
            i: "a1".into(),
            j: "a9".into(),
            options: AddOptions::default(),
        },
        Event::AddAgent {
            component: common::PointMass::plain(),
            options: AddOptions::named("a1"),
        },
        Event::SetParam {
            target: "a2".into(),
            name: "x_des".into(),
            values: vec![1.0],
        },
        Event::SetParam {
            target: "lim1".into(),
            name: "delta".into(),
            values: vec![-1.0],
        },
    ];
    for e in bad {
        assert!(run.c.apply(e).is_err());
        assert_eq!(run.c.snapshot(), layout);
    }
    assert_eq!(snapshot(&run.s), solver);

    // Maps that do not fit are refused without change too.
    let dims = run.c.dims();
    let wrong_old = LayoutMap::identity(denmpc::OcpDims { nx: 3, ..dims });
    assert!(matches!(
        run.s.adopt_layout(&mut run.c, &wrong_old, t, &run.x),
        Err(AdoptError::MapMismatch { .. })
    ));
    let mut broken = LayoutMap::identity(dims);
    broken.w[0] = Some(10_000);
    assert_eq!(
        run.s.adopt_layout(&mut run.c, &broken, t, &run.x),
        Err(AdoptError::InvalidMap)
    );
    let nan = vec![f64::NAN; dims.nx];
    assert_eq!(
        run.s
            .adopt_layout(&mut run.c, &LayoutMap::identity(dims), t, &nan),
        Err(AdoptError::NonFiniteMeasurement)
    );
    // A map whose new dims are not the OCP's (the events were not applied).
    let (mut other, _) = pair();
    other.apply(add_third().remove(0)).unwrap();
    let map = LayoutMap::between(&run.c.snapshot(), &other.snapshot());
    assert!(matches!(
        run.s.adopt_layout(&mut run.c, &map, t, &run.x),
        Err(AdoptError::OcpDimsChanged { .. })
    ));
    assert_eq!(snapshot(&run.s), solver);
    // And the loop runs on.
    let (allocs, f) = run.steps(50);
    assert_eq!(allocs, 0);
    assert!(f.iter().all(|v| v.is_finite()));
}

#[test]
fn adopt_without_prepare_uses_zero_residual() {
    let mut run = Run::new(settings());
    run.steps(150);
    let map = {
        // Apply without prepare_events.
        let mut map = LayoutMap::identity(run.c.dims());
        for e in add_third() {
            map = map.then(&run.c.apply(e).unwrap().layout_map.unwrap());
        }
        let mut x = vec![0.0; map.new.nx];
        map.carry_x(&run.x, &mut x, f64::NAN);
        let a3 = a3_state();
        for (v, a) in x.iter_mut().filter(|v| v.is_nan()).zip(a3) {
            *v = a;
        }
        run.x = x;
        run.plant.resize(&run.c);
        map
    };
    let t = run.t();
    let info = run.s.adopt_layout(&mut run.c, &map, t, &run.x).unwrap();
    assert!(!info.g_carried && info.g_norm == 0.0 && info.f_norm_before.is_nan());
    assert!(info.f_norm.is_finite());
    let (_, f) = run.steps(300);
    assert!(f[299] < 0.05 * f[0].max(1e-3));
}

/// The optional refinement (beyond the thesis) solves the new agent's rows over the whole
/// horizon instead of copying its zero-horizon solution into every stage: the ||F|| jump of an
/// add shrinks, the staying entries of U stay untouched.
#[test]
fn refinement_of_the_new_entries_shrinks_the_jump() {
    let mut f = Vec::new();
    for refine in [0, 3] {
        let mut run = Run::new(Settings {
            event_refine_iterations: refine,
            event_start: EventStart::ZeroHorizon,
            event_polish: EventPolish {
                iterations: 0,
                kmax: 0,
            },
            ..settings()
        });
        run.steps(60);
        let old = run.s.clone();
        // a3 starts away from its target (0.5, 0.8): its zero-horizon plan is poor.
        let map = run.apply(add_third(), &[1.2, 1.6, 0.3, 0.0]);
        let t = run.t();
        let info = run.s.adopt_layout(&mut run.c, &map, t, &run.x).unwrap();
        let nw = run.c.dims().nw();
        for (k, o) in map.w.iter().enumerate() {
            if let Some(o) = o {
                let (a, b) = (
                    run.s.stage_vectors()[nw + k],
                    old.stage_vectors()[old.dims().nw() + o],
                );
                assert_eq!(a.to_bits(), b.to_bits());
            }
        }
        eprintln!(
            "refine {refine}: ||F|| {:.3e} (zero-horizon {:.3e}, {} it, {:?})",
            info.f_norm, info.f_norm_unrefined, info.refine_iterations, info.elapsed
        );
        f.push((info.f_norm, info.refine_iterations));
        // Both go on converging (to the same plateau, set by the clipped slacks of active
        // limits).
        let (_, fs) = run.steps(200);
        assert!(fs[199] < 0.05 * info.f_norm_unrefined, "{:?}", &fs[190..]);
    }
    assert_eq!(f[0].1, 0);
    assert!(f[1].1 > 0);
    assert!(f[1].0 < 0.7 * f[0].0, "{f:?}");
}

/// Settings with one event strategy: the start of the new entries, the polish on or off,
/// no time budget (so that the iteration counts, not the machine, decide).
fn strategy(start: EventStart, polish: bool) -> Settings {
    Settings {
        event_start: start,
        event_polish: if polish {
            EventPolish::default()
        } else {
            EventPolish {
                iterations: 0,
                kmax: 0,
            }
        },
        event_budget: Some(f64::INFINITY),
        ..settings()
    }
}

/// What an add of `a3` far from its target (1.2, 1.6, moving) gave under `settings`, 60
/// updates into the run: the adoption's report, the solver before and after, the map, and
/// the allocations and `||F||` of the 300 updates that follow.
fn add_far(
    settings: Settings,
) -> (
    denmpc::solver::AdoptInfo,
    Solver,
    Solver,
    LayoutMap,
    u64,
    Vec<f64>,
) {
    let mut run = Run::new(settings);
    run.steps(60);
    let old = run.s.clone();
    let map = run.apply(add_third(), &[1.2, 1.6, 0.3, 0.0]);
    let t = run.t();
    let info = run.s.adopt_layout(&mut run.c, &map, t, &run.x).unwrap();
    let adopted = run.s.clone();
    let (allocs, f) = run.steps(300);
    (info, old, adopted, map, allocs, f)
}

/// The horizon start (deliverable of issue 15): the new agent's controls, multipliers and
/// aux variables solved over the whole horizon against the staying agents' held
/// predictions, instead of its zero-horizon solution copied to every stage. The new rows'
/// residual falls below the copy's (here, far from the target with saturated inputs, by a
/// third), the staying entries of `U` and the horizon clock are untouched, the new aux
/// variables (the auxiliary-variable input limit of `a3`) stay on their branch, and the
/// updates after the event do not allocate.
#[test]
fn horizon_start_solves_the_new_rows_over_the_horizon() {
    for shooting in [Shooting::Multiple, Shooting::Single] {
        let with = |start| Settings {
            shooting,
            ..strategy(start, false)
        };
        let (copy, ..) = add_far(with(EventStart::ZeroHorizon));
        let (info, old, adopted, map, allocs, f) =
            add_far(with(EventStart::Horizon { iterations: 4 }));
        let h = info.horizon.expect("the horizon start ran");
        eprintln!(
            "{shooting:?}: new rows ||F|| copy {:.3e} -> horizon {:.3e} ({} Newton, {} GMRES, {:?}); \
             staying rows {:.3e} / {:.3e}; whole {:.3e} / {:.3e}",
            copy.f_norm_new_rows,
            info.f_norm_new_rows,
            h.iterations,
            h.gmres_iterations,
            h.elapsed,
            copy.f_norm_staying_rows,
            info.f_norm_staying_rows,
            copy.f_norm,
            info.f_norm
        );
        assert!(copy.horizon.is_none());
        assert!(
            h.iterations > 0 && !h.budget_exhausted && !h.reverted,
            "{h:?}"
        );
        assert!(
            info.f_norm_new_rows < 0.8 * copy.f_norm_new_rows,
            "{} vs copy {}",
            info.f_norm_new_rows,
            copy.f_norm_new_rows
        );
        assert!(
            info.f_norm < copy.f_norm,
            "{} vs {}",
            info.f_norm,
            copy.f_norm
        );
        // The staying entries of U bitwise as carried; the clock kept.
        let (nw, nw_old) = (adopted.dims().nw(), old.dims().nw());
        for l in 0..old.settings().stages {
            for (k, o) in map.w.iter().enumerate() {
                if let Some(o) = o {
                    assert_eq!(
                        adopted.stage_vectors()[l * nw + k].to_bits(),
                        old.stage_vectors()[l * nw_old + o].to_bits()
                    );
                }
            }
        }
        assert_eq!(adopted.time_origin(), old.time_origin());
        // The new agent's plan now varies over the horizon (the copy is constant).
        let first = adopted.stage_vector(0).unwrap()[..adopted.dims().nu].to_vec();
        let last = adopted.stage_vector(9).unwrap()[..adopted.dims().nu].to_vec();
        assert_ne!(
            first[4..6],
            last[4..6],
            "a3's controls differ between stages"
        );
        assert_eq!(allocs, 0, "allocation in updates after the horizon start");
        assert!(f.iter().all(|v| v.is_finite()));
        assert!(f[299] < 0.05 * f[0], "{:?}", &f[290..]);
    }
}

/// The polish (one Newton-GMRES iteration on the whole solution) takes up part of the
/// staying agents' reaction to the new couplings, which the horizon start leaves in their
/// rows: the whole `||F||` falls below both the copy's and the horizon start's; the staying
/// agents' controls move; the updates after it do not allocate.
#[test]
fn polish_removes_the_staying_rows_residual() {
    let (copy, ..) = add_far(strategy(EventStart::ZeroHorizon, false));
    let (horizon, ..) = add_far(strategy(EventStart::HORIZON, false));
    let (info, old, adopted, map, allocs, f) = add_far(strategy(EventStart::HORIZON, true));
    let p = info.polish.expect("the polish ran");
    eprintln!(
        "whole ||F||: copy {:.3e}, horizon {:.3e} (staying rows {:.3e}), polished {:.3e} \
         (staying {:.3e}; {} Newton, {} GMRES, {:?})",
        copy.f_norm,
        horizon.f_norm,
        horizon.f_norm_staying_rows,
        info.f_norm,
        info.f_norm_staying_rows,
        p.iterations,
        p.gmres_iterations,
        p.elapsed
    );
    assert!(
        p.iterations == 1 && !p.budget_exhausted && !p.reverted,
        "{p:?}"
    );
    assert!(
        info.f_norm < horizon.f_norm,
        "{} vs {}",
        info.f_norm,
        horizon.f_norm
    );
    assert!(
        info.f_norm < copy.f_norm,
        "{} vs {}",
        info.f_norm,
        copy.f_norm
    );
    let nw_old = old.dims().nw();
    let moved = map.w[..2]
        .iter()
        .enumerate()
        .any(|(k, o)| adopted.stage_vectors()[k] != old.stage_vectors()[o.unwrap() % nw_old]);
    assert!(moved, "the staying agents' controls react");
    assert_eq!(adopted.time_origin(), old.time_origin());
    assert_eq!(allocs, 0);
    assert!(f[299] < 0.05 * f[0].max(1e-3), "{:?}", &f[290..]);
}

/// `Settings::event_budget` bounds the Newton solves of the event phase: with a budget no
/// iteration fits in, neither the horizon start nor the polish runs and the result is the
/// zero-horizon copy, bitwise.
#[test]
fn event_budget_stops_the_event_solves() {
    let (copy, _, copied, ..) = add_far(strategy(EventStart::ZeroHorizon, false));
    let (info, _, adopted, ..) = add_far(Settings {
        event_budget: Some(1e-12),
        ..strategy(EventStart::HORIZON, true)
    });
    let (h, p) = (info.horizon.unwrap(), info.polish.unwrap());
    assert!(h.budget_exhausted && h.iterations == 0, "{h:?}");
    assert!(p.budget_exhausted && p.iterations == 0, "{p:?}");
    assert_eq!(info.f_norm.to_bits(), copy.f_norm.to_bits());
    assert_eq!(snapshot(&adopted)[..5], snapshot(&copied)[..5]);
}

/// Cold restarts by rule (`Settings::event_restart`): `Regrow` re-initialises in the new
/// layout and restarts the clock at the event, `KeepHorizon` keeps it (the zero-horizon
/// solution spans the current horizon). `Solver::restart` does the same without an event
/// and refuses a bad measurement without change.
#[test]
fn restart_rules_reinitialise_by_rule() {
    for (restart, keeps_clock) in [
        (EventRestart::Regrow, false),
        (EventRestart::KeepHorizon, true),
    ] {
        let mut run = Run::new(Settings {
            event_restart: restart,
            ..settings()
        });
        run.steps(60);
        let t0 = run.s.time_origin();
        let map = run.apply(add_third(), &a3_state());
        let t = run.t();
        let info = run.s.adopt_layout(&mut run.c, &map, t, &run.x).unwrap();
        assert!(info.cold && info.horizon.is_none(), "{info:?}");
        let origin = if keeps_clock { t0 } else { t };
        assert_eq!(run.s.time_origin(), origin);
        // Every stage holds the same zero-horizon solution.
        let nw = run.c.dims().nw();
        let w0 = run.s.stage_vector(0).unwrap().to_vec();
        assert!(run.s.stage_vectors().chunks_exact(nw).all(|w| w == w0));
        let (allocs, f) = run.steps(100);
        assert_eq!(allocs, 0);
        assert!(f.iter().all(|v| v.is_finite()));

        // Without an event.
        let t = run.t();
        let before = snapshot(&run.s);
        let nan = vec![f64::NAN; run.x.len()];
        assert!(run.s.restart(&mut run.c, t, &nan, keeps_clock).is_err());
        assert_eq!(snapshot(&run.s), before);
        let t_origin = run.s.time_origin();
        run.s.restart(&mut run.c, t, &run.x, keeps_clock).unwrap();
        let origin = if keeps_clock { t_origin } else { t };
        assert_eq!(run.s.time_origin(), origin);
        let (allocs, _) = run.steps(10);
        assert_eq!(allocs, 0);
    }
}

/// The fallback rule (`EventRestart::Fallback`): the warm start runs; if it leaves `||F||`
/// above the threshold the solver restarts cold (as `Regrow`: clock restarted at the event),
/// else it keeps the warm solution (clock kept). The far add leaves `||F||` about 12.
#[test]
fn fallback_restarts_when_the_warm_start_leaves_a_large_residual() {
    for (threshold, falls_back) in [(1.0, true), (1e3, false)] {
        let mut run = Run::new(Settings {
            event_restart: EventRestart::Fallback {
                max_residual: threshold,
            },
            ..strategy(EventStart::HORIZON, true)
        });
        run.steps(60);
        let t0 = run.s.time_origin();
        let map = run.apply(add_third(), &[1.2, 1.6, 0.3, 0.0]);
        let t = run.t();
        let info = run.s.adopt_layout(&mut run.c, &map, t, &run.x).unwrap();
        assert_eq!(info.fallback.is_some(), falls_back, "{info:?}");
        if let Some(fb) = info.fallback {
            assert!(
                fb.f_norm > threshold && fb.max_residual == threshold,
                "{fb:?}"
            );
        }
        assert_eq!(info.cold, falls_back);
        if falls_back {
            assert_eq!(run.s.time_origin(), t);
        } else {
            assert_eq!(run.s.time_origin(), t0);
            assert!(info.f_norm <= threshold);
            assert!(info.horizon.is_some());
        }
        let (allocs, f) = run.steps(100);
        assert_eq!(allocs, 0);
        assert!(f.iter().all(|v| v.is_finite()));
    }
    let bad = Settings {
        event_restart: EventRestart::Fallback { max_residual: 0.0 },
        ..settings()
    };
    assert!(bad.validate().is_err());
}
