//! Events on a composition: random event sequences against a model (offsets, a fresh rebuild,
//! the layout map), invalid events, event sources.

mod common;

use std::collections::HashMap;

use common::{
    Damping, Distance, Inert, InputLimit, LIMIT_BARRIER_DEFAULTS, Method, PointMass, Rng, outputs,
};
use denmpc::compose::{ComponentLayout, Var, Who};
use denmpc::event::{self, Applied, TimedEvents};
use denmpc::{
    AddOptions, ComponentRef, ComposeError, Composition, Event, Handle, Kind, LayoutMap, Ocp,
    OcpDims,
};
use proptest::prelude::*;

// ---- a model of what the composition should hold -------------------------------------------

#[derive(Clone, Copy, Debug, PartialEq)]
enum Which {
    Plain,
    Limited,
    Limit(Method),
    Damping,
    Distance,
}

impl Which {
    fn boxed(self) -> Box<dyn denmpc::Component> {
        match self {
            Which::Plain => PointMass::plain(),
            Which::Limited => PointMass::limited(),
            Which::Limit(m) => InputLimit::boxed(m),
            Which::Damping => Box::new(Damping),
            Which::Distance => Box::new(Distance),
        }
    }
    fn constraint(k: u8) -> Self {
        match k % 4 {
            0 => Which::Limit(Method::Barrier),
            1 => Which::Limit(Method::Auxiliary),
            2 => Which::Limit(Method::Sigmoid),
            _ => Which::Damping,
        }
    }
}

#[derive(Clone, Debug)]
struct Item {
    which: Which,
    handle: Handle,
    name: Option<String>,
    agents: [Option<Handle>; 2],
    params: Vec<f64>,
}

#[derive(Default)]
struct Model {
    items: Vec<Item>,
    removed: Vec<Handle>,
    names: usize,
}

impl Model {
    fn agents(&self) -> Vec<&Item> {
        self.items
            .iter()
            .filter(|i| matches!(i.which, Which::Plain | Which::Limited))
            .collect()
    }

    /// A composition built from scratch with the model's components, order and parameters.
    fn rebuild(&self) -> Composition {
        let mut c = Composition::new();
        let mut new: HashMap<Handle, Handle> = HashMap::new();
        for it in &self.items {
            let opts = AddOptions {
                name: it.name.clone(),
                params: Some(it.params.clone()),
            };
            let h = match it.agents {
                [None, None] => c.add_agent(it.which.boxed(), opts),
                [Some(a), None] => c.add_constraint(it.which.boxed(), new[&a], opts),
                [Some(i), Some(j)] => c.add_coupling(it.which.boxed(), new[&i], new[&j], opts),
                _ => unreachable!(),
            };
            new.insert(it.handle, h.unwrap());
        }
        c
    }
}

#[derive(Clone, Debug)]
enum Op {
    AddAgent {
        limited: bool,
        named: bool,
    },
    AddConstraint {
        which: u8,
        agent: usize,
        by_name: bool,
    },
    AddCoupling {
        i: usize,
        j: usize,
    },
    Remove {
        pick: usize,
    },
    RemoveStale {
        pick: usize,
    },
    SetParam {
        pick: usize,
        param: usize,
        value: f64,
        bad_len: bool,
    },
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        3 => (any::<bool>(), any::<bool>()).prop_map(|(limited, named)| Op::AddAgent { limited, named }),
        3 => (any::<u8>(), any::<usize>(), any::<bool>())
            .prop_map(|(which, agent, by_name)| Op::AddConstraint { which, agent, by_name }),
        2 => (any::<usize>(), any::<usize>()).prop_map(|(i, j)| Op::AddCoupling { i, j }),
        2 => any::<usize>().prop_map(|pick| Op::Remove { pick }),
        1 => any::<usize>().prop_map(|pick| Op::RemoveStale { pick }),
        2 => (any::<usize>(), any::<usize>(), 0.1f64..2.0, proptest::bool::weighted(0.2))
            .prop_map(|(pick, param, value, bad_len)| Op::SetParam { pick, param, value, bad_len }),
    ]
}

/// Who owns each entry of `x` and `w`: (component, segment, index within the segment).
type Tag = Option<(Handle, char, usize)>;

