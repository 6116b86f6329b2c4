//! Raw identifiers (`r#type`) name what they spell, as in Rust: the state `type` with the
//! constant `STATE_TYPE`, in every position a name can take.

denmpc_macros::agent! {
    /// An agent whose names are Rust keywords.
    pub struct RawNames {
        state x, r#type;
        control r#move;
        param r#loop = 2;
        param_set r#fast { r#loop = 3 }
        let r#let = r#loop * r#move;
        dynamics { x = r#type, r#type = r#let }
        inequality r#in: r#move * r#move <= 1, barrier(weight = 1e-3);
    }
}

denmpc_macros::coupling! {
    /// A coupling whose agents are `in` and `j`.
    pub struct RawPair {
        agent r#in { state r#type; }
        agent j { state r#type; }
        stage_cost = sq(r#in.r#type - j.r#type);
    }
}

denmpc_macros::ocp! {
    /// A fixed composition with an agent named `type`.
    pub struct RawFixed {
        agent r#type: RawNames;
        agent other: RawNames;
        coupling RawPair(r#type, other);
    }
}

#[test]
fn raw_identifiers_name_what_they_spell() {
    assert_eq!(RawNames::STATES, ["x", "type"]);
    assert_eq!(RawNames::CONTROLS, ["move"]);
    assert_eq!((RawNames::STATE_TYPE, RawNames::CONTROL_MOVE), (1, 0));
    assert_eq!((RawNames::P_LOOP, RawNames::P_IN_WEIGHT), (0..1, 1..2));
    assert_eq!(RawNames::PARAMS_FAST[RawNames::P_LOOP.start], 3.0);
    let params: Vec<&str> = RawNames::INFO.params.iter().map(|p| p.name).collect();
    assert_eq!(params, ["loop", "in.weight", "in.delta"]);
    assert_eq!(RawNames::INFO.inequalities[0].name, "in");
    assert_eq!(RawPair::INFO.sides[0].name, "in");
    assert_eq!(RawPair::STATES_I, ["type"]);
    // The dynamics read the names: d type/dt = loop * move.
    let mut dx = [0.0; 2];
    RawNames::dynamics(0.0, &[0.0, 5.0], &[0.5], &RawNames::DEFAULT_PARAMS, &mut dx);
    assert_eq!(dx, [5.0, 1.0]);
    // The fixed composition binds the coupling to agent `type` by name.
    assert_eq!(RawFixed::AGENTS, ["type", "other"]);
    assert_eq!((RawFixed::X_TYPE, RawFixed::X_OTHER), (0, 2));
    let modular = RawFixed::default()
        .modular()
        .expect("the modular twin composes");
    let _ = modular;
}