fn tags(c: &Composition) -> (Vec<Tag>, Vec<Tag>) {
    let d = c.dims();
    let mut x = vec![None; d.nx];
    let mut w = vec![None; d.nw()];
    for &h in c.handles() {
        let l = c.layout(h).unwrap();
        for (seg, r) in [('x', l.x), ('u', l.u), ('e', l.eq), ('a', l.aux)] {
            let v = if seg == 'x' { &mut x } else { &mut w };
            for (k, i) in r.enumerate() {
                assert!(v[i].is_none(), "entry {i} owned twice");
                v[i] = Some((h, seg, k));
            }
        }
    }
    assert!(
        x.iter().chain(&w).all(Option::is_some),
        "entry owned by nobody"
    );
    (x, w)
}

/// Offsets tile every global vector in the model's order, with the components' sizes.
fn check_offsets(c: &Composition, m: &Model) {
    let handles: Vec<Handle> = m.items.iter().map(|i| i.handle).collect();
    assert_eq!(c.handles(), &handles[..]);
    let d = c.dims();
    let (mut x, mut u, mut eq, mut aux, mut p) = (0, 0, d.nu, d.nu + d.neq, 0);
    for it in &m.items {
        let l = c.layout(it.handle).unwrap();
        let info = c.info(it.handle).unwrap();
        if info.kind == Kind::Agent {
            assert_eq!(l.x, x..x + info.sides[0].states.len());
            assert_eq!(l.u, u..u + info.sides[0].controls.len());
            (x, u) = (l.x.end, l.u.end);
        } else {
            assert!(l.x.is_empty() && l.u.is_empty());
        }
        assert_eq!(l.eq, eq..eq + info.n_eq);
        eq = l.eq.end;
        assert_eq!(l.aux.start, aux);
        aux = l.aux.end;
        assert_eq!(l.params, p..p + info.n_params());
        p = l.params.end;
        assert_eq!(c.params(it.handle).unwrap(), &it.params[..]);
        assert_eq!(c.attached(it.handle).unwrap(), it.agents);
        assert_eq!(c.name(it.handle).unwrap(), it.name.as_deref());
    }
    assert_eq!((x, u, eq, aux), (d.nx, d.nu, d.nu + d.neq, d.nw()));
    assert_eq!(p, c.all_params().len());
    tags(c);
}

fn same_functions(c: &mut Composition, m: &Model, rng: &mut Rng) {
    let mut fresh = m.rebuild();
    assert_eq!(fresh.dims(), c.dims());
    let layouts = |c: &Composition| -> Vec<ComponentLayout> {
        c.snapshot()
            .entries()
            .iter()
            .map(|(_, l)| l.clone())
            .collect()
    };
    assert_eq!(layouts(&fresh), layouts(c));
    assert_eq!(fresh.all_params(), c.all_params());
    let d = c.dims();
    for _ in 0..2 {
        let x = rng.vec(d.nx, -2.0, 2.0);
        let w = rng.vec(d.nw(), 0.05, 1.5);
        let lam = rng.vec(d.nx, -1.0, 1.0);
        assert_eq!(outputs(c, &x, &w, &lam), outputs(&mut fresh, &x, &w, &lam));
    }
}

fn check_map(
    map: &LayoutMap,
    old: &(Vec<Tag>, Vec<Tag>),
    new: &(Vec<Tag>, Vec<Tag>),
    added: Option<Handle>,
) {
    for (m, o, n) in [(&map.x, &old.0, &new.0), (&map.w, &old.1, &new.1)] {
        assert_eq!(m.len(), n.len());
        for (k, &src) in m.iter().enumerate() {
            match src {
                Some(i) => assert_eq!(o[i], n[k], "entry {k} mapped from {i}"),
                None => assert_eq!(n[k].map(|t| t.0), added, "unmapped entry {k}"),
            }
        }
    }
}

/// Applies `op`: the event, the expected outcome, the model update.
fn step(c: &mut Composition, m: &mut Model, op: &Op) {
    let before = snapshot(c);
    let old_tags = tags(c);
    let agents: Vec<Item> = m.agents().into_iter().cloned().collect();
    let (event, expect_ok) = match *op {
        Op::AddAgent { limited, named } => {
            let name = named.then(|| {
                m.names += 1;
                format!("a{}", m.names)
            });
            let which = if limited {
                Which::Limited
            } else {
                Which::Plain
            };
            let ev = Event::AddAgent {
                component: which.boxed(),
                options: AddOptions {
                    name: name.clone(),
                    params: None,
                },
            };
            (ev, Some((which, name, [None, None])))
        }
        Op::AddConstraint {
            which,
            agent,
            by_name,
        } => {
            if agents.is_empty() {
                return;
            }
            let a = &agents[agent % agents.len()];
            let r = match (&a.name, by_name) {
                (Some(n), true) => ComponentRef::Name(n.clone()),
                _ => ComponentRef::Handle(a.handle),
            };
            let which = Which::constraint(which);
            let ev = Event::AddConstraint {
                component: which.boxed(),
                agent: r,
                options: AddOptions::default(),
            };
            (ev, Some((which, None, [Some(a.handle), None])))
        }
        Op::AddCoupling { i, j } => {
            if agents.is_empty() {
                return;
            }
            let (i, j) = (&agents[i % agents.len()], &agents[j % agents.len()]);
            let ev = Event::AddCoupling {
                component: Box::new(Distance),
                i: i.handle.into(),
                j: j.handle.into(),
                options: AddOptions::default(),
            };
            let ok = (i.handle != j.handle).then_some((
                Which::Distance,
                None,
                [Some(i.handle), Some(j.handle)],
            ));
            (ev, ok)
        }
        Op::Remove { pick } => {
            if m.items.is_empty() {
                return;
            }
            let h = m.items[pick % m.items.len()].handle;
            let ev = Event::Remove { target: h.into() };
            let Applied { removed, .. } = c.apply(ev).unwrap();
            let gone: Vec<Handle> = m
                .items
                .iter()
                .filter(|i| i.handle == h || i.agents.contains(&Some(h)))
                .map(|i| i.handle)
                .collect();
            assert_eq!(removed, gone);
            m.items.retain(|i| !gone.contains(&i.handle));
            m.removed.extend(gone);
            return;
        }
        Op::RemoveStale { pick } => {
            if m.removed.is_empty() {
                return;
            }
            let h = m.removed[pick % m.removed.len()];
            (Event::Remove { target: h.into() }, None)
        }
        Op::SetParam {
            pick,
            param,
            value,
            bad_len,
        } => {
            if m.items.is_empty() {
                return;
            }
            let k = pick % m.items.len();
            let h = m.items[k].handle;
            let info = c.info(h).unwrap();
            let p = info.params[param % info.params.len()];
            let values = vec![value; p.len + usize::from(bad_len)];
            let ev = Event::SetParam {
                target: h.into(),
                name: p.name.to_owned(),
                values: values.clone(),
            };
            let res = c.apply(ev);
            if bad_len {
                assert!(matches!(res, Err(ComposeError::ParamLength { .. })));
                assert_eq!(snapshot(c), before);
            } else {
                assert_eq!(res.unwrap().layout_map, None);
                m.items[k].params[p.offset..p.offset + p.len].copy_from_slice(&values);
            }
            return;
        }
    };
    let res = c.apply(event);
    match expect_ok {
        None => {
            assert!(res.is_err());
            assert_eq!(snapshot(c), before);
        }
        Some((which, name, agents)) => {
            let applied = res.unwrap();
            let h = applied.added.unwrap();
            m.items.push(Item {
                which,
                handle: h,
                name,
                agents,
                params: c.params(h).unwrap().to_vec(),
            });
            assert!(!m.removed.contains(&h), "a removed handle was reissued");
            assert_eq!(c.params(h).unwrap(), which.boxed().info().default_params);
            let new_tags = tags(c);
            check_map(
                applied.layout_map.as_ref().unwrap(),
                &old_tags,
                &new_tags,
                Some(h),
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// (c) After every event of a random sequence: offsets tile the global vectors in the
    /// model's order, the composed functions equal those of a freshly built composition with the
    /// same components and parameters, and the layout map sends each surviving entry to its old
    /// index (checked inside `step` for adds and below for removals).
    #[test]
    fn random_event_sequences(ops in proptest::collection::vec(op(), 1..24), seed in any::<u64>()) {
        let mut c = Composition::new();
        let mut m = Model::default();
        let mut rng = Rng(seed);
        for op in &ops {
            let old_tags = tags(&c);
            let old_snap = c.snapshot();
            step(&mut c, &mut m, op);
            if matches!(op, Op::Remove { .. }) {
                let map = LayoutMap::between(&old_snap, &c.snapshot());
                check_map(&map, &old_tags, &tags(&c), None);
            }
            check_offsets(&c, &m);
            same_functions(&mut c, &m, &mut rng);
        }
    }
}

// ---- invalid events -------------------------------------------------------------------------

type Snapshot = (
    OcpDims,
    Vec<Handle>,
    Vec<(
        Kind,
        Option<String>,
        ComponentLayout,
        Vec<f64>,
        [Option<Handle>; 2],
    )>,
    Vec<f64>,
);

fn snapshot(c: &Composition) -> Snapshot {
    let per = c
        .handles()
        .iter()
        .map(|&h| {
            (
                c.kind(h).unwrap(),
                c.name(h).unwrap().map(str::to_owned),
                c.layout(h).unwrap(),
                c.params(h).unwrap().to_vec(),
                c.attached(h).unwrap(),
            )
        })
        .collect();
    (c.dims(), c.handles().to_vec(), per, c.all_params().to_vec())
}

/// An event and a check of the error it must produce.
type Case = (Event, fn(&ComposeError) -> bool);

/// (d) Every invalid event returns an error with data and a message, and leaves the
/// composition unchanged.
#[test]
fn invalid_events_leave_the_composition_unchanged() {
    let mut c = Composition::new();
    let a1 = c
        .add_agent(PointMass::plain(), AddOptions::named("a1"))
        .unwrap();
    let a2 = c
        .add_agent(PointMass::limited(), AddOptions::named("a2"))
        .unwrap();
    let lim = c
        .add_constraint(
            InputLimit::boxed(Method::Barrier),
            a1,
            AddOptions::default(),
        )
        .unwrap();
    let k = c
        .add_coupling(Box::new(Distance), a1, a2, AddOptions::named("k"))
        .unwrap();
    let a3 = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    c.remove(a3).unwrap();
    // The slot of a3 is reused; a3's handle must stay dead.
    let a4 = c
        .add_agent(PointMass::plain(), AddOptions::named("a4"))
        .unwrap();
    assert_ne!(a3, a4);

    let agent = || Event::AddAgent {
        component: PointMass::plain(),
        options: AddOptions::default(),
    };
    let cases: Vec<Case> = vec![
        (
            Event::Remove {
                target: "ghost".into(),
            },
            |e| matches!(e, ComposeError::UnknownName { name, .. } if name == "ghost"),
        ),
        (Event::Remove { target: a3.into() }, |e| {
            matches!(e, ComposeError::UnknownHandle(_))
        }),
        (
            Event::SetParam {
                target: a3.into(),
                name: "m".into(),
                values: vec![1.0],
            },
            |e| matches!(e, ComposeError::UnknownHandle(_)),
        ),
        (
            Event::SetParam {
                target: a1.into(),
                name: "x_des".into(),
                values: vec![0.0; 3],
            },
            |e| {
                matches!(
                    e,
                    ComposeError::ParamLength {
                        param: Some("x_des"),
                        expected: 4,
                        found: 3,
                        ..
                    }
                )
            },
        ),
        (
            Event::SetParam {
                target: "k".into(),
                name: "nope".into(),
                values: vec![1.0],
            },
            |e| matches!(e, ComposeError::UnknownParam { component, name, .. } if name == "nope" && component.component == "Distance" && component.name.as_deref() == Some("k")),
        ),
        (
            Event::SetParam {
                target: a1.into(),
                name: "m".into(),
                values: vec![f64::NAN],
            },
            |e| matches!(e, ComposeError::NonFiniteParam { index: 0, .. }),
        ),
        (
            Event::SetParam {
                target: lim.into(),
                name: "delta".into(),
                values: vec![0.0],
            },
            |e| matches!(e, ComposeError::InvalidMethodParam { block: "limit", .. }),
        ),
        (
            Event::AddConstraint {
                component: Box::new(Damping),
                agent: k.into(),
                options: AddOptions::default(),
            },
            |e| {
                matches!(
                    e,
                    ComposeError::NotAnAgent {
                        kind: Kind::Coupling,
                        ..
                    }
                )
            },
        ),
        (
            Event::AddConstraint {
                component: Box::new(Damping),
                agent: "nobody".into(),
                options: AddOptions::default(),
            },
            |e| matches!(e, ComposeError::UnknownName { .. }),
        ),
        (
            Event::AddAgent {
                component: Box::new(Damping),
                options: AddOptions::default(),
            },
            |e| {
                matches!(
                    e,
                    ComposeError::WrongKind {
                        expected: Kind::Agent,
                        found: Kind::Constraint,
                        ..
                    }
                )
            },
        ),
        (
            Event::AddConstraint {
                component: PointMass::plain(),
                agent: a1.into(),
                options: AddOptions::default(),
            },
            |e| {
                matches!(
                    e,
                    ComposeError::WrongKind {
                        expected: Kind::Constraint,
                        found: Kind::Agent,
                        ..
                    }
                )
            },
        ),
        (
            Event::AddCoupling {
                component: Inert::needs_z(),
                i: a1.into(),
                j: a2.into(),
                options: AddOptions::default(),
            },
            |e| {
                matches!(e, ComposeError::MissingName {
                    component,
                    side: "j",
                    var: Var::State,
                    name: "z",
                    agent,
                } if component.component == "NeedsZ" && agent.component == "LimitedPointMass"
                    && agent.name.as_deref() == Some("a2"))
            },
        ),
        (
            Event::AddCoupling {
                component: Box::new(Distance),
                i: a2.into(),
                j: "a2".into(),
                options: AddOptions::default(),
            },
            |e| matches!(e, ComposeError::SelfCoupling { .. }),
        ),
        (
            Event::AddCoupling {
                component: Box::new(Distance),
                i: a2.into(),
                j: lim.into(),
                options: AddOptions::default(),
            },
            |e| {
                matches!(
                    e,
                    ComposeError::NotAnAgent {
                        kind: Kind::Constraint,
                        ..
                    }
                )
            },
        ),
        (
            Event::AddAgent {
                component: PointMass::plain(),
                options: AddOptions::default().with_params(vec![1.0; 3]),
            },
            |e| {
                matches!(
                    e,
                    ComposeError::ParamLength {
                        param: None,
                        expected: 17,
                        found: 3,
                        ..
                    }
                )
            },
        ),
        (
            Event::AddAgent {
                component: PointMass::plain(),
                options: AddOptions::named("a2"),
            },
            |e| matches!(e, ComposeError::DuplicateName(n) if n == "a2"),
        ),
        (
            Event::AddConstraint {
                component: InputLimit::boxed(Method::Auxiliary),
                agent: "a1".into(),
                options: AddOptions::default().with_params(vec![1.0, 0.0, 1e-3]),
            },
            |e| matches!(e, ComposeError::InvalidMethodParam { reason, .. } if reason.contains(" r ")),
        ),
        (
            Event::AddConstraint {
                component: Inert::bad_blocks(),
                agent: a1.into(),
                options: AddOptions::default(),
            },
            |e| {
                matches!(
                    e,
                    ComposeError::InvalidInfo { component, .. } if component.component == "BadBlocks"
                )
            },
        ),
    ];
    for (ev, check) in cases {
        let before = snapshot(&c);
        let what = format!("{ev:?}");
        let err = c.apply(ev).expect_err(&what);
        assert!(check(&err), "{what}: {err:?}");
        assert!(!err.to_string().is_empty());
        assert_eq!(snapshot(&c), before, "{what} changed the composition");
    }
    // Agent-only queries on other kinds.
    assert!(matches!(
        c.state_index(k, "x"),
        Err(ComposeError::NotAnAgent { .. })
    ));
    assert!(matches!(
        c.control_index(lim, "ux"),
        Err(ComposeError::NotAnAgent { .. })
    ));
    assert!(matches!(
        c.state_index(a1, "z"),
        Err(ComposeError::UnknownVar {
            var: Var::State,
            ..
        })
    ));
    // A valid event still works afterwards.
    assert!(c.apply(agent()).is_ok());
}

#[test]
fn error_messages_name_the_culprit() {
    let e = ComposeError::MissingName {
        component: Who::of_type("NeedsZ", None),
        side: "j",
        var: Var::State,
        name: "z",
        agent: Who::of_type("PointMass", Some("uav2")),
    };
    assert_eq!(
        e.to_string(),
        "`NeedsZ` side `j` needs state `z`, which agent `uav2` (PointMass) does not have"
    );

    // Parameter, state and component names get a suggestion when one is close.
    let mut c = Composition::new();
    let a = c
        .add_agent(PointMass::plain(), AddOptions::named("uav1"))
        .unwrap();
    let e = c.set_param(a, "x_dse", &[0.0; 4]).unwrap_err();
    assert_eq!(
        e.to_string(),
        "`uav1` (PointMass) has no parameter `x_dse`; did you mean `x_des`?"
    );
    let e = c.state_index(a, "vz").unwrap_err();
    assert_eq!(
        e.to_string(),
        "agent `uav1` (PointMass) has no state `vz`; did you mean `vx`?"
    );
    let e = c.handle("uav2").unwrap_err();
    assert_eq!(
        e.to_string(),
        "no component named `uav2`; did you mean `uav1`?"
    );
    let e = c.handle("obstacle").unwrap_err();
    assert_eq!(e.to_string(), "no component named `obstacle`");
    // Unnamed components are named by type and handle.
    let b = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    let e = c.set_param(b, "m", &[f64::NAN]).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!("parameter entry 0 of `PointMass` {b} is not finite")
    );
}

// ---- layout maps ---------------------------------------------------------------------------

#[test]
fn removing_an_agent_removes_its_constraints_and_couplings_and_maps_the_rest() {
    let mut c = Composition::new();
    let a1 = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    let a2 = c
        .add_agent(PointMass::limited(), AddOptions::default())
        .unwrap();
    let a3 = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    let l2 = c
        .add_constraint(
            InputLimit::boxed(Method::Auxiliary),
            a2,
            AddOptions::default(),
        )
        .unwrap();
    let d3 = c
        .add_constraint(Box::new(Damping), a3, AddOptions::default())
        .unwrap();
    let k12 = c
        .add_coupling(Box::new(Distance), a1, a2, AddOptions::default())
        .unwrap();
    let k31 = c
        .add_coupling(Box::new(Distance), a3, a1, AddOptions::default())
        .unwrap();
    // x: a1 0..4, a2 4..8, a3 8..12; w: u 0..6 | d3 mu 6 | a2 aux 7..9, l2 aux 9..13.
    assert_eq!(
        c.dims(),
        OcpDims {
            nx: 12,
            nu: 6,
            neq: 1,
            naux: 6
        }
    );
    let applied = c.apply(Event::Remove { target: a2.into() }).unwrap();
    assert_eq!(applied.removed, vec![a2, l2, k12]);
    assert_eq!(c.handles(), &[a1, a3, d3, k31]);
    let map = applied.layout_map.unwrap();
    let s = |r: std::ops::Range<usize>| r.map(Some).collect::<Vec<_>>();
    assert_eq!(map.x, [s(0..4), s(8..12)].concat());
    // New w: u of a1, a3 | d3's mu.
    assert_eq!(map.w, [s(0..2), s(4..6), vec![Some(6)]].concat());
    assert!(!c.contains(a2) && !c.contains(l2) && !c.contains(k12));

    // Carrying two stages of U over.
    let old: Vec<f64> = (0..26).map(f64::from).collect();
    let mut new = vec![0.0; 2 * c.dims().nw()];
    map.carry_w(&old, &mut new, -1.0);
    assert_eq!(new, [0.0, 1.0, 4.0, 5.0, 6.0, 13.0, 14.0, 17.0, 18.0, 19.0]);
}

/// Constraints and couplings without equality rows are laid out alone when appended (the
/// other entries do not move); the result is the one of a whole relayout, which a removal
/// forces: the same layout, bitwise the same functions.
#[test]
fn appended_couplings_lay_out_as_a_whole_relayout_would() {
    let build = |with_damping: bool| {
        let mut c = Composition::new();
        let a1 = c
            .add_agent(PointMass::plain(), AddOptions::default())
            .unwrap();
        let a2 = c
            .add_agent(PointMass::limited(), AddOptions::default())
            .unwrap();
        let a3 = c
            .add_agent(PointMass::plain(), AddOptions::default())
            .unwrap();
        c.add_constraint(Box::new(Damping), a1, AddOptions::default())
            .unwrap();
        c.add_constraint(
            InputLimit::boxed(Method::Auxiliary),
            a2,
            AddOptions::default(),
        )
        .unwrap();
        c.add_coupling(Box::new(Distance), a1, a2, AddOptions::default())
            .unwrap();
        c.add_coupling(Box::new(Distance), a3, a1, AddOptions::default())
            .unwrap();
        let d3 = with_damping.then(|| {
            c.add_constraint(Box::new(Damping), a3, AddOptions::default())
                .unwrap()
        });
        // Appended after an equality row, so the aux variables start behind two multipliers.
        c.add_constraint(
            InputLimit::boxed(Method::Barrier),
            a3,
            AddOptions::default(),
        )
        .unwrap();
        c.add_coupling(Box::new(Distance), a2, a3, AddOptions::default())
            .unwrap();
        if let Some(d3) = d3 {
            // Leaves the same components in the same order, laid out as a whole.
            c.apply(Event::Remove { target: d3.into() }).unwrap();
        }
        c
    };
    let (mut appended, mut whole) = (build(false), build(true));
    assert_eq!(appended.dims(), whole.dims());
    assert!(appended.dims().naux > 0 && appended.dims().neq == 1);
    let layouts = |c: &Composition| {
        (c.handles().iter())
            .map(|&h| c.layout(h).unwrap())
            .collect::<Vec<ComponentLayout>>()
    };
    assert_eq!(layouts(&appended), layouts(&whole));
    let d = appended.dims();
    let mut rng = Rng(7);
    for _ in 0..3 {
        let (x, w, lambda) = (
            rng.vec(d.nx, -1.0, 1.0),
            rng.vec(d.nw(), 0.1, 1.0),
            rng.vec(d.nx, -1.0, 1.0),
        );
        let (a, b) = (
            outputs(&mut appended, &x, &w, &lambda),
            outputs(&mut whole, &x, &w, &lambda),
        );
        let bits = |o: &common::Outputs| {
            (o.dx
                .iter()
                .chain(&o.lambda_n)
                .chain(&o.dhdx)
                .chain(&o.residual))
            .chain([&o.h])
            .map(|v| v.to_bits())
            .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b));
        assert!(a.residual.iter().all(|v| v.is_finite()) && a.residual.iter().any(|&v| v != 0.0));
    }
}

#[test]
fn maps_compose_and_identity_is_detected() {
    let mut c = Composition::new();
    let a1 = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    let s0 = c.snapshot();
    let a2 = c
        .add_agent(PointMass::limited(), AddOptions::default())
        .unwrap();
    let s1 = c.snapshot();
    c.add_constraint(
        InputLimit::boxed(Method::Auxiliary),
        a1,
        AddOptions::default(),
    )
    .unwrap();
    c.remove(a2).unwrap();
    let s2 = c.snapshot();
    let direct = LayoutMap::between(&s0, &s2);
    let via = LayoutMap::between(&s0, &s1).then(&LayoutMap::between(&s1, &s2));
    assert_eq!(direct, via);
    assert_eq!(direct.x, (0..4).map(Some).collect::<Vec<_>>());
    assert_eq!(direct.w[..2], [Some(0), Some(1)]);
    assert!(direct.w[2..].iter().all(Option::is_none));
    assert!(LayoutMap::between(&s2, &c.snapshot()).is_identity());
    assert!(LayoutMap::identity(c.dims()).is_identity());
    assert!(!direct.is_identity());
}

#[test]
fn composition_and_events_can_move_between_threads() {
    fn send<T: Send>() {}
    fn sync<T: Sync>() {}
    send::<Composition>();
    sync::<Composition>();
    send::<Event>();
    send::<event::EventSender>();
    sync::<event::EventSender>();
    send::<event::EventReceiver>();
}

#[test]
fn handles_are_generational() {
    let mut c = Composition::new();
    let a = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    c.remove(a).unwrap();
    let b = c
        .add_agent(PointMass::plain(), AddOptions::default())
        .unwrap();
    assert_ne!(a, b);
    assert!(!c.contains(a));
    assert_eq!(c.params(a), Err(ComposeError::UnknownHandle(a)));
    assert!(c.params(b).is_ok());
}

#[test]
fn parameters_by_name() {
    let mut c = Composition::new();
    let a = c
        .add_agent(PointMass::plain(), AddOptions::named("uav"))
        .unwrap();
    let l = c
        .add_constraint(InputLimit::boxed(Method::Barrier), a, AddOptions::default())
        .unwrap();
    assert_eq!(c.param(a, "u_des").unwrap(), [0.1, -0.2]);
    let applied = c
        .apply(Event::SetParam {
            target: "uav".into(),
            name: "u_des".into(),
            values: vec![0.5, 0.25],
        })
        .unwrap();
    assert_eq!(
        applied,
        Applied {
            layout_map: None,
            added: None,
            removed: vec![]
        }
    );
    assert_eq!(c.param(a, "u_des").unwrap(), [0.5, 0.25]);
    c.set_param(l, "q", &[0.5]).unwrap();
    assert_eq!(
        c.params(l).unwrap(),
        [LIMIT_BARRIER_DEFAULTS[0], 0.5, LIMIT_BARRIER_DEFAULTS[2]]
    );
    let mut w = vec![0.0; c.dims().nw()];
    c.initial_guess(&mut w);
    assert_eq!(w, [0.5, 0.25]);
    assert!(c.set_params(l, &[1.0, 1.0]).is_err());
    c.set_params(l, &[2.0, 1.0, 0.5]).unwrap();
    assert_eq!(c.param(l, "u_max").unwrap(), [2.0]);
}

// ---- event sources -------------------------------------------------------------------------

#[test]
fn timed_events_pop_in_time_order_when_due() {
    let mut t = TimedEvents::new();
    let rm = |n: &str| Event::Remove { target: n.into() };
    t.push(2.0, rm("c")).unwrap();
    t.push(1.0, rm("a")).unwrap();
    t.push(2.0, rm("d")).unwrap();
    t.push(1.5, rm("b")).unwrap();
    assert!(t.push(f64::NAN, rm("x")).is_err());
    assert_eq!(t.len(), 4);
    assert_eq!(t.next_time(), Some(1.0));
    assert!(t.pop_due(0.99).is_none());
    let names = |t: &mut TimedEvents, now: f64| -> Vec<String> {
        std::iter::from_fn(|| t.pop_due(now))
            .map(|e| match e {
                Event::Remove {
                    target: ComponentRef::Name(n),
                } => n,
                other => panic!("{other:?}"),
            })
            .collect()
    };
    assert_eq!(names(&mut t, 1.5), ["a", "b"]);
    assert_eq!(names(&mut t, 10.0), ["c", "d"]);
    assert!(t.is_empty());
}

#[test]
fn events_from_other_threads_address_new_agents_by_name() {
    let mut c = Composition::new();
    let (tx, rx) = event::channel();
    let producers: Vec<_> = (0..2)
        .map(|k| {
            let tx = tx.clone();
            std::thread::spawn(move || {
                tx.send(Event::AddAgent {
                    component: PointMass::plain(),
                    options: AddOptions::named(format!("uav{k}")),
                })
                .unwrap();
            })
        })
        .collect();
    for p in producers {
        p.join().unwrap();
    }
    tx.send(Event::AddCoupling {
        component: Box::new(Distance),
        i: "uav0".into(),
        j: "uav1".into(),
        options: AddOptions::named("link"),
    })
    .unwrap();
    let mut maps = Vec::new();
    while let Some(e) = rx.try_next() {
        maps.push(c.apply(e).unwrap().layout_map.unwrap());
    }
    assert_eq!(maps.len(), 3);
    let link = c.handle("link").unwrap();
    let [i, j] = c.attached(link).unwrap();
    assert_eq!((i, j), (c.handle("uav0").ok(), c.handle("uav1").ok()));
    assert_eq!(c.dims().nx, 8);
    drop(rx);
    assert!(
        tx.send(Event::Remove {
            target: "link".into()
        })
        .is_err()
    );
}
